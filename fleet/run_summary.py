"""``summary.json`` and the printed summary of ``fleet run``, from a plain record of the run.

The launcher builds a :class:`RunRecord` once the run is over and its recorder has stopped:
the log's :class:`~fleet.mission_figures.MissionRecord` (read with ``fleet analyze``'s code,
:func:`fleet.analysis.mission_record`), what it saw on the bus (:class:`BusObservations`), its
children (:class:`ChildRecord`), the statistics every component wrote, and the fault drills'
reports. :func:`summarise` reads only that record. The executed figures (departure, arrival,
wait, energy, M, S, E, e, the plan counts) come from :func:`fleet.mission_figures.mission_figures`
on the log's record, so ``summary.json`` and ``fleet analyze`` of the same log agree exactly;
only when the log does not hold the whole run (a recorder drill, an unreadable file, a log
that lacks an arrival the launcher saw) are they computed, with the same function and rules,
from the bus observations, and ``figures_from`` and ``figures_note`` say so. The bus
observations also give what only the launcher knows: the final modes, and the drills' and
components' facts.

``all_met`` is true only when every vehicle of the scenario arrived; ``not_met`` gives, for each
one that did not, the reason (the drill that killed it, never rejoined, no arrival).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from fleet.mission_figures import (MissionFigures, MissionRecord, VehicleRecord, membership,
                                   mission_figures, newest_plan, plan_counts)
from protocols.messages import Plan, VehicleState


@dataclass(frozen=True)
class BusObservations:
    """What the launcher learnt from the bus during the run (times in seconds of sim time)."""

    vehicles: tuple[str, ...]                       # the scenario's vehicles, in its order
    sim_t: float = 0.0                              # the last clock tick seen
    expected: frozenset[str] = frozenset()          # who must meet (with ``vehicles``: all)
    first_plans: Mapping[str, Plan] = field(default_factory=dict)
    plans: Mapping[str, Plan] = field(default_factory=dict)    # the latest plan of each
    states: Mapping[str, VehicleState] = field(default_factory=dict)   # the last state of each
    arrivals: Mapping[str, float] = field(default_factory=dict)
    energy_at_departure: Mapping[str, float] = field(default_factory=dict)
    energy_at_arrival: Mapping[str, float] = field(default_factory=dict)
    events: tuple[dict, ...] = ()
    departed: Mapping[str, float] = field(default_factory=dict)   # when it set off
    # the departure promised by the plan in force when it set off (default: its first plan's)
    planned_departures: Mapping[str, float] = field(default_factory=dict)
    drag_constants: Mapping[str, float] = field(default_factory=dict)   # K (default 1)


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
    mission: MissionRecord | None = None    # from the log, when it holds the whole run
    log: str = "run.mcap"                   # the file (in ``out``) that holds the run's data
    log_note: str | None = None             # why the figures are not the log's
    log_recovered: Mapping | None = None    # after a recorder drill: what recover() kept
    log_missing: tuple[str, ...] = ()       # arrivals the bus showed and the log lacks


def mission_record(bus: BusObservations) -> MissionRecord:
    """The executed-figures record of what the launcher saw (the fallback when the log does not
    hold the whole run): the scenario's vehicles, then any other that arrived; the same rules
    as :func:`fleet.analysis.mission_record`."""
    ids = list(bus.vehicles) + sorted(set(bus.arrivals) - set(bus.vehicles))
    joined = membership(bus.events)
    newest = newest_plan(bus.plans.values())
    published, rounds = plan_counts(bus.events)
    return MissionRecord(
        {vid: VehicleRecord.from_plans(bus.first_plans.get(vid), bus.plans.get(vid),
                                       bus.arrivals.get(vid),
                                       bus.energy_at_departure.get(vid, 0.0),
                                       bus.energy_at_arrival.get(vid),
                                       bus.drag_constants.get(vid, 1.0),
                                       joined.get(vid, (None, None)), bus.departed.get(vid),
                                       bus.planned_departures.get(vid))
         for vid in ids},
        frozenset(bus.vehicles) | bus.expected,
        tuple(float(x) for x in newest.rendezvous_point) if newest is not None else None,
        published, rounds)


def summarise(run: RunRecord, wall: float) -> dict:
    """``summary.json`` of a finished run: the executed figures of the log (or, failing that,
    of the bus), what the launcher saw and what every component wrote as its statistics
    (DESIGN.md section 4 keys, plus extras)."""
    bus, stats = run.bus, run.stats
    sim_seconds = float(stats.get("sim", {}).get("sim_seconds", bus.sim_t))
    mission = run.mission if run.mission is not None else mission_record(bus)
    figures = mission_figures(mission)
    coordinator = stats.get("coordinator") or stats.get(run.coordinator_on or "", {}).get(
        "coordinator", {})
    faults = [{**f, "outcome": drill_outcome(f, run.log, run.log_recovered)} for f in run.faults]
    summary = {
        "scenario": run.scenario, "seed": run.seed,
        "all_met": figures.all_met, "not_met": not_met_reasons(figures, run.faults),
        "stop_reason": run.stop_reason,
        "wall_seconds": wall, "sim_seconds": sim_seconds,
        "real_time_factor": sim_seconds / wall if wall > 0 else None,
        "M": figures.M, "S": figures.S, "E": figures.E, "e": figures.e,
        "S_over_M": figures.S_over_M,
        "figures_from": run.log if run.mission is not None else "bus",
        "planned": _planned(coordinator),
        "rendezvous_point": list(mission.rendezvous_point)
        if mission.rendezvous_point is not None else None,
        "replans": mission.plans_published,
        "plans_published": mission.plans_published,
        "planning_rounds": mission.planning_rounds,
        "vehicles": _vehicles(bus, mission, figures),
        "components": _components(run),
        "faults": faults,
        "memory": dict(run.memory),
        "events": list(bus.events),
        "rejected_messages": {c.name: _rejected(stats[c.name]) for c in run.children
                              if stats.get(c.name)},
        "log": run.log,
    }
    if run.log_note:
        summary["figures_note"] = run.log_note
    if run.log_recovered is not None:
        summary["log_recovered"] = dict(run.log_recovered)
    if run.log_missing:
        summary["log_missing_arrivals"] = list(run.log_missing)
    return summary


def not_met_reasons(figures: MissionFigures, faults: tuple[dict, ...] = ()) -> dict[str, str]:
    """Per vehicle of the scenario that did not arrive: why, with the drill that took it out
    when there was one, else what the record tells (lost, never rejoined; no arrival)."""
    out = {}
    for vid, why in figures.not_met.items():
        drills = [f for f in faults if f.get("target") == vid
                  and f.get("killed_at_sim_s") is not None]
        out[vid] = _drilled(drills[-1]) if drills else why
    return out


def _drilled(f: dict) -> str:
    """Why a vehicle that a drill took out did not arrive."""
    what, at = f"the drill {f['fault']}", f"at t = {f['killed_at_sim_s']:.0f} s"
    if str(f["fault"]).startswith("hang:"):
        return f"hung by {what} {at}, never resumed; no arrival"
    if "restarted_after_s" not in f:
        return f"killed by {what} {at}, not restarted before the run ended; no arrival"
    if f.get("rejoined_after_s") is None:
        return (f"never rejoined after {what} (killed {at}, restarted "
                f"{f['restarted_after_s']:.1f} s later); no arrival")
    return (f"rejoined {f['rejoined_after_s']:.1f} s after {what} (killed {at}) but did not "
            "arrive")


def drill_outcome(f: dict, log: str = "run.mcap", recovered: Mapping | None = None) -> str:
    """One fault drill and its outcome, in words: what was done and when, then detected after,
    taken over after, re-planned, restarted, rejoined, or what did not happen."""
    if f.get("killed_at_sim_s") is None:
        why = "; ".join(f.get("notes", [])) or "the sim clock never reached its time"
        return f"{f['fault']}: not carried out ({why})"
    verb = "hung" if str(f["fault"]).startswith("hang:") else "killed"
    parts = [f"{f['target']} {verb} at t = {f['killed_at_sim_s']:.0f} s"]
    if f["target"] == "recorder":
        parts.append("the fleet carried on")
        if recovered is not None:
            parts.append(f"the log was recovered as {log} ({recovered.get('messages', 0):,} "
                         "messages, up to the kill)")
        else:
            parts.append("the log was not recovered")
    elif f["target"] == "coordinator":
        takeover, first = f.get("takeover_after_s"), f.get("first_plan_after_s")
        if takeover is None:
            parts.append("no coordinator took over")
        else:
            parts.append(f"taken over after {_duration(takeover)}")
            parts.append(f"first plan after {_duration(first)}" if first is not None
                         else "the new leader published no plan")
    else:
        detected = f.get("detected_after_s")
        parts.append(f"detected after {_duration(detected)}" if detected is not None
                     else "NOT detected")
        parts.append("the others re-planned" if f.get("replanned") else "NOT re-planned")
        if "restarted_after_s" in f:
            parts.append(f"restarted after {f['restarted_after_s']:.1f} s")
            rejoined = f.get("rejoined_after_s")
            parts.append(f"rejoined after {rejoined:.1f} s" if rejoined is not None
                         else "never rejoined")
            if rejoined is not None:
                parts.append("re-planned in" if f.get("replanned_on_rejoin")
                             else "NOT re-planned in")
        elif verb == "hung":
            parts.append("left hung to the end")
        else:
            parts.append("not restarted")
    parts += list(f.get("notes", []))
    return f"{f['fault']}: " + ", ".join(parts)


def _duration(seconds: float) -> str:
    """A wall-clock delay: milliseconds below a tenth of a second, else seconds."""
    return f"{1000 * seconds:.1f} ms" if seconds < 0.1 else f"{seconds:.2f} s"


def _vehicles(bus: BusObservations, mission: MissionRecord, figures: MissionFigures) -> dict:
    """Per scenario vehicle: its first and latest plans against execution, and where it ended
    (the last state the launcher saw)."""
    out = {}
    for vid in bus.vehicles:
        record = mission.vehicles.get(vid, VehicleRecord())
        state = bus.states.get(vid)
        f = figures.vehicles.get(vid)
        out[vid] = {
            "departure_s": f.departure_s if f else None,
            "planned_departure_s": record.planned_departure_s,
            "travel_time_s": f.travel_time_s if f else None,
            "planned_arrival_s": record.planned_arrival_s,
            "replanned_arrival_s": record.replanned_arrival_s,
            "arrival_s": f.arrival_s if f else None,
            "met": f.met if f else False,
            "waiting_s": f.waiting_s if f else None,
            "energy": f.energy if f else None,
            "waiting_energy": f.waiting_energy if f else None,
            "speed_mps": record.speed_mps,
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
    """The readable summary ``fleet run`` prints: the verdict and, when not all met, why per
    vehicle; the arrivals the first and the latest plans promised against the executed ones;
    each fault drill and its outcome; the log that holds the run's data."""
    lines = [f"fleet run {summary['scenario']} (seed {summary['seed']}): "
             f"{'ALL MET' if summary['all_met'] else 'NOT ALL MET'} ({summary['stop_reason']})"]
    lines += [f"  not met: {vid}: {why}" for vid, why in summary.get("not_met", {}).items()]
    lines.append(f"  {summary['sim_seconds'] / 3600:.2f} h of sim time in "
                 f"{summary['wall_seconds']:.1f} s wall ({summary['real_time_factor'] or 0:.0f}x "
                 f"real time), {summary['plans_published']} plans published "
                 f"({summary['planning_rounds']} planning rounds)")
    if summary["rendezvous_point"]:
        lines.append(f"  rendezvous point {[round(x) for x in summary['rendezvous_point']]} "
                     "(latest plan)")
    lines.append(f"  {'vehicle':<10}{'first plan s':>14}{'latest plan s':>15}{'arrived s':>11}"
                 f"{'wait s':>9}{'energy':>12}")
    for vid, v in summary["vehicles"].items():
        lines.append(f"  {vid:<10}{_fmt(v['planned_arrival_s']):>14}"
                     f"{_fmt(v['replanned_arrival_s']):>15}{_fmt(v['arrival_s']):>11}"
                     f"{_fmt(v['waiting_s'], 1):>9}{_fmt(v['energy']):>12}")
    departures = departures_text(summary["vehicles"])
    if departures:
        lines.append(departures)
    if summary["M"] is not None:
        lines.append(f"  executed   M {summary['M']:.0f} s, S {summary['S']:.1f} s "
                     f"({100 * summary['S_over_M']:.2f} % of M), E {summary['E']:.0f}, "
                     f"e {summary['e']:.0f}")
    p = summary["planned"]
    if p.get("M") is not None:
        lines.append(f"  first plan M {p['M']:.0f} s, S {p['S']:.1f} s, E {p['E']:.0f}")
    elif summary["plans_published"]:
        lines.append("  first plan M, S, E unknown (its coordinator wrote no statistics)")
    for f in summary["faults"]:
        lines.append(f"  drill {f.get('outcome') or f['fault']}")
    source = summary.get("figures_from", summary["log"])
    where = ("executed figures from it, as fleet analyze computes them" if source != "bus"
             else "executed figures from what the launcher saw on the bus: "
             + summary.get("figures_note", "the log does not hold the whole run"))
    lines.append(f"  log {summary['log']} ({where})")
    return "\n".join(lines)


def departures_text(vehicles: Mapping[str, Mapping]) -> str | None:
    """``  departures planned -> executed: auv1 600 -> 600 s, ...`` when any vehicle's plan
    held it at its start (a planned departure after 0, 6.3.3); None otherwise."""
    if not any((v.get("planned_departure_s") or 0.0) > 0.0 for v in vehicles.values()):
        return None
    return "  departures planned -> executed: " + ", ".join(
        f"{vid} {_fmt(v.get('planned_departure_s'))} -> {_fmt(v.get('departure_s'))} s"
        for vid, v in vehicles.items())


def _fmt(x: float | None, places: int = 0) -> str:
    return "-" if x is None else f"{x:.{places}f}"
