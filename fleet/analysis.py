"""``fleet analyze``: the figures of a run from its log alone.

From the recorded bus traffic: each vehicle's departure (its first plan's valid-from time), its
arrival (its first ``arrived`` state), the executed travel time, the energy used in between
(5-9), the waiting for the last arrival and the waiting energy e (5-11, with the drag constants
recorded in the log's metadata), the path length sailed (from its navigation samples), its
minimum clearance to the obstacles' true keep-out regions and the metres it drove inside them
(both from the simulator's ground truth ``ocean/obstacles``, which only the recorder and this
analysis read, with the run's ``keep_out_sigmas``), its minimum distance to the other vehicles,
and planned against executed arrival. Departure, arrival, wait, energy and M, S, E, e (5-3), (5-4),
(5-10), (5-11) come from :func:`fleet.mission_figures.mission_figures`, the function
``summary.json`` uses, so the two follow the same rules.
"""

from __future__ import annotations

import json
import math
import os
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fleet.mission_figures import (MissionRecord, PlanDeparture, membership, mission_figures,
                                   newest_plan, plan_counts, plan_departure, vehicle_record)
from fleet.run_summary import departures_text
from protocols import authority, keys
from protocols.mcap_log import LogError, log_files, read_log_set, read_metadata, read_summary
from protocols.messages import (CurrentForecast, FleetEvent, MessageRejected, NavSample,
                                ObstacleReport, Plan, TargetState, VehicleState, decode)
from protocols.units import NS
from sim_ocean.model.obstacles import KEEP_OUT_SIGMAS, Obstacles, metres_inside
from sim_ocean.wire import target_of

WANTED = {"nav", "state", "plan", "obstacles", "event", "forecast"}


@dataclass
class RunLog:
    """The parts of a log the analysis needs, decoded and in order."""

    path: str
    metadata: dict
    nav: dict[str, list[tuple[float, np.ndarray]]] = field(
        default_factory=lambda: defaultdict(list))
    states: dict[str, list[tuple[int, VehicleState]]] = field(
        default_factory=lambda: defaultdict(list))
    first_plans: dict[str, Plan] = field(default_factory=dict)
    last_plans: dict[str, Plan] = field(default_factory=dict)
    # per vehicle, every plan's fleet.mission_figures.plan_departure
    plan_departures: dict[str, list[PlanDeparture]] = field(
        default_factory=lambda: defaultdict(list))
    obstacles: list[tuple[float, ObstacleReport]] = field(default_factory=list)
    target: list[tuple[float, TargetState]] = field(default_factory=list)   # ocean/target
    events: list[dict] = field(default_factory=list)
    forecast: CurrentForecast | None = None
    messages: int = 0
    invalid: int = 0
    unattributed: int = 0     # decoded, but its header's sender is not the key's: left out
    mavlink_frames: int = 0
    end_t: float = 0.0


def load_run(path: str | Path) -> RunLog:
    """Decode what the analysis needs from a log: ``path`` and the rest of its split set beside
    it (:func:`protocols.mcap_log.log_files`), merged in log-time order; raises
    :class:`LogError` for a damaged or missing file."""
    files = log_files(path)
    try:
        meta = read_metadata(files[0]).get("run", {})
    except Exception as exc:
        raise LogError(f"{path}: damaged log ({type(exc).__name__}: {exc}); try "
                       f"`fleet log recover {path} --out FIXED.mcap`") from None
    run = RunLog(str(path), meta)
    counts = _channel_counts(files)
    run.messages = sum(counts.values())
    run.mavlink_frames = sum(n for topic, n in counts.items() if topic.endswith("/mavlink"))
    needed = ("nav", "state", "plan", "obstacles", "events", "currents", "target")
    for m in read_log_set(files, lambda topic: not topic.startswith("foxglove/")
                          and topic.rsplit("/", 1)[-1] in needed):
        try:
            env = decode(m.payload)
        except MessageRejected:
            run.invalid += 1
            continue
        msg, stamp = env.message, env.stamp_ns
        sender, _ = authority.sender_of(m.key, env.sender)   # the key's identity, as live
        if sender is None and m.key == keys.LEGACY_EVENTS:   # older logs had one event key
            sender = env.sender
        if sender is None:
            run.unattributed += 1
            continue
        if getattr(msg, "vehicle", None) not in (None, keys.vehicle_of(m.key)):
            run.unattributed += 1
            continue
        run.end_t = max(run.end_t, stamp / NS)
        _take(run, m.key, msg, stamp, sender)
    return run


def _take(run: RunLog, key: str, msg, stamp: int, sender: str) -> None:
    """File one decoded, attributed message of the log into ``run``."""
    if isinstance(msg, NavSample):
        run.nav[msg.vehicle].append((stamp / NS, np.asarray(msg.position)))
    elif isinstance(msg, VehicleState):
        run.states[msg.vehicle].append((stamp, msg))
    elif isinstance(msg, Plan):
        run.first_plans.setdefault(msg.vehicle, msg)
        run.plan_departures[msg.vehicle].append(plan_departure(msg))
        old = run.last_plans.get(msg.vehicle)
        if old is None or (msg.epoch, msg.sequence) > (old.epoch, old.sequence):
            run.last_plans[msg.vehicle] = msg
    elif isinstance(msg, ObstacleReport) and key == keys.OBSTACLES:   # the ground truth
        run.obstacles.append((stamp / NS, msg))
    elif isinstance(msg, TargetState) and key == keys.TARGET:
        run.target.append((stamp / NS, msg))
    elif isinstance(msg, FleetEvent) \
            and authority.event_refusal(sender, msg.event, msg.subject) is None:
        run.events.append({"t": stamp / NS, "event": msg.event, "subject": msg.subject,
                           "detail": msg.detail, "sender": sender})
    elif isinstance(msg, CurrentForecast) and run.forecast is None:
        run.forecast = msg


def _channel_counts(files: list[Path]) -> dict[str, int]:
    """Messages per topic from the files' statistics (no need to read them all)."""
    counts: dict[str, int] = defaultdict(int)
    for f in files:
        for topic, n in read_summary(f).counts.items():
            counts[topic] += n
    return dict(counts)


def _path_length(track: list[tuple[float, np.ndarray]], t0: float, t1: float) -> float:
    pts = np.array([p for t, p in track if t0 - 1e-9 <= t <= t1 + 1e-9])
    return float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()) if len(pts) > 1 else 0.0


def keep_out_sigmas(run: RunLog) -> float:
    """k of the run's keep-out radius k sigma(t), as the launcher recorded it (2 in older
    logs)."""
    try:
        k = float(run.metadata.get("keep_out_sigmas", KEEP_OUT_SIGMAS))
    except (TypeError, ValueError):
        return KEEP_OUT_SIGMAS
    return k if math.isfinite(k) and k > 0 else KEEP_OUT_SIGMAS


def _obstacle_clearance(run: RunLog, vid: str, t1: float) -> float | None:
    """Smallest distance (m) from the vehicle to any true keep-out region (k sigma(t)) while
    it travelled, using the ground-truth report nearest in time before each navigation
    sample; negative: it was inside."""
    if not run.obstacles:
        return None
    times = np.array([t for t, _ in run.obstacles])
    k_sigmas = keep_out_sigmas(run)
    best = math.inf
    for t, p in run.nav.get(vid, []):
        if t > t1:
            break
        k = int(np.searchsorted(times, t, side="right")) - 1
        if k < 0:
            continue
        t_obs, rep = run.obstacles[k]
        dt = t - t_obs
        centres = rep.positions + dt * rep.velocities
        radius = k_sigmas * (rep.sigmas + dt * rep.sigma_growth)
        if len(radius):
            best = min(best, float(np.min(np.linalg.norm(centres - p, axis=1) - radius)))
    return None if math.isinf(best) else best


def _metres_in_keep_out(run: RunLog, vid: str, t1: float) -> float | None:
    """Metres the vehicle drove inside any true keep-out region before ``t1``
    (:func:`sim_ocean.model.obstacles.metres_inside`, the one measure): each stretch of its
    navigation track against the ground-truth report in force when the stretch began."""
    track = [(t, p) for t, p in run.nav.get(vid, []) if t <= t1 + 1e-9]
    if not run.obstacles:
        return None
    if len(track) < 2:
        return 0.0
    times = np.array([t for t, _ in track])
    points = np.array([p for _, p in track])
    report_t = np.array([t for t, _ in run.obstacles])
    which = np.maximum(np.searchsorted(report_t, times[:-1], side="right") - 1, 0)
    k_sigmas = keep_out_sigmas(run)
    total = 0.0
    start = 0
    for end in range(1, len(which) + 1):
        if end < len(which) and which[end] == which[start]:
            continue
        t_rep, rep = run.obstacles[int(which[start])]
        truth = Obstacles(rep.positions, rep.velocities, rep.sigmas, rep.sigma_growth, t_rep,
                          k_sigmas)
        total += metres_inside(points[start:end + 1], times[start:end + 1], truth, k_sigmas)
        start = end
    return total


def _vehicle_separation(run: RunLog, vid: str, t1: float) -> float | None:
    """Smallest distance (m) to another vehicle at the same sim time, before arriving."""
    mine = {round(t * 1000): p for t, p in run.nav.get(vid, []) if t <= t1}
    best = math.inf
    for other, track in run.nav.items():
        if other == vid:
            continue
        for t, p in track:
            q = mine.get(round(t * 1000))
            if q is not None:
                best = min(best, float(np.linalg.norm(q - p)))
    return None if math.isinf(best) else best


def fleet_separation(run: RunLog) -> dict | None:
    """The closest any two vehicles came at the same sim time over the whole run, at the
    meeting point too (their navigation samples): ``m``, ``between`` (the two ids) and ``t``
    (s); None with fewer than two vehicles."""
    tracks = {vid: {round(t * 1000): p for t, p in nav} for vid, nav in run.nav.items()}
    ids = sorted(tracks)
    best: dict | None = None
    for i, a in enumerate(ids):
        for b in ids[i + 1:]:
            common = sorted(set(tracks[a]) & set(tracks[b]))
            if not common:
                continue
            d = np.linalg.norm(np.array([tracks[a][k] for k in common])
                               - np.array([tracks[b][k] for k in common]), axis=1)
            k = int(np.argmin(d))
            if best is None or d[k] < best["m"]:
                best = {"m": float(d[k]), "between": [a, b], "t": common[k] / 1000.0}
    return best


def mission_record(run: RunLog) -> MissionRecord:
    """What the log says happened, for :func:`mission_figures`: the scenario's vehicles (from the
    log's metadata) must all meet; a vehicle's energy at departure is that of its last state
    stamped at or before its first plan's valid-from time; losses, rejoins and the plan counts
    come from the logged events."""
    drag = _drag_constants(run.metadata)
    scenario = scenario_vehicles(run)
    ids = list(scenario) + sorted((set(run.nav) | set(run.states)) - set(scenario))
    joined = membership(run.events)
    vehicles = {vid: vehicle_record(run.states.get(vid, []), run.first_plans.get(vid),
                                    run.last_plans.get(vid), run.plan_departures.get(vid, []),
                                    drag.get(vid, 1.0), joined.get(vid, (None, None)))
                for vid in ids}
    newest = newest_plan(run.last_plans.values())
    published, rounds = plan_counts(run.events)
    return MissionRecord(
        vehicles, frozenset(scenario),
        tuple(float(x) for x in newest.rendezvous_point) if newest is not None else None,
        published, rounds)


def _hold_offset(track: list[tuple[float, np.ndarray]], t1: float) -> float | None:
    """How far (m) the vehicle strayed from its first navigated position before ``t1``: the
    station keeping at its start while it waited for its departure."""
    pts = [p for t, p in track if t <= t1 + 1e-9]
    return float(max(np.linalg.norm(p - pts[0]) for p in pts)) if pts else None


def target_at(run: RunLog, t: float) -> np.ndarray | None:
    """Where the moving target was at sim time t (3,), m: its report at t, or the last one
    before, predicted on as the fleet predicts it (:func:`sim_ocean.wire.target_of`, its rate
    of turn too); None without reports before t."""
    times = [s for s, _ in run.target]
    k = int(np.searchsorted(times, t + 1e-9)) - 1
    if k < 0:
        return None
    t_rep, rep = run.target[k]
    return np.array([*target_of(rep, t_rep).predict(t), float(rep.position[2])])


def _target_miss(run: RunLog, vid: str, arrival: float | None) -> float | None:
    """The distance (m) from the vehicle to the moving target at its arrival: the miss."""
    if arrival is None or not run.target:
        return None
    at = [p for t, p in run.nav.get(vid, []) if abs(t - arrival) < 1e-6]
    target = target_at(run, arrival)
    return float(np.linalg.norm(at[0][:2] - target[:2])) if at and target is not None else None


def _slot_miss(run: RunLog, vid: str, arrival: float | None) -> float | None:
    """The distance (m) from the vehicle to its own slot on the moving target's ring at its
    arrival: the target's position then plus the slot's offset from the point of the
    vehicle's newest plan (the slot rides with the ship, docs/rendezvous.md)."""
    plan = run.last_plans.get(vid)
    if arrival is None or not run.target or plan is None:
        return None
    at = [p for t, p in run.nav.get(vid, []) if abs(t - arrival) < 1e-6]
    target = target_at(run, arrival)
    if not at or target is None:
        return None
    slot = target + (np.asarray(plan.path[-1], float) - np.asarray(plan.rendezvous_point, float))
    return float(np.linalg.norm(at[0][:2] - slot[:2]))


def target_separation(run: RunLog) -> dict | None:
    """The closest any vehicle came to the moving target over the whole run (its navigation
    samples against the target's reports at the same sim time): ``m``, ``vehicle`` and ``t``
    (s); None without a target."""
    ship = {round(t * 1000): np.asarray(rep.position, float) for t, rep in run.target}
    best: dict | None = None
    for vid in sorted(run.nav):
        for t, p in run.nav[vid]:
            q = ship.get(round(t * 1000))
            if q is None:
                continue
            d = float(np.linalg.norm(np.asarray(p, float) - q))
            if best is None or d < best["m"]:
                best = {"m": d, "vehicle": vid, "t": t}
    return best


def scenario_vehicles(run: RunLog) -> tuple[str, ...]:
    """The scenario's vehicles, in its order, as the launcher recorded them in the log's
    metadata (``vehicles``; older logs: the keys of ``drag_constants``); a log without either
    falls back to the vehicles the simulator navigated and those that reported a state."""
    for key in ("vehicles", "drag_constants"):
        try:
            ids = json.loads(run.metadata.get(key, ""))
        except ValueError:
            continue
        if isinstance(ids, (list, dict)) and ids:
            return tuple(str(v) for v in ids)
    return tuple(sorted(set(run.nav) | set(run.states)))


def _drag_constants(metadata: dict) -> dict[str, float]:
    """The vehicles' drag constants K of (5-9), as the launcher recorded them."""
    try:
        return {k: float(v) for k, v in json.loads(metadata.get("drag_constants", "{}")).items()}
    except ValueError:
        return {}


def analyze(run: RunLog) -> dict:
    """The figures of one run (the keys of ``summary.json`` where they overlap)."""
    record = mission_record(run)
    figures = mission_figures(record)
    out_vehicles = {}
    for vid, v in record.vehicles.items():
        f = figures.vehicles[vid]
        t1 = f.arrival_s if f.arrival_s is not None else run.end_t
        t0 = f.departure_s if f.departure_s is not None else 0.0
        out_vehicles[vid] = {
            "departure_s": f.departure_s,
            "planned_departure_s": v.planned_departure_s,
            "start_offset_m": _hold_offset(run.nav.get(vid, []), t0),
            "planned_arrival_s": v.planned_arrival_s,
            "replanned_arrival_s": v.replanned_arrival_s,
            "arrival_s": f.arrival_s,
            "met": f.met,
            "travel_time_s": f.travel_time_s,
            "waiting_s": f.waiting_s,
            "energy": f.energy,
            "waiting_energy": f.waiting_energy,
            "speed_mps": v.speed_mps,
            "path_length_m": _path_length(run.nav.get(vid, []), t0, t1),
            "min_obstacle_clearance_m": _obstacle_clearance(run, vid, t1),
            "metres_in_keep_out": _metres_in_keep_out(run, vid, t1),
            "min_vehicle_separation_m": _vehicle_separation(run, vid, t1),
            "slot": (run.last_plans[vid].path[-1].tolist() if vid in run.last_plans else None),
        }
        if run.target:
            out_vehicles[vid]["target_miss_m"] = _target_miss(run, vid, f.arrival_s)
            out_vehicles[vid]["slot_miss_m"] = _slot_miss(run, vid, f.arrival_s)
    point = list(record.rendezvous_point) if record.rendezvous_point is not None else None
    clearances = [v["min_obstacle_clearance_m"] for v in out_vehicles.values()
                  if v["min_obstacle_clearance_m"] is not None]
    inside = [v["metres_in_keep_out"] for v in out_vehicles.values()
              if v["metres_in_keep_out"] is not None]
    return {"log": run.path, "scenario": run.metadata.get("scenario"),
            "seed": _int(run.metadata.get("seed")), "all_met": figures.all_met,
            "not_met": dict(figures.not_met),
            "sim_seconds": run.end_t, "M": figures.M, "S": figures.S, "E": figures.E,
            "e": figures.e, "S_over_M": figures.S_over_M,
            "rendezvous_point": point, "plans": record.plans_published,
            "min_separation": (closest := fleet_separation(run)),
            "min_separation_m": closest["m"] if closest is not None else None,
            "plans_published": record.plans_published,
            "planning_rounds": record.planning_rounds,
            "vehicles": out_vehicles, "events": run.events,
            "min_true_clearance_m": min(clearances) if clearances else None,
            "metres_in_keep_out": float(sum(inside)) if inside else None,
            "keep_out_sigmas": keep_out_sigmas(run),
            "messages": run.messages, "invalid_messages": run.invalid,
            "unattributed_messages": run.unattributed,
            "mavlink_frames": run.mavlink_frames,
            "target": _target_summary(run, out_vehicles)}


def _target_summary(run: RunLog, vehicles: dict) -> dict | None:
    """The moving target's reports, the largest distances at arrival to the ship and to the
    own slot on its ring, and the closest any vehicle came to the ship (None without a
    target)."""
    if not run.target:
        return None
    misses = [v["target_miss_m"] for v in vehicles.values() if v.get("target_miss_m") is not None]
    slots = [v["slot_miss_m"] for v in vehicles.values() if v.get("slot_miss_m") is not None]
    first, last = run.target[0][1], run.target[-1][1]
    closest = target_separation(run)
    return {"reports": len(run.target), "start": [float(x) for x in first.position],
            "end": [float(x) for x in last.position],
            "max_miss_m": max(misses) if misses else None,
            "max_slot_miss_m": max(slots) if slots else None,
            "min_separation": closest,
            "min_separation_m": closest["m"] if closest is not None else None}


def _int(text):
    try:
        return int(text)
    except (TypeError, ValueError):
        return None


def run_labels(a: dict, b: dict) -> tuple[str, str]:
    """Names that tell two runs' figures apart: their scenarios when those differ, else the
    last parts of their logs' paths that differ (the run directories for two ``run.mcap``)."""
    sa, sb = a.get("scenario"), b.get("scenario")
    if sa and sb and sa != sb:
        return str(sa), str(sb)
    pa, pb = (Path(os.path.abspath(r["log"])) for r in (a, b))
    if pa == pb:
        return pa.name, pa.name
    names = (pa.name, pb.name) if pa.name != pb.name else ("", "")
    if pa.parent == pb.parent:
        return names
    for k in range(1, max(len(pa.parent.parts), len(pb.parent.parts)) + 1):
        da, db = "/".join(pa.parent.parts[-k:]), "/".join(pb.parent.parts[-k:])
        if da != db:
            break
    return tuple(f"{d}/{n}" if n else d for d, n in zip((da, db), names, strict=True))


def side_by_side(a: dict, b: dict) -> str:
    """Two runs' figures as a readable table, each column headed by its label
    (:func:`run_labels`)."""
    rows = [("all met", a["all_met"], b["all_met"]),
            ("sim seconds", a["sim_seconds"], b["sim_seconds"]),
            ("M s", a["M"], b["M"]), ("S s", a["S"], b["S"]), ("E", a["E"], b["E"]),
            ("e", a["e"], b["e"]),
            ("plans published", a["plans_published"], b["plans_published"])]
    for vid in sorted(set(a["vehicles"]) | set(b["vehicles"])):
        va, vb = a["vehicles"].get(vid, {}), b["vehicles"].get(vid, {})
        rows.append((f"{vid} arrival s", va.get("arrival_s"), vb.get("arrival_s")))
        rows.append((f"{vid} path km", _km(va.get("path_length_m")), _km(vb.get("path_length_m"))))
    width = max(len(r[0]) for r in rows)
    la, lb = run_labels(a, b)
    col = max(14, len(la), len(lb))
    lines = [f"{'':<{width}}  {'A':>{col}}  {'B':>{col}}",
             f"{'':<{width}}  {la:>{col}}  {lb:>{col}}"]
    for name, x, y in rows:
        lines.append(f"{name:<{width}}  {_fmt(x):>{col}}  {_fmt(y):>{col}}")
    return "\n".join(lines)


def _km(v):
    return None if v is None else v / 1000.0


def _fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return f"{v:,}"
    return f"{v:,.2f}" if abs(v) < 100 else f"{v:,.0f}"


def text_report(r: dict) -> str:
    """The readable report of one run; "first plan" and "latest plan" are the arrivals the
    vehicle's first and latest plans promised."""
    lines = [f"{r['log']}: scenario {r['scenario']} (seed {r['seed']}), "
             f"{'all met' if r['all_met'] else 'NOT all met'}, {r['sim_seconds'] / 3600:.2f} h, "
             f"{r['plans_published']} plans published ({r['planning_rounds']} planning rounds)"]
    lines += [f"  not met: {vid}: {why}" for vid, why in r.get("not_met", {}).items()]
    lines.append(f"  {'vehicle':<8}{'first plan s':>14}{'latest plan s':>15}{'arrived s':>11}"
                 f"{'wait s':>8}{'energy':>10}{'path km':>9}{'obst m':>8}{'sep m':>8}")
    for vid, v in r["vehicles"].items():
        lines.append(f"  {vid:<8}{_fmt(v['planned_arrival_s']):>14}"
                     f"{_fmt(v['replanned_arrival_s']):>15}{_fmt(v['arrival_s']):>11}"
                     f"{_fmt(v['waiting_s']):>8}{_fmt(v['energy']):>10}"
                     f"{_fmt(_km(v['path_length_m'])):>9}{_fmt(v['min_obstacle_clearance_m']):>8}"
                     f"{_fmt(v['min_vehicle_separation_m']):>8}")
    departures = departures_text(r["vehicles"])
    if departures:
        lines.append(departures)
    if r.get("target"):
        lines.append("  moving target: distance at arrival " + ", ".join(
            f"{vid} {_fmt(v.get('target_miss_m'))} m" for vid, v in r["vehicles"].items()))
        lines.append("  own slot on its ring at arrival " + ", ".join(
            f"{vid} {_fmt(v.get('slot_miss_m'))} m" for vid, v in r["vehicles"].items()))
        c = r["target"].get("min_separation")
        if c:
            lines.append(f"  closest to the target: {c['m']:,.1f} m ({c['vehicle']} at "
                         f"t = {c['t']:,.0f} s)")
    if r.get("min_separation"):
        c = r["min_separation"]
        lines.append(f"  closest two vehicles: {c['m']:,.1f} m ({c['between'][0]} and "
                     f"{c['between'][1]} at t = {c['t']:,.0f} s)")
    if r["M"] is not None:
        lines.append(f"  M {r['M']:,.0f} s, S {r['S']:,.1f} s ({100 * r['S_over_M']:.2f} % of M), "
                     f"E {r['E']:,.0f}, e {r['e']:,.0f}")
    if r.get("metres_in_keep_out") is not None:
        lines.append(f"  true keep-out regions ({r['keep_out_sigmas']:g} sigma, from the log's "
                     f"ground truth): minimum clearance {_fmt(r['min_true_clearance_m'])} m, "
                     f"{r['metres_in_keep_out']:,.1f} m driven inside")
    foreign = (f", {r['unattributed_messages']} from a sender other than their key's (left out)"
               if r.get("unattributed_messages") else "")
    lines.append(f"  {r['messages']} messages ({r['invalid_messages']} invalid{foreign}), "
                 f"{r['mavlink_frames']} MAVLink frames")
    return "\n".join(lines)
