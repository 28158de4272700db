"""The Zenoh key space (DESIGN.md section 5): every key expression the fleet uses, in one place.

``fleet/<id>/...`` is what a vehicle publishes or receives as a member of the fleet;
``sim/...`` is the simulated world's side (a real vehicle's sensors and actuators);
``ocean/...`` the currents and obstacles the simulator publishes; presence through liveliness
tokens under ``fleet/alive/``.
"""

from __future__ import annotations

import re

ALL = "**"
CLOCK = "sim/clock"
CURRENTS = "ocean/currents"            # forecast: published on change, and a queryable
OBSTACLES = "ocean/obstacles"          # every obstacle the simulator knows (ground truth)
EVENTS = "fleet/events"
COORDINATOR_STATUS = "fleet/coordinator/status"
ALIVE = "fleet/alive"

_ID = re.compile(r"^[A-Za-z0-9_-]{1,64}$")


def valid_id(name: str) -> bool:
    """Vehicle and component ids are 1-64 letters, digits, '_' or '-' (no key separators)."""
    return bool(_ID.match(name))


def check_id(name: str) -> str:
    if not valid_id(name):
        raise ValueError(f"id {name!r}: use 1-64 letters, digits, '_' or '-'")
    return name


def state(vehicle: str) -> str:
    return f"fleet/{vehicle}/state"


def plan(vehicle: str) -> str:
    return f"fleet/{vehicle}/plan"


def mavlink(vehicle: str) -> str:
    return f"fleet/{vehicle}/mavlink"


def nav(vehicle: str) -> str:
    return f"sim/{vehicle}/nav"


def command(vehicle: str) -> str:
    return f"sim/{vehicle}/command"


def adcp(vehicle: str) -> str:
    return f"sim/{vehicle}/adcp"


def detections(vehicle: str) -> str:
    return f"sim/{vehicle}/detections"


def ack(participant: str) -> str:
    return f"sim/ack/{participant}"


def alive(name: str) -> str:
    return f"{ALIVE}/{name}"


def vehicle_of(key: str) -> str | None:
    """The vehicle id in ``fleet/<id>/...`` or ``sim/<id>/...``, else None."""
    parts = key.split("/")
    if len(parts) == 3 and parts[0] in ("fleet", "sim") and valid_id(parts[1]):
        return parts[1]
    return None


def alive_name(key: str) -> str | None:
    parts = key.split("/")
    if len(parts) == 3 and f"{parts[0]}/{parts[1]}" == ALIVE:
        return parts[2]
    return None
