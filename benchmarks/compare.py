"""Two checkouts side by side: ``python -m benchmarks.compare OLD [NEW] [--front]``.

The Table 3.2 workload (``fleet bench planner --json``, :mod:`benchmarks.planning`) runs in
the checkout OLD and in NEW (default: this one) in turn, ``--rounds`` times each, every run in
a process of its own with this interpreter and its packages and the checkout first on the
path (``git worktree add /tmp/old m17`` makes an old one). Printed: per checkout the median
over the rounds of each run's median wall and process seconds per plan, their ratios old /
new, the best travel time and the cost's midpoint-rule error, and the load average before
and after (the machine is shared: alternating keeps both under the same load).

``--front`` times the level-set front instead: process seconds per node and time step of
:func:`~coordinator.planning.levelset.arrival_field` on the closed-form cases of
:mod:`benchmarks.zermelo` at h = 78 m (the reference's fine solve).

Each checkout compiles into its own numba cache beside its sources; a first unmeasured run
of each does it.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: The front's timing, run in each checkout (which need not have this module).
_FRONT = """
import json, sys, tempfile, time
from pathlib import Path
import numpy as np
from benchmarks.zermelo import case_scenario, cases, write_case
from coordinator.planning.levelset import arrival_field
from coordinator.planning.path import PathProblem
from fleet.scenario.reader import parse_scenario
from fleet.scenario.world import build_world
folder = Path(tempfile.mkdtemp())
out = {}
for case in cases():
    scenario = parse_scenario(case_scenario(case, write_case(case, folder)), "compare")
    world = build_world(scenario)
    args = (world, np.array(case.start), np.array(case.goal), case.speed, 0.0)
    arrival_field(*args, 1000.0)                                     # compiled or loaded
    c = time.process_time()
    f = arrival_field(*args, float(sys.argv[1]))
    out[case.name] = {"cpu_seconds": time.process_time() - c, "nodes": f.nodes,
                      "steps": f.steps, "goal_time_s": f.goal_time}
print(json.dumps(out))
"""


def _run(checkout: Path, argv: list[str]) -> dict:
    """One process in ``checkout`` (its directory first on the path); its JSON output."""
    env = dict(os.environ, PYTHONPATH=str(checkout), MPLBACKEND="Agg")
    with tempfile.TemporaryDirectory() as home:
        env["MPLCONFIGDIR"] = home
        done = subprocess.run([sys.executable, *argv], cwd=checkout, env=env,
                              capture_output=True, text=True, timeout=3600, check=False)
    if done.returncode != 0:
        raise SystemExit(f"benchmarks.compare: {' '.join(argv[:4])} failed in {checkout}:\n"
                         f"{done.stderr[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def _planner(checkout: Path, repeats: int) -> dict:
    return _run(checkout, ["-m", "fleet", "bench", "planner", "--json", "--repeats",
                           str(repeats)])


def _front(checkout: Path, spacing: float) -> dict:
    cases = _run(checkout, ["-c", _FRONT, str(spacing)])
    per = [c["cpu_seconds"] / (c["nodes"] * c["steps"]) for c in cases.values()]
    return {"ns_per_node_step": statistics.median(per) * 1e9, "cases": cases}


def compare(old: Path, new: Path, rounds: int = 6, repeats: int = 5,
            front: bool = False, spacing: float = 78.0) -> dict:
    """Alternate OLD and NEW ``rounds`` times (module docstring); the medians and ratios."""
    def once(checkout: Path) -> dict:
        return _front(checkout, spacing) if front else _planner(checkout, repeats)

    load_start = os.getloadavg()
    for checkout in (old, new):           # compile (or load) each one's kernels, unmeasured
        if front:
            once(checkout)
        else:
            _planner(checkout, 1)
    runs: dict[str, list[dict]] = {"old": [], "new": []}
    for _ in range(rounds):
        runs["old"].append(once(old))
        runs["new"].append(once(new))
    result: dict = {"benchmark": "compare-front" if front else "compare-planner",
                    "old": str(old), "new": str(new), "rounds": rounds,
                    "load_average_start": load_start[0], "load_average_end": os.getloadavg()[0]}
    if front:
        for side in ("old", "new"):
            result[f"{side}_ns_per_node_step"] = statistics.median(
                r["ns_per_node_step"] for r in runs[side])
            result[f"{side}_rounds_ns_per_node_step"] = [r["ns_per_node_step"]
                                                         for r in runs[side]]
            result[f"{side}_goal_times_s"] = {k: v["goal_time_s"]
                                             for k, v in runs[side][0]["cases"].items()}
        result["speedup"] = result["old_ns_per_node_step"] / result["new_ns_per_node_step"]
        return result
    for side in ("old", "new"):
        r = runs[side]
        result[f"{side}_seconds"] = statistics.median(x["seconds"] for x in r)
        result[f"{side}_cpu_seconds"] = statistics.median(x["cpu_seconds"] for x in r)
        result[f"{side}_rounds_seconds"] = [x["seconds"] for x in r]
        result[f"{side}_rounds_cpu_seconds"] = [x["cpu_seconds"] for x in r]
        result[f"{side}_best_travel_time_s"] = r[0]["best_travel_time_s"]
        result[f"{side}_travel_times_s"] = r[0]["travel_times_s"]
        result[f"{side}_cost_relative_error"] = r[0]["cost_relative_error"]
        result[f"{side}_threads"] = r[0]["threads"]
    result["speedup_wall"] = result["old_seconds"] / result["new_seconds"]
    result["speedup_cpu"] = result["old_cpu_seconds"] / result["new_cpu_seconds"]
    return result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.compare",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("old", type=Path, help="the old checkout (e.g. git worktree add)")
    parser.add_argument("new", type=Path, nargs="?", default=ROOT,
                        help="the new checkout (default: this one)")
    parser.add_argument("--rounds", type=int, default=6, help="runs of each (default 6)")
    parser.add_argument("--repeats", type=int, default=5,
                        help="timed plans per run of fleet bench planner (default 5)")
    parser.add_argument("--front", action="store_true",
                        help="time the level-set front instead of the planner")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")
    args = parser.parse_args(argv)
    for path in (args.old, args.new):
        if not (path / "coordinator" / "planning" / "cost.py").is_file():
            parser.error(f"{path} is not a checkout of this project")
    result = compare(args.old.resolve(), args.new.resolve(), args.rounds, args.repeats,
                     args.front)
    if args.json:
        print(json.dumps(result))
        return 0
    print(f"load average {result['load_average_start']:.1f} -> "
          f"{result['load_average_end']:.1f}, {args.rounds} rounds each, alternating")
    if args.front:
        for side in ("old", "new"):
            print(f"{side}: {result[f'{side}_ns_per_node_step']:.1f} ns per node-step "
                  f"({result[side]})")
        print(f"speed-up {result['speedup']:.2f}x")
        return 0
    for side in ("old", "new"):
        print(f"{side}: {result[f'{side}_seconds']:.3f} s wall, "
              f"{result[f'{side}_cpu_seconds']:.3f} s process per plan; best "
              f"{result[f'{side}_best_travel_time_s']:.6f} s, midpoint-rule error "
              f"{result[f'{side}_cost_relative_error']:.3g} ({result[side]})")
    print(f"speed-up {result['speedup_wall']:.2f}x wall, {result['speedup_cpu']:.2f}x process")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
