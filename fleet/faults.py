"""Fault drills of ``fleet run --fault kill:TARGET@WHEN`` (DESIGN.md section 4).

TARGET is a vehicle id, ``coordinator`` or ``recorder``; ``hang:TARGET@WHEN`` (an addition)
stops the process instead (SIGSTOP), to show that a hung component is noticed through its
liveliness lease, not only a dead one. WHEN is sim seconds (``3600``,
``3600s``) or a percentage of the planned mission time (``50%``: of the first plan's
rendezvous time). The launcher SIGKILLs the target's process when the sim clock passes WHEN,
then watches the bus: for a vehicle, when the coordinator declares it lost and whether it
re-planned the survivors, then restarts the agent and watches it rejoin and get a plan; for the
coordinator with a standby, when the standby took the lead and sent its first plan.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

from fleet.errors import FleetInputError

FORMS = ("kill:VEHICLE_ID@SECONDS", "kill:VEHICLE_ID@N%", "kill:coordinator@SECONDS|N%",
         "kill:recorder@SECONDS|N%", "hang:VEHICLE_ID|coordinator@SECONDS|N%")
_SPEC = re.compile(r"^(kill|hang):([A-Za-z0-9_-]+)@([0-9]+(?:\.[0-9]*)?)(s|%)?$")


@dataclass(frozen=True)
class FaultSpec:
    """``kill`` is SIGKILL (a crash: its connections close at once); ``hang`` is SIGSTOP (a
    hung process: only the liveliness lease notices it)."""

    text: str
    target: str
    value: float
    percent: bool
    action: str = "kill"

    def due(self, sim_t: float, mission_s: float | None) -> bool:
        if self.percent:
            return mission_s is not None and sim_t >= self.value / 100.0 * mission_s
        return sim_t >= self.value


def parse_fault(text: str, vehicles: tuple[str, ...]) -> FaultSpec:
    m = _SPEC.match(text.strip())
    if m is None:
        raise FleetInputError(f"--fault {text!r}: expected one of {', '.join(FORMS)}")
    action, target, value, unit = m.group(1), m.group(2), float(m.group(3)), m.group(4)
    if target not in vehicles and target not in ("coordinator", "recorder"):
        raise FleetInputError(f"--fault {text!r}: unknown target {target!r}; valid: "
                              f"{', '.join(vehicles + ('coordinator', 'recorder'))}")
    if unit == "%" and not 0.0 <= value <= 100.0:
        raise FleetInputError(f"--fault {text!r}: a percentage in 0..100")
    if action == "hang" and target == "recorder":
        raise FleetInputError(f"--fault {text!r}: hang takes a vehicle or the coordinator")
    return FaultSpec(text, target, value, unit == "%", action)


@dataclass
class Drill:
    """One fault as it happened (wall-clock seconds relative to the kill)."""

    spec: FaultSpec
    killed_wall: float | None = None
    killed_sim: float | None = None
    detected_wall: float | None = None
    replanned: bool = False
    takeover_wall: float | None = None
    first_plan_wall: float | None = None
    restarted_wall: float | None = None
    rejoined_wall: float | None = None
    replanned_on_rejoin: bool = False
    notes: list[str] = field(default_factory=list)

    def report(self) -> dict:
        def after(t):
            return None if t is None or self.killed_wall is None else t - self.killed_wall
        out = {"fault": self.spec.text, "target": self.spec.target,
               "killed_at_sim_s": self.killed_sim, "detected_after_s": after(self.detected_wall),
               "replanned": self.replanned}
        if self.spec.target == "coordinator":
            out["takeover_after_s"] = after(self.takeover_wall)
            out["first_plan_after_s"] = after(self.first_plan_wall)
        if self.restarted_wall is not None:
            out["restarted_after_s"] = after(self.restarted_wall)
            out["rejoined_after_s"] = after(self.rejoined_wall)
            out["replanned_on_rejoin"] = self.replanned_on_rejoin
        if self.notes:
            out["notes"] = self.notes
        return out
