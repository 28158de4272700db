"""The executed figures of a mission, in the terms of chapter 5: the one place they are computed.

``fleet run`` (``summary.json``, from what the launcher saw on the bus) and ``fleet analyze``
(from the MCAP log) each observe what happened and reduce it to a :class:`MissionRecord`;
:func:`mission_figures` turns that record into the figures, with the same rules for both:

- a vehicle departs at its first plan's valid-from time (0 when it never had a plan) and
  arrives at its first ``arrived`` state; its travel time T_i is the difference;
- the fleet has met when every vehicle the latest plan expects, and every vehicle that arrived,
  has arrived; only then are the waits and the fleet sums defined;
- the wait of a vehicle is dT_i = max_j T_j - T_i over the arrival times (5-4);
- its energy is the energy it used between departure and arrival (5-9), its waiting energy
  V_i^3 K_i dT_i (5-11) with its latest plan's water speed and its drag constant;
- M = sum T_i (5-3), S = sum dT_i (5-4), E = sum of the energies (5-10), e = sum of the waiting
  energies (5-11), each over the arrived vehicles in the order of their ids.

The planned counterparts (from the planner's paths) are
:class:`coordinator.planning.rendezvous.FleetFigures`. This module is pure (no I/O, no clock);
it lives in the front door because only the front door measures executed runs.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from protocols.messages import Plan
from protocols.units import NS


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

    @classmethod
    def from_plans(cls, first: Plan | None, latest: Plan | None, arrival_s: float | None,
                   energy_at_departure: float, energy_at_arrival: float | None,
                   drag_constant: float = 1.0) -> VehicleRecord:
        """The record of a vehicle from its first and latest plans and its observations."""
        return cls(
            departure_s=first.valid_from_ns / NS if first is not None else None,
            arrival_s=arrival_s,
            energy_at_departure=energy_at_departure,
            energy_at_arrival=energy_at_arrival,
            planned_arrival_s=float(first.times_ns[-1] / NS) if first is not None else None,
            speed_mps=float(latest.speed_mps) if latest is not None else None,
            drag_constant=drag_constant)


@dataclass(frozen=True)
class MissionRecord:
    """What happened in a run: every observed vehicle (in the order the figures list them) and
    the vehicles the latest plan expects at the rendezvous."""

    vehicles: Mapping[str, VehicleRecord]
    expected: frozenset[str] = frozenset()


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
    """The fleet's executed figures (``None`` unless every expected vehicle arrived)."""

    all_met: bool
    M: float | None
    S: float | None
    E: float | None
    e: float | None
    vehicles: Mapping[str, VehicleFigures]

    @property
    def S_over_M(self) -> float | None:
        """The waiting share of the travel time, S / M."""
        return (self.S / self.M) if self.all_met and self.M and self.S is not None else None


def newest_plan(plans: Iterable[Plan]) -> Plan | None:
    """The plan with the highest (epoch, sequence); the first of equals; None if none."""
    return max(plans, key=lambda p: (p.epoch, p.sequence), default=None)


def mission_figures(record: MissionRecord) -> MissionFigures:
    """Departure, arrival, travel time, wait and energy per vehicle, and M (5-3), S (5-4),
    E (5-10) and e (5-11) of the fleet, from what happened."""
    arrivals = {vid: v.arrival_s for vid, v in record.vehicles.items() if v.arrival_s is not None}
    fleet = set(record.expected) | set(arrivals)
    met = bool(fleet) and fleet <= set(arrivals)
    last = max(arrivals.values()) if arrivals else None
    vehicles = {vid: _vehicle_figures(v, last if met else None)
                for vid, v in record.vehicles.items()}
    if not met:
        return MissionFigures(False, None, None, None, None, vehicles)
    arrived = [vehicles[vid] for vid in sorted(arrivals)]
    energies = [v.energy for v in arrived]
    return MissionFigures(
        True,
        M=float(sum(v.travel_time_s or 0.0 for v in arrived)),
        S=float(sum(v.waiting_s or 0.0 for v in arrived)),
        E=float(sum(x for x in energies if x is not None)) if None not in energies else None,
        e=float(sum(v.waiting_energy or 0.0 for v in arrived)),
        vehicles=vehicles)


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
