"""The executed figures of a mission, in the terms of chapter 5: the one place they are computed.

``fleet analyze`` reduces the MCAP log to a :class:`MissionRecord`; ``fleet run`` does the same
with the same code once its recorder has stopped (``summary.json`` is computed from the log, and
from what the launcher saw on the bus only when the log is incomplete, after a recorder drill).
:func:`mission_figures` turns that record into the figures, with the same rules for both:

- a vehicle departs at its first plan's valid-from time (0 when it never had a plan), or, when
  its plan held it at its start until a planned departure (``departure_window``, 6.3.3), at its
  first state after that hold; it arrives at its first ``arrived`` state; its travel time T_i
  is the difference;
- the fleet has met when every vehicle of the scenario (``MissionRecord.expected``), and every
  other vehicle that arrived, has arrived: a vehicle the latest plan dropped (lost, never
  rejoined) still counts; only then are the waits and the fleet sums defined; each vehicle
  that has not arrived gets a reason (``MissionFigures.not_met``);
- the wait of a vehicle is dT_i = max_j T_j - T_i over the arrival times (5-4);
- its energy is the energy it used between departure and arrival (5-9), its waiting energy
  V_i^3 K_i dT_i (5-11) with its latest plan's water speed and its drag constant;
- M = sum T_i (5-3), S = sum dT_i (5-4), E = sum of the energies (5-10), e = sum of the waiting
  energies (5-11), each over the arrived vehicles in the order of their ids.

The plan count has one meaning everywhere (:func:`plan_counts`): ``plans_published`` is the
number of plans the coordinators published (one per feasible planning round, the first plan
included; each round sends one plan to every member), ``planning_rounds`` also counts the rounds
that found no feasible rendezvous and published nothing. Both come from the coordinators'
``replanned`` events.

The planned counterparts (from the planner's paths) are
:class:`coordinator.planning.rendezvous.FleetFigures`. This module is pure (no I/O, no clock);
it lives in the front door because only the front door measures executed runs.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

from protocols.messages import Plan, VehicleState
from protocols.units import NS

#: Each plan a vehicle was sent, as (valid_from_ns, (epoch, sequence), planned departure ns).
PlanDeparture = tuple[int, tuple[int, int], int]


@dataclass(frozen=True)
class VehicleRecord:
    """What one vehicle did, as observed (times in seconds of sim time).

    ``energy_at_arrival`` is known when, and only when, the vehicle has arrived.
    """

    departure_s: float | None = None          # its first plan's valid-from; None: never planned
    arrival_s: float | None = None            # its first arrival; None: not arrived
    energy_at_departure: float = 0.0          # energy counter when it set off
    energy_at_arrival: float | None = None    # energy counter at its arrival
    planned_arrival_s: float | None = None    # the arrival its first plan promised
    speed_mps: float | None = None            # its latest plan's water speed
    drag_constant: float = 1.0                # K of (5-9) and (5-11)
    replanned_arrival_s: float | None = None  # the arrival its latest plan promised
    lost_s: float | None = None               # when a coordinator last declared it lost
    rejoined_s: float | None = None           # when it rejoined after that loss; None: never
    planned_departure_s: float | None = None  # the departure of the plan in force when it left

    @classmethod
    def from_plans(cls, first: Plan | None, latest: Plan | None, arrival_s: float | None,
                   energy_at_departure: float, energy_at_arrival: float | None,
                   drag_constant: float = 1.0,
                   membership: tuple[float | None, float | None] = (None, None),
                   departed_s: float | None = None,
                   planned_departure_s: float | None = None) -> VehicleRecord:
        """The record of a vehicle from its first and latest plans and its observations;
        ``membership`` is (lost_s, rejoined_s) from :func:`membership`; ``departed_s`` the end of
        a hold at its start before a planned departure (None: it set off with its first plan)
        and ``planned_departure_s`` the departure the plan in force then promised (None: the
        first plan's)."""
        if planned_departure_s is None and first is not None:
            planned_departure_s = float(first.times_ns[0] / NS)
        if departed_s is None and first is not None:
            departed_s = first.valid_from_ns / NS
        return cls(
            departure_s=departed_s,
            arrival_s=arrival_s,
            energy_at_departure=energy_at_departure,
            energy_at_arrival=energy_at_arrival,
            planned_arrival_s=float(first.times_ns[-1] / NS) if first is not None else None,
            speed_mps=float(latest.speed_mps) if latest is not None else None,
            drag_constant=drag_constant,
            replanned_arrival_s=float(latest.times_ns[-1] / NS) if latest is not None else None,
            lost_s=membership[0], rejoined_s=membership[1],
            planned_departure_s=planned_departure_s)


@dataclass(frozen=True)
class MissionRecord:
    """What happened in a run: every observed vehicle (in the order the figures list them),
    the vehicles that must meet (the scenario's), the newest plan's rendezvous point and the
    plan counts of :func:`plan_counts`."""

    vehicles: Mapping[str, VehicleRecord]
    expected: frozenset[str] = frozenset()
    rendezvous_point: tuple[float, ...] | None = None
    plans_published: int = 0
    planning_rounds: int = 0


@dataclass(frozen=True)
class VehicleFigures:
    """One vehicle's executed figures; ``None`` where they are not defined (not arrived, or
    the fleet has not met for the wait)."""

    departure_s: float | None
    arrival_s: float | None
    met: bool
    travel_time_s: float | None
    waiting_s: float | None
    energy: float | None
    waiting_energy: float | None


@dataclass(frozen=True)
class MissionFigures:
    """The fleet's executed figures (``None`` unless every expected vehicle arrived);
    ``not_met`` says, for each expected vehicle that did not arrive, why (as far as the record
    tells)."""

    all_met: bool
    M: float | None
    S: float | None
    E: float | None
    e: float | None
    vehicles: Mapping[str, VehicleFigures]
    not_met: Mapping[str, str] = field(default_factory=dict)

    @property
    def S_over_M(self) -> float | None:
        """The waiting share of the travel time, S / M."""
        return (self.S / self.M) if self.all_met and self.M and self.S is not None else None


def newest_plan(plans: Iterable[Plan]) -> Plan | None:
    """The plan with the highest (epoch, sequence); the first of equals; None if none."""
    return max(plans, key=lambda p: (p.epoch, p.sequence), default=None)


def has_arrived(state: VehicleState) -> bool:
    """Whether a vehicle's own state report says it has arrived (its first such report is its
    arrival)."""
    return state.mode == "arrived" and state.arrived_ns >= 0


def plan_departure(plan: Plan) -> PlanDeparture:
    """What :func:`vehicle_record` keeps of each plan a vehicle was sent."""
    return plan.valid_from_ns, (plan.epoch, plan.sequence), int(plan.times_ns[0])


def vehicle_record(states: Sequence[tuple[int, VehicleState]], first: Plan | None,
                   latest: Plan | None, plans: Sequence[PlanDeparture] = (),
                   drag_constant: float = 1.0,
                   membership: tuple[float | None, float | None] = (None, None)
                   ) -> VehicleRecord:
    """One vehicle's record from what it reported and was sent, the same for a log
    (``fleet analyze``) and for the launcher's watch of the bus: ``states`` (stamp ns, state)
    in the order received, up to its arrival at least; its first and latest plans and every
    plan's :func:`plan_departure`. It arrives at its first :func:`has_arrived` state; it
    departs at its first plan's valid-from, or at the end of a hold at its start
    (:func:`departure`); its energy at departure is that of its last state stamped at or
    before then."""
    arrived = next((s for _, s in states if has_arrived(s)), None)
    dep_ns = first.valid_from_ns if first is not None else 0
    held = departure(((stamp, s.mode) for stamp, s in states), dep_ns)
    dep_ns = held if held is not None else dep_ns
    before = [s for stamp, s in states if stamp <= dep_ns]
    return VehicleRecord.from_plans(
        first, latest, arrived.arrived_ns / NS if arrived is not None else None,
        before[-1].energy if before else 0.0,
        arrived.energy if arrived is not None else None,
        drag_constant, membership, held / NS if held is not None else None,
        _planned_departure(plans, dep_ns))


def _planned_departure(plans: Sequence[PlanDeparture], departed_ns: int) -> float | None:
    """The departure (s) the plan in force at ``departed_ns`` promised: the newest plan valid
    by then (the first plan when none was yet); None without plans."""
    valid = [p for p in plans if p[0] <= departed_ns] or list(plans[:1])
    return max(valid, key=lambda p: p[1])[2] / NS if valid else None


def departure(states: Iterable[tuple[int, str]], valid_from_ns: int) -> int | None:
    """When a vehicle that held at its start for its planned departure set off: the stamp (ns)
    of its first state after its first ``holding`` one (from ``valid_from_ns`` on) that is not
    ``holding``; None when it never held (or never left). ``states`` are (stamp, mode) in
    order."""
    held = False
    for stamp, mode in states:
        if stamp < valid_from_ns:
            continue
        if mode == "holding":
            held = True
        elif held:
            return stamp
    return None


def _coordinator(event: Mapping) -> bool:
    return str(event.get("sender", "")).startswith("coordinator")


def membership(events: Iterable[Mapping]) -> dict[str, tuple[float | None, float | None]]:
    """Per vehicle, from the coordinators' ``vehicle-lost`` / ``vehicle-joined`` events
    (dicts with ``t``, ``event``, ``subject``, ``sender``, in the order they happened): when it
    was last declared lost and when it rejoined after that (None: it never did)."""
    out: dict[str, tuple[float | None, float | None]] = {}
    for e in events:
        if not _coordinator(e):
            continue
        vid, t = str(e.get("subject")), float(e.get("t", 0.0))
        if e.get("event") == "vehicle-lost":
            out[vid] = (t, None)
        elif e.get("event") == "vehicle-joined" and vid in out and out[vid][1] is None:
            out[vid] = (out[vid][0], t)
    return out


def plan_counts(events: Iterable[Mapping]) -> tuple[int, int]:
    """(plans published, planning rounds) from the coordinators' ``replanned`` events: a round
    that found no feasible rendezvous says ``infeasible: ...`` and publishes no plan."""
    rounds = [e for e in events if e.get("event") == "replanned" and _coordinator(e)]
    published = [e for e in rounds if not str(e.get("detail", "")).startswith("infeasible")]
    return len(published), len(rounds)


def mission_figures(record: MissionRecord) -> MissionFigures:
    """Departure, arrival, travel time, wait and energy per vehicle, and M (5-3), S (5-4),
    E (5-10) and e (5-11) of the fleet, from what happened."""
    arrivals = {vid: v.arrival_s for vid, v in record.vehicles.items() if v.arrival_s is not None}
    fleet = set(record.expected) | set(arrivals)
    met = bool(fleet) and fleet <= set(arrivals)
    last = max(arrivals.values()) if arrivals else None
    vehicles = {vid: _vehicle_figures(v, last if met else None)
                for vid, v in record.vehicles.items()}
    missing = [vid for vid in record.vehicles if vid in fleet and vid not in arrivals]
    missing += sorted(fleet - set(record.vehicles))
    not_met = {vid: _why_not(record.vehicles.get(vid)) for vid in missing}
    if not met:
        return MissionFigures(False, None, None, None, None, vehicles, not_met)
    arrived = [vehicles[vid] for vid in sorted(arrivals)]
    energies = [v.energy for v in arrived]
    return MissionFigures(
        True,
        M=float(sum(v.travel_time_s or 0.0 for v in arrived)),
        S=float(sum(v.waiting_s or 0.0 for v in arrived)),
        E=float(sum(x for x in energies if x is not None)) if None not in energies else None,
        e=float(sum(v.waiting_energy or 0.0 for v in arrived)),
        vehicles=vehicles)


def _why_not(v: VehicleRecord | None) -> str:
    """Why a vehicle that must meet has no arrival, as far as its record tells."""
    if v is None:
        return "never observed"
    if v.lost_s is not None and v.rejoined_s is None:
        return f"lost at t = {v.lost_s:.0f} s, never rejoined; no arrival"
    if v.lost_s is not None:
        return f"lost at t = {v.lost_s:.0f} s, rejoined at t = {v.rejoined_s:.0f} s; no arrival"
    if v.departure_s is None:
        return "never planned; no arrival"
    return "no arrival"


def _vehicle_figures(v: VehicleRecord, last: float | None) -> VehicleFigures:
    """One vehicle's figures; ``last`` is the fleet's last arrival once all have met."""
    if v.arrival_s is None:
        return VehicleFigures(v.departure_s, None, False, None, None, None, None)
    travel = v.arrival_s - (v.departure_s if v.departure_s is not None else 0.0)
    energy = (v.energy_at_arrival - v.energy_at_departure
              if v.energy_at_arrival is not None else None)
    wait = last - v.arrival_s if last is not None else None
    waiting_energy = (v.speed_mps ** 3 * v.drag_constant * wait
                      if wait is not None and v.speed_mps is not None else None)
    return VehicleFigures(v.departure_s, v.arrival_s, True, travel, wait, energy, waiting_energy)
