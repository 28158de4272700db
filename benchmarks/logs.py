"""``fleet bench recorder`` and ``fleet bench analyze``: the run log's two speed targets.

recorder: a separate ``fleet recorder`` process records while this process publishes, for
``seconds`` of wall time, every vehicle's state and MAVLink telemetry (9 frames) at ``rate`` Hz
for ``vehicles`` vehicles (50 x 10 Hz by default: 4,500 messages a second); then the log is
read back and every state's sequence number checked: drops = sent - recorded.

analyze: a day of sim time of the default fleet's traffic (3 vehicles, 10 s ticks: clock,
navigation, commands, 30 s states, 10 s MAVLink, 60 s ADCP and obstacles, half-hourly plans)
written to a temporary log, then ``fleet analyze``'s whole pipeline (read, decode, figures)
timed on it.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import zenoh

from fleet.analysis import analyze, load_run
from fleet.launcher import ANY_LOOPBACK_PORT, wait_ready
from protocols import keys
from protocols.mavlink_codec import MavlinkSender, Telemetry
from protocols.mcap_log import LogWriter, read_log
from protocols.messages import (Clock, Command, CurrentProfile, NavSample, ObstacleReport, Plan,
                                VehicleState, decode, encode)
from protocols.zenoh_bus import Endpoints, zenoh_config
from protocols.units import NS



def _cpu_seconds(pid: int) -> float:
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return float("nan")


def bench_recorder(vehicles: int = 50, rate: float = 10.0, seconds: float = 10.0) -> dict:
    with tempfile.TemporaryDirectory(prefix="fleet-rec-") as tmp:
        out = Path(tmp) / "bench.mcap"
        ready = Path(tmp) / "recorder.ready.json"
        rec = subprocess.Popen([sys.executable, "-m", "fleet", "recorder", "--out", str(out),
                                "--listen", ANY_LOOPBACK_PORT, "--ready-file", str(ready)],
                               stderr=subprocess.DEVNULL)
        endpoint = wait_ready(ready, rec)["listen"][0]   # the port the system gave it
        session = zenoh.open(zenoh_config(Endpoints(connect=(endpoint,),
                                                    connect_timeout_s=30.0)))
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and not list(
                session.liveliness().get(keys.alive("recorder"), timeout=0.5)):
            time.sleep(0.1)
        time.sleep(0.5)
        ids = [f"v{i:02d}" for i in range(vehicles)]
        state_pubs = {v: session.declare_publisher(keys.state(v)) for v in ids}
        mav_pubs = {v: session.declare_publisher(keys.mavlink(v)) for v in ids}
        senders = {v: MavlinkSender(i + 1) for i, v in enumerate(ids)}
        sent_states = sent_frames = 0
        started = time.monotonic()
        cpu0 = _cpu_seconds(rec.pid)
        tick = 0
        while time.monotonic() - started < seconds:
            t = tick / rate
            for i, v in enumerate(ids):
                p = np.array([100.0 * i + t, 50.0 * t, -10.0])
                state = VehicleState(v, "auv", p, np.array([1.0, 0.5, 0.0]), 0.3, 1.5, t,
                                     "following", 1, 1)
                state_pubs[v].put(encode(state, v, tick + 1, int(t * NS)))
                sent_states += 1
                for frame in senders[v].telemetry(Telemetry(t, "auv", "following", p,
                                                            np.zeros(3), 0.3, 1.5, t)):
                    mav_pubs[v].put(frame)
                    sent_frames += 1
            tick += 1
            due = started + tick / rate
            time.sleep(max(0.0, due - time.monotonic()))
        publish_wall = time.monotonic() - started
        time.sleep(1.0)
        cpu = _cpu_seconds(rec.pid) - cpu0
        rec.send_signal(signal.SIGTERM)
        rec.wait(timeout=60)
        session.close()
        got_states: dict[str, set[int]] = {v: set() for v in ids}
        frames = 0
        for m in read_log(out):
            if m.key.endswith("/mavlink"):
                frames += 1
            elif m.key.endswith("/state"):
                env = decode(m.payload)
                got_states[env.sender].add(env.seq)
        recorded_states = sum(len(s) for s in got_states.values())
        size = out.stat().st_size
    return {"vehicles": vehicles, "rate_hz": rate, "publish_seconds": publish_wall,
            "messages_per_second": (sent_states + sent_frames) / publish_wall,
            "states_sent": sent_states, "states_recorded": recorded_states,
            "frames_sent": sent_frames, "frames_recorded": frames,
            "drops": (sent_states - recorded_states) + (sent_frames - frames),
            "recorder_cpu_fraction": cpu / (publish_wall + 1.0), "log_bytes": size}


def write_day_log(path: Path, hours: float = 24.0, dt: float = 10.0) -> int:
    """A synthetic log with a day of the default fleet's traffic; returns its message count."""
    w = LogWriter(path, chunk_size=1024 * 1024)
    w.metadata("run", {"scenario": "synthetic-day", "seed": "0"})
    ids = ("asv1", "auv1", "auv2")
    rng = np.random.default_rng(0)
    senders = {v: MavlinkSender(i + 1) for i, v in enumerate(ids)}
    seq = 0
    wall0 = 1_800_000_000 * NS
    path_pts = np.column_stack([np.linspace(0, 30000, 1152), np.linspace(0, 20000, 1152),
                                np.zeros(1152)])
    times = np.linspace(0, hours * 3600, 1152).astype(np.int64) * NS
    obstacles = ObstacleReport(("obstacle0", "obstacle1"), np.array([[1e4, 1e4, 0], [2e4, 5e3, 0]]),
                               np.zeros((2, 3)), np.array([500.0, 400.0]), np.array([0.01, 0.01]))
    n = 0

    def put(key, message, sender, stamp):
        nonlocal seq, n
        seq += 1
        w.write(key, encode(message, sender, seq, stamp), wall0 + stamp // 600)
        n += 1

    steps = int(hours * 3600 / dt)
    for k in range(steps):
        t = k * dt
        stamp = int(t * NS)
        put(keys.CLOCK, Clock(k, int(dt * NS), True, 0.0), "sim", stamp)
        for i, v in enumerate(ids):
            p = np.array([1000.0 * i + 0.3 * t, 0.2 * t, 0.0]) + rng.normal(0, 1, 3) * [1, 1, 0]
            put(keys.nav(v), NavSample(v, k, p, np.array([0.3, 0.2, 0.0]), 0.5,
                                       np.array([0.1, 0.0, 0.0]), t, 1.5), "sim", stamp)
            put(keys.command(v), Command(v, k, np.array([1.0, 0.5, 0.0])), v, stamp)
            if k % 3 == 0:
                mode = "arrived" if k >= steps - 3 else "following"
                put(keys.state(v), VehicleState(v, "auv", p, np.zeros(3), 0.5, 1.5, t, mode, 1,
                                                1, stamp if mode == "arrived" else -1), v, stamp)
            for frame in senders[v].telemetry(Telemetry(t, "auv", "following", p, np.zeros(3),
                                                        0.5, 1.5, t)):
                w.write(keys.mavlink(v), frame, wall0 + stamp // 600)
                n += 1
            if k % 6 == 0:
                put(keys.adcp(v), CurrentProfile(v, np.zeros((10, 3)), np.zeros((10, 3))), "sim",
                    stamp)
            if k % 180 == 0:
                put(keys.plan(v), Plan(v, f"c-{k}", 1, k + i, stamp, path_pts, times, 1.5,
                                       path_pts[-1], int(times[-1]), ids), "coordinator", stamp)
        if k % 6 == 0:
            put(keys.OBSTACLES, obstacles, "sim", stamp)
    w.finish()
    return n


def bench_analyze(hours: float = 24.0) -> dict:
    with tempfile.TemporaryDirectory(prefix="fleet-day-") as tmp:
        path = Path(tmp) / "day.mcap"
        count = write_day_log(path, hours)
        runs = []
        for _ in range(3):
            started = time.perf_counter()
            figures = analyze(load_run(path))
            runs.append(time.perf_counter() - started)
        size = path.stat().st_size
    return {"sim_hours": hours, "messages": count, "log_bytes": size,
            "seconds": float(np.median(runs)), "seconds_all": runs,
            "all_met": figures["all_met"]}
