"""The kinds of vehicle in a fleet, as every layer names them (on the wire, in the world model,
in the planner and in scenario files)."""

from __future__ import annotations

from enum import StrEnum


class VehicleKind(StrEnum):
    """An autonomous underwater vehicle, or a surface vehicle (an ASV stays at z = 0)."""

    AUV = "auv"
    ASV = "asv"
