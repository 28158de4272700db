"""``fleet reproduce``: re-run the comparisons of thesis chapters 2, 3 and 5 and write
docs/reproduction.md with our numbers beside the thesis's and a verdict for every claim.

The verdicts are computed from the runs (means, and a two-sided Mann-Whitney U test at the
5 % level for "A beats B"); nothing is tuned to make a claim hold. Run counts are reduced from
the thesis's 100 / 1000 to fit in about ten minutes on two cores (``make reproduce``).
Chapter 5 (the rendezvous schemes, the speed modes and the robustness studies of 5.7) is one
section between markers; ``fleet reproduce --only chapter5`` re-runs it alone and replaces it
in the existing report, keeping the rest.
"""

from __future__ import annotations

import platform
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from scipy.stats import mannwhitneyu

from studies.montecarlo import (Cell, FleetVariation, RunRecord, cells_for, resize_fleet,
                              run_montecarlo, summarise, worker_pool)
from fleet.scenario.reader import load_scenario
from fleet.scenario.specs import Scenario

THESIS = Path(__file__).resolve().parent.parent / "scenarios" / "thesis"
CHAPTER5 = THESIS / "chapter5"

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


#: Tables 5.4-5.6: scheme -> (M, S) in s, the thesis's single plans.
TABLE_5_SCHEMES = {
    "5.4": {"centroid": (85144.0, 11928.0), "mass-centre": (72291.0, 6482.0),
            "optimized-full-scale": (68242.0, 358.0), "optimized-mass-centre": (67683.0, 156.0)},
    "5.5": {"centroid": (72010.0, 17299.0), "mass-centre": (70323.0, 7314.0),
            "optimized-full-scale": (64895.0, 2566.0), "optimized-mass-centre": (64156.0, 2125.0)},
    "5.6": {"centroid": (7748.79, 1099.32), "mass-centre": (7275.89, 224.19),
            "optimized-full-scale": (6951.79, 4.78), "optimized-mass-centre": (6895.18, 0.94)},
}
#: Table 5.7: speed mode -> (M, S, E, e) as printed. The printed deterministic E (1,189,017)
#: is not the sum of its own row (333,939 + 72,097 + 156,787 = 562,823).
TABLE_5_7 = {"deterministic": (62332.0, 1784.0, 1189017.0, 14224.0),
             "optimised": (63372.0, 352.0, 537528.0, 2109.0)}
TABLE_5_7_ROW_E = {"deterministic": 333939.0 + 72097.0 + 156787.0,
                   "optimised": 327309.0 + 69607.0 + 140612.0}
SCHEME_NAMES = {"centroid": "Centroid", "mass-centre": "Mass-centre",
                "optimized-full-scale": "Optimised full-scale",
                "optimized-mass-centre": "Optimised mass-centre"}
FOUR = tuple(SCHEME_NAMES)
DETERMINISTIC = ("centroid", "mass-centre")
OPTIMISED = ("optimized-full-scale", "optimized-mass-centre")
BEGIN_5 = "<!-- chapter 5: begin (fleet reproduce --only chapter5 replaces this section) -->"
END_5 = "<!-- chapter 5: end -->"
TITLE = "# Reproduction of the thesis comparisons (chapters 2, 3 and 5)"
CHAPTER4_NOTE = ("Chapter 4 (on-line re-planning: cases 4-1..4-5, the Monte Carlo studies of 4.5, "
                 "re-planning against reactive at equal iterations, the adaptive opening angle) "
                 "is in [replanning-reproduction.md](replanning-reproduction.md), generated by "
                 "`python -m studies.replanning --out docs/replanning-reproduction.md`.")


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
    # Chapter 5: the scheme tables (2D, 3D), the speed modes, the 5.7 studies and the sweeps.
    runs_5_schemes: int = 10
    runs_5_3d: int = 5
    runs_5_speed: int = 10
    runs_5_7: int = 10
    runs_5_sweep: int = 6
    populations: tuple[int, ...] = (200, 500, 1000)
    fleet_sizes: tuple[int, ...] = (3, 5, 7)


def _scenario(name: str, budget: RunCounts, folder: Path = THESIS) -> Scenario:
    s = load_scenario(folder / name)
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


def _lower(records: list[RunRecord], a: str, b: str, value: Callable[[RunRecord], float],
           feasible: bool = False) -> tuple[bool | None, str]:
    """Is ``value`` lower for cell a than for cell b over all their runs (or the feasible)?"""
    va = [value(r) for r in records if r.cell.label == a and (r.feasible or not feasible)]
    vb = [value(r) for r in records if r.cell.label == b and (r.feasible or not feasible)]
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
              outside: bool = True, only: str | None = None, previous: str | None = None) -> str:
    """Run every experiment (on one pool of worker processes) and return the markdown report.

    ``only="chapter5"`` runs the chapter 5 section alone and puts it into ``previous`` (the
    existing report, whose other sections are kept), or into a report of its own."""
    global _POOL
    with worker_pool(budget.jobs) as pool:
        _POOL = pool
        try:
            if only == "chapter5":
                return merge_chapter5(previous, _chapter5(budget, progress))
            if only is not None:
                raise ValueError(f"unknown section {only!r}; valid: chapter5")
            return _reproduce(budget, progress, outside)
        finally:
            _POOL = None


def _reproduce(budget: RunCounts, progress: Callable[[str], None] | None, outside: bool) -> str:
    started = time.perf_counter()
    parts = [TITLE, "",
             "Generated by `make reproduce` (`fleet reproduce`); do not edit by hand. Every "
             "verdict below is computed from these runs: *confirmed* means our runs show the "
             "claimed ordering with a two-sided Mann-Whitney U test at p < 0.05, *refuted* "
             "that they show the opposite ordering at that level, *not shown* that the "
             "difference is not significant at these run counts.", "",
             CHAPTER4_NOTE, ""]
    header_end = len(parts)
    decomps = ["fs", "cc", "ssd"]
    from coordinator.planning.external import baseline_available
    outside_algos = [a for a in ("pyswarms", "cmaes") if outside and baseline_available(a)]

    # ---- Table 2.4
    parts += ["## Table 2.4: QPSO against PSO, GA, A*, RRT and RRT* (2.5)", "",
              f"25 x 25 km, V = 2 m/s, (6, 5) -> (18, 18) km; population 100, 8 control points, "
              f"100 iterations; {budget.runs_2_4} runs per planner (thesis: 100). The "
              "evolutionary planners search the full space (FS), as in chapter 2"
              + (f"; {' and '.join(outside_algos)} run at the same evaluation budget"
                 if outside_algos else "")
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
        others = ["pso-fs", "ga-fs", "astar", "rrt", "rrtstar"] + [f"{a}-fs" for a in outside_algos]
        for other in others:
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
            name = {"fs": "FS", "cc": "CC" if dim == "2d" else "CS",
                    "ssd": "ASD" if dim == "2d" else "SSD"}[r["decomposition"]]
            parts.append(f"| QPSO-{name} | {_pm(t[0], t[1])} | {_pm(r['mean'], r['std'])} | "
                         f"{_pm(t[2], t[3], '.1f')} | "
                         f"{_pm(r['mean_iterations'], r['std_iterations'], '.1f')} | "
                         f"{_pm(t[4], t[5], ',.0f')} | "
                         f"{_pm(r['mean_seconds'], r['std_seconds'], '.2f')} | "
                         f"{r['feasible']}/{r['runs']} |")
        parts.append("")
        v, ev = _beats(records, "qpso-ssd", "qpso-cc")
        parts.append(f"- SSD finds better paths than CC/CS: {_verdict(v)} ({ev})")
        verdict, ev = _lower(records, "qpso-ssd", "qpso-fs", lambda r: float(r.iterations))
        parts.append(f"- SSD converges in fewer iterations than FS: {_verdict(verdict)} ({ev})")
        verdict, ev = _lower(records, "qpso-ssd", "qpso-fs", lambda r: r.cpu_seconds)
        parts.append(f"- SSD takes less computation time than FS: {_verdict(verdict)} ({ev} CPU s)")
        v, ev = _beats(records, "qpso-ssd", "qpso-fs")
        parts.append(f"- SSD finds better paths than FS: {_verdict(v)} ({ev})")
        parts.append("")

    # ---- Table 3.3
    parts += ["## Table 3.3: wins and losses over ten scenario classes (3.5.2)", "",
              f"Each class re-draws what Table 3.3 says for every run; {budget.runs_3_3_2d} runs "
              f"per class in 2D and {budget.runs_3_3_3d} in 3D (thesis: 1000). A win is the lowest "
              "best fitness of FS, CC/CS and SSD on the same run, a loss the highest.", ""]
    for dim, runs in (("2d", budget.runs_3_3_2d), ("3d", budget.runs_3_3_3d)):
        if runs <= 0:
            continue
        parts += [f"### {dim.upper()}", "",
                  "| class | varies | thesis FS w/l | ours | thesis CC/CS w/l | ours | "
                  "thesis SSD w/l | ours | feasible runs |",
                  "|---|---|---|---|---|---|---|---|---|"]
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
    parts[header_end:header_end] = ["## Verdicts at a glance", ""] + _glance(parts, "## Table")
    if budget.runs_5_schemes > 0:
        parts += _chapter5(budget, progress)
    elapsed = time.perf_counter() - started
    parts += ["## How this was made", "",
              f"- {elapsed:.0f} s wall on {platform.machine()} with "
              f"{budget.jobs or 'all'} worker processes; seeds are the scenario files' own.",
              "- Budgets: the scenario files' (thesis values) unless overridden: "
              f"population {budget.population or 'as in the files'}, iterations "
              f"{budget.iterations or 'as in the files'}, samples "
              f"{budget.samples or 'as in the files'}.",
              "- Regenerate: `make reproduce`; the chapter 5 section alone: `fleet reproduce "
              "--only chapter5` (it replaces that section of the existing report).", ""]
    return "\n".join(parts)


def _glance(parts: list[str], heading: str, lower: bool = True) -> list[str]:
    """One line per verdict of ``parts``, named by its ``heading`` section and sub-section."""
    claims = [line for line in parts if line.startswith("- ") and "**" in line]
    summary = []
    table = sub = ""
    for line in parts:
        if line.startswith(heading):
            table, sub = line.lstrip("# ").split(":")[0], ""
        elif line.startswith("### "):
            sub = line[4:].lower() if lower else line[4:].split(":")[0]
        section = f"{table}, {sub}" if sub else table
        if line in claims:
            claim, _, rest = line[2:].partition(": ")
            summary.append(f"- {section}: {claim}: {rest.split(' (')[0]}")
    summary.append("")
    return summary


# ---------------------------------------------------------------- chapter 5

def merge_chapter5(previous: str | None, section: list[str]) -> str:
    """``previous`` (a report) with its chapter 5 section replaced by ``section`` (or added
    before "How this was made"); a report of its own when there is none."""
    text = "\n".join(section)
    if not previous:
        return "\n".join([TITLE, "", "Generated by `fleet reproduce --only chapter5`; do not "
                          "edit by hand.", "", text, ""])
    lines = previous.split("\n")
    if lines and lines[0].startswith("# Reproduction of the thesis comparisons"):
        lines[0] = TITLE
    previous = "\n".join(lines)
    if BEGIN_5 in previous and END_5 in previous:
        head, rest = previous.split(BEGIN_5, 1)
        return head + text + rest.split(END_5, 1)[1]
    marker = "## How this was made"
    if marker in previous:
        head, rest = previous.split(marker, 1)
        return head + text + "\n\n" + marker + rest
    return previous.rstrip("\n") + "\n\n" + text + "\n"


#: CPU seconds of every fleet plan of the chapter 5 section (for its timing line).
_PLANS: list[float] = []


def _fleet_label(scenario: Scenario, scheme: str, speed: str) -> str:
    return Cell(scenario.planner.algorithm, scenario.planner.path.decomposition, scheme,
                speed).label


def _fleet_experiment(scenario: Scenario, runs: int, schemes: tuple[str, ...],
                      speeds: tuple[str, ...], progress: Callable[[str], None] | None,
                      variation: FleetVariation | None = None) -> tuple[dict, list[RunRecord]]:
    """Every (scheme, speed mode) cell of the scenario's planner over ``runs`` runs."""
    cells = cells_for([scenario.planner.algorithm], [scenario.planner.path.decomposition],
                      list(schemes), list(speeds))
    if progress:
        progress(f"{scenario.name} ({len(scenario.vehicles)} vehicles, population "
                 f"{scenario.planner.budget.population}): {len(cells)} cells x {runs} runs")
    started = time.perf_counter()
    records = run_montecarlo(scenario, runs, cells, pool=_POOL, variation=variation,
                             jobs=None if _POOL is not None else 1)
    _PLANS.extend(r.cpu_seconds for r in records)
    return summarise(scenario, records, cells, runs, time.perf_counter() - started), records


def _rows(summary: dict) -> dict[tuple[str, str], dict]:
    return {(r["scheme"], r["speed"]): r for r in summary["results"]}


def _values(records: list[RunRecord], label: str, key: str) -> list[float]:
    return [getattr(r, key) for r in records if r.cell.label == label and r.feasible]


def _combine(results: list[tuple[bool | None, str]], names: list[str]) -> tuple[bool | None, str]:
    """All confirmed: confirmed; any refuted: refuted; otherwise not shown."""
    verdicts = [v for v, _ in results]
    v = True if all(x is True for x in verdicts) else False if any(x is False for x in verdicts) \
        else None
    return v, "; ".join(f"{n}: {ev}" for n, (_, ev) in zip(names, results, strict=False))


def _pct(a: float | None, b: float | None) -> str:
    """The change from b to a in per cent."""
    if a is None or b is None or not b:
        return "-"
    return f"{(a / b - 1.0) * 100.0:+.1f} %"


def _ratio(row: dict) -> str:
    r = row.get("S_over_M")
    return "-" if r is None else f"{100.0 * r:.2f} %"


def _scheme_claims(records: list[RunRecord], s: Scenario,
                   speed: str = "deterministic") -> list[str]:
    """The thesis's claims that the optimised points beat the deterministic ones (F, S)."""
    lab = {k: _fleet_label(s, k, speed) for k in FOUR}
    v, ev = _beats(records, lab["mass-centre"], lab["centroid"])
    out = [f"- Mass-centre beats centroid (F): {_verdict(v)} ({ev})"]
    for opt in OPTIMISED:
        v, ev = _combine([_beats(records, lab[opt], lab[d]) for d in DETERMINISTIC],
                         [f"vs {d}" for d in DETERMINISTIC])
        out.append(f"- {SCHEME_NAMES[opt]} beats both deterministic points (F): {_verdict(v)} "
                   f"({ev})")
    v, ev = _beats(records, lab["optimized-mass-centre"], lab["optimized-full-scale"])
    out.append(f"- Optimised mass-centre beats optimised full-scale (F): {_verdict(v)} ({ev})")
    v, ev = _combine([_lower(records, lab["optimized-mass-centre"], lab[o], lambda r: r.S, True)
                      for o in FOUR[:3]], [f"vs {o}" for o in FOUR[:3]])
    out.append(f"- Optimised mass-centre waits least (S): {_verdict(v)} ({ev})")
    return out


def _scheme_table(records: list[RunRecord], summary: dict, s: Scenario,
                  thesis: dict | None) -> list[str]:
    rows = _rows(summary)
    head = "| scheme | "
    head += "thesis M (s) | thesis S (s) | thesis S/M | " if thesis else ""
    head += "ours F (s) | M (s) | S (s) | S/M | E | e | iterations | feasible |"
    out = [head, "|" + "---|" * (head.count("|") - 1)]
    for k in FOUR:
        r = rows[(k, "deterministic")]
        line = f"| {SCHEME_NAMES[k]} | "
        if thesis:
            m, w = thesis[k]
            line += f"{m:,.0f} | {w:,.0f} | {100 * w / m:.2f} % | "
        line += (f"{_pm(r['mean'], r['std'], ',.0f')} | {_pm(r['M'], None, ',.0f')} | "
                 f"{_pm(r['S'], r['std_S'], ',.0f')} | {_ratio(r)} | {_pm(r['E'], None, ',.0f')} | "
                 f"{_pm(r['e'], None, ',.0f')} | {_pm(r['mean_iterations'], None, '.1f')} | "
                 f"{r['feasible']}/{r['runs']} |")
        out.append(line)
    return out + [""]


def _schemes_section(budget: RunCounts, progress) -> list[str]:
    parts = []
    cases = (("5.4", "table-5.4-variable-ocean.toml", budget.runs_5_schemes,
              "Case 5.6.3-1: a variable ocean, no obstacles"),
             ("5.5", "table-5.5-2d-obstacles.toml", budget.runs_5_schemes,
              "Case 5.6.3-2, 2D: terrain and dynamic obstacles"),
             ("5.6", "table-5.6-3d.toml", budget.runs_5_3d,
              "Case 5.6.3-2, 3D: seabed and moving spheres"))
    for table, name, runs, what in cases:
        s = _scenario(name, budget, CHAPTER5)
        summary, records = _fleet_experiment(s, runs, FOUR, ("deterministic",), progress)
        parts += [f"### Table {table}: {what}", "",
                  f"`{name}`, {runs} runs per scheme (planner seeds; the thesis: one plan), "
                  f"full speeds, population {s.planner.budget.population}.", ""]
        parts += _scheme_table(records, summary, s, TABLE_5_SCHEMES[table])
        parts += _scheme_claims(records, s)
        lab = {k: _fleet_label(s, k, "deterministic") for k in FOUR}
        v, ev = _combine([_lower(records, lab[o], lab["centroid"], lambda r: r.S, True)
                          for o in FOUR[1:]], [f"{o} vs centroid" for o in FOUR[1:]])
        parts.append(f"- Centroid waits most (S): {_verdict(v)} ({ev})")
        v, ev = _lower(records, lab["mass-centre"], lab["optimized-mass-centre"],
                       lambda r: float(r.iterations))
        parts.append(f"- The deterministic mass-centre point converges in fewer iterations "
                     f"than the optimised one: {_verdict(v)} ({ev})")
        parts.append("")
    return parts


def _speed_rows(summary: dict, scheme: str, thesis: str | None) -> list[str]:
    """Both speed modes of ``scheme``; ``thesis`` "values" adds the Table 5.7 columns, "blank"
    adds them empty."""
    rows = _rows(summary)
    out = []
    for mode in ("deterministic", "optimised"):
        r = rows[(scheme, mode)]
        t = TABLE_5_7[mode]
        out.append(f"| {SCHEME_NAMES[scheme]} | {mode} | "
                   + {"values": f"{t[0]:,.0f} | {t[1]:,.0f} | {t[2]:,.0f} | {t[3]:,.0f} | ",
                      "blank": "- | - | - | - | ", None: ""}[thesis]
                   + f"{_pm(r['mean'], r['std'], ',.0f')} | {_pm(r['M'], None, ',.0f')} | "
                   f"{_pm(r['S'], None, ',.0f')} | {_pm(r['E'], r['std_E'], ',.0f')} | "
                   f"{_pm(r['e'], None, ',.0f')} | {_pm(r['speed_fraction'], None, '.3f')} | "
                   f"{r['feasible']}/{r['runs']} |")
    return out


def _reduction(rows: dict, scheme: str, key: str) -> float | None:
    det, opt = rows[(scheme, "deterministic")][key], rows[(scheme, "optimised")][key]
    if det is None or opt is None or not det:
        return None
    return (1.0 - opt / det) * 100.0


def _magnitude(ours: float | None, claimed: float, what: str) -> str:
    """A claimed size of effect: confirmed within 10 percentage points, refuted outside."""
    if ours is None:
        return f"- {what} about {claimed:.0f} % lower: {_verdict(None)} (no feasible runs)"
    v = abs(ours - claimed) <= 10.0
    said = f"{ours:.1f} % lower" if ours >= 0 else f"{-ours:.1f} % higher"
    return (f"- {what} about {claimed:.0f} % lower: {_verdict(v)} (ours {said}; confirmed "
            "within 10 percentage points of the claim)")


def _speed_claims(records: list[RunRecord], s: Scenario, scheme: str, tag: str) -> list[str]:
    det, opt = _fleet_label(s, scheme, "deterministic"), _fleet_label(s, scheme, "optimised")
    out = []
    for key, what in (("E", "less propulsion energy E"), ("S", "less waiting S"),
                      ("e", "less waiting energy e")):
        v, ev = _lower(records, opt, det, lambda r, k=key: getattr(r, k), True)
        out.append(f"- Optimised speed spends {what}{tag}: {_verdict(v)} ({ev})")
    v, ev = _lower(records, det, opt, lambda r: r.M, True)
    out.append(f"- Optimised speed travels longer (M){tag}: {_verdict(v)} (deterministic vs "
               f"optimised: {ev})")
    return out


def _speed_section(budget: RunCounts, progress) -> list[str]:
    s = _scenario("table-5.7-speed.toml", budget, CHAPTER5)
    runs = budget.runs_5_speed
    schemes = ("optimized-mass-centre", "mass-centre")
    summary, records = _fleet_experiment(s, runs, schemes, ("deterministic", "optimised"),
                                         progress)
    rows = _rows(summary)
    det_e, opt_e = TABLE_5_7["deterministic"], TABLE_5_7["optimised"]
    printed = (1.0 - opt_e[2] / det_e[2]) * 100.0
    own_rows = (1.0 - TABLE_5_7_ROW_E["optimised"] / TABLE_5_7_ROW_E["deterministic"]) * 100.0
    parts = ["### Table 5.7: deterministic against optimised operational speed (5.6.4-1)", "",
             f"`table-5.7-speed.toml`, {runs} runs per cell; speeds chosen in 90-100 % of full "
             "(5.4.2). The thesis's case uses an optimised point; the deterministic mass-centre "
             "point is added to show the speed module where the point cannot absorb the "
             "differences in arrival.", "",
             "| point | speed | thesis M | thesis S | thesis E | thesis e | ours F (s) | M (s) | "
             "S (s) | E | e | speed / full | feasible |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    parts += _speed_rows(summary, schemes[0], "values") + _speed_rows(summary, schemes[1], "blank")
    parts.append("")
    for scheme in schemes:
        opt, det = rows[(scheme, "optimised")], rows[(scheme, "deterministic")]
        parts.append(f"- {SCHEME_NAMES[scheme]} point, optimised against deterministic speed: "
                     f"E {_pct(opt['E'], det['E'])}, S {_pct(opt['S'], det['S'])}, "
                     f"e {_pct(opt['e'], det['e'])}, M {_pct(opt['M'], det['M'])} (means).")
    parts += [f"- The thesis: E {-printed:+.1f} % as printed, but its deterministic E "
              "(1,189,017) is not the sum of its own row "
              f"({TABLE_5_7_ROW_E['deterministic']:,.0f});"
              f" from the rows E changes by {-own_rows:+.1f} %. S {_pct(opt_e[1], det_e[1])}, "
              f"e {_pct(opt_e[3], det_e[3])}, M {_pct(opt_e[0], det_e[0])}. With speeds of at "
              "least 90 % of full, still-water energy V^3 t ~ V^2 can fall by at most 19 %. "
              "F (5-2) holds no energy term, and with p = 1 an early vehicle that slows down "
              "leaves F unchanged (its travel grows as much as its wait shrinks): the planner "
              "has no reason to slow down, so what energy it saves is incidental.", ""]
    parts += _speed_claims(records, s, schemes[0], "")
    parts.append(_magnitude(_reduction(rows, schemes[0], "E"), printed, "Energy E"))
    parts.append(_magnitude(_reduction(rows, schemes[0], "S"),
                            (1.0 - opt_e[1] / det_e[1]) * 100.0, "Waiting S"))
    parts.append(_magnitude(_reduction(rows, schemes[0], "e"),
                            (1.0 - opt_e[3] / det_e[3]) * 100.0, "Waiting energy e"))
    parts += _speed_claims(records, s, schemes[1], " (mass-centre point)")
    parts.append("")

    # 5.7.4: the Monte Carlo of the speed modes.
    base = _scenario("table-5.7-robustness.toml", budget, CHAPTER5)
    runs = budget.runs_5_7
    var = FleetVariation(speeds=(1.0, 3.0), start_sigma=10000.0)
    summary, records = _fleet_experiment(base, runs, schemes[:1], ("deterministic", "optimised"),
                                         progress, var)
    rows = _rows(summary)
    parts += ["### Section 5.7.4: the speed modes over random instances", "",
              f"`table-5.7-robustness.toml` with every full speed drawn in 1-3 m/s and every "
              f"start displaced (standard deviation 10 km) per run; {runs} runs per mode "
              "(thesis: 1000), optimised mass-centre point. The thesis reports the mean "
              "\"fitness with respect to power\" 5.2e6 (optimised) against 6.1e6 (deterministic).",
              "", "| point | speed | F (s) | M (s) | S (s) | E | e | speed / full | feasible |",
              "|---|---|---|---|---|---|---|---|---|"]
    parts += _speed_rows(summary, schemes[0], None)
    parts.append("")
    opt, det = rows[(schemes[0], "optimised")], rows[(schemes[0], "deterministic")]
    parts.append(f"- Optimised against deterministic speed: E {_pct(opt['E'], det['E'])}, "
                 f"e {_pct(opt['e'], det['e'])}, E + e {_pct(_sum(opt), _sum(det))} "
                 "(thesis: -14.8 %).")
    parts += _speed_claims(records, base, schemes[0], "")
    parts.append("")
    return parts


def _sum(row: dict) -> float | None:
    return None if row["E"] is None or row["e"] is None else row["E"] + row["e"]


def _study_table(label: str, summaries: list[tuple[str, dict]]) -> list[str]:
    """One row per setting: F (S) per scheme."""
    head = f"| {label} | " + " | ".join(f"{SCHEME_NAMES[k]} F / M / S (s)" for k in FOUR) + " |"
    out = [head, "|" + "---|" * (len(FOUR) + 1)]
    for setting, summary in summaries:
        rows = _rows(summary)
        cells = []
        for k in FOUR:
            r = rows[(k, "deterministic")]
            cells.append("-" if r["mean"] is None else
                         f"{r['mean']:,.0f} / {r['M']:,.0f} / {r['S']:,.0f}"
                         + ("" if r["feasible"] == r["runs"]
                            else f" ({r['feasible']}/{r['runs']})"))
        out.append(f"| {setting} | " + " | ".join(cells) + " |")
    return out + [""]


def _robustness_section(budget: RunCounts, progress) -> list[str]:
    base = _scenario("table-5.7-robustness.toml", budget, CHAPTER5)
    runs = budget.runs_5_7
    parts = ["### Section 5.7.1: the vehicles' speeds and starts", "",
             f"`table-5.7-robustness.toml`, {runs} runs per scheme (thesis: 1000), full speeds. "
             "Speeds: every full speed drawn in 1-3 m/s per run, starts fixed. Starts: every "
             "start displaced uniformly with a 10 km standard deviation, all at 2 m/s.", ""]
    studies = []
    for what, var in (("speeds 1-3 m/s", FleetVariation(speeds=(1.0, 3.0))),
                      ("starts +- 10 km", FleetVariation(start_sigma=10000.0))):
        summary, records = _fleet_experiment(base, runs, FOUR, ("deterministic",), progress, var)
        studies.append((what, summary, records))
    parts += _study_table("varying", [(w, sm) for w, sm, _ in studies])
    for what, _, records in studies:
        parts += [line.replace(": **", f" ({what}): **", 1)
                  for line in _scheme_claims(records, base)]
    parts.append("")

    # 5.7.2: the population.
    runs = budget.runs_5_sweep
    speeds = FleetVariation(speeds=(1.0, 3.0))
    pops = []
    for pop in budget.populations:
        s = replace(base, planner=replace(base.planner, budget=replace(base.planner.budget,
                                                                      population=pop)))
        pops.append((pop, *_fleet_experiment(s, runs, FOUR, ("deterministic",), progress, speeds)))
    parts += ["### Section 5.7.2: the population", "",
              f"Speeds drawn in 1-3 m/s per run, {runs} runs per scheme and population "
              f"(thesis: 100, populations 200-2000 in steps of 200).", ""]
    parts += _study_table("population", [(f"{p:,}", sm) for p, sm, _ in pops])
    lab = {k: _fleet_label(base, k, "deterministic") for k in FOUR}
    results, names = [], []
    for pop, _, records in pops:
        for opt in OPTIMISED:
            for det in DETERMINISTIC:
                results.append(_beats(records, lab[opt], lab[det]))
                names.append(f"{pop}: {opt} vs {det}")
    v, ev = _combine(results, names)
    parts.append(f"- The optimised points beat the deterministic ones at every population: "
                 f"{_verdict(v)} ({ev})")
    (lo, _, rec_lo), (hi, _, rec_hi) = pops[0], pops[-1]
    gains = {}
    for k in FOUR:
        a, b = _values(rec_hi, lab[k], "fitness"), _values(rec_lo, lab[k], "fitness")
        gains[k] = (1.0 - np.mean(a) / np.mean(b)) * 100.0 if a and b else None
    v, ev = _combine([_compare(_values(rec_hi, lab[k], "fitness"),
                               _values(rec_lo, lab[k], "fitness"), " s") if gains[k] is not None
                      else (None, "no feasible runs") for k in OPTIMISED],
                     [f"{k} {hi} vs {lo}" for k in OPTIMISED])
    parts.append(f"- The optimised points improve with the population: {_verdict(v)} ({ev})")
    g_det = [gains[k] for k in DETERMINISTIC if gains[k] is not None]
    g_opt = [gains[k] for k in OPTIMISED if gains[k] is not None]
    v = None if not g_det or not g_opt else bool(max(g_det) < min(g_opt))
    parts.append(f"- The deterministic points gain less from a larger population than the "
                 f"optimised ones: {_verdict(v)} (F {lo} -> {hi}: "
                 + ", ".join(f"{k} {'-' if gains[k] is None else format(-gains[k], '+.2f')} %"
                             for k in FOUR) + "; means, no test)")
    parts.append("")

    # 5.7.3: the fleet size.
    sizes = []
    for n in budget.fleet_sizes:
        s = replace(resize_fleet(base, n), name=f"{base.name}-{n}")
        sizes.append((n, *_fleet_experiment(s, runs, FOUR, ("deterministic",), progress, speeds)))
    parts += ["### Section 5.7.3: the fleet size", "",
              f"N vehicles evenly on the circle of the three starts (radius 40 km), speeds drawn "
              f"in 1-3 m/s per run, {runs} runs per scheme and size "
              "(thesis: 200, 3-7 vehicles).", ""]
    parts += _study_table("vehicles", [(str(n), sm) for n, sm, _ in sizes])
    (n_lo, _, rec_lo), (n_hi, _, rec_hi) = sizes[0], sizes[-1]
    v, ev = _combine([_compare(_values(rec_lo, lab[k], "fitness"),
                               _values(rec_hi, lab[k], "fitness"), " s") for k in FOUR],
                     [f"{k} {n_lo} vs {n_hi}" for k in FOUR])
    parts.append(f"- F grows with the number of vehicles (every scheme): {_verdict(v)} ({ev})")
    parts += [line.replace(": **", f" ({n_lo} vehicles): **", 1)
              for line in _scheme_claims(rec_lo, base)[1:3]]
    growth = {}
    for k in FOUR:
        a, b = _values(rec_hi, lab[k], "S"), _values(rec_lo, lab[k], "S")
        growth[k] = float(np.mean(a) - np.mean(b)) if a and b else None
    det_s = [x for k in DETERMINISTIC for x in _values(rec_hi, lab[k], "S")]
    opt_s = [x for k in OPTIMISED for x in _values(rec_hi, lab[k], "S")]
    v, ev = _compare(opt_s, det_s, " s") if det_s and opt_s else (None, "no feasible runs")
    known = [growth[k] for k in FOUR if growth[k] is not None]
    if v is not None and len(known) == 4:
        faster = min(growth[k] for k in DETERMINISTIC) > max(growth[k] for k in OPTIMISED)
        v = v if faster == v else None
    parts.append(f"- The deterministic points' waiting S grows faster with the fleet than the "
                 f"optimised ones': {_verdict(v)} (S growth {n_lo} -> {n_hi} vehicles: "
                 + ", ".join(f"{k} {'-' if growth[k] is None else format(growth[k], '+,.0f')} s"
                             for k in FOUR)
                 + f"; S at {n_hi} vehicles, optimised vs deterministic points pooled: {ev})")
    parts.append("")
    return parts


def _chapter5(budget: RunCounts, progress: Callable[[str], None] | None) -> list[str]:
    """The chapter 5 section: Tables 5.4-5.7 and the robustness studies of 5.7."""
    started = time.perf_counter()
    _PLANS.clear()
    parts = [BEGIN_5, "## Chapter 5: rendezvous point schemes and speed modes (5.6.3, 5.6.4, 5.7)",
             "", "Three or more vehicles planned together with DSSD-QPSO "
             "(`coordinator/planning/rendezvous.py`), F = M + p S with p = 1 (5-2..5-4), "
             "E = sum V^3 K T and e = sum V^3 K dT with K = 1 (5-9..5-11); all figures are means "
             "over the feasible runs. The scenario files are in `scenarios/thesis/chapter5/` "
             "(reduced budgets: 500 particles, 100 iterations with the stopping rule (3-41), 600 "
             "samples). With p = 1 and a point fixed in advance F is n times the last arrival, so "
             "the early vehicles' M and S trade one for one. The thesis reports one plan per "
             "table; we report means over planner seeds (and, in 5.7, over random instances).",
             "", "The mass centre (5-6) weights each start by its vehicle's speed, which pulls the "
             "point towards the fast vehicles; simultaneous arrival in still water needs the "
             "opposite (each distance proportional to the speed; for two vehicles, weights 1 / V). "
             "Where the "
             "mass-centre point loses to the centroid below, this is why; the optimised "
             "mass-centre scheme searches a disc of radius R (the mean distance from the starts "
             "to the mass centre) about that point.", ""]
    body = _schemes_section(budget, progress) + _speed_section(budget, progress) \
        + _robustness_section(budget, progress)
    glance = _glance(["## Chapter 5"] + body, "## Chapter 5", lower=False)
    elapsed = time.perf_counter() - started
    parts += ["### Chapter 5 verdicts at a glance", ""] + glance + body
    parts += [f"Chapter 5 took {elapsed:.0f} s wall on {platform.machine()} with "
              f"{budget.jobs or 'all'} worker processes: {len(_PLANS)} fleet plans, "
              f"{sum(_PLANS):.0f} CPU s of planning (`fleet reproduce --only chapter5`).", "",
              END_5]
    return parts
