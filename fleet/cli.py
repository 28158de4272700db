"""The ``fleet`` command (DESIGN.md section 4).

Exit codes: 0 success, 2 bad input (one-line reason on stderr), 1 failure (for ``plan``: no
feasible path), 141 when the reader of stdout went away (``| head``: quietly, no traceback).
Long work reports progress on stderr when it is a terminal.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
from pathlib import Path

from fleet import __version__
from fleet.runtime_cli import add_runtime_commands
from protocols.errors import BadInput, TransportError

EXIT_OK = 0
EXIT_FAILURE = 1
EXIT_BAD_INPUT = 2
EXIT_PIPE_CLOSED = 141   # 128 + SIGPIPE: the reader of stdout went away


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # argparse's own errors: exit 2 with one line
        self.print_usage(sys.stderr)
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(EXIT_BAD_INPUT)


def _progress_printer():
    if not sys.stderr.isatty():
        return None
    from fleet.warmup import cold_kernels
    if cold_kernels():      # numba compiles the planner on its first call: say so, not hang
        print("compiling the planner's kernels first (first run only, up to a minute; "
              "`python -m fleet.warmup` does it ahead) ...", file=sys.stderr, flush=True)

    def show(vehicle: str, iteration: int, total: int, best: float) -> None:
        end = "\n" if iteration == total else ""
        print(f"\r{vehicle}: iteration {iteration}/{total}  best fitness {best:,.1f}",
              end=end, file=sys.stderr, flush=True)
    return show


def cmd_plan(args: argparse.Namespace) -> int:
    from fleet.offline import plan_report, plan_scenario
    from fleet.outputs import picture_file
    from fleet.scenario.budget import check_scenario
    from fleet.scenario.reader import load_scenario
    plot = picture_file(args.plot) if args.plot else None   # before any work
    scenario = load_scenario(args.scenario)
    if args.seed is not None:
        scenario = dataclasses.replace(scenario, seed=args.seed)
    check_scenario(scenario)
    fleet = plan_scenario(scenario, _progress_printer())
    report = plan_report(fleet)
    if args.json:     # the results first: a plot that fails does not take them with it
        json.dump(report, sys.stdout)
        sys.stdout.write("\n")
    else:
        _print_plan(report, None)
    sys.stdout.flush()
    code = EXIT_OK if report["feasible"] else EXIT_FAILURE
    if plot is not None:
        from fleet.plot import plot_fleet
        if not _plotted(lambda: plot_fleet(fleet, plot), plot, "plan"):
            return EXIT_FAILURE
        if not args.json:
            print(f"  plot: {args.plot}")
    return code


def _seed(text: str) -> int:
    """A --seed value: a whole number >= 0 (numpy's generators take no negative seed)."""
    try:
        seed = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
    if seed < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {seed}")
    return seed


def _plotted(draw, path: Path, command: str) -> bool:
    """Draw a picture whose path was checked; a write that still fails (a full disk) is one
    line on stderr, the results already printed."""
    try:
        draw()
    except OSError as exc:
        print(f"fleet {command}: cannot write the plot {path} ({exc.strerror or exc})",
              file=sys.stderr)
        return False
    return True


def _print_plan(report: dict, plot: str | None) -> None:
    print(f"scenario {report['scenario']} (seed {report['seed']}), planner {report['algorithm']}"
          + (f"-{report['decomposition']}" if report["decomposition"] else "")
          + (" (the default)" if report.get("algorithm_default") else "")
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

    from fleet.outputs import output_file
    from fleet.scenario.budget import check_scenario
    from fleet.scenario.reader import load_scenario
    from fleet.scenario.world import build_currents
    out = output_file(args.out, "--out", (".npz",))   # before any work
    scenario = load_scenario(args.scenario)
    check_scenario(scenario, plan=False)
    grid = build_currents(scenario)
    surface = grid.z.size - 1
    arrays = {"x": grid.x, "y": grid.y, "u": grid.u[0, surface], "v": grid.v[0, surface],
              "t": grid.t}
    if grid.dims == 3:
        arrays.update(z=grid.z, u3=grid.u[0], v3=grid.v[0], w3=grid.w[0])
    with out.open("wb") as fh:
        np.savez(fh, **arrays)
    print(f"wrote {out}: {grid.x.size} x {grid.y.size} (x, y), {grid.z.size} layer(s), "
          f"{grid.t.size} time(s); peak speed {grid.max_speed():.2f} m/s")
    return EXIT_OK


PLUGIN_GROUP = "fleet.commands"


def add_plugin_commands(sub) -> None:
    """Subcommands owned by the layers above the front door (studies, benchmarks).

    Each entry point of the ``fleet.commands`` group names a ``register(sub)`` function; the
    front door loads them by name, so it never imports a higher layer. A plugin that cannot be
    loaded is named on stderr and left out; the core commands keep working.
    """
    from importlib.metadata import entry_points
    for point in sorted(entry_points(group=PLUGIN_GROUP), key=lambda p: p.name):
        try:
            register = point.load()
        except ImportError as exc:
            print(f"fleet: command {point.name!r} unavailable ({exc})", file=sys.stderr)
            continue
        register(sub)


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
    p.add_argument("--seed", type=_seed, metavar="N",
                   help="plan with this seed instead of the scenario's (to see the spread)")
    p.set_defaults(func=cmd_plan)

    p = sub.add_parser("field", help="write the current field the planner uses",
                       description="Write the current field at t = 0 as .npz: x (nx), y (ny), "
                       "u, v (ny, nx) in metres and m/s (the surface layer in 3D, plus z, u3, "
                       "v3, w3 (nz, ny, nx)).")
    p.add_argument("scenario", help="scenario TOML file")
    p.add_argument("--out", required=True, metavar="FILE.npz", help="output file")
    p.set_defaults(func=cmd_field)

    add_plugin_commands(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    try:
        return _main(argv)
    except BrokenPipeError:      # `fleet plan --json S | head -c 100`, `fleet --help | head -1`
        return _pipe_closed()


def _main(argv: list[str] | None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit:           # --help, --version, a usage error: what they printed, now
        sys.stdout.flush()
        raise
    try:
        code = args.func(args)
        sys.stdout.flush()       # inside main: a closed pipe shows here, not at exit
        return code
    except BadInput as err:
        reason = " ".join(str(err).split())  # one line, whatever the library said
        print(f"fleet {args.command}: {reason}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except TransportError as err:   # the network, not the input: one line, exit 1
        print(f"fleet {args.command}: {' '.join(str(err).split())}", file=sys.stderr)
        return EXIT_FAILURE
    except KeyboardInterrupt:
        print(f"fleet {args.command}: interrupted", file=sys.stderr)
        return 130


def _pipe_closed() -> int:
    """The reader of stdout went away (``fleet plan --json | head -c 100``): end quietly,
    as a tool killed by SIGPIPE would, with its exit status 128 + 13. Whatever is still
    buffered goes to /dev/null, so Python's own flush at exit cannot complain either."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass
    return EXIT_PIPE_CLOSED


if __name__ == "__main__":
    raise SystemExit(main())
