"""Chapter 4 reproduction: on-line re-planning against the reactive baseline (cases 4-1..4-5,
the Monte Carlo studies of 4.5 at reduced run counts, the adaptive opening angle of 6.3.2).

A *mission* (:func:`run_mission`) plays the planning cycle of 4.2 in a continuously changing
true ocean: the off-line plan (50 iterations), then every refresh period dt the vehicle follows
the committed section while the planner, given the field at that time held constant with an
H-ADCP profile ahead of the vehicle blended in, the obstacles its sensor sees and the target's
measured state, re-plans from the section's end (10 iterations). Two clocks are kept, as in
Figures 4.6-4.10: the travel time the planner expects ("-S": the planned durations of the
sections) and the time actually taken following the same sections through the true field
("-R"). Both schemes see the same truth (same seeds), so their difference is the planner's.

Run alone: ``python -m studies.replanning --out docs/replanning-reproduction.md``;
:func:`replanning_report` returns the markdown section.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from itertools import pairwise
from pathlib import Path

import numpy as np

from coordinator.planning.replanning import (Replan, ReplanProblem, ReplanSettings,
                                             committed_section, follow, replan)
from fleet.random_streams import Stream, stream
from fleet.scenario.reader import load_scenario
from fleet.scenario.specs import Scenario
from fleet.scenario.studies import ReplanningSpec, load_replanning
from fleet.scenario.world import build_world
from sim_ocean.model.measurement import BlendSettings, Forecast, assimilate, hadcp_profile, snapshot
from sim_ocean.model.obstacles import Obstacles, propagate
from sim_ocean.model.target import MovingTarget, step
from sim_ocean.model.world import World

CASES = ("4-1", "4-2", "4-3", "4-4", "4-5")
SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios" / "thesis"
# Random streams of a mission (beside the scenario's ocean/terrain/planner streams).


@dataclass(frozen=True, eq=False)
class Mission:
    """One mission's outcome: simulated ("-S") and executed ("-R") travel times (s), whether
    the vehicle got there, metres of the executed track in violation (true obstacles, land),
    cycles, miss distance to the true target, rejected measurements, the best fitness per
    iteration (expected total time: elapsed + the plan's remaining), and every cycle's plan."""

    scheme: str
    adaptive: bool
    simulated: float
    executed: float
    arrived: bool
    violation: float
    cycles: int
    miss: float
    rejected: int
    history: np.ndarray
    plans: tuple[Replan, ...]
    track: np.ndarray


def _known_obstacles(truth: Obstacles, position: np.ndarray, sensor_range: float | None,
                     t_plan: float) -> Obstacles:
    """The obstacles the vehicle knows at a cycle (4.4.5): inside the sensor range (keep-out
    edge within range), with their measured state, predicted from the planner's time (4.3.2.1)."""
    if len(truth) == 0:
        return truth
    keep = np.ones(len(truth), dtype=bool)
    if sensor_range is not None:
        d = np.linalg.norm(truth.position[:, :position.size] - position, axis=1)
        keep = d - truth.keep_out_radius(truth.t0) <= sensor_range
    if not keep.any():
        return Obstacles.none()
    return Obstacles(truth.position[keep], truth.velocity[keep], truth.sigma[keep],
                     truth.sigma_growth[keep], t_plan)


def _target(spec: ReplanningSpec) -> MovingTarget | None:
    t = spec.target
    if t is None:
        return None
    return MovingTarget(t.position, t.speed, t.heading, t.turn_rate, t.speed_noise, t.heading_noise)


def run_mission(scenario: Scenario, spec: ReplanningSpec, scheme: str = "replan",
                adaptive: bool | None = None, truth: World | None = None,
                run: int = 0) -> Mission:
    """Play one mission (module docstring). ``truth`` is the scenario's world (time-varying
    currents, obstacles at t = 0, terrain) unless given; ``run`` picks the mission's random
    streams (the truth's obstacle and target walks, the H-ADCP errors; the planner's)."""
    truth = truth if truth is not None else build_world(scenario)
    v = scenario.vehicles[0]
    speed = v.speed
    start = np.asarray(v.start, dtype=float)
    goal_point = np.asarray(scenario.rendezvous.point, dtype=float)
    target_truth = _target(spec)
    p = scenario.planner
    settings = ReplanSettings(
        control_points=p.path.control_points, samples=p.path.samples, order=p.path.order,
        per_shell=p.path.per_shell, population=p.budget.population,
        iterations=spec.cycle_iterations, initial_iterations=spec.initial_iterations,
        scheme=scheme, opening_angle=p.path.opening_angle,
        adaptive_angle=spec.adaptive_angle if adaptive is None else adaptive,
        narrowest_angle=min(spec.narrowest_angle, p.path.opening_angle), beta=p.budget.beta)
    world_rng = stream(scenario.seed, Stream.MISSION, run, 0)
    sensor_rng = stream(scenario.seed, Stream.MISSION, run, 1)
    planner_rng = stream(scenario.seed, Stream.MISSION, run, 2)
    obstacles = truth.obstacles
    dt = spec.refresh_period
    blend = BlendSettings()
    forecast = Forecast(snapshot(truth.currents, 0.0))

    def problem(position: np.ndarray, look_from: np.ndarray, heading_to: np.ndarray,
                t_plan: float, t_exec: float, forecast: Forecast) -> tuple[ReplanProblem, Forecast]:
        """The cycle's inputs, measured at true time t_exec at ``look_from``."""
        fc = replace(forecast, currents=snapshot(truth.currents, t_exec))
        profile = hadcp_profile(truth.currents, look_from, heading_to - look_from, t_exec,
                                spec.hadcp_range, spec.hadcp_bins,
                                sensor_rng if spec.measurement_noise else None)
        profile = replace(profile, time=0.0)          # the forecast is static: blend at its t
        fc = assimilate(fc, profile, blend)
        known = _known_obstacles(obstacles, look_from, spec.sensor_range, t_plan)
        goal = goal_point if target_truth is None else replace(target_truth, t0=t_plan)
        world = World(fc.currents, known, truth.terrain, truth.lower, truth.upper,
                      truth.terrain_clearance)
        return ReplanProblem(world, position, t_plan, goal, speed), fc

    first, forecast = problem(start, start, goal_point if target_truth is None
                              else np.asarray(target_truth.position), 0.0, 0.0, forecast)
    plan = replan(first, None, settings, planner_rng)
    plans = [plan]
    history = [plan.history]
    sim_clock = exec_clock = 0.0
    violation = 0.0
    arrived = False
    track = [start[None]]
    cycles = 0
    for _ in range(spec.max_cycles):
        if plan.status not in ("ok", "violating"):
            arrived = plan.status == "arrived"
            break
        final = plan.travel_time <= dt * (1 + 1e-9)
        section, times = (plan.path, plan.times) if final else committed_section(plan, dt)
        executed = World(truth.currents, obstacles, truth.terrain, truth.lower, truth.upper,
                         truth.terrain_clearance)
        exec_times, bad = follow(section, plan.speed, executed, exec_clock)
        violation += bad
        sim_clock += float(times[-1] - times[0])
        took = float(exec_times[-1] - exec_times[0])
        track.append(section[1:])
        if final:
            exec_clock += took
            arrived = True
            break
        # While the vehicle follows the section, the planner re-plans from its end.
        heading_to = plan.goal
        nxt, forecast = problem(section[-1], section[0], heading_to, float(times[-1]),
                                exec_clock, forecast)
        plan = replan(nxt, plan.state, settings, planner_rng)
        cycles += 1
        plans.append(plan)
        history.append(sim_clock + plan.history)
        exec_clock += took
        obstacles = propagate(obstacles, took, spec.obstacle_velocity_noise, world_rng) \
            if len(obstacles) else obstacles
        if target_truth is not None:
            target_truth = step(target_truth, took, world_rng)
    end = np.concatenate(track)[-1]
    miss = 0.0
    if target_truth is not None:
        miss = float(np.linalg.norm(target_truth.predict(target_truth.t0) - end[:2]))
    return Mission(scheme, settings.adaptive_angle, sim_clock, exec_clock, arrived, violation,
                   cycles, miss, forecast.rejected, np.concatenate(history), tuple(plans),
                   np.concatenate(track))


def load_case(case: str) -> tuple[Scenario, ReplanningSpec]:
    path = SCENARIOS / f"case-{case}.toml"
    scenario = load_scenario(path)
    spec = load_replanning(path)
    assert spec is not None, f"{path} has no [replanning] table"
    return scenario, spec


def _fmt(x: float) -> str:
    return f"{x:,.1f}" if math.isfinite(x) else "n/a"


def _margin(a: float, b: float) -> str:
    """How much shorter a is than b, in s and %."""
    return f"{b - a:+.1f} s ({(b - a) / b * 100:+.1f} %)"


def case_rows(runs: int = 3, say: Callable[[str], None] = print) -> list[dict]:
    """Cases 4-1..4-5: each scheme (and the adaptive angle) over ``runs`` seeds of the
    planner and sensor streams, one truth per case."""
    rows = []
    for case in CASES:
        scenario, spec = load_case(case)
        truth = build_world(scenario)
        row = {"case": case}
        for label, scheme, adaptive in (("replan", "replan", False),
                                        ("reactive", "reactive", False),
                                        ("adaptive", "replan", True),
                                        ("reactive-adaptive", "reactive", True)):
            ms = [run_mission(scenario, spec, scheme, adaptive, truth, r) for r in range(runs)]
            row[label] = ms
        say(f"case {case}: replan R {np.mean([m.executed for m in row['replan']]):.1f} s, "
            f"reactive R {np.mean([m.executed for m in row['reactive']]):.1f} s")
        rows.append(row)
    return rows


def _mean(ms: list[Mission], key: str) -> float:
    return float(np.mean([getattr(m, key) for m in ms])) if ms else math.nan


def _paired(a: list[Mission], b: list[Mission]) -> tuple[list[Mission], list[Mission]]:
    """The runs in which both missions reached the goal (the means compare like with like)."""
    keep = [(x, y) for x, y in zip(a, b, strict=False) if x.arrived and y.arrived]
    return [x for x, _ in keep], [y for _, y in keep]


def _case_table(rows: list[dict]) -> list[str]:
    out = ["| case | PRP-S | PRP-R | RPP-S | RPP-R | re-plan better by (R) | wins (R) | "
           "collision m PRP / RPP | PRP adaptive R | adaptive better by (R) | RPP adaptive R | "
           "adaptive better by (R) | thesis PRP-R / RPP-R |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    thesis = {"4-1": "320 / 330", "4-2": "lower (no figure)", "4-3": "263 / 292",
              "4-4": "325 / 376", "4-5": "58 s (17 %) lower"}
    for row in rows:
        rp, rc = _paired(row["replan"], row["reactive"])
        ad, fx = _paired(row["adaptive"], row["replan"])
        rad, rfx = _paired(row["reactive-adaptive"], row["reactive"])
        wins = sum(a.executed < b.executed for a, b in zip(rp, rc, strict=False))
        n = len(row["replan"])
        out.append(f"| {row['case']} | {_fmt(_mean(rp, 'simulated'))} | "
                   f"{_fmt(_mean(rp, 'executed'))} "
                   f"| {_fmt(_mean(rc, 'simulated'))} | {_fmt(_mean(rc, 'executed'))} | "
                   f"{_margin(_mean(rp, 'executed'), _mean(rc, 'executed'))} | {wins}/{len(rp)}"
                   f"{'' if len(rp) == n else f' ({n - len(rp)} not arrived)'} | "
                   f"{_mean(row['replan'], 'violation'):.0f} / "
                   f"{_mean(row['reactive'], 'violation'):.0f} | "
                   f"{_fmt(_mean(ad, 'executed'))} | "
                   f"{_margin(_mean(ad, 'executed'), _mean(fx, 'executed'))} | "
                   f"{_fmt(_mean(rad, 'executed'))} | "
                   f"{_margin(_mean(rad, 'executed'), _mean(rfx, 'executed'))} | "
                   f"{thesis[row['case']]} |")
    return out


@dataclass(frozen=True)
class Study:
    """One Monte Carlo study of 4.5: a name, the values swept and how a value changes the case."""

    name: str
    case: str
    values: tuple
    label: str
    apply: Callable[[Scenario, ReplanningSpec, object, int], tuple[Scenario, ReplanningSpec]]


def _random_obstacles(scenario: Scenario, count: int, run: int) -> Obstacles:
    """``count`` obstacles placed at random between start and goal (4.5.1), away from both."""
    rng = stream(scenario.seed, Stream.MISSION, 1000 + run, count)
    pos = rng.uniform(80.0, 440.0, size=(count, 2))
    vel = rng.uniform(-0.05, 0.05, size=(count, 2))
    sigma = rng.uniform(8.0, 15.0, size=count)
    growth = rng.uniform(0.005, 0.035, size=count)
    return Obstacles(pos, vel, sigma, growth)


def _with_obstacles(s, spec, count, run):
    return (replace(s, seed=s.seed + 100 * run, obstacles=_random_obstacles(s, int(count), run)),
            spec)


def _with_target_noise(s, spec, noise, run):
    t = replace(spec.target, speed_noise=float(noise), heading_noise=float(noise))
    return replace(s, seed=s.seed + 100 * run), replace(spec, target=t)


def _with_drift(s, spec, rate, run):
    vo = s.ocean.vortices
    drift = replace(vo.drift, centre=float(rate), circulation=0.004 * float(rate),
                    core_radius=0.1 * float(rate))
    ocean = replace(s.ocean, vortices=replace(vo, drift=drift))
    return replace(s, seed=s.seed + 100 * run, ocean=ocean), spec


def _with_refresh(s, spec, period, run):
    return replace(s, seed=s.seed + 100 * run), replace(spec, refresh_period=float(period))


STUDIES = (
    Study("4.5.1 number of obstacles", "4-1", (1, 4, 7, 10), "obstacles", _with_obstacles),
    Study("4.5.2 moving target (speed and heading noise)", "4-3", (0.005, 0.02, 0.035, 0.05),
          "noise", _with_target_noise),
    Study("4.5.3 rate of change of the currents", "4-1", (0.1, 0.4, 0.7, 1.0),
          "centre drift m/s", _with_drift),
    Study("4.5.4 refresh period", "4-1", (128.0, 64.0, 32.0, 16.0), "dt s", _with_refresh),
)


_CURRENTS: dict = {}


def _truth(scenario: Scenario) -> World:
    """The scenario's world; the currents (the costly part) are kept for the last ocean, so
    that runs differing only in obstacles, target or refresh period share them."""
    key = (scenario.seed, scenario.ocean)
    if key not in _CURRENTS:
        _CURRENTS.clear()
        _CURRENTS[key] = build_world(replace(scenario, obstacles=Obstacles.none()))
    world = _CURRENTS[key]
    return replace(world, obstacles=scenario.obstacles)


def monte_carlo(runs: int = 6, say: Callable[[str], None] = print) -> list[dict]:
    """Every study of :data:`STUDIES` at ``runs`` runs per value, both schemes on each truth."""
    out = []
    for study in STUDIES:
        base, spec = load_case(study.case)
        cells = {value: ([], []) for value in study.values}
        for r in range(runs):
            for value in study.values:
                scenario, sp = study.apply(base, spec, value, r)
                truth = _truth(scenario)
                rp, rc = cells[value]
                rp.append(run_mission(scenario, sp, "replan", False, truth, r))
                rc.append(run_mission(scenario, sp, "reactive", False, truth, r))
        for value, (rp, rc) in cells.items():
            out.append({"study": study.name, "label": study.label, "value": value,
                        "replan": rp, "reactive": rc})
            say(f"{study.name} {study.label}={value}: replan R {_mean(rp, 'executed'):.1f}, "
                f"reactive R {_mean(rc, 'executed'):.1f}")
    return out


def _mc_table(rows: list[dict]) -> list[str]:
    out = []
    study = None
    for row in rows:
        if row["study"] != study:
            study = row["study"]
            out += ["", f"**{study}**", "",
                    f"| {row['label']} | PRP-S | PRP-R | RPP-S | RPP-R | R: re-plan better by | "
                    "R wins | sd PRP-R / RPP-R | collision m PRP / RPP | not arrived PRP / RPP |",
                    "|---|---|---|---|---|---|---|---|---|---|"]
        rp, rc = _paired(row["replan"], row["reactive"])
        wins = sum(a.executed < b.executed for a, b in zip(rp, rc, strict=False))
        sd = f"{np.std([m.executed for m in rp]):.1f} / {np.std([m.executed for m in rc]):.1f}"
        lost = (f"{sum(not m.arrived for m in row['replan'])} / "
                f"{sum(not m.arrived for m in row['reactive'])}")
        out.append(f"| {row['value']} | {_fmt(_mean(rp, 'simulated'))} | "
                   f"{_fmt(_mean(rp, 'executed'))} "
                   f"| {_fmt(_mean(rc, 'simulated'))} | {_fmt(_mean(rc, 'executed'))} | "
                   f"{_margin(_mean(rp, 'executed'), _mean(rc, 'executed'))} | {wins}/{len(rp)} | "
                   f"{sd} | {_mean(row['replan'], 'violation'):.0f} / "
                   f"{_mean(row['reactive'], 'violation'):.0f} | {lost} |")
    return out


def _verdict(case_rows_: list[dict], mc_rows: list[dict]) -> list[str]:
    paired_cases = [_paired(r["replan"], r["reactive"]) for r in case_rows_]
    cases_won = sum(_mean(a, "executed") < _mean(b, "executed") for a, b in paired_cases)
    pairs = [(a.executed, b.executed) for row in mc_rows
             for a, b in zip(*_paired(row["replan"], row["reactive"]), strict=False)]
    wins = sum(a < b for a, b in pairs)
    margin = np.mean([(b - a) / b for a, b in pairs]) * 100 if pairs else float("nan")
    adaptive = [tuple(_mean(x, "executed") for x in _paired(r["adaptive"], r["replan"]))
                for r in case_rows_]
    ad_wins = sum(a < f for a, f in adaptive)
    reactive = [tuple(_mean(x, "executed") for x in _paired(r["reactive-adaptive"], r["reactive"]))
                for r in case_rows_]
    rad_wins = sum(a < f for a, f in reactive)
    claim = "confirmed" if cases_won == len(case_rows_) and wins > len(pairs) / 2 else (
        "partly confirmed" if cases_won > len(case_rows_) / 2 else "refuted")
    return [f"- **Re-planning beats reactive at equal compute (executed time): {claim}.** "
            "Cases: re-planning's mean executed time is lower in "
            f"{cases_won} of {len(case_rows_)}; "
            f"Monte Carlo: lower in {wins} of {len(pairs)} paired missions, by {margin:+.1f} % "
            "on average.",
            f"- **Adaptive opening angle (6.3.2, pi/3 narrowing to pi/6) against the fixed pi/3:** "
            f"with re-planning lower executed time in {ad_wins} of {len(adaptive)} cases (mean "
            f"{np.mean([(f - a) / f for a, f in adaptive]) * 100:+.2f} %); with the reactive "
            f"planner, whose fresh swarm the narrower region should help most, in {rad_wins} of "
            f"{len(reactive)} (mean {np.mean([(f - a) / f for a, f in reactive]) * 100:+.2f} %)."]


def _claims(mc_rows: list[dict]) -> list[str]:
    """The thesis's statements about each study of 4.5, checked on our numbers."""
    by = {}
    for row in mc_rows:
        rp, rc = _paired(row["replan"], row["reactive"])
        by.setdefault(row["study"][:5], []).append(
            (row["value"], _mean(rp, "executed"), _mean(rc, "executed"), _mean(rp, "simulated"),
             _mean(row["replan"], "violation"), _mean(row["reactive"], "violation")))

    def yes(ok: bool) -> str:
        return "holds" if ok else "does not hold"

    out = []
    rows = by.get("4.5.1", [])
    if rows:
        better = all(r[1] < r[2] for r in rows)
        out.append(f"- 4.5.1, re-planning better than reactive for every obstacle count: "
                   f"{yes(better)} (margins "
                   f"{', '.join(f'{(r[2] - r[1]) / r[2] * 100:+.1f} %' for r in rows)}). "
                   f"Re-planning's executed tracks touch keep-out regions more "
                   f"({np.mean([r[4] for r in rows]):.0f} m against "
                   f"{np.mean([r[5] for r in rows]):.0f} m "
                   "on average): its paths hug the obstacles (the thesis's 'more aggressive', "
                   "4.4.5), and the vehicle passes the moving, growing obstacles later or earlier "
                   "than planned when the true currents differ.")
    rows = by.get("4.5.2", [])
    if rows:
        out.append(f"- 4.5.2, re-planning better for every target noise level: "
                   f"{yes(all(r[1] < r[2] for r in rows))}.")
    rows = by.get("4.5.3", [])
    if rows:
        gap_lo, gap_hi = rows[0][1] - rows[0][3], rows[-1][1] - rows[-1][3]
        m_lo = (rows[0][2] - rows[0][1]) / rows[0][2] * 100
        m_hi = (rows[-1][2] - rows[-1][1]) / rows[-1][2] * 100
        out.append(f"- 4.5.3, executed exceeds simulated more as the currents change faster: "
                   f"{yes(gap_hi > gap_lo)} (PRP R - S {gap_lo:+.1f} s at {rows[0][0]}, "
                   f"{gap_hi:+.1f} s at {rows[-1][0]}); re-planning's advantage shrinks as the "
                   f"rate grows: {yes(m_hi < m_lo)} ({m_lo:+.1f} % -> {m_hi:+.1f} %).")
    rows = by.get("4.5.4", [])
    if rows:
        prp = [r[1] for r in rows]
        rpp = [r[2] for r in rows]
        out.append(f"- 4.5.4, re-planning's executed time falls as the refresh period halves: "
                   f"{yes(all(b <= a + 0.5 for a, b in pairwise(prp)))} "
                   f"({' -> '.join(f'{x:.1f}' for x in prp)} s); the reactive planner's falls "
                   f"too: {'yes' if all(b <= a + 0.5 for a, b in pairwise(rpp)) else 'no'} "
                   f"({' -> '.join(f'{x:.1f}' for x in rpp)} s; each refresh restarts it from "
                   "scratch at the same 10 iterations).")
    return out


def replanning_report(say: Callable[[str], None] = print, case_runs: int = 5,
                      mc_runs: int = 6) -> str:
    """The chapter-4 section of the reproduction report (markdown)."""
    t0, c0 = time.perf_counter(), time.process_time()
    cases = case_rows(case_runs, say)
    mc = monte_carlo(mc_runs, say)
    seconds, cpu = time.perf_counter() - t0, time.process_time() - c0
    lines = ["## Chapter 4: on-line re-planning (cases 4-1..4-5, Monte Carlo of 4.5)", "",
             "Generated by `python -m studies.replanning --out docs/replanning-reproduction.md` "
             f"in {seconds:.0f} s ({cpu:.0f} CPU s on a shared 2-core machine). "
             "Missions as in 4.4.1: QPSO 100 particles, 50 iterations off-line, "
             "10 per cycle, dt = 64 s, V = 3 m/s from (1, 1) to (500, 500) m in a field re-drawn "
             "every 4 s (scenarios/thesis/case-4-*.toml). PRP = path re-planning with population "
             "reuse (Algorithm 4.1), RPP = reactive path planning (4.3.1), both on the dynamic "
             "shells at the same iteration budget; -S = the travel time the planner expects, "
             "-R = the time taken following the committed sections through the true, "
             "continuously changing field. Times in seconds, means over the runs.", "",
             "### Verdict", ""] + _verdict(cases, mc) + _claims(mc) + [
             "", f"### Cases 4-1..4-5 ({case_runs} runs each: planner and sensor seeds; one truth "
             "per case)", ""] + _case_table(cases) + [
             "", f"### Monte Carlo (4.5), {mc_runs} runs per value (the thesis: 100 or 1000)",
             "", "4.5.1 places the obstacles at random per run (sigma 8-15 m, moving, growing); "
             "4.5.2 sweeps the target's speed and heading noise; 4.5.3 sweeps the vortex-centre "
             "random walk (m/s; strength 0.4 % and radius 10 % of it per second); 4.5.4 the "
             "refresh period. Every run draws a new ocean (seed), the same for both schemes."] \
        + _mc_table(mc)
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m studies.replanning",
                                     description="Chapter 4 re-planning reproduction")
    parser.add_argument("--out", default="docs/replanning-reproduction.md")
    parser.add_argument("--case-runs", type=int, default=5)
    parser.add_argument("--mc-runs", type=int, default=6)
    args = parser.parse_args(argv)
    text = replanning_report(lambda s: print(s, file=sys.stderr, flush=True), args.case_runs,
                             args.mc_runs)
    Path(args.out).write_text("# Re-planning reproduction (thesis chapter 4)\n\n" + text,
                              encoding="utf-8")
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
