"""The fleet as real OS processes over real Zenoh sessions (loopback, multicast scouting off)."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import socket
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from protocols.messages import decode

MINI = Path(__file__).parents[1] / "data" / "mini-fleet.toml"
FLEET = [sys.executable, "-m", "fleet"]


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def mini_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    proc = subprocess.run(FLEET + ["run", str(MINI), "--out", str(out), "--json"],
                          capture_output=True, text=True, timeout=300)
    return proc, out


@pytest.mark.slow
def test_fleet_run_meets_and_writes_the_summary(mini_run):
    proc, out = mini_run
    assert proc.returncode == 0, proc.stderr[-2000:]
    summary = json.loads(proc.stdout)
    assert summary == json.loads((out / "summary.json").read_text())
    for key in ("all_met", "wall_seconds", "sim_seconds", "M", "S", "E", "vehicles",
                "components", "faults"):
        assert key in summary
    assert summary["all_met"] is True
    assert set(summary["vehicles"]) == {"asv1", "auv1", "auv2"}
    for v in summary["vehicles"].values():
        assert v["met"] and v["arrival_s"] > 0 and v["planned_arrival_s"] > 0
        assert abs(v["arrival_s"] - v["planned_arrival_s"]) < 0.05 * v["planned_arrival_s"]
    assert summary["S"] <= 0.01 * summary["M"]
    pids = {c["pid"] for c in summary["components"].values()}
    assert len(pids) == 6 and os.getpid() not in pids          # six separate processes
    assert {c["role"] for c in summary["components"].values()} >= {"sim", "coordinator",
                                                                     "recorder"}
    assert all(c["exit_code"] == 0 for c in summary["components"].values())
    assert all(n == 0 for n in summary["rejected_messages"].values())


@pytest.mark.slow
def test_the_recorded_log_holds_every_channel_and_decodes(mini_run):
    _, out = mini_run
    with open(out / "run.mcap", "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        topics = {c.topic for c in summary.channels.values()}
        count, fixes = 0, 0
        by_sender: Counter[str] = Counter()
        nav_stamps: dict[str, list[int]] = {}
        for schema, channel, message in reader.iter_messages():
            if channel.message_encoding == "msgpack":
                env = decode(message.data)
                by_sender[env.sender] += 1
                if channel.topic.endswith("/nav"):
                    nav_stamps.setdefault(channel.topic.split("/")[1], []).append(env.stamp_ns)
                count += 1
            elif channel.topic.endswith("/location"):
                fix = json.loads(message.data)
                assert schema.name == "foxglove.LocationFix" and schema.encoding == "jsonschema"
                assert abs(fix["latitude"]) < 0.1 and abs(fix["longitude"]) < 0.1   # origin 0, 0
                fixes += 1
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        encodings = {c.topic: c.message_encoding for c in summary.channels.values()}
    assert {"sim/clock", "ocean/currents", "fleet/sim/events", "fleet/coordinator/events",
            "fleet/auv1/events", "fleet/asv1/state",
            "fleet/auv1/plan", "sim/auv2/nav", "sim/auv2/command", "foxglove/auv1/location",
            "foxglove/auv1/plan", "foxglove/obstacles"} <= topics
    assert encodings["fleet/auv1/mavlink"] == "mavlink"
    n_mavlink = sum(1 for c in summary.channels.values() if c.message_encoding == "mavlink")
    assert n_mavlink == 3
    per_channel = summary.statistics.channel_message_counts
    on = {c.topic: per_channel.get(i, 0) for i, c in summary.channels.items()}
    states = sum(n for t, n in on.items() if t.startswith("fleet/") and t.endswith("/state"))
    assert fixes == states > 0                     # one LocationFix per state report
    from fleet.scenario.reader import load_scenario
    stats = {name: json.loads((out / "components" / f"{name}.json").read_text())
             for name in ("recorder", "sim", "coordinator", "asv1", "auv1", "auv2")}
    rec, sim = stats["recorder"], stats["sim"]
    mavlink = sum(on[f"fleet/{vid}/mavlink"] for vid in ("asv1", "auv1", "auv2"))
    mirrored = sum(n for t, n in on.items() if t.startswith("foxglove/"))
    # the file holds each message the recorder took once, and one mirror per one it mirrored
    assert summary.statistics.message_count == rec["messages"] + rec["mirrored"]
    assert rec["messages"] == count + mavlink and rec["mirrored"] == mirrored
    # every message a process put on the bus is in the log exactly once, none lost, none twice
    for vid in ("asv1", "auv1", "auv2"):
        assert by_sender[vid] + on[f"fleet/{vid}/mavlink"] == stats[vid]["bus"]["sent"], vid
        assert stats[vid]["bus"]["telemetry_dropped"] == 0, vid
        # a navigation sample on every tick from 0 to the last, again on each re-published
        # tick, and one command answering each sample
        stamps = sorted(set(nav_stamps[vid]))
        dt = round(load_scenario(MINI).run.dt * 1e9)
        assert stamps == list(range(0, round(sim["sim_seconds"] * 1e9) + 1, dt)), vid
        assert on[f"sim/{vid}/nav"] == len(stamps) + sim["resent_ticks"], vid
        assert on[f"sim/{vid}/command"] == on[f"sim/{vid}/nav"], vid
        assert on[f"foxglove/{vid}/plan"] == on[f"fleet/{vid}/plan"]
    for name in ("sim", "coordinator"):
        assert by_sender[name] == stats[name]["bus"]["sent"], name
    assert meta["run"]["scenario"] == "mini-fleet" and meta["run"]["seed"] == "5"
    started = {k: json.loads(v) for k, v in meta["components"].items()}
    assert set(started) == {"recorder", "sim", "coordinator", "asv1", "auv1", "auv2"}
    assert all(v["pid"] > 0 for v in started.values())


def test_an_unknown_vehicle_id_is_bad_input():
    proc = subprocess.run(FLEET + ["agent", str(MINI), "--id", "nobody"], capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 2
    assert "no vehicle 'nobody'" in proc.stderr and "asv1, auv1, auv2" in proc.stderr


def test_a_component_that_cannot_reach_its_endpoint_exits_1_within_seconds():
    started = time.monotonic()
    proc = subprocess.run(FLEET + ["sim", str(MINI), "--connect", f"tcp/127.0.0.1:{_port()}",
                                   "--connect-timeout", "2"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 1
    assert "cannot open a Zenoh session" in proc.stderr
    assert time.monotonic() - started < 15.0


def _start(argv, log: Path, prefix=()):
    return subprocess.Popen(list(prefix) + argv, stdout=open(log, "wb"), stderr=subprocess.STDOUT)


def _deploy(tmp: Path, router_ep: str, hub_prefix=(), edge_prefix=(), scenario: Path = MINI,
            connect: dict[str, str] | None = None, during=None) -> dict:
    """Router, simulator and coordinator on one 'host', agents on another, all in client mode
    through the router (a vehicle may connect elsewhere, ``connect``); the coordinator ends the
    mission when everyone has met; ``during(tmp)`` runs meanwhile."""
    common = [str(scenario), "--mode", "client"]
    procs = [_start(FLEET + ["router", "--listen", router_ep], tmp / "router.log", hub_prefix)]
    time.sleep(1.0)
    for name, cmd in (("sim", "sim"), ("coord", "coordinator")):
        procs.append(_start(FLEET + [cmd] + common + ["--connect", router_ep, "--stats",
                                                      str(tmp / f"{name}.json")],
                            tmp / f"{name}.log", hub_prefix))
    for vid in ("asv1", "auv1", "auv2"):
        ep = (connect or {}).get(vid, router_ep)
        procs.append(_start(FLEET + ["agent", "--id", vid] + common
                            + ["--connect", ep, "--stats", str(tmp / f"{vid}.json")],
                            tmp / f"{vid}.log", edge_prefix))
    try:
        if during is not None:
            during(tmp)
        procs[1].wait(timeout=240)            # the simulator stops at mission complete
    finally:
        for p in procs[2:] + [procs[0]]:
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
    assert procs[1].returncode == 0, (tmp / "sim.log").read_text()[-2000:]
    return {name: json.loads((tmp / f"{name}.json").read_text())
            for name in ("sim", "coord", "asv1", "auv1", "auv2")}


def _check_deployment(stats: dict) -> None:
    assert stats["coord"]["plans_made"] >= 1
    slots = stats["coord"]["plans"][-1]["slots"]        # each on its own slot (issue 15)
    for vid in ("asv1", "auv1", "auv2"):
        assert stats[vid]["mode"] == "arrived", stats[vid]
        p = np.asarray(stats["sim"]["vehicles"][vid]["position"])
        assert np.linalg.norm(p - np.asarray(slots[vid])) < 100.0


@pytest.mark.slow
def test_deployment_through_a_router_on_distinct_loopback_endpoints(tmp_path):
    _check_deployment(_deploy(tmp_path, f"tcp/127.0.0.1:{_port()}"))


def _netns_available() -> bool:
    if shutil.which("ip") is None or os.geteuid() != 0:
        return False
    probe = subprocess.run(["ip", "netns", "add", "fleet-probe"], capture_output=True)
    subprocess.run(["ip", "netns", "del", "fleet-probe"], capture_output=True)
    return probe.returncode == 0


@pytest.fixture
def two_hosts():
    """Two network namespaces joined by a veth pair: 10.231.7.1 (hub) and 10.231.7.2 (edge)."""
    if not _netns_available():
        pytest.skip("network namespaces unavailable (needs root and iproute2); the loopback "
                    "deployment test covers the same path")
    tag = f"{os.getpid() % 10000}"
    hub, edge = f"fleet-hub-{tag}", f"fleet-edge-{tag}"
    cmds = [["ip", "netns", "add", hub], ["ip", "netns", "add", edge],
            ["ip", "link", "add", f"vh{tag}", "type", "veth", "peer", "name", f"ve{tag}"],
            ["ip", "link", "set", f"vh{tag}", "netns", hub],
            ["ip", "link", "set", f"ve{tag}", "netns", edge],
            ["ip", "-n", hub, "addr", "add", "10.231.7.1/24", "dev", f"vh{tag}"],
            ["ip", "-n", edge, "addr", "add", "10.231.7.2/24", "dev", f"ve{tag}"],
            ["ip", "-n", hub, "link", "set", f"vh{tag}", "up"],
            ["ip", "-n", edge, "link", "set", f"ve{tag}", "up"],
            ["ip", "-n", hub, "link", "set", "lo", "up"],
            ["ip", "-n", edge, "link", "set", "lo", "up"]]
    try:
        for c in cmds:
            subprocess.run(c, check=True, capture_output=True)
        yield ("ip", "netns", "exec", hub), ("ip", "netns", "exec", edge)
    finally:
        subprocess.run(["ip", "netns", "del", hub], capture_output=True)
        subprocess.run(["ip", "netns", "del", edge], capture_output=True)


@pytest.mark.slow
def test_deployment_across_two_network_namespaces(tmp_path, two_hosts):
    hub, edge = two_hosts
    _check_deployment(_deploy(tmp_path, "tcp/10.231.7.1:7447", hub, edge))


@pytest.mark.slow
def test_the_coordinator_can_ride_in_the_asv_agent(tmp_path):
    proc = subprocess.run(FLEET + ["run", str(MINI), "--out", str(tmp_path), "--json",
                                   "--coordinator-on", "asv1"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    summary = json.loads(proc.stdout)
    assert summary["all_met"] and "coordinator" not in summary["components"]
    assert summary["components"]["asv1"]["role"] == "agent (asv) + coordinator"
    assert summary["replans"] >= 1 and summary["S"] <= 0.01 * summary["M"]


def test_bad_run_flags_exit_2():
    for extra, needle in ((["--coordinator-on", "nobody"], "no such vehicle"),
                          (["--fault", "kill:nobody@50%"], "unknown target 'nobody'")):
        proc = subprocess.run(FLEET + ["run", str(MINI)] + extra, capture_output=True, text=True,
                              timeout=60)
        assert proc.returncode == 2 and needle in proc.stderr


@pytest.mark.slow
def test_sigterm_stops_every_child_and_still_writes_the_summary(tmp_path):
    default = Path(__file__).parents[2] / "scenarios" / "default.toml"   # hours of sim time
    # Every plan 3 s slower (the test hook): in lockstep the mission cannot end before the
    # signal, however fast the machine (the default run takes about 10 s otherwise).
    proc = subprocess.Popen(FLEET + ["run", str(default), "--out", str(tmp_path)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "FLEET_PLANNER_DELAY": "3"})
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not (tmp_path / "logs").exists():
        time.sleep(0.2)
    time.sleep(4.0)                                  # mid-mission
    proc.terminate()
    _out, _ = proc.communicate(timeout=120)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["stop_reason"] == "interrupted (SIGTERM)" and not summary["all_met"]
    assert proc.returncode == 1
    for c in summary["components"].values():
        assert c["exit_code"] == 0, (c, summary["components"])   # each stopped cleanly
        with pytest.raises(ProcessLookupError):
            os.kill(c["pid"], 0)
    with open(tmp_path / "run.mcap", "rb") as f:     # the recorder finished its file
        assert make_reader(f).get_summary() is not None


def _analyze(log: Path, *extra: str) -> dict:
    proc = subprocess.run(FLEET + ["analyze", str(log), "--json", *extra],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


def _assert_summary_is_the_analysis(summary: dict, figures: dict) -> None:
    """summary.json and `fleet analyze` of the same log: the same executed figures, exactly."""
    assert summary["figures_from"] == "run.mcap"
    for key in ("all_met", "M", "S", "E", "e", "S_over_M", "rendezvous_point",
                "plans_published", "planning_rounds"):
        assert figures[key] == summary[key], key
    assert figures["plans"] == summary["replans"] == summary["plans_published"]
    assert set(figures["not_met"]) == set(summary["not_met"])
    assert list(figures["vehicles"]) == list(summary["vehicles"])
    for vid, v in summary["vehicles"].items():
        a = figures["vehicles"][vid]
        for key in ("departure_s", "planned_arrival_s", "replanned_arrival_s", "arrival_s",
                    "met", "travel_time_s", "waiting_s", "energy", "waiting_energy",
                    "speed_mps"):
            assert a[key] == v[key], (vid, key)


@pytest.mark.slow
def test_fleet_analyze_of_the_log_agrees_with_the_live_summary(mini_run, tmp_path):
    _, out = mini_run
    summary = json.loads((out / "summary.json").read_text())
    figures = _analyze(out / "run.mcap", "--plot", str(tmp_path / "run.png"))
    assert figures["all_met"] is summary["all_met"] is True
    # seeded lockstep: the mission-start plan and the periodic re-plans at 900 s and 1800 s
    assert [(e["t"], e["detail"]) for e in summary["events"] if e["event"] == "replanned"] == \
        [(0.0, "mission start"), (900.0, "periodic re-plan"), (1800.0, "periodic re-plan")]
    assert summary["plans_published"] == 3
    vehicles = summary["vehicles"].values()
    assert summary["M"] == sum(v["travel_time_s"] for v in vehicles)
    assert summary["S"] == sum(v["waiting_s"] for v in vehicles)
    assert summary["E"] == pytest.approx(sum(v["energy"] for v in vehicles), rel=1e-12)
    assert summary["e"] == pytest.approx(sum(v["waiting_energy"] for v in vehicles), rel=1e-12)
    assert summary["S"] > 0 and summary["e"] > 0       # one vehicle waited, and that cost energy
    _assert_summary_is_the_analysis(summary, figures)
    for vid in summary["vehicles"]:
        a = figures["vehicles"][vid]
        assert 3000 < a["path_length_m"] < 6000
        assert a["min_obstacle_clearance_m"] > -10.0
    assert (tmp_path / "run.png").stat().st_size > 20_000
    assert figures["invalid_messages"] == 0 and figures["mavlink_frames"] > 0


@pytest.mark.slow
def test_on_the_default_scenario_the_summary_is_the_analysis_of_its_log(tmp_path):
    proc = subprocess.run(FLEET + ["run", "--out", str(tmp_path), "--json"],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    summary = json.loads(proc.stdout)
    assert summary["all_met"] is True and summary["not_met"] == {}
    assert summary["plans_published"] >= 5           # the first plan, then every 30 min
    _assert_summary_is_the_analysis(summary, _analyze(tmp_path / "run.mcap"))


def test_fleet_analyze_names_a_damaged_log_and_suggests_recover(tmp_path):
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"\x89MCAP0\r\n" + b"\x00" * 100)
    proc = subprocess.run(FLEET + ["analyze", str(bad)], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 2
    assert "fleet log recover" in proc.stderr and str(bad) in proc.stderr


def _listening_session(port: int):
    import zenoh

    from protocols.zenoh_bus import Endpoints, zenoh_config
    return zenoh.open(zenoh_config(Endpoints(listen=(f"tcp/127.0.0.1:{port}",))))


@pytest.mark.slow
def test_fleet_replay_republishes_the_log_on_its_keys_with_scaled_timing(mini_run):
    from protocols.mcap_log import read_log
    _, out = mini_run
    logged = list(read_log(out / "run.mcap"))
    want = sum(1 for m in logged if m.key.endswith("/state"))
    span = (logged[-1].log_time_ns - logged[0].log_time_ns) / 1e9
    port = _port()
    session = _listening_session(port)
    got, tokens = [], set()
    try:
        session.declare_subscriber("fleet/*/state", lambda s: got.append(time.monotonic()))
        session.liveliness().declare_subscriber(
            "fleet/alive/*", lambda s: tokens.add(str(s.key_expr)), history=True)
        proc = subprocess.run(FLEET + ["replay", str(out / "run.mcap"), "--speed", "4",
                                       "--connect", f"tcp/127.0.0.1:{port}"],
                              capture_output=True, text=True, timeout=120)
        time.sleep(0.5)
    finally:
        session.close()
    assert proc.returncode == 0, proc.stderr[-1500:]
    assert len(got) == want
    assert (got[-1] - got[0]) == pytest.approx(span / 4, rel=0.35, abs=0.3)
    assert {"fleet/alive/asv1", "fleet/alive/auv1", "fleet/alive/auv2"} <= tokens


@pytest.mark.slow
def test_a_replay_onto_a_bus_where_the_vehicle_is_live_is_refused_unless_forced(mini_run):
    _, out = mini_run
    port = _port()
    session = _listening_session(port)
    try:
        token = session.liveliness().declare_token("fleet/alive/auv1")  # noqa: F841 (kept alive)
        refused = subprocess.run(FLEET + ["replay", str(out / "run.mcap"), "--speed", "50",
                                          "--connect", f"tcp/127.0.0.1:{port}"],
                                 capture_output=True, text=True, timeout=120)
        forced = subprocess.run(FLEET + ["replay", str(out / "run.mcap"), "--speed", "50",
                                         "--force", "--connect", f"tcp/127.0.0.1:{port}"],
                                capture_output=True, text=True, timeout=120)
    finally:
        session.close()
    assert refused.returncode == 2 and "auv1 live on this bus" in refused.stderr
    assert forced.returncode == 0, forced.stderr[-1500:]


DEFAULT = Path(__file__).parents[2] / "scenarios" / "default.toml"


def _drill(tmp_path, *flags, scenario=MINI):
    proc = subprocess.run(FLEET + ["run", str(scenario), "--out", str(tmp_path), "--json", *flags],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode in (0, 1), proc.stderr[-2000:]
    return proc.returncode, json.loads(proc.stdout)


@pytest.mark.slow
def test_a_killed_vehicle_is_detected_replanned_around_and_rejoins(tmp_path):
    code, s = _drill(tmp_path, "--fault", "kill:auv2@25%", "--restart-after", "0.3",
                     scenario=DEFAULT)          # hours of mission: time to come back
    (f,) = s["faults"]
    assert f["detected_after_s"] is not None and f["detected_after_s"] <= 1.0
    assert f["replanned"] is True
    assert f["restarted_after_s"] >= 0.3 and f["rejoined_after_s"] is not None
    assert f["replanned_on_rejoin"] is True
    assert code == 0 and s["all_met"] and s["vehicles"]["auv2"]["met"]
    assert len(s["components"]["auv2"]["pids"]) == 2


@pytest.mark.slow
def test_a_hung_vehicle_is_noticed_through_its_lease(tmp_path):
    code, s = _drill(tmp_path, "--fault", "hang:auv1@25%")
    (f,) = s["faults"]
    assert 0.3 < f["detected_after_s"] <= 3.5 and f["replanned"]   # within one lease (3 s)
    assert not s["vehicles"]["auv1"]["met"]          # hung to the end: it cannot arrive
    assert set(s["vehicles"]) - {"auv1"} <= {v for v, x in s["vehicles"].items() if x["met"]}
    assert code == 1 and s["all_met"] is False and s["M"] is None
    at = f"{f['killed_at_sim_s']:.0f}"
    assert s["not_met"] == {"auv1": f"hung by the drill hang:auv1@25% at t = {at} s, never "
                                    "resumed; no arrival"}
    assert f["outcome"] == (f"hang:auv1@25%: auv1 hung at t = {at} s, detected after "
                            f"{f['detected_after_s']:.2f} s, the others re-planned, left hung "
                            "to the end")


@pytest.mark.slow
def test_a_vehicle_killed_and_never_back_is_not_met_in_the_summary_and_the_analysis(tmp_path):
    """auv1 killed at 60 % and never restarted: the survivors are re-planned and meet, the run
    is NOT ALL MET with the reason, and `fleet analyze` of its log says the same."""
    proc = subprocess.run(FLEET + ["run", "--out", str(tmp_path), "--fault", "kill:auv1@60%",
                                   "--restart-after", "-1"],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 1, proc.stderr[-2000:]
    s = json.loads((tmp_path / "summary.json").read_text())
    (f,) = s["faults"]
    at = f"{f['killed_at_sim_s']:.0f}"
    why = f"killed by the drill kill:auv1@60% at t = {at} s, not restarted before the run ended"
    assert s["all_met"] is False and s["not_met"] == {"auv1": why + "; no arrival"}
    assert s["stop_reason"] == "the latest plan's vehicles met; auv1 not among them"
    assert s["vehicles"]["asv1"]["met"] and s["vehicles"]["auv2"]["met"]
    assert s["vehicles"]["auv1"]["arrival_s"] is None and s["M"] is None
    lines = proc.stdout.splitlines()
    assert lines[0].startswith("fleet run default-fleet (seed 11): NOT ALL MET")
    assert lines[1] == f"  not met: auv1: {why}; no arrival"
    assert f"  drill {f['outcome']}" in lines and "not restarted" in f["outcome"]
    figures = _analyze(tmp_path / "run.mcap")
    _assert_summary_is_the_analysis(s, figures)
    assert figures["not_met"]["auv1"].startswith("lost at t = ")


@pytest.mark.slow
def test_a_standby_coordinator_takes_over_within_two_seconds(tmp_path):
    code, s = _drill(tmp_path, "--fault", "kill:coordinator@30%", "--standby-coordinator")
    (f,) = s["faults"]
    assert f["takeover_after_s"] <= 2.0 and f["replanned"]
    assert code == 0 and s["all_met"]
    leaders = [e for e in s["events"] if e["event"] == "leader"]
    assert [e["sender"] for e in leaders] == ["coordinator-standby"]


@pytest.mark.slow
def test_the_fleet_carries_on_without_its_recorder_and_the_log_is_recovered(tmp_path):
    from protocols.mcap_log import check_log
    code, s = _drill(tmp_path, "--fault", "kill:recorder@30%")
    assert code == 0 and s["all_met"]
    assert s["log"] == "run-recovered.mcap" and s["log_recovered"]["messages"] > 100
    assert s["figures_from"] == "bus"                   # the log ends at the kill
    assert "run-recovered.mcap ends there" in s["figures_note"]
    assert s["faults"][0]["outcome"].endswith(
        f"the log was recovered as run-recovered.mcap ({s['log_recovered']['messages']:,} "
        "messages, up to the kill)")
    assert check_log(tmp_path / "run.mcap") is not None
    assert check_log(tmp_path / "run-recovered.mcap") is None


def test_unknown_fault_specs_exit_2_listing_the_valid_forms():
    proc = subprocess.run(FLEET + ["run", str(MINI), "--fault", "explode:auv1"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "kill:VEHICLE_ID@SECONDS" in proc.stderr


def _intruder(security: Path, hub: str, identity: str | None):
    import zenoh

    from protocols.zenoh_bus import Endpoints, zenoh_config
    ep = Endpoints("client", (), (hub,), 3.0,
                   config_file=str(security / f"{identity}.json5") if identity else None)
    return zenoh.open(zenoh_config(ep))


def _forged_plan() -> bytes:
    from protocols.messages import Plan, encode
    pts = np.array([[0.0, 0.0, 0.0], [29000.0, 29000.0, 0.0]])
    forged = Plan("auv1", "forged", 99, 99, 0, pts, np.array([0, 10**12], np.int64), 1.5,
                  pts[-1], 10**12, ("auv1",))
    return encode(forged, "coordinator", 10**16, 0)      # claims to be the coordinator


def _forged(message, sender: str, seq: int) -> bytes:
    from protocols.messages import encode
    return encode(message, sender, seq, 0)


@pytest.mark.slow
def test_with_authentication_a_stolen_vehicle_identity_can_neither_command_nor_end_the_mission(
        tmp_path):
    """auv1's credentials in a thief's hands: its puts on keys auv1 does not own (its own plan
    key, the simulator's events, another vehicle's state, the old shared event key) are dropped
    by the router; what it may put on its own event key (the mission's end, another vehicle's
    arrival or recovery) every receiver refuses and counts, with sequence numbers far above the
    real sender's that lock nobody out. The run meets as if nothing happened."""
    import zenoh

    from protocols.mcap_log import read_log
    from protocols.messages import FleetEvent, VehicleState, decode
    proc = subprocess.Popen(FLEET + ["run", str(DEFAULT), "--out", str(tmp_path), "--secure",
                                     "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not (tmp_path / "logs" / "auv2.log").exists():
        time.sleep(0.2)
    time.sleep(4.0)                                           # the mission is under way
    meta = json.loads((tmp_path / "metadata.json").read_text())
    hub = meta["hub"]
    with pytest.raises(zenoh.ZError):                         # no credentials: no connection
        _intruder(tmp_path / "security", hub, None)
    thief = _intruder(tmp_path / "security", hub, "auv1")     # a vehicle's stolen credentials
    big = 10**16
    v3 = np.array([29000.0, 29000.0, 0.0])
    arrived = VehicleState("auv2", "auv", v3, v3 * 0, 0.0, 0.0, 0.0, "arrived", 9, 9, 10**9)
    refused = [FleetEvent("mission-complete", "fleet"), FleetEvent("arrived", "auv2"),
               FleetEvent("recovery-request", "auv2")]
    rounds = 20
    for i in range(rounds):
        thief.put("fleet/auv1/plan", _forged_plan())                       # dropped
        thief.put("fleet/sim/events", _forged(FleetEvent("mission-complete", "sim"), "sim",
                                              big + i))                     # dropped
        thief.put("fleet/events", _forged(FleetEvent("mission-complete", "fleet"), "auv1",
                                          big + i))                         # dropped
        thief.put("fleet/auv2/state", _forged(arrived, "auv2", big + i))   # dropped
        thief.put("sim/auv2/command", b"\x00")                             # dropped
        for k, event in enumerate(refused):                                 # refused, counted
            thief.put("fleet/auv1/events", _forged(event, "auv1", big + 3 * i + k))
        time.sleep(0.05)
    thief.close()
    out, err = proc.communicate(timeout=240)
    assert proc.returncode == 0, err[-2000:]
    summary = json.loads(out)
    assert summary["all_met"] and meta["scenario"] == "default-fleet"
    plans = [decode(m.payload).message for m in read_log(tmp_path / "run.mcap",
                                                         lambda t: t == "fleet/auv1/plan")]
    assert plans and all(p.plan_id != "forged" for p in plans)
    assert summary["rejected_messages"]["auv1"] == 0          # it never even saw the forgery
    coordinator = json.loads((tmp_path / "components" / "coordinator.json").read_text())
    # the positive control: the thief was connected, and each of its events was refused
    assert coordinator["inbox"]["rejected"] == {"unauthorised": rounds * len(refused)}
    sim = json.loads((tmp_path / "components" / "sim.json").read_text())
    assert sim["inbox"]["rejected_total"] == 0                # nothing forged reached it
    last = max(v["arrival_s"] for v in summary["vehicles"].values())
    assert last <= sim["mission_complete_s"] <= last + 30.0   # the mission ended on arrival


class _PartitionProxy:
    """A TCP relay between one component and the router that can stop passing bytes (a
    partition: the sessions' leases lapse) and resume (heal), in its own thread."""

    def __init__(self, target_port: int) -> None:
        import asyncio
        import threading
        self.port = _port()
        self.target = target_port
        self.blocked = False
        self.loop = asyncio.new_event_loop()
        self.ready = threading.Event()
        self.thread = threading.Thread(target=self._serve, daemon=True)
        self.thread.start()
        self.ready.wait(10)

    def _serve(self) -> None:
        import asyncio
        asyncio.set_event_loop(self.loop)

        async def pipe(r, w):
            try:
                while data := await r.read(65536):
                    while self.blocked:
                        await asyncio.sleep(0.01)
                    w.write(data)
                    await w.drain()
            except (OSError, asyncio.CancelledError):
                pass
            finally:
                w.close()

        async def handle(r, w):
            try:
                tr, tw = await asyncio.open_connection("127.0.0.1", self.target)
            except OSError:
                w.close()
                return
            await asyncio.gather(pipe(r, tw), pipe(tr, w), return_exceptions=True)

        async def main():
            await asyncio.start_server(handle, "127.0.0.1", self.port)
            self.ready.set()
            while True:
                await asyncio.sleep(3600)
        with contextlib.suppress(RuntimeError):
            self.loop.run_until_complete(main())


@pytest.mark.slow
def test_a_partition_between_a_vehicle_and_the_fleet_heals_and_the_vehicle_resyncs(tmp_path):
    router_port = _port()
    proxy = _PartitionProxy(router_port)

    def partition(tmp: Path) -> None:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and "plan coordinator-1-1" not in (
                (tmp / "coord.log").read_text() if (tmp / "coord.log").exists() else ""):
            time.sleep(0.1)
        time.sleep(2.0)                          # under way on the first plan
        proxy.blocked = True                     # auv1 cut off from everyone
        time.sleep(5.0)                          # longer than one lease (3 s)
        proxy.blocked = False                    # healed: its session comes back
    try:
        stats = _deploy(tmp_path, f"tcp/127.0.0.1:{router_port}", scenario=DEFAULT,
                        connect={"auv1": f"tcp/127.0.0.1:{proxy.port}"}, during=partition)
    finally:
        proxy.loop.call_soon_threadsafe(proxy.loop.stop)
    coord, auv1, sim = stats["coord"], stats["auv1"], stats["sim"]
    reasons = [h["reason"] for h in coord["plans"]]
    assert any("auv1 lost" in r for r in reasons), reasons
    lost = next(h for h in coord["plans"] if "auv1 lost" in h["reason"])
    assert lost["members"] == ["asv1", "auv2"]
    back = [h for h in coord["plans"] if h["t"] > lost["t"] and "auv1" in h["members"]]
    assert back, reasons                         # re-planned in after the heal
    assert auv1["mode"] == "arrived" and auv1["plans_applied"] >= 2
    slots = coord["plans"][-1]["slots"]                  # each on its own slot (issue 15)
    for vid in ("asv1", "auv1", "auv2"):
        assert np.linalg.norm(np.asarray(sim["vehicles"][vid]["position"])
                              - np.asarray(slots[vid])) < 150.0
