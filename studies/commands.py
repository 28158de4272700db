"""The study subcommands of ``fleet``: ``montecarlo`` and ``reproduce``.

Registered through the ``fleet.commands`` entry point (``pyproject.toml``), so that the front
door names them without importing this layer; the heavy modules load only when one runs.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from fleet.errors import FleetInputError

EXIT_OK = 0
MAX_VEHICLES = 10_000    # a fleet of more is refused before its vehicles are drawn


def _names(text: str, valid: tuple[str, ...], what: str, aliases: dict | None = None) -> list[str]:
    """The comma-separated names in ``text``, each as its entry of ``valid`` (an enum member
    where ``valid`` lists an enum's), aliases resolved, duplicates dropped."""
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise FleetInputError(f"--{what} needs at least one name; valid: {', '.join(valid)}")
    out = []
    for n in names:
        n = (aliases or {}).get(n, n)
        if n not in valid:
            raise FleetInputError(f"unknown {what[:-1]} {n!r}; valid: {', '.join(valid)}")
        n = valid[valid.index(n)]
        if n not in out:
            out.append(n)
    return out


def cmd_montecarlo(args: argparse.Namespace) -> int:
    import time as _time

    from coordinator.planning.decomposition import KIND_ALIASES, DecompositionKind
    from coordinator.planning.planners import PLANAR, Algorithm
    from coordinator.planning.rendezvous import RendezvousScheme
    from studies.montecarlo import (SPEED_ALIASES, SPEED_MODES, fleet_cells, markdown_table,
                                  overrides, plot_summary, progress_bar, run_montecarlo,
                                  summarise, vary_options)
    from fleet.outputs import output_dir
    from fleet.scenario.budget import check_scenario
    from fleet.scenario.reader import load_scenario
    out = output_dir(args.out, "--out") if args.out else None   # before any run
    if args.runs < 1:
        raise FleetInputError(f"--runs must be >= 1, got {args.runs}")
    if args.vehicles is not None and args.vehicles > MAX_VEHICLES:   # before drawing them
        raise FleetInputError(f"--vehicles {args.vehicles:,}: at most {MAX_VEHICLES:,}")
    if args.jobs is not None and args.jobs < 1:
        raise FleetInputError(f"--jobs must be >= 1, got {args.jobs}")
    algorithms = _names(args.algorithms, tuple(Algorithm), "algorithms")
    decompositions = _names(args.decompositions, tuple(DecompositionKind), "decompositions",
                            KIND_ALIASES)
    schemes = (_names(args.schemes, tuple(RendezvousScheme), "schemes")
               if args.schemes is not None else None)
    speeds = (_names(args.speed, SPEED_MODES, "speeds", SPEED_ALIASES)
              if args.speed is not None else None)
    variation = vary_options(args.vary_speeds, args.vary_starts)
    scenario = load_scenario(args.scenario)
    planar = [a for a in algorithms if a in PLANAR]
    if scenario.dims == 3 and planar:
        raise FleetInputError(f"{', '.join(planar)} plan 2D scenarios only; {args.scenario} is 3D")
    scenario = overrides(scenario, args.vehicles, args.population)
    check_scenario(scenario)   # the overrides' sizes too: per run, before any runs
    cells = fleet_cells(scenario, algorithms, decompositions, schemes, speeds)
    if variation is not None and len(scenario.vehicles) < 2:
        raise FleetInputError("--vary-speeds and --vary-starts need a fleet scenario (two or "
                              "more [[vehicles]], or --vehicles N)")
    started = _time.perf_counter()
    records = run_montecarlo(scenario, args.runs, cells, args.jobs, progress_bar(),
                             variation=variation)
    summary = summarise(scenario, records, cells, args.runs, _time.perf_counter() - started)
    table = markdown_table(summary)
    if args.json:    # the results first: a plot that fails does not take them with it
        json.dump(summary, sys.stdout)
        sys.stdout.write("\n")
    else:
        sys.stdout.write(table)
    sys.stdout.flush()
    if out is not None:
        out.mkdir(exist_ok=True)
        (out / "results.json").write_text(json.dumps(summary, indent=1) + "\n")
        (out / "results.md").write_text(table)
        plot_summary(records, cells, out / "fitness.png", out / "convergence.png")
        if not args.json:
            print(f"wrote {args.out}/results.json, results.md, fitness.png, convergence.png")
    return EXIT_OK


def cmd_reproduce(args: argparse.Namespace) -> int:
    from studies.reproduction import RunCounts, reproduce
    for name in ("runs", "population", "iterations", "samples", "jobs"):
        v = getattr(args, name)
        if v is not None and v < 1:
            raise FleetInputError(f"--{name} must be >= 1, got {v}")

    from fleet.outputs import output_file
    output_file(args.out, "--out")   # before hours of runs

    def say(msg: str) -> None:
        print(f"reproduce: {msg}", file=sys.stderr, flush=True)
    r = args.runs
    sweep = {} if args.population is None else {
        "populations": (max(2, args.population // 2), args.population)}
    tables = ("runs_2_4", "runs_3_2", "runs_3_3_2d", "runs_3_3_3d", "runs_5_schemes", "runs_5_3d",
              "runs_5_speed", "runs_5_7", "runs_5_sweep")
    budget = RunCounts(**({} if r is None else dict.fromkeys(tables, r)),
                    population=args.population, iterations=args.iterations,
                    samples=args.samples, jobs=args.jobs, classes=args.classes, **sweep)
    out = Path(args.out)
    previous = out.read_text() if args.only and out.exists() else None
    text = reproduce(budget, say, only=args.only, previous=previous)
    out.write_text(text)
    print(f"wrote {out}")
    return EXIT_OK


def register_montecarlo(sub) -> None:
    """Add ``fleet montecarlo``."""
    p = sub.add_parser("montecarlo", help="compare planners over many runs",
                       description="Monte Carlo comparison of planners (Tables 2.4, 3.2, 3.3): "
                       "RUNS runs per (algorithm, decomposition) on the scenario, re-drawing what "
                       "its [montecarlo] vary list says for every run, in parallel.")
    p.add_argument("scenario", help="scenario TOML file")
    p.add_argument("--runs", type=int, required=True, help="runs per cell")
    p.add_argument("--algorithms", default="qpso",
                   help="comma-separated: qpso, pso, ga, pyswarms, cmaes, rrt, rrtstar, astar, "
                   "grid8, grid32, reference (default qpso)")
    p.add_argument("--decompositions", default="ssd",
                   help="comma-separated: ssd, cc, fs (aliases asd, cs) for the population "
                   "optimisers (default ssd)")
    p.add_argument("--schemes", metavar="A,B",
                   help="fleets: comma-separated rendezvous schemes, one cell each: centroid, "
                   "mass-centre, optimized-full-scale, optimized-mass-centre, fixed (default: "
                   "the scenario's)")
    p.add_argument("--speed", metavar="A,B",
                   help="fleets: comma-separated speed modes, one cell each: deterministic (full "
                   "speed), optimised (chosen in each vehicle's speed_window; alias optimized) "
                   "(default: the scenario's optimise_speed)")
    p.add_argument("--vary-speeds", metavar="LO,HI",
                   help="fleets: draw every vehicle's full speed uniformly in [LO, HI] m/s per "
                   "run (thesis 5.7.1: 1,3)")
    p.add_argument("--vary-starts", type=float, metavar="SIGMA",
                   help="fleets: displace every start uniformly with standard deviation SIGMA "
                   "metres per run (thesis 5.7.1: 10000)")
    p.add_argument("--vehicles", type=int, metavar="N",
                   help="fleets: N vehicles evenly on the circle through the first start about "
                   "the centroid of the starts (thesis 5.7.3)")
    p.add_argument("--population", type=int, help="override the scenario's population (5.7.2)")
    p.add_argument("--jobs", type=int, default=None, help="worker processes (default: all cores)")
    p.add_argument("--out", metavar="DIR", help="write results.json, results.md and PNG plots")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=cmd_montecarlo)


def register_reproduce(sub) -> None:
    """Add ``fleet reproduce``."""
    p = sub.add_parser("reproduce", help="re-run the thesis comparisons, write the report",
                       description="Re-run the comparisons of Tables 2.4, 3.2, 3.3 and 5.4-5.7 "
                       "(with the studies of 5.7) on the scenarios in scenarios/thesis and write a "
                       "markdown report with the thesis's numbers beside ours and a verdict per "
                       "claim.")
    p.add_argument("--out", default="docs/reproduction.md",
                   help="report file (default %(default)s)")
    p.add_argument("--runs", type=int, help="runs per cell for every table (default: 20/20/10/4)")
    p.add_argument("--population", type=int, help="override every scenario's population")
    p.add_argument("--iterations", type=int, help="override every scenario's iterations")
    p.add_argument("--samples", type=int, help="override every scenario's B-spline samples")
    p.add_argument("--classes", type=int, default=10, choices=range(1, 11), metavar="1-10",
                   help="how many of the ten Table 3.3 classes to run (default 10)")
    p.add_argument("--jobs", type=int, help="worker processes (default: all cores)")
    p.add_argument("--only", choices=("chapter5",),
                   help="run one section alone and replace it in the existing --out report, "
                   "keeping the rest (chapter5: Tables 5.4-5.7 and the studies of 5.7)")
    p.set_defaults(func=cmd_reproduce)
