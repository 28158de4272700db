"""The ``fleet`` command (DESIGN.md section 4).

Exit codes: 0 success, 2 bad input (one-line reason on stderr), 1 failure (for ``plan``: no
feasible path). Long work reports progress on stderr when it is a terminal.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from fleet import __version__
from fleet.errors import FleetInputError
from fleet.runtime_cli import add_runtime_commands

EXIT_OK = 0
EXIT_FAILURE = 1
EXIT_BAD_INPUT = 2


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # argparse's own errors: exit 2 with one line
        self.print_usage(sys.stderr)
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(EXIT_BAD_INPUT)


def _progress_printer():
    if not sys.stderr.isatty():
        return None

    def show(vehicle: str, iteration: int, total: int, best: float) -> None:
        end = "\n" if iteration == total else ""
        print(f"\r{vehicle}: iteration {iteration}/{total}  best fitness {best:,.1f}",
              end=end, file=sys.stderr, flush=True)
    return show


def cmd_plan(args: argparse.Namespace) -> int:
    from fleet.offline import plan_report, plan_scenario
    from fleet.scenario import load_scenario
    scenario = load_scenario(args.scenario)
    fleet = plan_scenario(scenario, _progress_printer())
    report = plan_report(fleet)
    if args.plot:
        from fleet.plot import plot_fleet
        plot_fleet(fleet, Path(args.plot))
    if args.json:
        json.dump(report, sys.stdout)
        sys.stdout.write("\n")
    else:
        _print_plan(report, args.plot)
    return EXIT_OK if report["feasible"] else EXIT_FAILURE


def _print_plan(report: dict, plot: str | None) -> None:
    print(f"scenario {report['scenario']} (seed {report['seed']}), planner {report['algorithm']}"
          + (f"-{report['decomposition']}" if report["decomposition"] else "")
          + f", {report['planner_seconds']:.2f} s")
    for vid, v in report["vehicles"].items():
        if v["feasible"]:
            print(f"  {vid}: {v['travel_time_s']:,.0f} s at {v['speed_mps']:.2f} m/s, "
                  f"{v['path_length_m'] / 1e3:,.1f} km, energy {v['energy']:,.0f}")
        else:
            print(f"  {vid}: NO FEASIBLE PATH: {v.get('reason')}")
    if report["feasible"]:
        print(f"  M = {report['M']:,.0f} s, S = {report['S']:,.0f} s, E = {report['E']:,.0f}, "
              f"fitness = {report['fitness']:,.0f}")
    if plot:
        print(f"  plot: {plot}")


def cmd_field(args: argparse.Namespace) -> int:
    import numpy as np

    from fleet.scenario import build_currents, load_scenario
    scenario = load_scenario(args.scenario)
    grid = build_currents(scenario)
    surface = grid.z.size - 1
    arrays = {"x": grid.x, "y": grid.y, "u": grid.u[0, surface], "v": grid.v[0, surface],
              "t": grid.t}
    if grid.dims == 3:
        arrays.update(z=grid.z, u3=grid.u[0], v3=grid.v[0], w3=grid.w[0])
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with out.open("wb") as fh:
        np.savez(fh, **arrays)
    print(f"wrote {out}: {grid.x.size} x {grid.y.size} (x, y), {grid.z.size} layer(s), "
          f"{grid.t.size} time(s); peak speed {grid.max_speed():.2f} m/s")
    return EXIT_OK


def cmd_bench(args: argparse.Namespace) -> int:
    if args.name == "run":
        from fleet.runtime_bench import bench_run
        result = bench_run(args.scenario)
    elif args.name == "recorder":
        from fleet.log_bench import bench_recorder
        result = bench_recorder()
    elif args.name == "analyze":
        from fleet.log_bench import bench_analyze
        result = bench_analyze()
    else:
        from fleet.bench import run_benchmark
        result = run_benchmark(args.name, repeats=args.repeats, reference=args.reference)
    if args.json:
        json.dump(result, sys.stdout)
        sys.stdout.write("\n")
    else:
        for k, v in result.items():
            print(f"{k}: {v}")
    return EXIT_OK


def _names(text: str, valid: tuple[str, ...], what: str, aliases: dict | None = None) -> list[str]:
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise FleetInputError(f"--{what} needs at least one name; valid: {', '.join(valid)}")
    out = []
    for n in names:
        n = (aliases or {}).get(n, n)
        if n not in valid:
            raise FleetInputError(f"unknown {what[:-1]} {n!r}; valid: {', '.join(valid)}")
        if n not in out:
            out.append(n)
    return out


def cmd_montecarlo(args: argparse.Namespace) -> int:
    import time as _time

    from coordinator.planning.decomposition import KINDS
    from coordinator.planning.planners import ALGORITHMS, PLANAR
    from fleet.montecarlo import (SPEED_ALIASES, SPEED_MODES, fleet_cells, markdown_table,
                                  overrides, plot_summary, progress_bar, run_montecarlo,
                                  summarise, vary_options)
    from fleet.scenario import DECOMPOSITION_ALIASES, SCHEMES, load_scenario
    if args.runs < 1:
        raise FleetInputError(f"--runs must be >= 1, got {args.runs}")
    if args.jobs is not None and args.jobs < 1:
        raise FleetInputError(f"--jobs must be >= 1, got {args.jobs}")
    algorithms = _names(args.algorithms, ALGORITHMS, "algorithms")
    decompositions = _names(args.decompositions, KINDS, "decompositions", DECOMPOSITION_ALIASES)
    schemes = _names(args.schemes, SCHEMES, "schemes") if args.schemes is not None else None
    speeds = _names(args.speed, SPEED_MODES, "speeds", SPEED_ALIASES) if args.speed is not None else None
    variation = vary_options(args.vary_speeds, args.vary_starts)
    scenario = load_scenario(args.scenario)
    planar = [a for a in algorithms if a in PLANAR]
    if scenario.dims == 3 and planar:
        raise FleetInputError(f"{', '.join(planar)} plan 2D scenarios only; {args.scenario} is 3D")
    scenario = overrides(scenario, args.vehicles, args.population)
    cells = fleet_cells(scenario, algorithms, decompositions, schemes, speeds)
    if variation is not None and len(scenario.vehicles) < 2:
        raise FleetInputError("--vary-speeds and --vary-starts need a fleet scenario (two or "
                              "more [[vehicles]], or --vehicles N)")
    started = _time.perf_counter()
    records = run_montecarlo(scenario, args.runs, cells, args.jobs, progress_bar(),
                             variation=variation)
    summary = summarise(scenario, records, cells, args.runs, _time.perf_counter() - started)
    table = markdown_table(summary)
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "results.json").write_text(json.dumps(summary, indent=1) + "\n")
        (out / "results.md").write_text(table)
        plot_summary(records, cells, out / "fitness.png", out / "convergence.png")
    if args.json:
        json.dump(summary, sys.stdout)
        sys.stdout.write("\n")
    else:
        sys.stdout.write(table)
        if args.out:
            print(f"wrote {args.out}/results.json, results.md, fitness.png, convergence.png")
    return EXIT_OK


def cmd_reproduce(args: argparse.Namespace) -> int:
    from fleet.reproduction import RunCounts, reproduce
    for name in ("runs", "population", "iterations", "samples", "jobs"):
        v = getattr(args, name)
        if v is not None and v < 1:
            raise FleetInputError(f"--{name} must be >= 1, got {v}")

    def say(msg: str) -> None:
        print(f"reproduce: {msg}", file=sys.stderr, flush=True)
    r = args.runs
    sweep = {} if args.population is None else dict(
        populations=(max(2, args.population // 2), args.population))
    budget = RunCounts(**({} if r is None else dict(runs_2_4=r, runs_3_2=r, runs_3_3_2d=r,
                                                   runs_3_3_3d=r, runs_5_schemes=r, runs_5_3d=r,
                                                   runs_5_speed=r, runs_5_7=r, runs_5_sweep=r)),
                    population=args.population, iterations=args.iterations,
                    samples=args.samples, jobs=args.jobs, classes=args.classes, **sweep)
    out = Path(args.out)
    previous = out.read_text() if args.only and out.exists() else None
    text = reproduce(budget, say, only=args.only, previous=previous)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    print(f"wrote {out}")
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="fleet", description="Fleet rendezvous planning for marine vehicles "
                     "riding the ocean currents.")
    parser.add_argument("--version", action="version", version=f"fleet {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    add_runtime_commands(sub)

    p = sub.add_parser("plan", help="plan offline, in one process, no Zenoh",
                       description="Plan every vehicle of SCENARIO offline and print the plan.")
    p.add_argument("scenario", help="scenario TOML file")
    p.add_argument("--json", action="store_true", help="print the plan as one JSON object")
    p.add_argument("--plot", metavar="FILE.png", help="write a picture of the plan")
    p.set_defaults(func=cmd_plan)

    p = sub.add_parser("field", help="write the current field the planner uses",
                       description="Write the current field at t = 0 as .npz: x (nx), y (ny), "
                       "u, v (ny, nx) in metres and m/s (the surface layer in 3D, plus z, u3, "
                       "v3, w3 (nz, ny, nx)).")
    p.add_argument("scenario", help="scenario TOML file")
    p.add_argument("--out", required=True, metavar="FILE.npz", help="output file")
    p.set_defaults(func=cmd_field)

    p = sub.add_parser("montecarlo", help="compare planners over many runs",
                       description="Monte Carlo comparison of planners (Tables 2.4, 3.2, 3.3): "
                       "RUNS runs per (algorithm, decomposition) on the scenario, re-drawing what "
                       "its [montecarlo] vary list says for every run, in parallel.")
    p.add_argument("scenario", help="scenario TOML file")
    p.add_argument("--runs", type=int, required=True, help="runs per cell")
    p.add_argument("--algorithms", default="qpso",
                   help="comma-separated: qpso, pso, ga, pyswarms, cmaes, rrt, rrtstar, astar, "
                   "grid8, reference (default qpso)")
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

    p = sub.add_parser("reproduce", help="re-run the thesis comparisons, write the report",
                       description="Re-run the comparisons of Tables 2.4, 3.2, 3.3 and 5.4-5.7 "
                       "(with the studies of 5.7) on the scenarios in scenarios/thesis and write a "
                       "markdown report with the thesis's numbers beside ours and a verdict per "
                       "claim.")
    p.add_argument("--out", default="docs/reproduction.md", help="report file (default %(default)s)")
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

    p = sub.add_parser("bench", help="run a benchmark",
                       description="Benchmarks of speed and quality. planner: the Table 3.2 2D "
                       "workload (50 vortices, 100 x 100 grid at 1 km, 1000 particles, 100 "
                       "iterations, 6 control points, 1152 samples). rendezvous: three vehicles "
                       "planned together with DSSD at the same budget. optimality: QPSO-ASD "
                       "against the near-optimal reference on 12 seeded fields x 2 seeds. scaling: "
                       "rendezvous planning time for fleets of 2 to 20 vehicles. replan: one "
                       "on-line re-planning cycle (100 particles, 10 iterations, 12 control "
                       "points, 1152 samples), key cycle_ms. run: the default fleet (or "
                       "--scenario) launched as processes over Zenoh, keys wall_seconds and "
                       "sim_seconds, plus loopback state-message latency p50/p99. recorder: 50 "
                       "vehicles x 10 Hz state and MAVLink into a recorder process, drops "
                       "counted. analyze: fleet analyze on a day of sim time.")
    p.add_argument("name", choices=("planner", "rendezvous", "optimality", "scaling", "replan",
                                    "run", "recorder", "analyze"),
                   help="which benchmark")
    p.add_argument("--scenario", metavar="FILE", help="run: the scenario (default: the demo's)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--repeats", type=int, default=5, help="timed runs after the warm-up (default 5)")
    p.add_argument("--reference", action="store_true",
                   help="also run the near-optimal reference planner and the 8-connected grid")
    p.set_defaults(func=cmd_bench)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except FleetInputError as err:
        reason = " ".join(str(err).split())  # one line, whatever the library said
        print(f"fleet {args.command}: {reason}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"fleet {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
