"""``fleet bench``: speed and quality benchmarks (never run as timed tests).

``planner`` is the Table 3.2 2D workload of the thesis: 50 Lamb vortices on a 100 x 100 grid at
1 km, V = 2 m/s, from grid (1, 1) to (60, 80) (x = 1 km, y = 1 km to x = 60 km, y = 80 km),
seven static obstacles with fixed position uncertainty (3.4.1.2), QPSO-ASD with 1000 particles,
100 iterations, 6 control points and 1152 samples. It reports the median wall time of the
timed runs after a warm-up run (``seconds``), the compile/JIT and cache-load time of the first
run beyond that (``compile_seconds``), path points evaluated per second, the best travel time,
and the cost's accuracy against a 16x finer evaluation of the same B-spline.
"""

from __future__ import annotations

import statistics
import time
from pathlib import Path

import numba
import numpy as np

from coordinator.planning.bspline import path_points
from coordinator.planning.cost import evaluate_points
from coordinator.planning.path import PathProblem, plan_path
from coordinator.planning.planners import optimiser
from fleet.errors import FleetInputError
from fleet.random_streams import Stream, stream
from fleet.scenario.reader import parse_scenario
from fleet.scenario.world import build_world

#: Seven static obstacles around the straight line (km): x, y, sigma.
_TABLE_3_2_OBSTACLES = [(12.0, 18.0, 1.5), (20.0, 24.0, 1.0), (27.0, 38.0, 2.0), (36.0, 44.0, 1.2),
                        (40.0, 58.0, 1.8), (50.0, 62.0, 1.0), (52.0, 74.0, 1.4)]

TABLE_3_2_2D = {
    "name": "table-3.2-2d",
    "seed": 7,
    "dims": 2,
    "ocean": {"size": [99000.0, 99000.0], "grid": [100, 100], "vortices": 50},
    "obstacles": [{"position": [x * 1e3, y * 1e3], "sigma": s * 1e3}
                  for x, y, s in _TABLE_3_2_OBSTACLES],
    "vehicles": [{"id": "auv1", "kind": "auv", "start": [1000.0, 1000.0], "speed": 2.0}],
    "rendezvous": {"scheme": "fixed", "point": [60000.0, 80000.0]},
    "planner": {"algorithm": "qpso", "decomposition": "ssd", "population": 1000,
                "iterations": 100, "control_points": 6, "samples": 1152},
}


def _time_runs(run, repeats: int) -> dict:
    """One warm-up call of ``run(k)``, then ``repeats`` timed ones: median wall and CPU seconds,
    the warm-up's extra time (compilation or cache loading), every result."""
    def once(k: int):
        t, c = time.perf_counter(), time.process_time()
        result = run(k)
        return time.perf_counter() - t, time.process_time() - c, result

    first, _, _ = once(0)
    runs = [once(k + 1) for k in range(repeats)]
    seconds = statistics.median(w for w, _, _ in runs)
    return {"seconds": seconds, "runs_seconds": [w for w, _, _ in runs],
            "cpu_seconds": statistics.median(c for _, c, _ in runs),
            "first_run_seconds": first, "compile_seconds": max(first - seconds, 0.0),
            "results": [r for _, _, r in runs]}


def bench_planner(repeats: int = 5, reference: bool = False) -> dict:
    scenario = parse_scenario(TABLE_3_2_2D, "bench:table-3.2-2d")
    world = build_world(scenario)
    v = scenario.vehicles[0]
    problem = PathProblem(world, np.array(v.start), np.array(scenario.rendezvous.point), v.speed)
    spec = scenario.planner

    timing = _time_runs(lambda k: plan_path(problem, spec.path, optimiser("qpso", spec.budget),
                                            stream(scenario.seed, Stream.PLANNER, k)), repeats)
    timed = list(zip(timing["runs_seconds"], timing.pop("results"), strict=False))
    seconds = timing["seconds"]
    best = min((p for _, p in timed), key=lambda p: p.fitness)
    fine = path_points(np.vstack([problem.start, best.control_points, problem.goal]),
                       spec.path.order, spec.path.samples * 16)
    fine_time = float(evaluate_points(fine, problem.speed, world).time[0])
    points = spec.budget.population * (spec.budget.iterations + 1) * spec.path.samples
    result = {
        "benchmark": "planner",
        "workload": "Table 3.2 2D: 50 vortices, 100x100 grid at 1 km, V=2 m/s, (1,1)->(60,80) km, "
                    "7 static obstacles, QPSO-ASD 1000 particles x 100 iterations, 6 control "
                    "points, 1152 samples",
        **timing,
        "threads": numba.get_num_threads(),
        "path_points": points,
        "path_points_per_second": points / seconds,
        "best_travel_time_s": best.travel_time,
        "travel_times_s": [p.travel_time for _, p in timed],
        "feasible": all(p.feasible for _, p in timed),
        "fine_travel_time_s": fine_time,
        "cost_relative_error": abs(best.travel_time - fine_time) / fine_time,
        "straight_line_still_water_s": problem.length / problem.speed,
    }
    if reference:
        from coordinator.planning.graph import grid8_plan, grid32_plan
        from coordinator.planning.reference import reference_plan
        t = time.perf_counter()
        ref = reference_plan(problem)
        result["reference_seconds"] = time.perf_counter() - t
        result["reference_travel_time_s"] = ref.travel_time
        result["reference_error_estimate_s"] = ref.error_estimate
        t = time.perf_counter()
        g32 = grid32_plan(problem)
        result["grid32_seconds"] = time.perf_counter() - t
        result["grid32_travel_time_s"] = g32.travel_time
        result["qpso_vs_grid32"] = best.travel_time / g32.travel_time - 1.0
        t = time.perf_counter()
        g8 = grid8_plan(problem)
        result["grid8_seconds"] = time.perf_counter() - t
        result["grid8_travel_time_s"] = g8.travel_time
        result["qpso_vs_reference"] = best.travel_time / ref.travel_time - 1.0
        result["qpso_vs_grid8"] = best.travel_time / g8.travel_time - 1.0
        # qpso-polish on the same streams, timed the same way (warm-up, then the repeats).
        from coordinator.planning.planners import Algorithm, plan
        polish = _time_runs(lambda k: plan(Algorithm.QPSO_POLISH, problem, spec.path,
                                           spec.budget, stream(scenario.seed, Stream.PLANNER,
                                                               k)), repeats)
        polished = polish.pop("results")
        result["qpso_polish_seconds"] = polish["seconds"]
        result["qpso_polish_cpu_seconds"] = polish["cpu_seconds"]
        result["qpso_polish_travel_times_s"] = [p.travel_time for p in polished]
        result["qpso_polish_vs_reference_worst"] = (max(p.travel_time for p in polished)
                                                    / ref.travel_time - 1.0)
        result["qpso_vs_reference_worst"] = (max(p.travel_time for _, p in timed)
                                             / ref.travel_time - 1.0)
    return result


FLEET_3AMV = {
    "name": "fleet-3amv",
    "seed": 7,
    "dims": 2,
    "ocean": {"size": [99000.0, 99000.0], "grid": [100, 100], "vortices": 50},
    "vehicles": [{"id": "auv1", "start": [10000.0, 10000.0], "speed": 3.0},
                 {"id": "auv2", "start": [40000.0, 90000.0], "speed": 1.5},
                 {"id": "asv1", "kind": "asv", "start": [90000.0, 40000.0], "speed": 2.0}],
    "rendezvous": {"scheme": "optimized-mass-centre"},
    "planner": {"algorithm": "qpso", "decomposition": "ssd", "population": 1000,
                "iterations": 100, "control_points": 6, "samples": 1152},
}


def bench_rendezvous(repeats: int = 5) -> dict:
    """3 vehicles, population 1000, 100 iterations, 6 control points, 1152 samples."""
    from fleet.offline import plan_scenario
    scenario = parse_scenario(FLEET_3AMV, "bench:fleet-3amv")
    world = build_world(scenario)
    timing = _time_runs(lambda k: plan_scenario(scenario, world=world), repeats)
    fleet = timing.pop("results")[0]
    seconds = timing["seconds"]
    points = 3 * 1000 * 101 * 1152
    return {
        "benchmark": "rendezvous",
        "workload": "3 vehicles (thesis 5.6.2 starts and speeds), optimized mass-centre point, "
                    "speed module, QPSO-DSSD 1000 particles x 100 iterations, 6 control points, "
                    "1152 samples",
        **timing,
        "path_points_per_second": points / seconds,
        "M": fleet.M, "S": fleet.S, "E": fleet.E,
        "S_over_M": fleet.S / fleet.M,
        "rendezvous_point": [float(v) for v in fleet.rendezvous_point],
        "feasible": fleet.feasible,
    }


def bench_scaling(sizes: tuple[int, ...] = (2, 5, 10, 20)) -> dict:
    """Rendezvous planning time against fleet size (expected about linear).

    Fleets of n vehicles start evenly on a 40 km circle in the Table 3.2 field (speeds 1.5 to
    2.5 m/s in turn) and meet at an optimised mass-centre point; 1000 particles x 100
    iterations, 6 control points, 1152 samples, as the rendezvous benchmark.
    """
    from fleet.offline import plan_scenario
    rows = []
    for n in sizes:
        angles = 2 * np.pi * np.arange(n) / n
        vehicles = [{"id": f"v{k}", "start": [49500.0 + 40000.0 * np.cos(a),
                                              49500.0 + 40000.0 * np.sin(a)],
                     "speed": 1.5 + (k % 3) * 0.5} for k, a in enumerate(angles)]
        data = dict(FLEET_3AMV, name=f"scaling-{n}", vehicles=vehicles)
        scenario = parse_scenario(data, f"bench:scaling-{n}")
        world = build_world(scenario)
        plan_scenario(scenario, world=world)          # warm-up
        t = time.perf_counter()
        fleet = plan_scenario(scenario, world=world)
        seconds = time.perf_counter() - t
        rows.append({"vehicles": n, "seconds": seconds, "seconds_per_vehicle": seconds / n,
                     "M": fleet.M, "S": fleet.S, "S_over_M": fleet.S / fleet.M,
                     "feasible": fleet.feasible})
    n = np.array([r["vehicles"] for r in rows], dtype=float)
    s = np.array([r["seconds"] for r in rows])
    slope, intercept = np.polyfit(n, s, 1)
    residual = np.abs(s - (slope * n + intercept)) / s
    return {"benchmark": "scaling", "rows": rows, "linear_fit_seconds_per_vehicle": float(slope),
            "linear_fit_intercept_seconds": float(intercept),
            "linear_fit_max_relative_residual": float(np.max(residual))}


def optimality_problem(seed: int) -> PathProblem:
    """A seeded field for the optimality benchmark: 50 km, 15 vortices, random start and
    goal across it, two obstacles a third and two thirds of the way, up to 3 km off the line."""
    from sim_ocean.model.obstacles import Obstacles
    from sim_ocean.model.ocean import VortexOcean, vortex_ocean
    from sim_ocean.model.world import World
    rng = np.random.default_rng([seed, 99])
    grid = vortex_ocean(VortexOcean((49000.0, 49000.0), (50, 50), 15), rng)
    start = rng.uniform(1000.0, 12000.0, size=2)
    goal = rng.uniform(37000.0, 48000.0, size=2)
    along = start + np.outer([0.35, 0.65], goal - start)
    normal = np.array([-(goal - start)[1], (goal - start)[0]]) / np.linalg.norm(goal - start)
    centres = along + np.outer(rng.uniform(-3000.0, 3000.0, size=2), normal)
    obstacles = Obstacles(centres, np.zeros((2, 2)), np.array([900.0, 700.0]), np.zeros(2))
    return PathProblem(World(grid, obstacles), start, goal, 1.5)


def _timed(run):
    t = time.perf_counter()
    out = run()
    return out, time.perf_counter() - t


def _gap(t: float, truth: float) -> float | None:
    return float(100.0 * (t / truth - 1.0)) if np.isfinite(t) and np.isfinite(truth) else None


def _reference_row(problem: PathProblem) -> dict:
    """The reference on one problem: its plan, and each level-set solve timed on its own."""
    from coordinator.planning.levelset import arrival_field
    from coordinator.planning.reference import reference_solve
    result, seconds = _timed(lambda: reference_solve(problem))
    solves = []
    for level in result.levels:
        _, front_seconds = _timed(lambda h=level.spacing: arrival_field(
            problem.world, problem.start, problem.goal, problem.speed, problem.t0, h))
        solves.append({"spacing_m": level.front.spacing[0], "nodes": level.front.nodes,
                       "steps": level.front.steps,
                       "front_time_s": level.front_time, "front_seconds": front_seconds,
                       "control_points": len(level.polished.polygon) - 2
                       if level.polished is not None else None,
                       "samples": level.samples, "detours": level.detours,
                       "path_time_s": level.travel_time})
    return {"time_s": result.plan.travel_time, "seconds": seconds,
            "error_estimate_s": result.plan.error_estimate, "feasible": result.plan.feasible,
            "solves": solves}


def _closed_form_rows(qpso_runs: int) -> list[dict]:
    """Every case of :mod:`benchmarks.zermelo`, its field loaded from NetCDF as users do."""
    import tempfile

    from benchmarks.zermelo import case_scenario, cases, write_case
    from coordinator.planning.graph import grid32_plan
    from coordinator.planning.path import PathSettings
    from coordinator.planning.qpso import QPSOSettings
    from coordinator.planning.qpso_polish import qpso_polish_plan
    rows = []
    with tempfile.TemporaryDirectory() as folder:
        for case in cases():
            scenario = parse_scenario(case_scenario(case, write_case(case, Path(folder))),
                                      f"bench:{case.name}")
            problem = PathProblem(build_world(scenario), np.array(case.start),
                                  np.array(case.goal), case.speed)
            ref = _reference_row(problem)
            g32, g32_seconds = _timed(lambda p=problem: grid32_plan(p))
            qpso = [_timed(lambda p=problem, k=k: plan_path(p, PathSettings(6, 1152),
                                                           QPSOSettings(1000, 100),
                                                           np.random.default_rng(k)))
                    for k in range(qpso_runs)]
            polished = [_timed(lambda p=problem, k=k: qpso_polish_plan(
                p, PathSettings(6, 1152), QPSOSettings(1000, 100), np.random.default_rng(k)))
                for k in range(qpso_runs)]
            rows.append({
                "case": case.name, "kind": case.kind, "truth_s": case.truth,
                "reference": {**ref, "gap_pct": _gap(ref["time_s"], case.truth)},
                "grid32": {"time_s": g32.travel_time, "seconds": g32_seconds,
                           "gap_pct": _gap(g32.travel_time, case.truth)},
                "qpso": {"time_s": [q.travel_time for q, _ in qpso],
                         "seconds": float(np.median([s for _, s in qpso])),
                         "gap_pct": [_gap(q.travel_time, case.truth) for q, _ in qpso]},
                "qpso_polish": {"time_s": [q.travel_time for q, _ in polished],
                                "seconds": float(np.median([s for _, s in polished])),
                                "gap_pct": [_gap(q.travel_time, case.truth)
                                            for q, _ in polished]},
            })
    return rows


def _distribution(gaps: list[float]) -> dict:
    a = np.asarray(gaps, dtype=float)
    return {"median_pct": float(np.median(a)), "worst_pct": float(a.max()),
            "mean_pct": float(a.mean()), "runs": int(a.size)}


#: The held-out instances: ``optimality_problem`` re-drawn with seeds 100-119 (the fields
#: 0-11 are the ones the qpso-polish settings were chosen on).
REDRAWN_SEEDS = tuple(range(100, 120))


def _side_by_side(problem: PathProblem, path, budget, rngs) -> dict:
    """qpso and qpso-polish on one problem, one run each per generator, alternating which goes
    first; their travel times, wall and process (CPU) seconds."""
    from coordinator.planning.planners import Algorithm, plan
    out: dict = {a: {"time_s": [], "seconds": [], "cpu_seconds": []}
                 for a in ("qpso", "qpso_polish")}
    names = {"qpso": Algorithm.QPSO, "qpso_polish": Algorithm.QPSO_POLISH}
    for k, make in enumerate(rngs):
        for key in (("qpso", "qpso_polish") if k % 2 == 0 else ("qpso_polish", "qpso")):
            wall, cpu = time.perf_counter(), time.process_time()
            result = plan(names[key], problem, path, budget, make())
            out[key]["seconds"].append(time.perf_counter() - wall)
            out[key]["cpu_seconds"].append(time.process_time() - cpu)
            out[key]["time_s"].append(result.travel_time)
    return out


def _with_gaps(runs: dict, truth: float) -> dict:
    return {key: {**r, "gap_pct": [_gap(t, truth) for t in r["time_s"]]}
            for key, r in runs.items()}


def _seeded_rows(seeds, runs: int) -> list[dict]:
    """The reference, and qpso and qpso-polish side by side (1000 x 100, 6 control points,
    1152 samples, generators 0 .. runs - 1) on seeded fields."""
    from coordinator.planning.path import PathSettings
    from coordinator.planning.planners import Budget
    rows = []
    for f in seeds:
        problem = optimality_problem(f)
        ref = _reference_row(problem)
        pair = _side_by_side(problem, PathSettings(6, 1152), Budget(),
                             [lambda k=k: np.random.default_rng(k) for k in range(runs)])
        rows.append({"field": f, "reference": ref, **_with_gaps(pair, ref["time_s"])})
    return rows


def _cpu_totals(rows: list[dict], prefix: str = "") -> dict:
    return {f"{prefix}{key}_cpu_seconds_total": float(sum(sum(r[key]["cpu_seconds"])
                                                           for r in rows))
            for key in ("qpso", "qpso_polish")}


def _gaps(rows: list[dict], key: str) -> list[float]:
    return [g for r in rows for g in r[key]["gap_pct"]]


def scenario_problems(folder=None, names: tuple[str, ...] | None = None
                      ) -> list[tuple[str, object, PathProblem]]:
    """Every 2D scenario under ``scenarios/`` (not its sub-folders), each vehicle from its
    start to the scheme's base point (the fixed point, or the centroid or mass centre the
    optimised schemes search about) at t = 0, on the charted world ``fleet plan`` starts
    from: (scenario:vehicle, scenario, problem)."""

    from coordinator.planning.rendezvous import RendezvousProblem, base_point
    from fleet.offline import fleet_vehicles
    from fleet.scenario.reader import load_scenario
    from fleet.scenario.world import chart_world
    folder = Path(folder) if folder else Path(__file__).resolve().parents[1] / "scenarios"
    out = []
    for file in sorted(folder.glob("*.toml")):
        if names is not None and file.stem not in names:
            continue
        scenario = load_scenario(file)
        if scenario.dims != 2:
            continue
        world = chart_world(scenario)
        point = base_point(RendezvousProblem(world=world, vehicles=fleet_vehicles(scenario),
                                             terms=scenario.rendezvous))
        for v in scenario.vehicles:
            out.append((f"{scenario.name}:{v.id}", scenario,
                        PathProblem(world, np.asarray(v.start, dtype=float), point, v.speed,
                                    drag_constant=v.drag_constant)))
    return out


def _scenario_rows(names: tuple[str, ...] | None = None) -> list[dict]:
    """The reference, and qpso and qpso-polish side by side with each scenario's own
    [planner] path settings and budget and its planner stream for the vehicle (``names``:
    only these files' stems)."""
    rows = []
    index: dict[str, int] = {}
    for name, scenario, problem in scenario_problems(names=names):
        k = index[scenario.name] = index.get(scenario.name, -1) + 1
        ref = _reference_row(problem)
        spec = scenario.planner
        pair = _side_by_side(problem, spec.path, spec.budget,
                             [lambda s=scenario.seed, k=k: stream(s, Stream.PLANNER, k)])
        rows.append({"vehicle": name, "reference": ref, **_with_gaps(pair, ref["time_s"])})
    return rows


def _variant_rows(runs: int) -> list[dict]:
    """qpso-polish with parts of it left out or changed, on the Table 3.2 workload and the
    seeded fields 0-11 (generators 0 .. runs - 1): the measurements behind its defaults."""
    from dataclasses import replace

    from coordinator.planning.path import PathSettings
    from coordinator.planning.qpso import QPSOSettings
    from coordinator.planning.qpso_polish import QPSOPolishSettings, qpso_polish_plan
    from coordinator.planning.reference import reference_plan
    base = QPSOPolishSettings()
    variants = {
        "polish only (1 swarm x 35 %, no front, no detours)": QPSOPolishSettings(
            swarms=1, front_cells=0, passes=0),
        "+ far-side detours": QPSOPolishSettings(swarms=1, front_cells=0),
        "+ two swarms": QPSOPolishSettings(front_cells=0),
        "+ coarse front (the default)": base,
        "default, 8 control points": replace(base, control_points=8),
        "default, 16 control points": replace(base, control_points=16),
        "default, 24 control points": replace(base, control_points=24),
        "default, 48 control points": replace(base, control_points=48),
        "default, finish 100 iterations at all samples only": replace(
            base, middle_iterations=0, final_iterations=100),
        "default, finish 200 iterations at all samples only": replace(
            base, middle_iterations=0, final_iterations=200),
        "default, screening at samples / 4": replace(base, screen_divisor=4),
        "default, swarms at 50 %": replace(base, swarm_share=0.5),
        "default, swarms at 20 %": replace(base, swarm_share=0.2),
    }
    t32 = parse_scenario(TABLE_3_2_2D, "bench:table-3.2-2d")
    v = t32.vehicles[0]
    problems = [PathProblem(build_world(t32), np.array(v.start), np.array(t32.rendezvous.point),
                            v.speed)] + [optimality_problem(f) for f in range(12)]
    truths = [reference_plan(p).travel_time for p in problems]
    rows = []
    for label, settings in variants.items():
        gaps, cpu = [], 0.0
        for problem, truth in zip(problems, truths, strict=True):
            for k in range(runs):
                c = time.process_time()
                result = qpso_polish_plan(problem, PathSettings(6, 1152), QPSOSettings(1000, 100),
                                          np.random.default_rng(k), settings=settings)
                cpu += time.process_time() - c
                gaps.append(_gap(result.travel_time, truth))
        rows.append({"variant": label, **_distribution(gaps),
                     "over_0_1_pct": int(sum(g > 0.1 for g in gaps)), "cpu_seconds": cpu})
    return rows


#: The parts of ``bench optimality``, each of which ``--part`` can run alone.
OPTIMALITY_PARTS = ("closed-form", "fields", "table-3.2", "redrawn", "scenarios", "variants")


def optimality_parts(parts: list[str]) -> dict:
    """``bench_optimality``'s arguments for the parts named (``redrawn:A-B`` is the re-drawn
    seeds A..B, ``scenarios:NAME,...`` those files of scenarios/ by stem): so that the parts of
    the long bench can run as separate processes and be merged
    (:func:`benchmarks.optimality_report.merge`)."""
    kwargs: dict = {"fields": 0, "closed_form": False, "table_3_2": False, "redrawn": (),
                    "scenarios": False, "variants": False}
    for part in parts:
        head, _, arg = part.partition(":")
        if head not in OPTIMALITY_PARTS or (arg and head not in ("redrawn", "scenarios")):
            raise FleetInputError(f"--part {part!r}: expected one of "
                                  f"{', '.join(OPTIMALITY_PARTS)}, redrawn:A-B or "
                                  "scenarios:NAME,...")
        if head == "fields":
            kwargs["fields"] = 12
        elif head == "closed-form":
            kwargs["closed_form"] = True
        elif head == "table-3.2":
            kwargs["table_3_2"] = True
        elif head == "variants":
            kwargs["variants"] = True
        elif head == "redrawn":
            lo, _, hi = arg.partition("-") if arg else ("100", "", "119")
            try:
                seeds = tuple(range(int(lo), int(hi or lo) + 1))
            except ValueError:
                raise FleetInputError(f"--part {part!r}: expected redrawn:A-B (seeds)") from None
            kwargs["redrawn"] = tuple(kwargs["redrawn"]) + seeds
        else:
            kwargs["scenarios"] = True
            if arg:
                names = tuple(arg.split(","))
                known = {Path(scenario.source).stem
                         for _, scenario, _ in scenario_problems(names=names)}
                unknown = [n for n in names if n not in known]
                if unknown:
                    raise FleetInputError(f"--part {part!r}: {unknown[0]!r} is not a 2D "
                                          "scenario of scenarios/ (a file's stem)")
                kwargs["scenario_names"] = names
    return kwargs


def bench_optimality(fields: int = 12, seeds: int = 2, closed_form: bool = True,
                     redrawn: tuple[int, ...] = REDRAWN_SEEDS, scenarios: bool = True,
                     variants: bool = True, table_3_2: bool = True,
                     scenario_names: tuple[str, ...] | None = None) -> dict:
    """Against the truth: the closed-form Zermelo cases (reference, grid32, QPSO-ASD,
    qpso-polish), then seeded vortex fields with obstacles, where the level-set reference is
    the truth (QPSO-ASD 1000 x 100 and qpso-polish side by side, grid32, grid8 against it;
    gap distribution: median and worst), the same on the held-out re-drawn fields and on every
    2D scenario under scenarios/ (each vehicle to the base point), the Table 3.2 workload, and
    qpso-polish's variants."""
    from coordinator.planning.graph import grid8_plan, grid32_plan
    from coordinator.planning.path import PathSettings
    from coordinator.planning.planners import Budget
    out: dict = {"benchmark": "optimality"}
    if closed_form:
        out["closed_form"] = _closed_form_rows(1)
        gaps = [r["reference"]["gap_pct"] for r in out["closed_form"]]
        out["closed_form_reference_worst_gap_pct"] = float(max(np.abs(gaps)))
        out["closed_form_qpso_polish_worst_gap_pct"] = float(max(
            g for r in out["closed_form"] for g in r["qpso_polish"]["gap_pct"]))
    rows = []
    vs_ref, polish_vs_ref, g32_vs_ref, g8_vs_ref = [], [], [], []
    for f in range(fields):
        problem = optimality_problem(f)
        ref = _reference_row(problem)
        g32, g32_seconds = _timed(lambda p=problem: grid32_plan(p))
        g8 = grid8_plan(problem)
        truth = ref["time_s"]
        pair = _with_gaps(_side_by_side(problem, PathSettings(6, 1152), Budget(),
                                        [lambda k=k: np.random.default_rng(k)
                                         for k in range(seeds)]), truth)
        vs_ref.extend(pair["qpso"]["gap_pct"])
        polish_vs_ref.extend(pair["qpso_polish"]["gap_pct"])
        g32_vs_ref.append(_gap(g32.travel_time, truth))
        g8_vs_ref.append(_gap(g8.travel_time, truth))
        rows.append({"field": f, "reference": ref,
                     "grid32": {"time_s": g32.travel_time, "seconds": g32_seconds,
                                "gap_pct": g32_vs_ref[-1]},
                     "grid8_gap_pct": g8_vs_ref[-1],
                     "qpso": {"gap_pct": pair["qpso"]["gap_pct"],
                              "seconds": float(np.median(pair["qpso"]["seconds"])),
                              "cpu_seconds": pair["qpso"]["cpu_seconds"]},
                     "qpso_polish": {"gap_pct": pair["qpso_polish"]["gap_pct"],
                                     "seconds": float(np.median(pair["qpso_polish"]["seconds"])),
                                     "cpu_seconds": pair["qpso_polish"]["cpu_seconds"]}})
    if rows:
        out.update({
            "fields": rows,
            "qpso_vs_reference": _distribution(vs_ref),
            "grid32_vs_reference": _distribution(g32_vs_ref),
            "grid8_vs_reference": _distribution(g8_vs_ref),
            "reference_seconds_median": float(np.median([r["reference"]["seconds"]
                                                         for r in rows])),
        })
        out["qpso_polish_vs_reference"] = _distribution(polish_vs_ref)
        out.update(_cpu_totals(rows))
    if table_3_2:
        t32 = parse_scenario(TABLE_3_2_2D, "bench:table-3.2-2d")
        v = t32.vehicles[0]
        problem = PathProblem(build_world(t32), np.array(v.start),
                              np.array(t32.rendezvous.point), v.speed)
        ref = _reference_row(problem)
        pair = _side_by_side(problem, t32.planner.path, t32.planner.budget,
                             [lambda k=k: stream(t32.seed, Stream.PLANNER, k)
                              for k in range(seeds)])
        out["table_3_2"] = {"reference": ref, **_with_gaps(pair, ref["time_s"])}
    if redrawn:
        again = _seeded_rows(redrawn, seeds)
        out["redrawn"] = again
        out["redrawn_qpso_vs_reference"] = _distribution(_gaps(again, "qpso"))
        out["redrawn_qpso_polish_vs_reference"] = _distribution(_gaps(again, "qpso_polish"))
        out.update(_cpu_totals(again, "redrawn_"))
    if scenarios:
        rows = _scenario_rows(scenario_names)
        out["scenarios"] = rows
        out["scenarios_qpso_vs_reference"] = _distribution(_gaps(rows, "qpso"))
        out["scenarios_qpso_polish_vs_reference"] = _distribution(_gaps(rows, "qpso_polish"))
        out.update(_cpu_totals(rows, "scenarios_"))
    if variants:
        out["qpso_polish_variants"] = _variant_rows(seeds)
    return out


def bench_default_planner(repeats: int = 3) -> dict:
    """What the default's qpso-polish costs against qpso, in one process: scenarios/single-auv.toml
    (as ``fleet plan`` plans it: the charted world, the scenario's [planner] budget and its
    planner stream) and the Table 3.2 workload of ``bench planner``; one warm-up run of each,
    then ``repeats`` runs of each alternating which goes first (generators 1 .. repeats of the
    planner stream); median wall and process (CPU) seconds and the travel times."""

    from coordinator.planning.planners import Algorithm, plan
    from fleet.scenario.reader import load_scenario
    from fleet.scenario.world import chart_world
    single = load_scenario(Path(__file__).resolve().parents[1] / "scenarios" / "single-auv.toml")
    t32 = parse_scenario(TABLE_3_2_2D, "bench:table-3.2-2d")
    rows = []
    for label, scenario, world in (("scenarios/single-auv.toml", single, chart_world(single)),
                                   ("Table 3.2 workload", t32, build_world(t32))):
        v = scenario.vehicles[0]
        problem = PathProblem(world, np.array(v.start), np.array(scenario.rendezvous.point),
                              v.speed, drag_constant=v.drag_constant)
        spec = scenario.planner
        for name in (Algorithm.QPSO, Algorithm.QPSO_POLISH):     # warm-up: kernels, caches
            plan(name, problem, spec.path, spec.budget, stream(scenario.seed, Stream.PLANNER, 0))
        pair = _side_by_side(problem, spec.path, spec.budget,
                             [lambda s=scenario.seed, k=k: stream(s, Stream.PLANNER, k)
                              for k in range(1, repeats + 1)])
        row: dict = {"workload": label}
        for key in ("qpso", "qpso_polish"):
            r = pair[key]
            row[key] = {"seconds": float(np.median(r["seconds"])),
                        "cpu_seconds": float(np.median(r["cpu_seconds"])),
                        "runs_cpu_seconds": r["cpu_seconds"], "runs_seconds": r["seconds"],
                        "travel_time_s": r["time_s"]}
        row["cpu_ratio"] = row["qpso_polish"]["cpu_seconds"] / row["qpso"]["cpu_seconds"]
        row["wall_ratio"] = row["qpso_polish"]["seconds"] / row["qpso"]["seconds"]
        rows.append(row)
    return {"benchmark": "default-planner", "repeats": repeats,
            "threads": numba.get_num_threads(), "rows": rows}


REPLAN_CASE = {
    "name": "replan-case-4",
    "seed": 7,
    "dims": 2,
    "ocean": {"size": [520.0, 520.0], "grid": [100, 100], "vortices": 50,
              "peak_speed": [0.3, 0.9]},
    "vehicles": [{"id": "auv1", "kind": "auv", "start": [1.0, 1.0], "speed": 3.0}],
    "rendezvous": {"scheme": "fixed", "point": [500.0, 500.0]},
    "planner": {"algorithm": "qpso", "decomposition": "ssd", "population": 100,
                "iterations": 50, "control_points": 12, "samples": 1152},
}


def _percentiles(ms: list[float]) -> dict:
    a = np.asarray(ms)
    return {"p10": float(np.percentile(a, 10)), "p50": float(np.percentile(a, 50)),
            "p90": float(np.percentile(a, 90)), "min": float(a.min()), "max": float(a.max())}


def bench_replan(repeats: int = 5) -> dict:
    """One on-line re-planning cycle: population 100, 10 iterations, 12 control
    points, 1152 samples, in the thesis 4.4 setting (500 m, 100 x 100 grid, 50 vortices,
    V = 3 m/s), from the predicted position after the first 64 s committed section, reusing
    the off-line population (Algorithm 4.1). ``cycle_ms`` is the median over 20 x ``repeats``
    timed cycles after warm-up; the reactive scheme and a 3-vehicle fleet re-plan (DSSD,
    100 x 10) are timed alike."""
    from dataclasses import replace as _replace

    from coordinator.planning.path import PathSettings
    from coordinator.planning.qpso import QPSOSettings
    from coordinator.planning.rendezvous import FleetVehicle, RendezvousProblem
    from coordinator.planning.fleet_replanning import replan_rendezvous
    from coordinator.planning.replanning import (ReplanProblem, ReplanSettings, committed_section,
                                                 replan)
    scenario = parse_scenario(REPLAN_CASE, "bench:replan")
    world = build_world(scenario)
    goal = np.array(scenario.rendezvous.point)
    settings = ReplanSettings()
    rng = stream(scenario.seed, Stream.PLANNER)
    offline = replan(ReplanProblem(world, np.array([1.0, 1.0]), 0.0, goal, 3.0), None, settings,
                     rng)
    section, times = committed_section(offline, 64.0)
    problem = ReplanProblem(world, section[-1], float(times[-1]), goal, 3.0)
    count = 20 * repeats

    def cycles(plan_once) -> list[float]:
        for k in range(3):
            plan_once(k)
        out = []
        for k in range(count):
            t = time.perf_counter()
            plan_once(k)
            out.append((time.perf_counter() - t) * 1e3)
        return out

    results = []
    replan_ms = cycles(lambda k: results.append(
        replan(problem, offline.state, settings, np.random.default_rng(k))))
    reactive = _replace(settings, scheme="reactive")
    reactive_ms = cycles(lambda k: replan(problem, offline.state, reactive,
                                          np.random.default_rng(k)))
    vehicles = (FleetVehicle("auv1", np.array([10.0, 10.0]), 3.0),
                FleetVehicle("auv2", np.array([60.0, 480.0]), 2.0),
                FleetVehicle("asv1", np.array([480.0, 60.0]), 2.5, "asv"))
    fleet = RendezvousProblem(world=world, vehicles=vehicles)
    path = PathSettings(12, 1152)
    first = replan_rendezvous(fleet, None, path, QPSOSettings(100, 50), np.random.default_rng(0))
    fleet_ms = cycles(lambda k: replan_rendezvous(fleet, first.state, path, QPSOSettings(100, 10),
                                                  np.random.default_rng(k)))
    arrivals = [r.arrival_time for r in results[3:]]
    return {
        "benchmark": "replan",
        "workload": "one re-planning cycle: QPSO 100 particles x 10 iterations, 12 control points, "
                    "1152 samples; thesis 4.4 setting (500 m, 100x100 grid, 50 vortices, V=3 m/s), "
                    "population reused after a 64 s committed section",
        "cycle_ms": statistics.median(replan_ms),
        **_percentiles(replan_ms),
        "cycles": count,
        "reactive_cycle_ms": statistics.median(reactive_ms),
        "fleet_cycle_ms": statistics.median(fleet_ms),
        "fleet_vehicles": len(vehicles),
        "threads": numba.get_num_threads(),
        "offline_arrival_s": offline.arrival_time,
        "replan_arrival_s_median": float(np.median(arrivals)),
        "control_points_after_first_section": results[-1].control_points,
    }


def run_benchmark(name: str, repeats: int = 5, reference: bool = False,
                  parts: list[str] | None = None) -> dict:
    if repeats < 1:
        raise FleetInputError(f"--repeats must be >= 1, got {repeats}")
    if name == "planner":
        return bench_planner(repeats, reference)
    if name == "rendezvous":
        return bench_rendezvous(repeats)
    if name == "optimality":
        if not parts:
            return bench_optimality()
        return {**bench_optimality(**optimality_parts(parts)), "parts": list(parts)}
    if name == "scaling":
        return bench_scaling()
    if name == "replan":
        return bench_replan(repeats)
    if name == "default-planner":
        return bench_default_planner(repeats)
    raise FleetInputError(f"unknown benchmark {name!r}; valid: planner, rendezvous, optimality, "
                          "scaling, replan, default-planner")
