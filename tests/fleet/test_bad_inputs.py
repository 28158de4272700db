"""Every bad input a new user was seen to try (issue 14, section 2), and its kin: exit 2 with one
line naming what was wrong, before any work, and nothing written or lost (docs/cli.md).

Each case runs the CLI's ``main`` in process (capsys) unless the process boundary is the point
(a closed pipe). With ``FLEET_BAD_INPUT_TABLE=FILE`` every case appends its test id, exit code
and stderr line to FILE as JSON lines (the table of the issue's closing note).
"""

from __future__ import annotations

import asyncio
import errno
import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from scenario_texts import crossing

from benchmarks.logs import write_day_log
from fleet.cli import main
from fleet.scenario import budget
from ground.mavlink_bridge import MavlinkBridge
from ground.replay import Replayer, replayable
from protocols.mcap_log import LogWriter, log_files, read_log, read_metadata
from protocols.messages import MessageRejected, decode

ROOT = Path(__file__).resolve().parents[2]
MINI = ROOT / "tests" / "data" / "mini-fleet.toml"
FLEET = [sys.executable, "-m", "fleet"]

# A tiny single-AUV scenario: a 30 x 30 field of four vortices, one obstacle, a small swarm.
TINY = crossing("tiny", ((2500.0, 2400.0, 250.0),), population=20, iterations=3, samples=100)


def _record(code: int, line: str) -> None:
    table = os.environ.get("FLEET_BAD_INPUT_TABLE")
    if table:
        case = os.environ.get("PYTEST_CURRENT_TEST", "?").split(" ")[0]
        with open(table, "a") as f:
            f.write(json.dumps({"case": case, "code": code, "message": line}) + "\n")


def bad(capsys, *argv: str | Path, code: int = 2) -> str:
    """Run ``fleet ARGV`` in process: exit ``code``, nothing on stdout, one line on stderr
    (returned)."""
    got = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert got == code and out == "" and len(lines) == 1, (got, out, err)
    _record(got, lines[0])
    return lines[0]


def tree(root: Path) -> dict[str, tuple[int, int]]:
    """Every file under ``root``: size and modification time (to show nothing changed)."""
    return {str(p.relative_to(root)): (p.stat().st_size, p.stat().st_mtime_ns)
            for p in sorted(root.rglob("*")) if p.is_file()}


def scenario(tmp_path: Path, text: str = TINY, name: str = "s.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def limit_text() -> str:
    phys = budget.physical_memory()
    return (f"the limit is {0.5 * phys / 2 ** 30:,.1f} GiB (half of this machine's "
            f"{phys / 2 ** 30:,.1f} GiB)")


def test_the_memory_limit_is_the_machines_or_its_containers(tmp_path, monkeypatch):
    phys = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    monkeypatch.setattr(budget, "CGROUP_LIMITS", (str(tmp_path / "none"),))
    assert budget.physical_memory() == phys and budget.memory_limit() == 0.5 * phys
    cgroup = tmp_path / "memory.max"
    for text, expected in (("max\n", phys), ("9223372036854771712\n", phys),
                           (f"{2 ** 31}\n", 2 ** 31)):
        cgroup.write_text(text)
        monkeypatch.setattr(budget, "CGROUP_LIMITS", (str(cgroup),))
        assert budget.physical_memory() == min(phys, expected)


# --------------------------------------------------------------------------- scenario files

def test_undecodable_scenario_bytes(tmp_path, capsys):
    path = tmp_path / "latin1.toml"
    path.write_bytes(TINY.replace('"tiny"', '"t\xe9st"').encode("latin-1"))
    at = path.read_bytes().index(b"\xe9")
    assert bad(capsys, "plan", path) == (f"fleet plan: {path}: not a UTF-8 text file (byte 0xe9 "
                                         f"at offset {at}); a scenario is TOML text")


@pytest.mark.parametrize(("old", "new", "key", "shown", "meant"), [
    ("speed = 1.5", "Speed = 1.5", "vehicles[0].Speed", "1.5", "speed"),        # required key
    ("population = 20", "Population = 20", "planner.Population", "20", "population"),  # default
    ("size = [5000.0, 5000.0]", "SIZE = [5000.0, 5000.0]", "ocean.SIZE",        # has() key
     "[5000.0, 5000.0]", "size"),
    ("[ocean]", "[Ocean]", "Ocean", "{...}", "ocean"),                           # a table
    ("sigma = 250.0", "sigma = 250.0\nsigma-growth = 0.1", "obstacles[0].sigma-growth", "0.1",
     "sigma_growth"),
    ("population = 20", "populaton = 20", "planner.populaton", "20", "population"),   # near miss
    ("vortices = 4", "vortexes = 4", "ocean.vortexes", "4", "vortices"),
])
def test_unknown_key_names_the_key_meant(tmp_path, capsys, old, new, key, shown, meant):
    path = scenario(tmp_path, TINY.replace(old, new))
    before = tree(tmp_path)
    assert bad(capsys, "field", path, "--out", tmp_path / "f.npz") == (
        f"fleet field: {path}: unknown key {key!r} = {shown} (did you mean {meant!r}?)")
    assert tree(tmp_path) == before


# --------------------------------------------------------------------------- sizes

@pytest.mark.parametrize(("command", "old", "new", "message"), [
    ("field", "grid = [30, 30]", "grid = [100000, 100000]",
     "the current field would need about 1.4 TiB of memory (ocean.grid = 100,000 x 100,000, "
     "1 snapshot (ocean.horizon / time_step), 4 vortices); {limit}"),
    ("plan", "grid = [30, 30]\nvortices = 4", "grid = [200, 200]\nvortices = 20000000",
     "the current field would take about 5.7 h (ocean.grid = 200 x 200, 1 snapshot "
     "(ocean.horizon / time_step), 20,000,000 vortices); the budget is 1.0 h (FLEET_TIME_BUDGET)"),
    ("field", "vortices = 4", "vortices = 4\ncentre_drift = 0.01\nhorizon = 1e9\ntime_step = 1.0",
     "the current field would need about 124.6 TiB of memory (ocean.grid = 30 x 30, "
     "1,000,000,001 snapshots (ocean.horizon / time_step), 4 vortices); {limit}"),
    ("plan", "population = 20", "population = 1000000000",
     "one plan would need about 953.7 GiB of memory (planner.population = 1,000,000,000 x "
     "(iterations = 3 + 1) x samples = 100 x 1 vehicle); {limit}"),
    ("plan", "iterations = 3", "iterations = 100000000",
     "one plan would take about 1.4 h (planner.population = 20 x (iterations = 100,000,000 + 1) "
     "x samples = 100 x 1 vehicle); the budget is 1.0 h (FLEET_TIME_BUDGET)"),
    ("plan", "samples = 100", 'samples = 100\nalgorithm = "rrtstar"\nrrt_iterations = 1000000',
     "one plan would take about 7.0 h (planner.rrt_iterations = 1,000,000 x 1 vehicle); the "
     "budget is 1.0 h (FLEET_TIME_BUDGET)"),
])
def test_a_size_beyond_the_machine_is_refused_with_the_estimate(tmp_path, capsys, command, old,
                                                                new, message):
    text = TINY.replace(old, new)
    assert text != TINY
    path = scenario(tmp_path, text)
    before = tree(tmp_path)
    args = ["--out", tmp_path / "f.npz"] if command == "field" else []
    started = time.monotonic()
    line = bad(capsys, command, path, *args)
    assert time.monotonic() - started < 10.0          # refused at once, nothing allocated
    assert line == f"fleet {command}: {path}: " + message.format(limit=limit_text())
    assert tree(tmp_path) == before


def test_the_time_budget_is_the_documented_variable(tmp_path, capsys, monkeypatch):
    text = TINY.replace("samples = 100", 'samples = 100\nalgorithm = "grid32"').replace(
        "grid = [30, 30]", "grid = [1000, 1000]")
    path = scenario(tmp_path, text)
    monkeypatch.setenv("FLEET_TIME_BUDGET", "600")
    assert bad(capsys, "plan", path) == (
        f"fleet plan: {path}: one plan would take about 17 min (a search grid of 16,000,000 nodes "
        "(ocean.grid x 4 per axis) x 32 headings x 1 vehicle); the budget is 10 min "
        "(FLEET_TIME_BUDGET)")
    monkeypatch.setenv("FLEET_TIME_BUDGET", "soon")
    assert bad(capsys, "plan", path) == ("fleet plan: FLEET_TIME_BUDGET='soon': expected seconds "
                                         "> 0")


def test_every_shipped_scenario_is_far_inside_the_limits():
    from fleet.scenario.reader import load_scenario
    files = sorted((ROOT / "scenarios").rglob("*.toml")) + sorted((ROOT / "tests/data").glob(
        "*.toml"))
    assert len(files) > 30
    for f in files:
        s = load_scenario(f)
        costs = [budget.plan_cost(s), budget.plan_cost(s, joint=True)]
        field = budget.field_cost(s)
        costs += [field] if field is not None else []
        assert max(c.seconds for c in costs) < budget.TIME_BUDGET_S / 10, f
        assert max(c.bytes for c in costs) < 1 << 30, f


def test_run_counts_the_field_once_per_process_that_holds_it(tmp_path, capsys):
    n = int((0.75 * budget.memory_limit() / (19 * 8)) ** 0.5)    # 3/4 of the limit per copy
    path = scenario(tmp_path, MINI.read_text().replace("grid = [33, 33]", f"grid = [{n}, {n}]"))
    line = bad(capsys, "run", path, "--out", tmp_path / "run")
    each, total = 19 * 8 * n * n, 2 * 19 * 8 * n * n
    assert line.startswith(f"fleet run: {path}: the current field would need about "
                           f"{budget._bytes(total)} of memory ({budget._bytes(each)} in each "
                           f"of the 2 processes that hold it; ocean.grid = {n:,} x {n:,}, ")
    assert line.endswith(limit_text())
    assert not (tmp_path / "run").exists()


def test_montecarlo_overrides_are_sized_too(tmp_path, capsys):
    path = scenario(tmp_path)
    before = tree(tmp_path)
    line = bad(capsys, "montecarlo", path, "--runs", "2", "--population", "1000000000",
               "--out", tmp_path / "mc")
    assert line.startswith(f"fleet montecarlo: {path}: one plan would need about 953.7 GiB")
    assert bad(capsys, "montecarlo", path, "--runs", "2", "--vehicles", "1000000000") == (
        "fleet montecarlo: --vehicles 1,000,000,000: at most 10,000")
    assert tree(tmp_path) == before


# --------------------------------------------------------------------------- output paths

def _targets(tmp_path: Path):
    """(command line with OUT for the output, what OUT is) for every command that writes."""
    s = scenario(tmp_path)
    log = tmp_path / "logs" / "run.mcap"
    log.parent.mkdir()
    write_day_log(log, hours=0.05)
    return [
        (["field", s, "--out", "OUT"], "file"),
        (["plan", s, "--plot", "OUT"], "picture"),
        (["analyze", log, "--plot", "OUT"], "picture"),
        (["recorder", "--out", "OUT"], "file"),
        (["log", "recover", log, "--out", "OUT"], "file"),
        (["run", MINI, "--out", "OUT"], "dir"),
        (["montecarlo", s, "--runs", "1", "--out", "OUT"], "dir"),
        (["security", "init", MINI, "--out", "OUT"], "dir"),
        (["reproduce", "--runs", "1", "--out", "OUT"], "file"),
    ]


def _flag(argv: list) -> str:
    return argv[argv.index("OUT") - 1]


def _with(argv: list, out) -> list:
    return [out if a == "OUT" else a for a in argv]


def test_output_paths_are_checked_before_any_work(tmp_path, capsys):
    targets = _targets(tmp_path)
    a_file = tmp_path / "a-file.txt"
    a_file.write_text("keep me\n")
    a_dir = tmp_path / "a-dir"
    a_dir.mkdir()
    before = tree(tmp_path)
    for argv, kind in targets:
        flag, command = _flag(argv), argv[0]
        name = {"file": "x.npz" if argv[0] == "field" else "x.mcap", "picture": "x.png",
                "dir": "x"}[kind]
        if argv[0] == "reproduce":
            name = "x.md"
        missing = Path("/nonexistent") / name
        assert bad(capsys, *_with(argv, missing)) == (
            f"fleet {command}: {flag} {missing}: the directory /nonexistent does not exist "
            "(create it first)")
        sysfs = Path("/sys") / name
        assert bad(capsys, *_with(argv, sysfs)) == (
            f"fleet {command}: {flag} {sysfs}: cannot write in /sys (Permission denied)")
        if kind == "dir":
            assert bad(capsys, *_with(argv, a_file)) == (
                f"fleet {command}: {flag} {a_file}: is a file; expected a directory")
            under = a_file / "x"
            assert bad(capsys, *_with(argv, under)) == (
                f"fleet {command}: {flag} {under}: {a_file} is not a directory")
        else:
            assert bad(capsys, *_with(argv, a_dir)) == (
                f"fleet {command}: {flag} {a_dir}: is a directory; expected a file")
        if kind == "picture":
            for wrong, shown in (("x.jpx", "unknown picture type '.jpx'"), ("x", "no extension")):
                line = bad(capsys, *_with(argv, tmp_path / wrong))
                assert line.startswith(f"fleet {command}: {flag} {tmp_path / wrong}: {shown}; "
                                       "matplotlib writes ")
                assert ", pdf, pgf, png, " in line
    assert bad(capsys, "field", targets[0][0][1], "--out", tmp_path / "f.png") == (
        f"fleet field: --out {tmp_path / 'f.png'}: expected a file ending in .npz")
    assert tree(tmp_path) == before                 # nothing written, nothing lost
    assert not Path("/nonexistent").exists()


def test_run_default_out_is_made_only_where_it_can_be(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir("/sys")         # its out/run-NAME would be made here: refused first
    assert bad(capsys, "run", MINI) == ("fleet run: --out out/run-mini-fleet: cannot write in . "
                                        "(Permission denied)")


def test_results_are_printed_before_a_plot_that_fails(tmp_path, capsys, monkeypatch):
    import fleet.plot
    import fleet.run_plot

    def full(*_):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    monkeypatch.setattr(fleet.plot, "plot_fleet", full)
    monkeypatch.setattr(fleet.run_plot, "plot_runs", full)
    path = scenario(tmp_path)
    picture = tmp_path / "p.png"
    assert main(["plan", str(path), "--json", "--plot", str(picture)]) == 1
    out, err = capsys.readouterr()
    assert json.loads(out)["feasible"] is True                   # the plan is not lost
    assert err.strip() == f"fleet plan: cannot write the plot {picture} (No space left on device)"
    log = tmp_path / "run.mcap"
    write_day_log(log, hours=0.05)
    assert main(["analyze", str(log), "--plot", str(picture)]) == 1
    out, err = capsys.readouterr()
    assert "scenario synthetic-day" in out and out.count("\n") > 3
    assert err.strip() == (f"fleet analyze: cannot write the plot {picture} (No space left on "
                           "device)")


def test_log_recover_never_writes_over_its_input(tmp_path, capsys):
    log = tmp_path / "run.mcap"
    write_day_log(log, hours=0.05)
    part = tmp_path / "run-0001.mcap"
    part.write_bytes(log.read_bytes())        # a lone later file of a set, recovered on its own
    before = tree(tmp_path)
    assert bad(capsys, "log", "recover", part, "--out", log) == (
        f"fleet log: {part.resolve()}: would be overwritten by the recovered log; write it "
        "elsewhere")
    assert tree(tmp_path) == before


# --------------------------------------------------------------------------- existing outputs

def _earlier_run(out: Path) -> None:
    out.mkdir()
    for name in ("summary.json", "metadata.json", "run.mcap", "run-0001.mcap",
                 "run-recovered.mcap"):
        (out / name).write_text("earlier\n")
    (out / "logs").mkdir()
    (out / "logs" / "sim.log").write_text("earlier\n")
    (out / "notes.txt").write_text("mine\n")


def test_run_into_an_earlier_run_is_refused_without_force(tmp_path, capsys):
    out = tmp_path / "run"
    _earlier_run(out)
    before = tree(tmp_path)
    assert bad(capsys, "run", MINI, "--out", out) == (
        f"fleet run: --out {out}: holds an earlier run (logs, metadata.json, run-0001.mcap, "
        "run-recovered.mcap, ...); --force replaces it, or choose another --out")
    assert tree(tmp_path) == before


def test_run_force_clears_the_earlier_runs_files_and_only_those(tmp_path, capsys, monkeypatch):
    from fleet.launcher import Launcher, LaunchError
    out = tmp_path / "run"
    _earlier_run(out)
    seen = {}

    def launch(self):       # the state of DIR when the launch begins, then stop there
        seen["names"] = sorted(p.name for p in self.out.iterdir())
        raise LaunchError("stopped by the test")
    monkeypatch.setattr(Launcher, "run", launch)
    assert main(["run", str(MINI), "--out", str(out), "--force"]) == 1
    assert seen["names"] == ["notes.txt"]
    assert (out / "notes.txt").read_text() == "mine\n"
    assert capsys.readouterr().err.strip() == "fleet run: launch failed: stopped by the test"


def test_security_init_into_existing_credentials_needs_force(tmp_path, capsys):
    out = tmp_path / "sec"
    assert main(["security", "init", str(MINI), "--out", str(out)]) == 0
    capsys.readouterr()
    from fleet.scenario.reader import load_scenario
    from fleet.security import identities
    configs = len(identities(load_scenario(MINI))) + 1          # each identity's, the router's
    assert len(list(out.glob("*.json5"))) == configs
    (out / "old-vehicle.json5").write_text("{}")        # an identity no longer in the fleet
    before = tree(tmp_path)
    passwords = (out / "credentials.txt").read_text()
    assert bad(capsys, "security", "init", MINI, "--out", out) == (
        f"fleet security: --out {out}: holds credentials already (credentials.txt, "
        f"{configs + 1} .json5 configurations); --force replaces them (every password changes)")
    assert tree(tmp_path) == before
    assert main(["security", "init", str(MINI), "--out", str(out), "--force"]) == 0
    assert (out / "credentials.txt").read_text() != passwords
    assert not (out / "old-vehicle.json5").exists()
    assert len(list(out.glob("*.json5"))) == configs


# --------------------------------------------------------------------------- logs of other tools

def _foreign_log(path: Path) -> None:
    w = LogWriter(path)
    for k in range(10):
        w.write_raw("/camera//image#1", "json", b'{"a": 1}', 10 ** 9 * k, 10 ** 9 * k)
    w.finish()


def _garbage_log(path: Path) -> None:
    w = LogWriter(path)
    w.metadata("run", {"scenario": "x", "seed": "0"})
    for k in range(7):
        w.write("fleet/auv1/state", b"\x93not an envelope", 10 ** 9 * k)
    w.finish()


@pytest.mark.parametrize("command", ["analyze", "replay"])
def test_a_log_of_another_tool_is_not_a_fleet_log(tmp_path, capsys, command):
    log = tmp_path / "camera.mcap"
    _foreign_log(log)
    assert bad(capsys, command, log) == (f"fleet {command}: {log}: not a fleet log: no fleet/ "
                                         "channels (its 1 channel: /camera//image#1)")


@pytest.mark.parametrize("command", ["analyze", "replay"])
def test_a_log_whose_fleet_payloads_are_all_invalid_says_so(tmp_path, capsys, command):
    log = tmp_path / "garbage.mcap"
    _garbage_log(log)
    with pytest.raises(MessageRejected) as why:
        decode(b"\x93not an envelope")
    assert bad(capsys, command, log) == (
        f"fleet {command}: {log}: none of its 7 fleet messages is valid (the first, "
        f"fleet/auv1/state: {why.value.reason}); nothing to {command}")


@pytest.mark.parametrize("command", [["analyze"], ["replay"], ["log", "recover"]])
def test_a_file_that_is_not_mcap_is_named_so(tmp_path, capsys, command):
    text, empty = tmp_path / "notes.txt", tmp_path / "empty.mcap"
    text.write_text("hello\n")
    empty.write_bytes(b"")
    before = tree(tmp_path)
    out = ["--out", tmp_path / "fixed.mcap"] if command[0] == "log" else []
    assert bad(capsys, *command, text, *out) == (
        f"fleet {command[0]}: {text}: not an MCAP log (it does not begin with MCAP's magic "
        "bytes)")
    assert bad(capsys, *command, empty, *out) == (
        f"fleet {command[0]}: {empty}: an empty file, not an MCAP log")
    assert tree(tmp_path) == before            # log recover wrote no empty "recovered" log


class _Bus:
    def __init__(self) -> None:
        self.published: list[str] = []

    def watch_tokens(self, key, callback):
        return self

    def declare_token(self, key):
        return self

    def publish(self, key, payload):
        zenoh_key_expr_check(key)
        self.published.append(key)

    def close(self) -> None:
        pass


def zenoh_key_expr_check(key: str) -> None:
    import zenoh
    zenoh.KeyExpr(key)       # raises on an invalid key expression, as a put would


def test_replay_skips_foreign_keys_instead_of_publishing_them(tmp_path, caplog):
    fleet_log = tmp_path / "fleet.mcap"
    write_day_log(fleet_log, hours=0.05)
    mixed = tmp_path / "mixed.mcap"
    w = LogWriter(mixed)
    w.metadata("run", read_metadata(fleet_log)["run"])
    messages = list(read_log(fleet_log))
    for k, m in enumerate(messages):
        w.write(m.key, m.payload, m.log_time_ns)
        if k % 50 == 0:       # another tool's traffic, recorded from the same bus
            w.write_raw("/camera//image#1", "json", b"{}", m.log_time_ns, m.log_time_ns)
            w.write_raw("rt/cmd_vel", "cdr", b"\0", m.log_time_ns, m.log_time_ns)
    w.finish()
    foreign = 2 * len(range(0, len(messages), 50))
    expected = [m.key for m in messages if not m.key.startswith("foxglove/")]
    bus = _Bus()
    result = asyncio.run(Replayer(bus, log_files(mixed), speed=1e6, settle=0.0).run(
        asyncio.Event()))
    assert bus.published == expected
    assert result["skipped"] == foreign and result["messages"] == result["of"] == len(expected)
    assert (f"skipping {foreign} messages on 2 channels that are not fleet keys "
            "('/camera//image#1', 'rt/cmd_vel')") in caplog.text
    assert [replayable(k) for k in ("fleet/auv1/state", "sim/clock", "a//b", "fleet/*/plan",
                                    "fleet/x?y", "foxglove/auv1/plan")] == [
        True, True, False, False, False, False]


# --------------------------------------------------------------------------- faults and limits

@pytest.mark.parametrize(("flags", "message"), [
    (["--time-limit", "-5"], "--time-limit -5: expected seconds > 0"),
    (["--time-limit", "0"], "--time-limit 0: expected seconds > 0"),
    (["--wall-limit", "0"], "--wall-limit 0: expected seconds > 0"),
    (["--wall-limit", "nan"], "--wall-limit nan: expected seconds > 0"),
    (["--restart-after", "inf"], "--restart-after inf: expected seconds (negative: never)"),
    (["--fault", "kill:auv1@30000"], "--fault 'kill:auv1@30000': due at 30,000 s, but the run "
     "ends at the sim time limit of 20,000 s ([run] time_limit)"),
    (["--fault", "kill:auv1@5000", "--time-limit", "3000"], "--fault 'kill:auv1@5000': due at "
     "5,000 s, but the run ends at the sim time limit of 3,000 s (--time-limit)"),
    (["--coordinator-on", "nobody"], "--coordinator-on nobody: no such vehicle (vehicles: asv1, "
     "auv1, auv2)"),
    (["--mavlink-udp", "gcs.invalid:14550"], "--mavlink-udp 'gcs.invalid:14550': cannot resolve "
     "'gcs.invalid' to an IPv4 address ("),
])
def test_bad_run_flags_exit_2_before_launch(tmp_path, capsys, flags, message):
    out = tmp_path / "run"
    line = bad(capsys, "run", MINI, "--out", out, *flags)
    assert line == f"fleet run: {message}" or (message.endswith("(")   # the resolver's words
                                               and line.startswith(f"fleet run: {message}"))
    assert not out.exists()


def test_a_fault_after_the_default_time_limit(tmp_path, capsys):
    path = scenario(tmp_path, MINI.read_text().replace("time_limit = 20000.0\n", ""))
    line = bad(capsys, "run", path, "--out", tmp_path / "run", "--fault", "kill:auv1@99999")
    limit = 3 * 8000 * 2 ** 0.5 / 1.5      # 3 x the 8 km square's diagonal at 1.5 m/s
    assert line == (f"fleet run: --fault 'kill:auv1@99999': due at 99,999 s, but the run ends "
                    f"at the sim time limit of {limit:,.0f} s (the default: 3 x the slowest "
                    "vehicle's run across the area)")


def test_sim_time_limit_and_security_coordinator_on(tmp_path, capsys):
    assert bad(capsys, "sim", MINI, "--time-limit", "-1") == (
        "fleet sim: --time-limit -1: expected seconds > 0")
    out = tmp_path / "sec"
    assert bad(capsys, "security", "init", MINI, "--out", out, "--coordinator-on", "nobody") == (
        "fleet security: --coordinator-on nobody: no such vehicle (vehicles: asv1, auv1, auv2)")
    assert not out.exists()


# --------------------------------------------------------------------------- places in run

@pytest.mark.parametrize(("old", "new", "message"), [
    ("start = [1000.0, 1500.0]", "start = [4500.0, 3600.0]",
     "vehicles[1].start = [4500.0, 3600.0]: expected a start clear of obstacles and land for auv1 "
     "(point [4500.0, 3600.0] is inside obstacle 0's keep-out radius 500 m at t = 0 s)"),
    ('scheme = "optimized-mass-centre"', 'scheme = "fixed"\npoint = [4400.0, 3500.0]',
     "rendezvous.point = [4400.0, 3500.0]: expected a rendezvous point clear of obstacles and "
     "land (point [4400.0, 3500.0] is inside obstacle 0's keep-out radius 500 m at t = 0 s)"),
    ("start = [1000.0, 1500.0]", "start = [9000.0, 1500.0]",
     "vehicles[1].start = [9000.0, 1500.0]: expected a point inside the operating area "
     "[0.0, 0.0] .. [8000.0, 8000.0]"),
    ('scheme = "optimized-mass-centre"\n\n[planner]\nalgorithm = "qpso"',
     'scheme = "centroid"\n\n[planner]\nalgorithm = "astar"', None),   # plan takes it, run not
])
def test_run_checks_the_places_and_the_planner_before_launching(tmp_path, capsys, old, new,
                                                                message):
    assert old in MINI.read_text()
    path = scenario(tmp_path, MINI.read_text().replace(old, new))
    out = tmp_path / "run"
    started = time.monotonic()
    line = bad(capsys, "run", path, "--out", out)
    assert time.monotonic() - started < 10.0             # was a 27 s run, NOT ALL MET
    if message is None:
        message = ("planner.algorithm = 'astar': the coordinator plans rendezvous with a "
                   "population optimiser (qpso, pso or ga)")
    assert line == f"fleet run: {path}: {message}"
    assert not out.exists()


def test_plan_checks_a_fleets_fixed_point_as_run_does(tmp_path, capsys):
    path = scenario(tmp_path, MINI.read_text().replace(
        'scheme = "optimized-mass-centre"', 'scheme = "fixed"\npoint = [4400.0, 3500.0]'))
    assert bad(capsys, "plan", path) == (
        f"fleet plan: {path}: rendezvous.point = [4400.0, 3500.0]: expected a rendezvous point "
        "clear of obstacles and land (point [4400.0, 3500.0] is inside obstacle 0's keep-out "
        "radius 500 m at t = 0 s)")


# --------------------------------------------------------------------------- the run's keys

@pytest.mark.parametrize(("old", "new", "message"), [
    ("time_limit = 20000.0", "time_limit = 20000.0\nagent_replan_period = 300.0\n\n"
     "[local_planner]\npopulation = 1",
     "local_planner.population = 1: expected an integer >= 2"),
    ("time_limit = 20000.0", "time_limit = 20000.0\n\n[local_planner]\npopulation = 30",
     "local_planner = '(a table)': expected [run] agent_replan_period > 0 (the agents' local "
     "planner is off; its keys would be ignored)"),
    ('motion = "dynamic"', 'motion = "dynamic"\n\n[vehicles.dynamics]\nmax_turn_rate = 4.0',
     "vehicles[2].dynamics.max_turn_rate = 4.0: expected a number in (0.0, 3.14159"),
    ('motion = "dynamic"', 'motion = "dynamic"\n\n[vehicles.dynamics]\nmass = 30.0',
     "unknown key 'vehicles[2].dynamics.mass' = 30.0 (valid here: "),
    ('scheme = "optimized-mass-centre"', 'scheme = "fixed"\n\n[rendezvous.target]\n'
     "position = [6000.0, 6000.0]\nspeed = 25.0\nheading = 0.0",
     "rendezvous.target.speed = 25.0: expected a number in [0.0, 20.0]"),
    ('scheme = "optimized-mass-centre"', 'scheme = "centroid"\n\n[rendezvous.target]\n'
     "position = [6000.0, 6000.0]\nspeed = 1.0\nheading = 0.0",
     "rendezvous.scheme = 'centroid': expected 'fixed' with a [rendezvous.target] (the point "
     "is where the target will be)"),
    ("sigma_growth = 0.0", "sigma_growth = 0.0\nknown = 0",
     "obstacles[0].known = 0: expected true or false"),
    ("samples = 288", "samples = 288\nkeep_out_sigmas = -1.0",
     "planner.keep_out_sigmas = -1.0: expected a number in (0.0, 10.0]"),
    ("speed = 2.0", "speed = 2.0\ndeparture_window = [0.0, 25000.0]",
     "vehicles[0].departure_window = [0.0, 25000.0]: expected a latest departure before "
     "run.time_limit = 20000 s"),
])
def test_the_run_keys_of_a_scenario_exit_2_with_one_line(tmp_path, capsys, old, new, message):
    """[local_planner], [vehicles.dynamics], [rendezvous.target], [[obstacles]] known,
    [planner] keep_out_sigmas and departure_window, through the command line."""
    text = MINI.read_text()
    assert old in text
    path = scenario(tmp_path, text.replace(old, new, 1))
    before = tree(tmp_path)
    line = bad(capsys, "field", path, "--out", tmp_path / "f.npz")
    assert line.startswith(f"fleet field: {path}: {message}"), line
    assert tree(tmp_path) == before


def test_the_router_runs_in_router_mode_only(capsys):
    with pytest.raises(SystemExit) as info:      # it was taken and ignored: a router anyway
        main(["router", "--mode", "client"])
    assert info.value.code == 2
    assert capsys.readouterr().err.strip().splitlines()[-1] == (
        "fleet router: error: argument --mode: invalid choice: 'client' (choose from 'router')")


ASTAR = ('scheme = "optimized-mass-centre"\n\n[planner]\nalgorithm = "qpso"',
         'scheme = "centroid"\n\n[planner]\nalgorithm = "astar"')


@pytest.mark.parametrize("argv", [["coordinator"], ["agent", "--id", "asv1", "--coordinator"]])
def test_a_component_refuses_its_planner_before_opening_a_session(tmp_path, capsys, monkeypatch,
                                                                  argv):
    import fleet.components

    def no_session(*_):
        raise AssertionError("a session was opened")
    monkeypatch.setattr(fleet.components, "open_session", no_session)
    path = scenario(tmp_path, MINI.read_text().replace(*ASTAR))
    assert bad(capsys, *argv, path) == (
        f"fleet {argv[0]}: {path}: planner.algorithm = 'astar': the coordinator plans "
        "rendezvous with a population optimiser (qpso, pso or ga)")


def test_bench_run_checks_its_scenario_as_fleet_run_does(tmp_path, capsys, monkeypatch):
    from fleet.launcher import Launcher, LaunchError

    def launch(self):
        raise LaunchError("sim could not start: stopped by the test")
    monkeypatch.setattr(Launcher, "run", launch)
    path = scenario(tmp_path, MINI.read_text().replace(*ASTAR))
    assert bad(capsys, "bench", "run", path) == (
        f"fleet bench: {path}: planner.algorithm = 'astar': the coordinator plans rendezvous "
        "with a population optimiser (qpso, pso or ga)")      # was a launch failure, traceback
    assert bad(capsys, "bench", "run", MINI, code=1) == (
        "fleet bench: launch failed: sim could not start: stopped by the test")


# --------------------------------------------------------------------------- addresses

def test_mavlink_udp_is_resolved_at_start(capsys):
    assert bad(capsys, "mavlink", "--udp", "gcs.invalid:14550").startswith(
        "fleet mavlink: --udp 'gcs.invalid:14550': cannot resolve 'gcs.invalid' to an IPv4 "
        "address (")     # then the resolver's words ("Name or service not known")
    assert bad(capsys, "mavlink", "--udp", "14550") == (
        "fleet mavlink: --udp '14550': expected HOST:PORT, e.g. 127.0.0.1:14550")


class _FrameBus:
    def __init__(self) -> None:
        self.handler = None

    def subscribe(self, key, handler):
        self.handler = handler
        return self

    def close(self) -> None:
        pass


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("frames", [0, 20])
def test_mavlink_bridge_warns_when_nobody_sees_its_frames(frames):
    port = _free_udp_port()      # nothing listens there

    async def play() -> dict:
        bus = _FrameBus()
        bridge = MavlinkBridge(bus, ("127.0.0.1", port), peer_check_s=0.5)
        stop = asyncio.Event()
        task = asyncio.create_task(bridge.run(stop))
        await asyncio.sleep(0.05)
        for _ in range(frames):
            bus.handler("fleet/auv1/mavlink", b"\xfd" + bytes(20))
            await asyncio.sleep(0.01)
        await asyncio.sleep(0.8)
        stop.set()
        return await task
    stats = asyncio.run(play())
    if frames:
        assert stats["warnings"] == [
            f"nothing listens on udp 127.0.0.1:{port}: its host answers 'port unreachable' (is "
            f"the ground station up, e.g. MAVProxy --master udpin:127.0.0.1:{port}?)"]
        assert stats["received"] == frames and stats["refused"] >= 1
    else:
        assert stats["warnings"] == ["no MAVLink frame from any vehicle in 0.5 s: is this bridge "
                                     "on the fleet's bus (--connect EP)?"]


def test_mavlink_bridge_is_quiet_when_a_ground_station_listens():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as gcs:
        gcs.bind(("127.0.0.1", 0))
        gcs.settimeout(2.0)

        async def play() -> dict:
            bus = _FrameBus()
            bridge = MavlinkBridge(bus, gcs.getsockname(), peer_check_s=0.3)
            stop = asyncio.Event()
            task = asyncio.create_task(bridge.run(stop))
            await asyncio.sleep(0.05)
            for _ in range(5):
                bus.handler("fleet/auv1/mavlink", b"\xfd" + bytes(20))
            await asyncio.sleep(0.5)
            stop.set()
            return await task
        stats = asyncio.run(play())
        assert gcs.recv(100) == b"\xfd" + bytes(20)
    assert stats["warnings"] == [] and stats["frames"] == {"auv1": 5}


def test_listen_on_a_port_in_use_is_one_line(capsys):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        assert bad(capsys, "router", "--listen", f"tcp/127.0.0.1:{port}", code=1) == (
            f"fleet router: --listen tcp/127.0.0.1:{port}: port {port} is in use (another "
            "component or router listens there?)")
    assert bad(capsys, "router", "--listen", "tcp/nohost.invalid:7447").startswith(
        "fleet router: --listen tcp/nohost.invalid:7447: cannot resolve 'nohost.invalid' (")
    assert bad(capsys, "router", "--listen", "tcp/192.0.2.1:7447") == (
        "fleet router: --listen tcp/192.0.2.1:7447: 192.0.2.1 is not an address of this machine")
    assert bad(capsys, "sim", MINI, "--connect-timeout", "0") == (
        "fleet sim: --connect-timeout 0: expected seconds > 0")


def test_a_zenoh_configuration_that_does_not_parse_is_one_line(tmp_path, capsys):
    conf = tmp_path / "bad.json5"
    conf.write_text("{{{\n")
    line = bad(capsys, "sim", MINI, "--zenoh-config", conf)
    assert line.startswith(f"fleet sim: --zenoh-config {conf}: not a valid Zenoh configuration (")
    assert ".rs:" not in line and "expected identifier or string" in line


def test_a_session_that_cannot_connect_is_one_line_without_rust_paths():
    proc = subprocess.run(FLEET + ["sim", str(MINI), "--connect", "tcp/127.0.0.1:1",
                                   "--connect-timeout", "1"], capture_output=True, text=True,
                          timeout=60)
    lines = proc.stderr.strip().splitlines()   # the process's log goes to stderr too
    assert proc.returncode == 1 and len(lines) == 1, proc.stderr
    _record(proc.returncode, lines[0])
    assert lines[0].startswith("fleet sim: cannot open a Zenoh session (peer, tcp/127.0.0.1:1): ")
    assert ".rs:" not in lines[0] and ".cargo" not in lines[0]


# --------------------------------------------------------------------------- pipes

@pytest.mark.parametrize("argv", [
    ["plan", "--json", "BIG"],
    ["plan", "BIG"],
    ["analyze", "LOG", "--json"],
    ["analyze", "LOG"],
    ["--help"],
    ["run", "--help"],
], ids=lambda a: " ".join(a))
def test_a_closed_pipe_ends_quietly(tmp_path, argv):
    big = scenario(tmp_path, TINY.replace("samples = 100", "samples = 100000"))  # 3 MB of JSON
    log = tmp_path / "run.mcap"
    if "LOG" in argv:
        write_day_log(log, hours=0.05)
    argv = [str(big) if a == "BIG" else str(log) if a == "LOG" else a for a in argv]
    proc = subprocess.Popen(FLEET + argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            cwd=tmp_path)
    proc.stdout.close()       # the reader is gone before the first byte, as `| head -c 0`
    err = proc.stderr.read().decode()
    code = proc.wait(timeout=300)
    assert err == "", err
    _record(code, "(nothing on stderr)")
    assert code in (0, 141)
    if argv[0] in ("plan", "analyze"):
        assert code == 141        # it had something to write, and stopped quietly


@pytest.mark.parametrize(("text", "why"), [
    ("[1, 2]", "expected a JSON object of metadata (key: value), got list"),
    ('"run"', "expected a JSON object of metadata (key: value), got str"),
    ("{not json", "cannot read the metadata JSON (Expecting property name enclosed in double "
                  "quotes: line 1 column 2 (char 1))")])
def test_recorder_metadata_that_is_not_a_json_object_exits_2(tmp_path, capsys, text, why):
    meta = tmp_path / "meta.json"
    meta.write_text(text)
    out = tmp_path / "run.mcap"
    assert bad(capsys, "recorder", "--out", out, "--metadata", meta) == (
        f"fleet recorder: {meta}: {why}")
    assert not out.exists()


def test_replay_puts_back_keys_under_the_fleets_roots_only():
    from protocols import keys
    assert keys.ROOTS == ("fleet", "sim", "ocean")
    assert [replayable(k) for k in ("ocean/currents", "sim/ack/coordinator", "comms/auv1/modem",
                                    "rt/cmd_vel")] == [True, True, False, False]


def _unit_file(tmp_path: Path, unit: str | None) -> Path:
    """A 5 x 5 km NetCDF field of u = 30, v = 10 in ``unit`` (no units attribute when None)."""
    import numpy as np
    import xarray as xr
    attrs = {} if unit is None else {"units": unit}
    x = np.linspace(0.0, 5000.0, 11)
    ds = xr.Dataset({"u": (("y", "x"), np.full((11, 11), 30.0), attrs),
                     "v": (("y", "x"), np.full((11, 11), 10.0), attrs)},
                    coords={"x": ("x", x, {"units": "m"}), "y": ("y", x, {"units": "m"})})
    path = tmp_path / "currents.nc"
    ds.to_netcdf(path)
    return path


def _file_scenario(tmp_path: Path, extra: str = "") -> Path:
    return scenario(tmp_path, TINY.replace(
        "size = [5000.0, 5000.0]\ngrid = [30, 30]\nvortices = 4\npeak_speed = [0.1, 0.3]\n",
        f'file = "currents.nc"\n{extra}'))


@pytest.mark.parametrize(("unit", "shown"), [("banana", "unit 'banana'"),
                                             ("degC", "unit 'degC'"),
                                             (None, "no units")])
def test_a_current_file_with_a_bad_unit_exits_2_naming_the_variable(tmp_path, capsys, unit,
                                                                    shown):
    _unit_file(tmp_path, unit)
    path = _file_scenario(tmp_path)
    line = bad(capsys, "field", path, "--out", tmp_path / "f.npz")
    assert line.startswith(f"fleet field: {tmp_path / 'currents.nc'}: variable 'u' has {shown}")
    assert "[ocean] assume_units.velocity" in line
    assert not (tmp_path / "f.npz").exists()


@pytest.mark.parametrize(("stated", "expected"), [
    ('{ velocity = "banana" }', "ocean.assume_units.velocity = 'banana': expected a UDUNITS unit"),
    ('{ velocity = "m" }', "ocean.assume_units.velocity = 'm': expected a speed"),
    ('{ depth = "m s-1" }', "ocean.assume_units.depth = 'm s-1': expected a length"),
    ('{ speed = "m s-1" }', "unknown key 'ocean.assume_units.speed'")])
def test_bad_assume_units_exit_2_naming_the_key(tmp_path, capsys, stated, expected):
    _unit_file(tmp_path, "banana")
    path = _file_scenario(tmp_path, f"assume_units = {stated}\n")
    assert expected in bad(capsys, "field", path, "--out", tmp_path / "f.npz")


def test_assume_units_needs_a_file(tmp_path, capsys):
    path = scenario(tmp_path, TINY.replace("vortices = 4\n",
                                           'vortices = 4\nassume_units = { velocity = "kt" }\n'))
    assert "ocean.assume_units = {'velocity': 'kt'}: expected no assume_units without " \
        "ocean.file" in bad(capsys, "plan", path)


@pytest.mark.parametrize(("unit", "stated", "factor"), [
    ("cm s-1", "", 0.01), ("knots", "", 1852.0 / 3600.0), ("kt", "", 1852.0 / 3600.0),
    ("banana", 'assume_units = { velocity = "cm/s" }\n', 0.01),
    (None, 'assume_units = { velocity = "m s-1" }\n', 1.0)])
def test_a_current_file_in_other_units_loads_converted(tmp_path, capsys, unit, stated, factor):
    import numpy as np
    _unit_file(tmp_path, unit)
    path = _file_scenario(tmp_path, stated)
    assert main(["field", str(path), "--out", str(tmp_path / "f.npz")]) == 0
    with np.load(tmp_path / "f.npz") as f:
        np.testing.assert_allclose(f["u"], 30.0 * factor, rtol=1e-12)
        np.testing.assert_allclose(f["v"], 10.0 * factor, rtol=1e-12)
