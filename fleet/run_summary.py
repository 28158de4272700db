"""``summary.json`` and the printed summary of ``fleet run``.

The executed figures follow the rules ``fleet analyze`` uses on the log: a vehicle departs at
its first plan's valid-from time and arrives at its first ``arrived`` state; M is the sum of
travel times (5-3), S the sum of waits for the last arrival (5-4), E the energy used between
departure and arrival (5-10).
"""

from __future__ import annotations

import json
import math
from typing import TYPE_CHECKING

from protocols.units import NS

if TYPE_CHECKING:
    from fleet.launcher import Launcher


def summarise(run: "Launcher", wall: float) -> dict:
    """``summary.json`` of a finished run: what the launcher saw on the bus and what every
    component wrote as its statistics (DESIGN.md section 4 keys, plus extras)."""
    w = run.watch
    stats = {}
    for c in run.children:
        path = run.out / "components" / f"{c.name}.json"
        try:
            stats[c.name] = json.loads(path.read_text())
        except (OSError, ValueError):
            stats[c.name] = {}
    sim_seconds = float(stats.get("sim", {}).get("sim_seconds", w.sim_t))
    fleet = sorted(w.fleet() | set(w.arrivals))   # early arrivals leave later plans
    arrivals = {v: w.arrivals[v] for v in fleet if v in w.arrivals}
    met = len(arrivals) == len(fleet) and bool(fleet)
    last = max(arrivals.values()) if arrivals else math.nan
    vehicles = {}
    departures = {vid: p.valid_from_ns / NS for vid, p in w.first_plans.items()}
    for vid in w.vehicles:
        first, latest = w.first_plans.get(vid), w.plans.get(vid)
        state = w.states.get(vid)
        vehicles[vid] = {
            "departure_s": departures.get(vid),
            "travel_time_s": (w.arrivals[vid] - departures.get(vid, 0.0))
            if vid in w.arrivals else None,
            "planned_arrival_s": float(first.times_ns[-1] / NS) if first is not None else None,
            "replanned_arrival_s": float(latest.times_ns[-1] / NS) if latest is not None else None,
            "arrival_s": w.arrivals.get(vid),
            "met": vid in w.arrivals,
            "waiting_s": (last - w.arrivals[vid]) if vid in w.arrivals and met else None,
            "energy": (w.energy_at_arrival[vid] - w.energy_at_departure.get(vid, 0.0))
            if vid in w.energy_at_arrival else None,
            "speed_mps": float(latest.speed_mps) if latest is not None else None,
            "final_mode": state.mode if state else None,
            "final_position": [float(x) for x in state.position] if state else None,
        }
    M = float(sum(t - departures.get(v, 0.0) for v, t in arrivals.items())) if met else None
    S = float(sum(last - t for t in arrivals.values())) if met else None
    E = float(sum(w.energy_at_arrival[v] - w.energy_at_departure.get(v, 0.0)
                  for v in fleet)) if met else None
    coordinator = stats.get("coordinator") or stats.get(run.coordinator_on or "", {}).get(
        "coordinator", {})
    first_plan = (coordinator.get("plans") or [{}])[0]
    components = {c.name: {"pid": c.pid, "role": c.role, "exit_code": c.exit_code,
                           "log": str(c.log.relative_to(run.out))} for c in run.children}
    for c in run.children:
        if len(c.pids) > 1:
            components[c.name]["pids"] = c.pids
        if c.killed or len(c.pids) > 1:
            components[c.name]["killed_by_drill"] = True
    rejected = {c.name: _rejected(stats[c.name]) for c in run.children if stats.get(c.name)}
    return {
        "scenario": run.scenario.name, "seed": run.scenario.seed,
        "all_met": met, "stop_reason": run.stop_reason,
        "wall_seconds": wall, "sim_seconds": sim_seconds,
        "real_time_factor": sim_seconds / wall if wall > 0 else None,
        "M": M, "S": S, "E": E,
        "S_over_M": (S / M) if met and M else None,
        "planned": {"M": first_plan.get("M"), "S": first_plan.get("S"),
                    "E": first_plan.get("E"),
                    "rendezvous_point": first_plan.get("rendezvous_point"),
                    "rendezvous_time_s": first_plan.get("rendezvous_time_s"),
                    "planner_seconds": first_plan.get("planner_seconds")},
        "rendezvous_point": [float(x) for x in next(iter(w.plans.values())).rendezvous_point]
        if w.plans else None,
        "replans": len(coordinator.get("plans", []))
        + len(stats.get("coordinator-standby", {}).get("plans", [])),
        "vehicles": vehicles,
        "components": components,
        "faults": [d.report() for d in run.drills],
        "memory": run.memory_report(),
        "events": w.events,
        "rejected_messages": rejected,
        "log": "run.mcap",
    }


def _rejected(stats: dict) -> int:
    """Rejected messages of a component (or of the services sharing its process)."""
    if "inbox" in stats:
        return int(stats["inbox"].get("rejected_total", 0))
    return sum(_rejected(v) for v in stats.values() if isinstance(v, dict))


def summary_text(summary: dict) -> str:
    """The readable summary ``fleet run`` prints."""
    lines = [f"fleet run {summary['scenario']} (seed {summary['seed']}): "
             f"{'ALL MET' if summary['all_met'] else 'NOT ALL MET'} ({summary['stop_reason']})",
             f"  {summary['sim_seconds'] / 3600:.2f} h of sim time in {summary['wall_seconds']:.1f} s "
             f"wall ({summary['real_time_factor'] or 0:.0f}x real time), {summary['replans']} plans"]
    if summary["rendezvous_point"]:
        lines.append(f"  rendezvous point {[round(x) for x in summary['rendezvous_point']]}")
    lines.append(f"  {'vehicle':<10}{'planned s':>11}{'arrived s':>11}{'wait s':>9}{'energy':>12}")
    for vid, v in summary["vehicles"].items():
        fmt = lambda x, p=0: "-" if x is None else f"{x:.{p}f}"  # noqa: E731
        lines.append(f"  {vid:<10}{fmt(v['planned_arrival_s']):>11}{fmt(v['arrival_s']):>11}"
                     f"{fmt(v['waiting_s'], 1):>9}{fmt(v['energy']):>12}")
    if summary["M"] is not None:
        lines.append(f"  executed M {summary['M']:.0f} s, S {summary['S']:.1f} s "
                     f"({100 * summary['S_over_M']:.2f} % of M), E {summary['E']:.0f}")
    p = summary["planned"]
    if p.get("M") is not None:
        lines.append(f"  planned  M {p['M']:.0f} s, S {p['S']:.1f} s, E {p['E']:.0f}")
    return "\n".join(lines)
