"""When the mission is over: every vehicle of the latest plan has arrived (pure).

Only the simulator ends a mission (:mod:`protocols.authority`). It keeps this tally from what
the wire says: the newest plan on any ``fleet/<id>/plan`` key names the fleet that is to meet
(a lost vehicle the coordinator re-planned without is no longer in it), and each vehicle's own
state key says whether that vehicle has arrived. Nobody else's word counts.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from protocols.messages import Plan, VehicleState


@dataclass(frozen=True)
class MissionTally:
    """The newest plan's version and fleet, and the vehicles that have reported arrival."""

    version: tuple[int, int] = (-1, -1)
    fleet: tuple[str, ...] = ()
    arrived: frozenset[str] = frozenset()

    @property
    def complete(self) -> bool:
        """Every vehicle of the newest plan has arrived (and there is a plan)."""
        return bool(self.fleet) and set(self.fleet) <= self.arrived


def with_plan(tally: MissionTally, plan: Plan) -> MissionTally:
    """The tally once ``plan`` (from a coordinator) is seen: a newer (epoch, sequence) names
    the fleet that is to meet."""
    version = (plan.epoch, plan.sequence)
    if version <= tally.version:
        return tally
    return replace(tally, version=version, fleet=tuple(plan.fleet) or (plan.vehicle,))


def with_state(tally: MissionTally, state: VehicleState) -> MissionTally:
    """The tally once a vehicle's state report, taken from its own state key, is seen: arrival
    is for good."""
    if state.mode == "arrived" and state.arrived_ns >= 0 and state.vehicle not in tally.arrived:
        return replace(tally, arrived=tally.arrived | {state.vehicle})
    return tally
