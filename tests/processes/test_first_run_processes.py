"""A newcomer's first run (issue 14, part 1), as real processes: ``fleet run`` through a pipe
(a line per stage and per plan, the compile stage on a cold numba cache, and a warm cache that
the components use as it is), ``fleet router`` printing its endpoints, a standalone recorder
naming its scenario in the log."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from protocols.mcap_log import read_metadata

ROOT = Path(__file__).resolve().parents[2]
QUICK = ROOT / "tests" / "data" / "quick-fleet.toml"
DEFAULT = ROOT / "scenarios" / "default.toml"
FLEET = [sys.executable, "-m", "fleet"]


def _cache(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*.nbc")}


def _stage_lines(stderr: str) -> list[str]:
    return [line for line in stderr.splitlines() if line.startswith("fleet run: ")]


@pytest.mark.slow
def test_fleet_run_through_a_pipe_says_each_stage_once_and_compiles_only_when_cold(tmp_path):
    cache = tmp_path / "numba-cache"
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
    scenario = tmp_path / "replanning.toml"       # the quick fleet, re-planning every minute
    scenario.write_text(QUICK.read_text().replace("replan_period = 900.0", "replan_period = 60.0"))
    runs = []
    for k in range(2):
        out = tmp_path / f"run{k}"
        proc = subprocess.run(FLEET + ["run", str(scenario), "--out", str(out), "--json"],
                              capture_output=True, text=True, timeout=900, env=env)
        assert proc.returncode == 0, proc.stderr[-3000:]
        summary = json.loads(proc.stdout)            # stdout is the JSON alone
        runs.append((_stage_lines(proc.stderr), summary, _cache(cache)))
        assert proc.stderr.count("\r") == 0          # no status line through a pipe

    (first, summary, compiled), (second, summary2, after) = runs
    # the cold run: the compile stage first, then the run's own stages
    assert first[0].startswith("fleet run: compiling the planner's and the simulator's kernels")
    assert first[1].startswith("fleet run: compiled ") and "kernel signatures" in first[1]
    assert int(first[1].split()[3]) >= 5 and len(compiled) >= 5
    kernels = [Path(name).name.split(".py3")[0].rsplit("-", 1)[0] for name in compiled]
    # One signature per kernel (no type instability), but for the level-set stages, which take
    # their first/second-order switch as a literal at each call site so that the loop
    # vectorises (coordinator/planning/levelset.py): one signature per literal, two each.
    twice = {"levelset._interior", "levelset._stage"}
    counts = {k: kernels.count(k) for k in set(kernels)}
    assert all(n == (2 if k in twice else 1) for k, n in counts.items() if n > 1), counts
    for lines, s in ((first[2:], summary), (second, summary2)):
        kinds = [line.split()[2] for line in lines]
        plans = s["plans_published"]
        assert plans >= 2, lines                     # the first plan and a re-plan
        # launched, planning, plan 1, running, plan 2 ... plan N, stopped: one line each
        assert kinds == ["launched", "planning", "plan", "running"] + ["plan"] * (plans - 1) \
            + ["stopped"], lines
        assert lines[0].startswith(f"fleet run: launched {len(s['components'])} processes")
        assert lines[-1].startswith("fleet run: stopped at t = ")
        assert "s after launch: " in lines[-1]
        assert lines[-1].endswith("all vehicles met; stopping the processes and reading the "
                                  "log ...")
    # the warm run compiles nothing, here or in any component: the cache served them all
    assert not any("compil" in line for line in second)
    assert after == compiled


def _until(predicate, what: str, timeout: float = 60.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


@pytest.mark.slow
def test_fleet_router_prints_the_endpoints_it_listens_on(tmp_path):
    import zenoh
    log = tmp_path / "router.out"
    with open(log, "wb") as fh:
        router = subprocess.Popen(FLEET + ["router", "--listen", "tcp/127.0.0.1:0"],
                                  stdout=fh, stderr=subprocess.DEVNULL)
    try:
        line = _until(lambda: next((x for x in log.read_text().splitlines()
                                    if x.startswith("fleet router: listening on ")), None),
                      "the router's endpoints")
        endpoint = line.split()[4].rstrip(";")
        assert endpoint.startswith("tcp/127.0.0.1:") and int(endpoint.rsplit(":", 1)[1]) > 0
        assert f"--mode client --connect {endpoint}" in line
        conf = zenoh.Config()                       # a client reaches the router there
        conf.insert_json5("mode", '"client"')
        conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
        conf.insert_json5("scouting/multicast/enabled", "false")
        session = zenoh.open(conf)
        try:
            assert session.info.routers_zid(), "no router at the printed endpoint"
        finally:
            session.close()
    finally:
        router.send_signal(signal.SIGTERM)
        assert router.wait(timeout=30) == 0


def _record(tmp_path: Path, name: str, *scenario: str) -> dict[str, str]:
    out, ready = tmp_path / f"{name}.mcap", tmp_path / f"{name}.ready.json"
    recorder = subprocess.Popen(FLEET + ["recorder", *scenario, "--out", str(out),
                                         "--listen", "tcp/127.0.0.1:0", "--ready-file",
                                         str(ready)],
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        _until(ready.exists, "the recorder's session")
    finally:
        recorder.send_signal(signal.SIGTERM)
        _, err = recorder.communicate(timeout=30)
    assert recorder.returncode == 0, err[-2000:]
    return read_metadata(out)["run"]


@pytest.mark.slow
def test_a_standalone_recorder_names_the_scenario_in_its_log(tmp_path):
    run = _record(tmp_path, "with", str(DEFAULT))
    assert run["scenario"] == "default-fleet" and run["seed"] == "11"
    assert run["scenario_file"] == str(DEFAULT)
    assert json.loads(run["vehicles"]) == ["asv1", "auv1", "auv2"]
    assert json.loads(run["drag_constants"]) == {"asv1": 1.0, "auv1": 1.0, "auv2": 1.0}
    # without a scenario the recorder does not know it, and does not pretend to
    assert "scenario" not in _record(tmp_path, "without")
