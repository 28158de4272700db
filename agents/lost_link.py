"""What a vehicle does when no coordinator has been alive for a while (the lost-link policy)."""

from __future__ import annotations

from enum import StrEnum


class LostLinkPolicy(StrEnum):
    """Go on with the last plan, hold station, or (an AUV) surface and hold there."""

    CONTINUE = "continue"
    HOLD = "hold"
    SURFACE = "surface"
