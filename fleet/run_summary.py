"""``summary.json`` and the printed summary of ``fleet run``, from a plain record of the run.

The launcher builds a :class:`RunRecord` once the run is over: what it saw on the bus
(:class:`BusObservations`), its children (:class:`ChildRecord`), the statistics every component
wrote, and the fault drills' reports. :func:`summarise` reads only that record. The executed
figures (departure, arrival, wait, energy, M, S, E) come from
:func:`fleet.mission_figures.mission_figures`, the same function ``fleet analyze`` uses on the log.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from fleet.mission_figures import (MissionFigures, MissionRecord, VehicleRecord,
                                   mission_figures)
from protocols.messages import Plan, VehicleState
from protocols.units import NS


@dataclass(frozen=True)
class BusObservations:
    """What the launcher learnt from the bus during the run (times in seconds of sim time)."""

    vehicles: tuple[str, ...]                       # the scenario's vehicles, in its order
    sim_t: float = 0.0                              # the last clock tick seen
    expected: frozenset[str] = frozenset()          # whom the latest plan expects to meet
    first_plans: Mapping[str, Plan] = field(default_factory=dict)
    plans: Mapping[str, Plan] = field(default_factory=dict)    # the latest plan of each
    states: Mapping[str, VehicleState] = field(default_factory=dict)   # the last state of each
    arrivals: Mapping[str, float] = field(default_factory=dict)
    energy_at_departure: Mapping[str, float] = field(default_factory=dict)
    energy_at_arrival: Mapping[str, float] = field(default_factory=dict)
    events: tuple[dict, ...] = ()


@dataclass(frozen=True)
class ChildRecord:
    """One component process of the run, as the launcher left it."""

    name: str
    role: str
    pid: int | None
    pids: tuple[int, ...]          # every process it ran as (restarts by a drill add one each)
    exit_code: int | None
    log: Path
    killed: bool                   # by a fault drill: its death was expected


@dataclass(frozen=True)
class RunRecord:
    """Everything ``summary.json`` reports, as plain data."""

    scenario: str
    seed: int
    stop_reason: str
    out: Path
    bus: BusObservations
    children: tuple[ChildRecord, ...] = ()
    stats: Mapping[str, dict] = field(default_factory=dict)   # per child ({} when unreadable)
    coordinator_on: str | None = None       # the vehicle whose agent hosts the coordinator
    faults: tuple[dict, ...] = ()           # each fault drill's report
    memory: Mapping[str, dict] = field(default_factory=dict)   # resident memory per component


def mission_record(bus: BusObservations) -> MissionRecord:
    """The executed-figures record of what the launcher saw: the scenario's vehicles, then any
    other that arrived."""
    ids = list(bus.vehicles) + sorted(set(bus.arrivals) - set(bus.vehicles))
    return MissionRecord(
        {vid: VehicleRecord.from_plans(bus.first_plans.get(vid), bus.plans.get(vid),
                                       bus.arrivals.get(vid),
                                       bus.energy_at_departure.get(vid, 0.0),
                                       bus.energy_at_arrival.get(vid))
         for vid in ids},
        bus.expected)


def summarise(run: RunRecord, wall: float) -> dict:
    """``summary.json`` of a finished run: what the launcher saw on the bus and what every
    component wrote as its statistics (DESIGN.md section 4 keys, plus extras)."""
    bus, stats = run.bus, run.stats
    sim_seconds = float(stats.get("sim", {}).get("sim_seconds", bus.sim_t))
    figures = mission_figures(mission_record(bus))
    coordinator = stats.get("coordinator") or stats.get(run.coordinator_on or "", {}).get(
        "coordinator", {})
    return {
        "scenario": run.scenario, "seed": run.seed,
        "all_met": figures.all_met, "stop_reason": run.stop_reason,
        "wall_seconds": wall, "sim_seconds": sim_seconds,
        "real_time_factor": sim_seconds / wall if wall > 0 else None,
        "M": figures.M, "S": figures.S, "E": figures.E, "S_over_M": figures.S_over_M,
        "planned": _planned(coordinator),
        "rendezvous_point": [float(x) for x in next(iter(bus.plans.values())).rendezvous_point]
        if bus.plans else None,
        "replans": len(coordinator.get("plans", []))
        + len(stats.get("coordinator-standby", {}).get("plans", [])),
        "vehicles": _vehicles(bus, figures),
        "components": _components(run),
        "faults": list(run.faults),
        "memory": dict(run.memory),
        "events": list(bus.events),
        "rejected_messages": {c.name: _rejected(stats[c.name]) for c in run.children
                              if stats.get(c.name)},
        "log": "run.mcap",
    }


def _vehicles(bus: BusObservations, figures: MissionFigures) -> dict:
    """Per scenario vehicle: plans against execution, and where it ended."""
    out = {}
    for vid in bus.vehicles:
        first, latest = bus.first_plans.get(vid), bus.plans.get(vid)
        state = bus.states.get(vid)
        f = figures.vehicles[vid]
        out[vid] = {
            "departure_s": f.departure_s,
            "travel_time_s": f.travel_time_s,
            "planned_arrival_s": float(first.times_ns[-1] / NS) if first is not None else None,
            "replanned_arrival_s": float(latest.times_ns[-1] / NS) if latest is not None
            else None,
            "arrival_s": f.arrival_s,
            "met": f.met,
            "waiting_s": f.waiting_s,
            "energy": f.energy,
            "speed_mps": float(latest.speed_mps) if latest is not None else None,
            "final_mode": state.mode if state else None,
            "final_position": [float(x) for x in state.position] if state else None,
        }
    return out


def _planned(coordinator: dict) -> dict:
    """The coordinator's first plan's figures, as it reported them."""
    first_plan = (coordinator.get("plans") or [{}])[0]
    return {key: first_plan.get(key) for key in ("M", "S", "E", "rendezvous_point",
                                                 "rendezvous_time_s", "planner_seconds")}


def _components(run: RunRecord) -> dict:
    """Per child: its process, role, exit code and log; restarts and drill kills marked."""
    components = {}
    for c in run.children:
        entry: dict = {"pid": c.pid, "role": c.role, "exit_code": c.exit_code,
                       "log": str(c.log.relative_to(run.out))}
        if len(c.pids) > 1:
            entry["pids"] = list(c.pids)
        if c.killed or len(c.pids) > 1:
            entry["killed_by_drill"] = True
        components[c.name] = entry
    return components


def _rejected(stats: dict) -> int:
    """Rejected messages of a component (or of the services sharing its process)."""
    if "inbox" in stats:
        return int(stats["inbox"].get("rejected_total", 0))
    return sum(_rejected(v) for v in stats.values() if isinstance(v, dict))


def summary_text(summary: dict) -> str:
    """The readable summary ``fleet run`` prints."""
    lines = [f"fleet run {summary['scenario']} (seed {summary['seed']}): "
             f"{'ALL MET' if summary['all_met'] else 'NOT ALL MET'} ({summary['stop_reason']})",
             f"  {summary['sim_seconds'] / 3600:.2f} h of sim time in "
             f"{summary['wall_seconds']:.1f} s wall ({summary['real_time_factor'] or 0:.0f}x "
             f"real time), {summary['replans']} plans"]
    if summary["rendezvous_point"]:
        lines.append(f"  rendezvous point {[round(x) for x in summary['rendezvous_point']]}")
    lines.append(f"  {'vehicle':<10}{'planned s':>11}{'arrived s':>11}{'wait s':>9}{'energy':>12}")
    for vid, v in summary["vehicles"].items():
        lines.append(f"  {vid:<10}{_fmt(v['planned_arrival_s']):>11}{_fmt(v['arrival_s']):>11}"
                     f"{_fmt(v['waiting_s'], 1):>9}{_fmt(v['energy']):>12}")
    if summary["M"] is not None:
        lines.append(f"  executed M {summary['M']:.0f} s, S {summary['S']:.1f} s "
                     f"({100 * summary['S_over_M']:.2f} % of M), E {summary['E']:.0f}")
    p = summary["planned"]
    if p.get("M") is not None:
        lines.append(f"  planned  M {p['M']:.0f} s, S {p['S']:.1f} s, E {p['E']:.0f}")
    return "\n".join(lines)


def _fmt(x: float | None, places: int = 0) -> str:
    return "-" if x is None else f"{x:.{places}f}"
