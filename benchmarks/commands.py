"""The ``fleet bench`` subcommand: speed and quality benchmarks.

Registered through the ``fleet.commands`` entry point (``pyproject.toml``); the benchmark
modules load only when one runs. ``--json`` prints the result's keys as they are (a public
contract, DESIGN.md); the text output gives each figure its unit, read from its key's name
(``_seconds``, ``_ms``, ``_s``, ``_m``, ``_bytes``, ``_per_second``, ratios as percentages),
rounded to what the figure can tell.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys

from fleet.errors import FleetInputError

EXIT_OK, EXIT_FAILURE = 0, 1
NAMES = ("planner", "rendezvous", "optimality", "scaling", "replan", "run", "recorder", "analyze",
         "default-planner")
WITH_SCENARIO = ("run",)

#: Ratios (a - b) / b or a / b - 1, shown as percentages.
_PERCENT = {"S_over_M", "cost_relative_error", "recorder_cpu_fraction", "growth",
            "linear_fit_max_relative_residual"}
_MS_PERCENTILES = {"p10", "p50", "p90", "p99", "min", "max"}   # bench replan's cycle, in ms


def _scenario(args: argparse.Namespace) -> str | None:
    """The scenario, given positionally or with --scenario (the same, if both)."""
    a, b = args.scenario, args.scenario_option
    if a and b and a != b:
        raise FleetInputError(f"two scenarios given: {a} and --scenario {b}; give one")
    scenario = a or b
    if scenario and args.name not in WITH_SCENARIO:
        raise FleetInputError(f"bench {args.name} takes no scenario (its workload is fixed); "
                              f"got {scenario} (only bench {', '.join(WITH_SCENARIO)} takes one)")
    return scenario


def cmd_bench(args: argparse.Namespace) -> int:
    scenario = _scenario(args)
    if args.markdown and args.name != "optimality":
        raise FleetInputError(f"--markdown is for bench optimality (docs/planner.md's tables); "
                              f"bench {args.name} has none")
    if args.name == "run":
        from benchmarks.runtime import bench_run
        from fleet.launcher import LaunchError
        try:
            result = bench_run(scenario)
        except LaunchError as exc:   # as fleet run says it: not a result, one line, exit 1
            print(f"fleet bench: launch failed: {' '.join(str(exc).split())}", file=sys.stderr)
            return EXIT_FAILURE
    elif args.name == "recorder":
        from benchmarks.logs import bench_recorder
        result = bench_recorder()
    elif args.name == "analyze":
        from benchmarks.logs import bench_analyze
        result = bench_analyze()
    else:
        from benchmarks.planning import run_benchmark
        if args.part and args.name != "optimality":
            raise FleetInputError(f"--part is for bench optimality; bench {args.name} has none")
        result = run_benchmark(args.name, repeats=args.repeats, reference=args.reference,
                               parts=args.part)
    if args.name == "optimality" and args.markdown:
        from benchmarks.optimality_report import optimality_markdown
        sys.stdout.write(optimality_markdown(result))
    elif args.json:
        json.dump(result, sys.stdout)
        sys.stdout.write("\n")
    else:
        print(text_report(result, args.name))
    return EXIT_OK


# ---- the text output ---------------------------------------------------------------------------

def unit(key: str, benchmark: str = "", parent: str = "") -> str:
    """The unit of a result's figure from its key (``parent``: the unit of the dict it is in);
    "%" for ratios (shown x 100), "" for counts and plain numbers."""
    if key in _PERCENT or key.endswith("_fraction") or key.startswith("vs_") \
            or "_vs_" in key:
        return "%"
    if "seconds_per_" in key:
        return "s/" + key.rsplit("_per_", 1)[1]
    if key.endswith("_per_second"):
        return "/s"
    if key.endswith("_seconds") or key.startswith("seconds") or key in ("M", "S") \
            or key.endswith("_s") or "_s_" in key:
        return "s"
    if key.endswith("_ms") or (benchmark == "replan" and key in _MS_PERCENTILES):
        return "ms"
    if key.endswith("_m") or key == "rendezvous_point":
        return "m"
    if key.endswith("_bytes"):
        return "bytes"
    if key.endswith("_hz"):
        return "Hz"
    if key.endswith("_hours"):
        return "h"
    if key == "real_time_factor":
        return "x real time"
    return parent if key in _MS_PERCENTILES else ""


def number(value: float) -> str:
    """A figure rounded to about three significant digits, thousands separated, no exponent."""
    a = abs(value)
    if a >= 100 or a == 0:
        return f"{value:,.0f}"
    if a >= 10:
        return f"{value:.1f}"
    if a >= 1:
        return f"{value:.2f}"
    if a >= 0.01:
        return f"{value:.3f}"
    return f"{value:.2g}"


def _bytes(value: float) -> str:
    for name, size in (("GiB", 1 << 30), ("MiB", 1 << 20), ("KiB", 1 << 10)):
        if abs(value) >= size:
            return f"{number(value / size)} {name}"
    return f"{value:,.0f} bytes"


def value_text(value, u: str = "") -> str:
    """One figure, or a list of them, with its unit."""
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, str):
        return value
    if isinstance(value, int) and u == "":
        return f"{value:,}"
    if isinstance(value, (int, float)):
        if u == "bytes":
            return _bytes(value)
        if u == "/s" and abs(value) >= 1e4:     # a rate: 94.6 M/s, not 94,567,812 /s
            big = abs(value) >= 1e6
            return f"{number(value / (1e6 if big else 1e3))} {'M' if big else 'k'}/s"
        if u == "%":
            return f"{number(100 * value)} %"
        return number(value) + (f" {u}" if u else "")
    if isinstance(value, list) and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                       for v in value):
        shown = [value_text(v, u).removesuffix(f" {u}") if u else value_text(v)
                 for v in value]
        tail = f" {u}" if u else ""
        if len(value) <= 6:
            return f"[{', '.join(shown)}]{tail}"
        return (f"{len(value)} values: min {value_text(min(value), u)}, median "
                f"{value_text(statistics.median(value), u)}, max {value_text(max(value), u)}")
    return str(value)


def text_report(result: dict, benchmark: str = "") -> str:
    """A benchmark's result as lines of ``key: value unit``; dicts and rows indented."""
    lines: list[str] = []

    def add(d: dict, indent: str, parent: str = "") -> None:
        for key, value in d.items():
            u = unit(key, benchmark, parent)
            if isinstance(value, dict):
                lines.append(f"{indent}{key}:")
                add(value, indent + "  ", u)
            elif isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
                lines.append(f"{indent}{key}:")
                for row in value:
                    lines.append(indent + "  " + ", ".join(
                        f"{k} {value_text(v, unit(k, benchmark))}" for k, v in row.items()))
            else:
                lines.append(f"{indent}{key}: {value_text(value, u)}")
    add(result, "")
    return "\n".join(lines)


def register(sub) -> None:
    """Add ``bench`` to the ``fleet`` subcommands."""
    p = sub.add_parser("bench", help="run a benchmark",
                       description="Benchmarks of speed and quality. planner: the Table 3.2 2D "
                       "workload (50 vortices, 100 x 100 grid at 1 km, 1000 particles, 100 "
                       "iterations, 6 control points, 1152 samples). rendezvous: three vehicles "
                       "planned together with DSSD at the same budget. optimality: the "
                       "closed-form Zermelo cases (uniform, linear shear, time-varying, discs; "
                       "NetCDF fields) with the level-set reference, grid32, QPSO-ASD and "
                       "qpso-polish, then QPSO-ASD, qpso-polish, grid32 and grid8 against the "
                       "reference on 12 seeded fields x 2 seeds (gap median and worst), qpso and "
                       "qpso-polish side by side (gaps, wall and CPU seconds) on 20 re-drawn "
                       "fields, the Table 3.2 workload and every 2D scenario under scenarios/, "
                       "and qpso-polish's variants. scaling: "
                       "rendezvous planning time for fleets of 2 to 20 vehicles. replan: one "
                       "on-line re-planning cycle (100 particles, 10 iterations, 12 control "
                       "points, 1152 samples), key cycle_ms. default-planner: qpso against "
                       "qpso-polish (the default for one 2D vehicle to a fixed point) on "
                       "scenarios/single-auv.toml and the Table 3.2 workload, wall and CPU "
                       "seconds side by side in one process (--repeats, say 3). run: the "
                       "default fleet (or "
                       "SCENARIO) launched as processes over Zenoh, keys wall_seconds and "
                       "sim_seconds, plus loopback state-message latency p50/p99. recorder: 50 "
                       "vehicles x 10 Hz state and MAVLink into a recorder process, drops "
                       "counted. analyze: fleet analyze on a day of sim time. The text output "
                       "gives every figure its unit; --json the result's keys as they are.")
    p.add_argument("name", choices=NAMES, help="which benchmark")
    p.add_argument("scenario", nargs="?", metavar="SCENARIO",
                   help="run: the scenario TOML file (default: the demo's)")
    p.add_argument("--scenario", dest="scenario_option", metavar="FILE",
                   help="the same as SCENARIO (kept for scripts)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--markdown", action="store_true",
                   help="optimality: print docs/planner.md's tables instead (python -m "
                   "benchmarks.optimality_report renders a saved --json result)")
    p.add_argument("--part", action="append", metavar="PART",
                   help="optimality: run only this part (repeatable): closed-form, fields, "
                   "table-3.2, redrawn[:A-B], scenarios[:NAME,...], variants; merge the "
                   "results with python -m benchmarks.optimality_report")
    p.add_argument("--repeats", type=int, default=5,
                   help="timed runs after the warm-up (default 5)")
    p.add_argument("--reference", action="store_true",
                   help="planner: also run the level-set reference, grid32, the 8-connected "
                   "grid and qpso-polish (timed like QPSO)")
    p.set_defaults(func=cmd_bench)
