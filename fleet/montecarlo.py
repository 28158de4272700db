"""``fleet montecarlo``: planners compared over many runs (the layout of Tables 2.4, 3.2, 3.3).

For every cell (algorithm, decomposition) and run r, the run's instance is the scenario with
what its ``[montecarlo] vary`` list says re-drawn from the seed stream of r (start and goal,
the current field, the obstacles), so that every cell meets the same instances; the search seed
of run r is the planner stream of r. Runs go to a pool of worker processes (one per core, one
numba thread each) and report:

* best fitness (mean, std over the runs that found a feasible path; infeasible runs counted),
* iterations until the stopping rule (3-41) fires (or the budget),
* CPU seconds per run,
* wins and losses per run among the cells (Table 3.3): the lowest fitness wins, the highest
  loses (ties count for every tied cell); an infeasible run is worse than any feasible one, and
  a run index where every cell is infeasible (or all are equal) counts for nobody.
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass, replace
import multiprocessing

import numpy as np

from coordinator.planning.planners import POPULATION
from fleet.scenario import STREAM_PLANNER, Scenario, build_world, stream
from sim_ocean.model.obstacles import Obstacles

STREAM_INSTANCE = 4


@dataclass(frozen=True)
class Cell:
    algorithm: str
    decomposition: str | None

    @property
    def label(self) -> str:
        return self.algorithm + (f"-{self.decomposition}" if self.decomposition else "")


@dataclass(frozen=True)
class RunRecord:
    cell: Cell
    run: int
    feasible: bool
    fitness: float
    travel_time: float
    iterations: int
    cpu_seconds: float
    history: tuple[float, ...]
    reason: str | None = None


def instance(scenario: Scenario, run: int) -> Scenario:
    """The scenario of run ``run``: what ``[montecarlo] vary`` lists, re-drawn."""
    spec = scenario.montecarlo
    if not spec.vary:
        return scenario
    rng = stream(scenario.seed, STREAM_INSTANCE, run)
    out = scenario
    lo, hi = _extent(scenario)
    if "currents" in spec.vary:
        # A new ocean stream: the scenario seed of this run's field.
        out = replace(out, seed=int(rng.integers(2 ** 31)))
    if "start-goal" in spec.vary:
        span = hi - lo
        s_box = spec.start_region or (tuple(lo + 0.05 * span), tuple(lo + 0.25 * span))
        g_box = spec.goal_region or (tuple(lo + 0.60 * span), tuple(lo + 0.90 * span))
        start = rng.uniform(s_box[0], s_box[1])
        goal = rng.uniform(g_box[0], g_box[1])
        if scenario.dims == 3:
            start[2] = min(start[2], 0.0)
            goal[2] = min(goal[2], 0.0)
        vehicle = replace(out.vehicles[0], start=tuple(float(v) for v in start))
        out = replace(out, vehicles=(vehicle,) + out.vehicles[1:],
                      rendezvous=replace(out.rendezvous, point=tuple(float(v) for v in goal)))
    if "obstacles" in spec.vary:
        box = spec.obstacle_region or (tuple(lo), tuple(hi))
        count = int(rng.integers(spec.obstacles[0], spec.obstacles[1] + 1))
        position = rng.uniform(box[0], box[1], size=(count, scenario.dims))
        sigma = rng.uniform(spec.obstacle_sigma[0], spec.obstacle_sigma[1], size=count)
        out = replace(out, obstacles=Obstacles(position, np.zeros_like(position), sigma,
                                               np.zeros(count)))
    return out


def _extent(scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    size = scenario.ocean.size
    if size is None:
        world = build_world(scenario)
        return world.lower, world.upper
    lo = np.zeros(scenario.dims)
    hi = np.array(size[:2] + ((0.0,) if scenario.dims == 3 else ()), dtype=float)
    if scenario.dims == 3:
        lo[2] = -size[2]
    return lo, hi


def run_one(scenario: Scenario, cell: Cell, run: int) -> RunRecord:
    """One planning run of ``cell`` on the instance of run ``run``."""
    from coordinator.planning.path import PathProblem, PathSettings
    from coordinator.planning.planners import Budget, plan
    case = instance(scenario, run)
    world = build_world(case)
    vehicle = case.vehicles[0]
    problem = PathProblem(world, np.asarray(vehicle.start, float),
                          np.asarray(case.rendezvous.point, float), vehicle.speed)
    spec = case.planner
    path: PathSettings = spec.path
    if cell.decomposition is not None:
        path = replace(path, decomposition=cell.decomposition)
    budget: Budget = replace(spec.budget, stop_tolerance=spec.budget.stop_tolerance
                             or case.montecarlo.stop_tolerance)
    started = time.process_time()
    result = plan(cell.algorithm, problem, path, budget,
                  stream(scenario.seed, STREAM_PLANNER, run))
    cpu = time.process_time() - started
    return RunRecord(cell, run, bool(result.feasible), float(result.fitness),
                     float(result.travel_time), int(result.iterations), cpu,
                     tuple(float(f) for f in result.history), result.reason)


def _task(args: tuple[Scenario, Cell, int]) -> RunRecord:
    return run_one(*args)


def _init_worker() -> None:
    import numba
    numba.set_num_threads(1)


def cells_for(algorithms: list[str], decompositions: list[str]) -> list[Cell]:
    """Population optimisers get one cell per decomposition; the others one cell each."""
    out = []
    for a in algorithms:
        if a in POPULATION:
            out.extend(Cell(a, d) for d in decompositions)
        else:
            out.append(Cell(a, None))
    return out


@contextmanager
def worker_pool(jobs: int | None = None) -> Iterator[ProcessPoolExecutor | None]:
    """A pool of ``jobs`` worker processes (all cores by default), each with one numba
    thread; None when one job is asked for (runs then stay in this process)."""
    jobs = max(1, jobs or os.cpu_count() or 1)
    if jobs == 1:
        yield None
        return
    saved = os.environ.get("NUMBA_NUM_THREADS")
    os.environ["NUMBA_NUM_THREADS"] = "1"
    try:
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=jobs, mp_context=context,
                                 initializer=_init_worker) as pool:
            yield pool
    finally:
        if saved is None:
            os.environ.pop("NUMBA_NUM_THREADS", None)
        else:
            os.environ["NUMBA_NUM_THREADS"] = saved


def run_montecarlo(scenario: Scenario, runs: int, cells: list[Cell], jobs: int | None = None,
                   progress: Callable[[int, int], None] | None = None,
                   pool: ProcessPoolExecutor | None = None) -> list[RunRecord]:
    """All runs of all cells, in parallel over ``jobs`` worker processes (or ``pool``)."""
    tasks = [(scenario, cell, r) for r in range(runs) for cell in cells]
    if pool is None and (jobs or os.cpu_count() or 1) > 1 and len(tasks) > 1:
        with worker_pool(min(jobs or os.cpu_count() or 1, len(tasks))) as own:
            return run_montecarlo(scenario, runs, cells, jobs, progress, own)
    results = pool.map(_task, tasks, chunksize=1) if pool is not None else map(_task, tasks)
    records: list[RunRecord] = []
    for k, rec in enumerate(results):
        records.append(rec)
        if progress:
            progress(k + 1, len(tasks))
    return records


def _stats(values: list[float]) -> tuple[float | None, float | None]:
    if not values:
        return None, None
    a = np.asarray(values, dtype=float)
    return float(a.mean()), float(a.std(ddof=1)) if a.size > 1 else 0.0


def wins_losses(records: list[RunRecord], cells: list[Cell]) -> tuple[dict, dict]:
    """Per cell, how often it was best (win) and worst (loss) on the same run (Table 3.3)."""
    wins = {c.label: 0 for c in cells}
    losses = {c.label: 0 for c in cells}
    by_run: dict[int, list[RunRecord]] = {}
    for rec in records:
        by_run.setdefault(rec.run, []).append(rec)
    for group in by_run.values():
        if len(group) < 2 or not any(r.feasible for r in group):
            continue
        key = [r.fitness if r.feasible else math.inf for r in group]
        best = min(key)
        worst = max(key)
        if best == worst:
            continue
        for r, k in zip(group, key):
            if k == best:
                wins[r.cell.label] += 1
            if k == worst:
                losses[r.cell.label] += 1
    return wins, losses


def summarise(scenario: Scenario, records: list[RunRecord], cells: list[Cell], runs: int,
              wall_seconds: float) -> dict:
    """The JSON of ``fleet montecarlo --json`` (DESIGN.md section 4 plus extras)."""
    wins, losses = wins_losses(records, cells)
    results = []
    for cell in cells:
        mine = [r for r in records if r.cell == cell]
        ok = [r for r in mine if r.feasible]
        mean, std = _stats([r.fitness for r in ok])
        it_mean, it_std = _stats([float(r.iterations) for r in mine])
        s_mean, s_std = _stats([r.cpu_seconds for r in mine])
        results.append({
            "algorithm": cell.algorithm, "decomposition": cell.decomposition, "label": cell.label,
            "runs": len(mine), "feasible": len(ok), "infeasible": len(mine) - len(ok),
            "mean": mean, "std": std, "best": min((r.fitness for r in ok), default=None),
            "mean_iterations": it_mean, "std_iterations": it_std,
            "mean_seconds": s_mean, "std_seconds": s_std,
            "wins": wins[cell.label], "losses": losses[cell.label],
        })
    return {"scenario": scenario.name, "seed": scenario.seed, "runs": runs,
            "vary": list(scenario.montecarlo.vary), "wall_seconds": wall_seconds,
            "results": results, "wins": wins, "losses": losses}


def markdown_table(summary: dict) -> str:
    """Tables 2.4 / 3.2 / 3.3 in one: fitness, iterations, CPU time, wins and losses."""
    lines = [f"Scenario `{summary['scenario']}`, {summary['runs']} runs per cell"
             + (f", varying {', '.join(summary['vary'])}" if summary["vary"] else "") + ".", "",
             "| planner | feasible | mean fitness (s) | std | mean iterations | std | "
             "mean CPU s | std | wins | losses |",
             "|---|---|---|---|---|---|---|---|---|---|"]

    def f(v, fmt):
        return "-" if v is None else format(v, fmt)
    for r in summary["results"]:
        lines.append(f"| {r['label']} | {r['feasible']}/{r['runs']} | {f(r['mean'], ',.1f')} | "
                     f"{f(r['std'], ',.1f')} | {f(r['mean_iterations'], '.1f')} | "
                     f"{f(r['std_iterations'], '.1f')} | {f(r['mean_seconds'], '.2f')} | "
                     f"{f(r['std_seconds'], '.2f')} | {r['wins']} | {r['losses']} |")
    return "\n".join(lines) + "\n"


def plot_summary(records: list[RunRecord], cells: list[Cell], out_box, out_conv) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    labels = [c.label for c in cells]
    data = [[r.fitness for r in records if r.cell == c and r.feasible] for c in cells]
    fig, ax = plt.subplots(figsize=(max(6, 1.2 * len(cells)), 4.5))
    ax.boxplot([d if d else [np.nan] for d in data], tick_labels=labels)
    ax.set_ylabel("best fitness (s)")
    ax.set_title("best fitness per run (feasible runs)")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out_box, dpi=110)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for c in cells:
        hist = [r.history for r in records if r.cell == c and r.history and r.feasible]
        if not hist:
            continue
        n = max(len(h) for h in hist)
        padded = np.array([list(h) + [h[-1]] * (n - len(h)) for h in hist])
        ax.plot(np.arange(n), padded.mean(axis=0), label=c.label)
    ax.set_xlabel("iteration")
    ax.set_ylabel("mean best fitness (s)")
    ax.set_title("convergence (mean over feasible runs)")
    ax.grid(alpha=0.3)
    if ax.lines:
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out_conv, dpi=110)
    plt.close(fig)


def progress_bar(label: str = "montecarlo") -> Callable[[int, int], None] | None:
    if not sys.stderr.isatty():
        return None
    started = time.perf_counter()

    def show(done: int, total: int) -> None:
        width = 30
        filled = int(width * done / total)
        elapsed = time.perf_counter() - started
        eta = elapsed / done * (total - done) if done else 0.0
        print(f"\r{label}: [{'#' * filled}{'.' * (width - filled)}] {done}/{total} runs, "
              f"{elapsed:.0f} s, ~{eta:.0f} s left", end="\n" if done == total else "",
              file=sys.stderr, flush=True)
    return show
