"""`fleet run` launches every time: no port is chosen in advance, and a component that cannot
start is started again or reported as a launch error, never as a mission result.

The old launcher chose each component's port with ``free_port()`` (bind port 0, close, pass the
number on) and the component bound it a second or more later: meanwhile the kernel could hand
that port to any outgoing connection. In a private network namespace with 200 ephemeral ports
(the back-to-back runs' own connections and TIME_WAITs filling them), 7 and 8 runs in 20 (two
batches) failed within 4.4 s with "Address already in use" ("NOT ALL MET (recorder exited with
code 1)"); on the host's own network the same batch of 20 passed, the failure being by chance.
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from fleet.launcher import LAUNCH_ATTEMPTS, Launcher, LaunchError
from fleet.scenario.reader import load_scenario

DATA = Path(__file__).parents[1] / "data"
QUICK = DATA / "quick-fleet.toml"           # two AUVs, a tiny planner: a run takes seconds
FLEET = [sys.executable, "-m", "fleet"]
PORT_RANGE = "40000 40199"                  # the namespace's ephemeral ports (Linux: 28232)

DRIVER = r"""
import json, subprocess, sys, time
scenario, out, runs = sys.argv[1], sys.argv[2], int(sys.argv[3])
for i in range(runs):
    started = time.monotonic()
    p = subprocess.run([sys.executable, "-m", "fleet", "run", scenario, "--out",
                        f"{out}/run{i:02d}", "--json"], capture_output=True, text=True,
                       timeout=300)
    try:
        summary = json.loads(p.stdout)
    except ValueError:
        summary = None
    print(json.dumps({"run": i, "code": p.returncode, "seconds": time.monotonic() - started,
                      "stderr": p.stderr.strip()[-400:], "summary": summary}), flush=True)
"""


def _private_network() -> list[str]:
    """A command prefix that runs in a new network namespace (its own loopback and port space)
    with only 200 ephemeral ports, when unprivileged namespaces are allowed; else []."""
    if not (shutil.which("unshare") and shutil.which("ip")):
        return []
    setup = (f"ip link set lo up && echo '{PORT_RANGE}' > /proc/sys/net/ipv4/ip_local_port_range"
             ' && exec "$0" "$@"')
    prefix = ["unshare", "-rn", "sh", "-c", setup]
    probe = subprocess.run(prefix + ["cat", "/proc/sys/net/ipv4/ip_local_port_range"],
                           capture_output=True, text=True, timeout=30)
    return prefix if probe.returncode == 0 and probe.stdout.split() == PORT_RANGE.split() else []


def _descendants_of(out: Path) -> list[int]:
    """Pids of processes whose command line names ``out`` (a run's components)."""
    pids = []
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit() or int(proc.name) == os.getpid():
            continue
        try:
            cmdline = (proc / "cmdline").read_bytes().decode(errors="replace")
        except OSError:
            continue
        if str(out) in cmdline:
            pids.append(int(proc.name))
    return pids


@pytest.mark.slow
def test_twenty_back_to_back_runs_launch_every_time(tmp_path):
    prefix = _private_network()
    proc = subprocess.run(prefix + [sys.executable, "-c", DRIVER, str(QUICK), str(tmp_path), "20"],
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-2000:]
    runs = [json.loads(line) for line in proc.stdout.splitlines()]
    assert len(runs) == 20
    failed = [r for r in runs if r["code"] != 0 or r["summary"] is None
              or not r["summary"]["all_met"]]
    where = "a 200-port private network" if prefix else "the host network"
    detail = [(r["run"], r["code"], r["summary"] and r["summary"]["stop_reason"], r["stderr"])
              for r in failed]
    assert not failed, f"{len(failed)} of 20 runs failed in {where}: {detail}"
    for r in runs:
        s = r["summary"]
        assert s["stop_reason"] == "all vehicles met"
        bad = {name: c for name, c in s["components"].items() if c["exit_code"] != 0}
        assert not bad, (r["run"], bad, {name: _log_tail(tmp_path / f"run{r['run']:02d}", c)
                                        for name, c in bad.items()})
        assert not any("pids" in c for c in s["components"].values())   # nothing restarted
    print(f"20 runs in {where}: {sum(r['seconds'] for r in runs):.0f} s, "
          f"longest {max(r['seconds'] for r in runs):.1f} s")


def _log_tail(run: Path, component: dict) -> str:
    """The last lines of a component's log, to say why it exited as it did."""
    try:
        return (run / component["log"]).read_text(errors="replace")[-1500:]
    except (KeyError, OSError) as e:
        return f"(no log: {e})"


def test_what_a_component_would_refuse_is_refused_before_anything_starts(tmp_path):
    # The coordinator refuses a graph planner (it plans with a population optimiser). `fleet
    # run` asks each component's settings before launching: exit 2, one line, nothing started,
    # and an older run's summary left as it was (no --force).
    scenario = tmp_path / "graph-planner.toml"
    text = QUICK.read_text().replace('scheme = "optimized-mass-centre"',
                                     'scheme = "fixed"\npoint = [1000.0, 1000.0]')
    text = text.replace('algorithm = "qpso"', 'algorithm = "grid8"')
    scenario.write_text("\n".join(line for line in text.splitlines() if not line.startswith(
        ("population", "iterations", "control_points", "samples"))))
    out = tmp_path / "run"
    out.mkdir()
    (out / "summary.json").write_text('{"all_met": true}')       # an older run's
    proc = subprocess.run(FLEET + ["run", str(scenario), "--out", str(out), "--force"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "population optimiser (qpso, pso or ga)" in lines[0], lines
    assert proc.stdout == ""                                     # no mission result printed
    assert sorted(p.name for p in out.iterdir()) == ["summary.json"]   # nothing started
    assert _descendants_of(out) == []


def _held_port() -> socket.socket:
    """A loopback port bound and listening, so that a second listener there fails."""
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    s.listen()
    return s


def _failing_first(child, held: int, marker: Path, times: int) -> None:
    """Make the child's first ``times`` starts also listen on a port that is taken (a real
    "Address already in use" from Zenoh), as the old launcher's chosen ports sometimes were."""
    script = ('n=$(cat "$MARK" 2>/dev/null || echo 0); echo $((n + 1)) > "$MARK"; '
              f'if [ "$n" -lt {times} ]; then exec "$@" --listen tcp/127.0.0.1:{held}; fi; '
              'exec "$@"')
    child.argv[:] = ["env", f"MARK={marker}", "sh", "-c", script, "sh", *child.argv]


def _launcher(out: Path, fail: str, held: int, times: int) -> Launcher:
    launcher = Launcher(load_scenario(QUICK), QUICK, out, wall_limit=120.0)
    plan = launcher.plan_children

    def planned() -> None:
        plan()
        child = next(c for c in launcher.children if c.name == fail)
        _failing_first(child, held, out / f"{fail}.starts", times)
    launcher.plan_children = planned
    return launcher


@pytest.mark.slow
def test_a_start_that_fails_is_retried_and_the_run_goes_on(tmp_path):
    held = _held_port()
    try:
        launcher = _launcher(tmp_path, "recorder", held.getsockname()[1], times=1)
        summary = launcher.run()
    finally:
        held.close()
    assert summary["all_met"] and summary["stop_reason"] == "all vehicles met"
    assert (tmp_path / "recorder.starts").read_text().strip() == "2"
    started = json.loads((tmp_path / "metadata.json").read_text())["components_started"]
    assert started["recorder"]["launch_attempts"] == 2
    assert {name: c["launch_attempts"] for name, c in started.items() if name != "recorder"} \
        == {"sim": 1, "coordinator": 1, "auv1": 1, "auv2": 1}
    recorder = summary["components"]["recorder"]
    assert recorder["exit_code"] == 0 and "pids" not in recorder   # a retry is not a restart
    assert "killed_by_drill" not in recorder
    log = (tmp_path / "logs" / "recorder.log").read_text()
    assert "is in use (another component or router listens there?)" in log   # the first start
    assert (tmp_path / "run.mcap").stat().st_size > 0


@pytest.mark.slow
def test_a_hub_that_never_starts_is_a_launch_error_after_its_retries(tmp_path):
    held = _held_port()
    try:
        launcher = _launcher(tmp_path, "sim", held.getsockname()[1], times=LAUNCH_ATTEMPTS)
        with pytest.raises(LaunchError, match=r"^sim could not start: fleet sim: --listen "
                           r"tcp/127\.0\.0\.1:\d+: port \d+ is in use"):
            launcher.run()
    finally:
        held.close()
    assert (tmp_path / "sim.starts").read_text().strip() == str(LAUNCH_ATTEMPTS)
    assert not (tmp_path / "summary.json").exists()
    assert [c.process for c in launcher.children if c.name != "sim"] == [None] * 4  # never begun
    assert _descendants_of(tmp_path) == []
