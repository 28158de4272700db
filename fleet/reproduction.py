"""``fleet reproduce``: re-run the comparisons of thesis chapters 2-3 and write
docs/reproduction.md with our numbers beside the thesis's and a verdict for every claim.

The verdicts are computed from the runs (means, and a two-sided Mann-Whitney U test at the
5 % level for "A beats B"); nothing is tuned to make a claim hold. Run counts are reduced from
the thesis's 100 / 1000 to fit in about ten minutes on two cores (``make reproduce``).
"""

from __future__ import annotations

import math
import platform
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from scipy.stats import mannwhitneyu

from fleet.montecarlo import RunRecord, cells_for, run_montecarlo, summarise, worker_pool
from fleet.scenario import Scenario, load_scenario

THESIS = Path(__file__).resolve().parent.parent / "scenarios" / "thesis"

#: Table 2.4 (mean, std of the best fitness in s; A* is deterministic).
TABLE_2_4 = {
    "free": {"qpso": (7.50e3, 11.9), "pso": (7.68e3, 79.1), "ga": (7.50e3, 92.9),
             "rrt": (1.10e4, 969.0), "rrtstar": (7.80e3, 71.0), "astar": (8.79e3, None)},
    "obstacles": {"qpso": (8.45e3, 230.0), "pso": (8.69e3, 277.0), "ga": (8.55e3, 213.0),
                  "rrt": (1.13e4, 1300.0), "rrtstar": (8.10e3, 250.0), "astar": (9.32e3, None)},
}
#: Table 3.2: fitness mean, std; iterations mean, std; CPU seconds mean, std (Matlab 2012).
TABLE_3_2 = {
    "2d": {"fs": (4.3081e4, 176.69, 74.62, 6.42, 1375.1, 300.5),
           "cc": (4.2020e4, 89.48, 97.84, 8.55, 2163.2, 457.1),
           "ssd": (4.1979e4, 174.27, 51.90, 3.56, 1223.1, 243.9)},
    "3d": {"fs": (3386.4, 18.52, 99.94, 1.83, 2889.9, 513.8),
           "cc": (3374.4, 0.125, 99.70, 1.01, 3111.3, 561.9),
           "ssd": (3370.8, 0.0117, 75.96, 1.20, 2376.2, 824.5)},
}
#: Table 3.3: (wins, losses) per class for FS, CC/CS, SSD; 2D then 3D.
TABLE_3_3 = {
    "2d": [((206, 471), (218, 427), (576, 102)), ((325, 471), (215, 397), (460, 132)),
           ((408, 271), (155, 564), (437, 165)), ((134, 617), (363, 150), (393, 123)),
           ((187, 623), (393, 244), (403, 116)), ((184, 449), (240, 197), (348, 126)),
           ((264, 398), (188, 424), (458, 87)), ((176, 389), (220, 246), (340, 101)),
           ((185, 450), (244, 313), (450, 116)), ((156, 459), (244, 181), (323, 83))],
    "3d": [((165, 730), (404, 136), (431, 134)), ((5, 966), (59, 26), (936, 8)),
           ((53, 752), (347, 190), (600, 58)), ((173, 740), (381, 144), (446, 146)),
           ((0, 1000), (0, 0), (1000, 0)), ((97, 772), (334, 166), (569, 62)),
           ((31, 955), (186, 26), (783, 19)), ((150, 741), (422, 142), (428, 117)),
           ((61, 677), (90, 298), (849, 25)), ((91, 726), (356, 199), (553, 75))],
}


@dataclass(frozen=True)
class RunCounts:
    """Run counts and optional overrides of the scenarios' planner budgets (for quick runs)."""

    runs_2_4: int = 20
    runs_3_2: int = 20
    runs_3_3_2d: int = 10
    runs_3_3_3d: int = 4
    population: int | None = None
    iterations: int | None = None
    samples: int | None = None
    jobs: int | None = None
    classes: int = 10


def _scenario(name: str, budget: RunCounts) -> Scenario:
    s = load_scenario(THESIS / name)
    b = s.planner.budget
    b = replace(b, population=budget.population or b.population,
                iterations=budget.iterations or b.iterations)
    path = replace(s.planner.path, samples=budget.samples or s.planner.path.samples)
    return replace(s, planner=replace(s.planner, budget=b, path=path))


def _fitness(records: list[RunRecord], label: str) -> list[float]:
    return [r.fitness for r in records if r.cell.label == label and r.feasible]


def _beats(records: list[RunRecord], a: str, b: str) -> tuple[bool | None, str]:
    """Does cell a reach a lower best fitness than cell b? (verdict, evidence)."""
    fa, fb = _fitness(records, a), _fitness(records, b)
    if not fa or not fb:
        return None, f"no feasible runs for {a if not fa else b}"
    return _compare(fa, fb, " s")


def _lower(records: list[RunRecord], a: str, b: str,
           value: Callable[[RunRecord], float]) -> tuple[bool | None, str]:
    """Is ``value`` lower for cell a than for cell b over all their runs?"""
    va = [value(r) for r in records if r.cell.label == a]
    vb = [value(r) for r in records if r.cell.label == b]
    if not va or not vb:
        return None, "no runs"
    return _compare(va, vb, "")


def _compare(fa: list[float], fb: list[float], unit: str) -> tuple[bool | None, str]:
    ma, mb = float(np.mean(fa)), float(np.mean(fb))
    if len(fa) < 3 or len(fb) < 3:
        return None, f"mean {ma:,.2f} vs {mb:,.2f}{unit}: too few runs to test"
    if np.ptp(fa) == 0 and np.ptp(fb) == 0:
        # Two deterministic results (e.g. A*): the ordering is exact.
        p = 0.0 if ma != mb else 1.0
    else:
        p = float(mannwhitneyu(fa, fb, alternative="two-sided").pvalue)
    diff = (ma / mb - 1.0) * 100.0 if mb else 0.0
    evidence = f"mean {ma:,.2f} vs {mb:,.2f}{unit} ({diff:+.2f} %), Mann-Whitney p = {p:.3g}"
    if ma < mb and p < 0.05:
        return True, evidence
    if ma > mb and p < 0.05:
        return False, evidence
    return None, evidence + " (no significant difference)"


def _verdict(v: bool | None) -> str:
    return {True: "**confirmed**", False: "**refuted**", None: "**not shown**"}[v]


_POOL = None


def experiment(scenario: Scenario, runs: int, algorithms: list[str], decompositions: list[str],
               jobs: int | None, progress: Callable[[str], None] | None) -> tuple[dict, list]:
    cells = cells_for(algorithms, decompositions)
    if progress:
        progress(f"{scenario.name}: {len(cells)} cells x {runs} runs")
    started = time.perf_counter()
    records = run_montecarlo(scenario, runs, cells, jobs, pool=_POOL)
    return summarise(scenario, records, cells, runs, time.perf_counter() - started), records


def _pm(v: float | None, s: float | None, fmt: str = ",.1f") -> str:
    if v is None:
        return "-"
    return format(v, fmt) + ("" if s is None else " ± " + format(s, fmt))


def reproduce(budget: RunCounts, progress: Callable[[str], None] | None = None,
              outside: bool = True) -> str:
    """Run every experiment (on one pool of worker processes) and return the markdown report."""
    global _POOL
    with worker_pool(budget.jobs) as pool:
        _POOL = pool
        try:
            return _reproduce(budget, progress, outside)
        finally:
            _POOL = None


def _reproduce(budget: RunCounts, progress: Callable[[str], None] | None, outside: bool) -> str:
    started = time.perf_counter()
    parts = ["# Reproduction of the thesis comparisons (chapters 2-3)", "",
             "Generated by `make reproduce` (`fleet reproduce`); do not edit by hand. Every "
             "verdict below is computed from these runs: *confirmed* means our runs show the "
             "claimed ordering with a two-sided Mann-Whitney U test at p < 0.05, *refuted* "
             "that they show the opposite ordering at that level, *not shown* that the "
             "difference is not significant at these run counts.", ""]
    header_end = len(parts)
    decomps = ["fs", "cc", "ssd"]
    from coordinator.planning.external import baseline_available
    outside_algos = [a for a in ("pyswarms", "cmaes") if outside and baseline_available(a)]

    # ---- Table 2.4
    parts += ["## Table 2.4: QPSO against PSO, GA, A*, RRT and RRT* (2.5)", "",
              f"25 x 25 km, V = 2 m/s, (6, 5) -> (18, 18) km; population 100, 8 control points, "
              f"100 iterations; {budget.runs_2_4} runs per planner (thesis: 100). The "
              "evolutionary planners search the full space (FS), as in chapter 2"
              + (f"; {' and '.join(outside_algos)} run at the same evaluation budget" if outside_algos else "")
              + ".", ""]
    for case in ("free", "obstacles"):
        s = _scenario(f"table-2.4-{case}.toml", budget)
        algos = ["qpso", "pso", "ga"] + outside_algos + ["rrt", "rrtstar", "astar"]
        summary, records = experiment(s, budget.runs_2_4, algos, ["fs"], budget.jobs, progress)
        parts += [f"### {'Without' if case == 'free' else 'With'} obstacles", "",
                  "| planner | thesis mean ± std (s) | ours mean ± std (s) | feasible runs |",
                  "|---|---|---|---|"]
        for r in summary["results"]:
            t = TABLE_2_4[case].get(r["algorithm"])
            parts.append(f"| {r['label']} | {_pm(*t) if t else '-'} | {_pm(r['mean'], r['std'])} | "
                         f"{r['feasible']}/{r['runs']} |")
        parts.append("")
        for other in ["pso-fs", "ga-fs", "astar", "rrt", "rrtstar"] + [f"{a}-fs" for a in outside_algos]:
            v, ev = _beats(records, "qpso-fs", other)
            parts.append(f"- QPSO beats {other.replace('-fs', '').upper()}: {_verdict(v)} ({ev})")
        parts.append("")

    # ---- Table 3.2
    parts += ["## Table 3.2: FS, CC/CS and SSD with QPSO (3.5.1)", "",
              f"{budget.runs_3_2} runs per scheme (thesis: 1000) with the stopping rule (3-41) "
              "(tolerance 1e-6 over 20 iterations). CPU seconds are ours on this machine; the "
              "thesis's are Matlab R2012a on a 3.33 GHz dual core.", ""]
    for dim in ("2d", "3d"):
        s = _scenario(f"table-3.2-{dim}.toml", budget)
        summary, records = experiment(s, budget.runs_3_2, ["qpso"], decomps, budget.jobs, progress)
        parts += [f"### {dim.upper()}", "",
                  "| scheme | thesis fitness | ours fitness | thesis iterations | ours iterations "
                  "| thesis CPU s | ours CPU s | feasible |", "|---|---|---|---|---|---|---|---|"]
        for r in summary["results"]:
            t = TABLE_3_2[dim][r["decomposition"]]
            name = {"fs": "FS", "cc": "CC" if dim == "2d" else "CS", "ssd": "ASD" if dim == "2d" else "SSD"}[r["decomposition"]]
            parts.append(f"| QPSO-{name} | {_pm(t[0], t[1])} | {_pm(r['mean'], r['std'])} | "
                         f"{_pm(t[2], t[3], '.1f')} | {_pm(r['mean_iterations'], r['std_iterations'], '.1f')} | "
                         f"{_pm(t[4], t[5], ',.0f')} | {_pm(r['mean_seconds'], r['std_seconds'], '.2f')} | "
                         f"{r['feasible']}/{r['runs']} |")
        parts.append("")
        v, ev = _beats(records, "qpso-ssd", "qpso-cc")
        parts.append(f"- SSD finds better paths than CC/CS: {_verdict(v)} ({ev})")
        res = {r["decomposition"]: r for r in summary["results"]}
        it_ssd, it_fs = res["ssd"]["mean_iterations"], res["fs"]["mean_iterations"]
        verdict, ev = _lower(records, "qpso-ssd", "qpso-fs", lambda r: float(r.iterations))
        parts.append(f"- SSD converges in fewer iterations than FS: {_verdict(verdict)} ({ev})")
        verdict, ev = _lower(records, "qpso-ssd", "qpso-fs", lambda r: r.cpu_seconds)
        parts.append(f"- SSD takes less computation time than FS: {_verdict(verdict)} ({ev} CPU s)")
        v, ev = _beats(records, "qpso-ssd", "qpso-fs")
        parts.append(f"- SSD finds better paths than FS: {_verdict(v)} ({ev})")
        parts.append("")

    # ---- Table 3.3
    parts += ["## Table 3.3: wins and losses over ten scenario classes (3.5.2)", "",
              f"Each class re-draws what Table 3.3 says for every run; {budget.runs_3_3_2d} runs per "
              f"class in 2D and {budget.runs_3_3_3d} in 3D (thesis: 1000). A win is the lowest "
              "best fitness of FS, CC/CS and SSD on the same run, a loss the highest.", ""]
    for dim, runs in (("2d", budget.runs_3_3_2d), ("3d", budget.runs_3_3_3d)):
        if runs <= 0:
            continue
        parts += [f"### {dim.upper()}", "",
                  "| class | varies | thesis FS w/l | ours | thesis CC/CS w/l | ours | "
                  "thesis SSD w/l | ours | feasible runs |", "|---|---|---|---|---|---|---|---|---|"]
        total = {d: [0, 0] for d in decomps}
        thesis_total = {d: [0, 0] for d in decomps}
        for k in range(1, budget.classes + 1):
            s = _scenario(f"class-{k:02d}-{dim}.toml", budget)
            summary, records = experiment(s, runs, ["qpso"], decomps, budget.jobs, progress)
            res = {r["decomposition"]: r for r in summary["results"]}
            row = [f"| {k} | {', '.join(s.montecarlo.vary) or '-'} "]
            for j, d in enumerate(decomps):
                tw, tl = TABLE_3_3[dim][k - 1][j]
                row.append(f"| {tw}/{tl} | {res[d]['wins']}/{res[d]['losses']} ")
                total[d][0] += res[d]["wins"]
                total[d][1] += res[d]["losses"]
                thesis_total[d][0] += tw
                thesis_total[d][1] += tl
            feas = "/".join(str(res[d]["feasible"]) for d in decomps)
            parts.append("".join(row) + f"| {feas} of {runs} |")
        parts.append("")
        most_wins = max(decomps, key=lambda d: total[d][0])
        fewest_losses = min(decomps, key=lambda d: total[d][1])
        parts.append(f"- Over all classes: FS {total['fs'][0]}/{total['fs'][1]}, CC/CS "
                     f"{total['cc'][0]}/{total['cc'][1]}, SSD {total['ssd'][0]}/{total['ssd'][1]} "
                     f"(wins/losses; thesis: FS {thesis_total['fs'][0]}/{thesis_total['fs'][1]}, "
                     f"CC/CS {thesis_total['cc'][0]}/{thesis_total['cc'][1]}, SSD "
                     f"{thesis_total['ssd'][0]}/{thesis_total['ssd'][1]}).")
        parts.append(f"- SSD wins most often: {_verdict(most_wins == 'ssd')} (most wins: "
                     f"{most_wins.upper()})")
        parts.append(f"- SSD loses least often: {_verdict(fewest_losses == 'ssd')} (fewest "
                     f"losses: {fewest_losses.upper()})")
        parts.append("")
    claims = [line for line in parts if line.startswith("- ") and "**" in line]
    summary = ["## Verdicts at a glance", ""]
    table = sub = ""
    for line in parts:
        if line.startswith("## Table"):
            table, sub = line.lstrip("# ").split(":")[0], ""
        elif line.startswith("### "):
            sub = line[4:].lower()
        section = f"{table}, {sub}" if sub else table
        if line in claims:
            claim, _, rest = line[2:].partition(": ")
            summary.append(f"- {section}: {claim}: {rest.split(' (')[0]}")
    summary.append("")
    parts[header_end:header_end] = summary
    elapsed = time.perf_counter() - started
    parts += ["## How this was made", "",
              f"- {elapsed:.0f} s wall on {platform.machine()} with "
              f"{budget.jobs or 'all'} worker processes; seeds are the scenario files' own.",
              "- Budgets: the scenario files' (thesis values) unless overridden: "
              f"population {budget.population or 'as in the files'}, iterations "
              f"{budget.iterations or 'as in the files'}, samples {budget.samples or 'as in the files'}.",
              "- Regenerate: `make reproduce`.", ""]
    return "\n".join(parts)
