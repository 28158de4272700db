"""The ``fleet bench`` subcommand: speed and quality benchmarks.

Registered through the ``fleet.commands`` entry point (``pyproject.toml``); the benchmark
modules load only when one runs.
"""

from __future__ import annotations

import argparse
import json
import sys

EXIT_OK = 0


def cmd_bench(args: argparse.Namespace) -> int:
    if args.name == "run":
        from benchmarks.runtime import bench_run
        result = bench_run(args.scenario)
    elif args.name == "recorder":
        from benchmarks.logs import bench_recorder
        result = bench_recorder()
    elif args.name == "analyze":
        from benchmarks.logs import bench_analyze
        result = bench_analyze()
    else:
        from benchmarks.planning import run_benchmark
        result = run_benchmark(args.name, repeats=args.repeats, reference=args.reference)
    if args.json:
        json.dump(result, sys.stdout)
        sys.stdout.write("\n")
    else:
        for k, v in result.items():
            print(f"{k}: {v}")
    return EXIT_OK


def register(sub) -> None:
    """Add ``bench`` to the ``fleet`` subcommands."""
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
    p.add_argument("--repeats", type=int, default=5,
                   help="timed runs after the warm-up (default 5)")
    p.add_argument("--reference", action="store_true",
                   help="also run the near-optimal reference planner and the 8-connected grid")
    p.set_defaults(func=cmd_bench)
