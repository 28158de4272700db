"""Run logs: MCAP round trip with the real reader, crash safety of the recorder, recovery."""

from __future__ import annotations

import json
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import zenoh
from mcap.reader import make_reader

from mcap_check import check_mcap
from protocols.mcap_log import (LogError, LogWriter, check_log, log_files, read_log,
                                read_log_set, read_metadata, recover)
from protocols.messages import VehicleState, decode, encode
from protocols.zenoh_bus import Endpoints, zenoh_config


def _state(k: int) -> VehicleState:
    p = np.array([float(k), 2.0, -3.0])
    return VehicleState("auv1", "auv", p, p * 0, 0.1, 1.5, float(k), "following", 1, k)


def test_a_log_round_trips_through_the_mcap_reader(tmp_path):
    path = tmp_path / "run.mcap"
    w = LogWriter(path)
    w.metadata("run", {"scenario": "x", "seed": 3})
    for k in range(500):
        w.write("fleet/auv1/state", encode(_state(k), "auv1", k + 1, k * 10**9), 10**18 + k)
    w.write("fleet/auv1/mavlink", b"\xfd\x09raw", 10**18 + 600)
    w.write("fleet/auv1/state", b"not msgpack", 10**18 + 601)     # kept, counted as schema-less
    w.finish()
    assert check_log(path) is None
    got = list(read_log(path))
    assert len(got) == 502
    assert [decode(m.payload).message.plan_seq for m in got[:500]] == list(range(500))
    assert got[0].publish_time_ns == 0 and got[499].publish_time_ns == 499 * 10**9
    assert read_metadata(path)["run"] == {"scenario": "x", "seed": "3"}
    with open(path, "rb") as f:
        reader = make_reader(f)
        enc = {c.topic: c.message_encoding for c in reader.get_summary().channels.values()}
        schemas = {s.name: s.encoding for s in reader.get_summary().schemas.values()}
    assert enc == {"fleet/auv1/state": "msgpack", "fleet/auv1/mavlink": "mavlink"}
    assert schemas == {"fleet.state": "fleet-msgpack/v1"}


def test_a_truncated_log_is_diagnosed_and_recovered(tmp_path):
    path = tmp_path / "run.mcap"
    w = LogWriter(path, chunk_size=4096)
    for k in range(2000):
        w.write("fleet/auv1/state", encode(_state(k), "auv1", k + 1, k), k)
    w.finish()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    assert check_log(cut) == "it has no summary or index (the writer did not finish: a crash?)"
    with pytest.raises(LogError, match="fleet log recover"):
        list(read_log(cut))
    fixed = tmp_path / "fixed.mcap"
    result = recover(cut, fixed)
    assert result.damage is not None and 500 < result.messages < 2000
    assert check_log(fixed) is None
    seqs = [decode(m.payload).message.plan_seq for m in read_log(fixed)]
    assert seqs == list(range(result.messages))                  # a prefix, nothing reordered


def _record(tmp_path, seconds: float, flags: tuple[str, ...] = (),
            sig: int = signal.SIGKILL) -> tuple[Path, list[float], float]:
    """A real recorder process fed states at 200 Hz for ``seconds``, then sent ``sig``:
    its log's first file, the send times and when the signal went."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    out = tmp_path / "run.mcap"
    rec = subprocess.Popen([sys.executable, "-m", "fleet", "recorder", "--out", str(out),
                            "--listen", f"tcp/127.0.0.1:{port}", *flags],
                           stderr=subprocess.DEVNULL)
    session = zenoh.open(zenoh_config(Endpoints(connect=(f"tcp/127.0.0.1:{port}",),
                                                connect_timeout_s=30.0)))
    try:
        alive = session.liveliness().get("fleet/alive/recorder", timeout=1.0)
        deadline = time.monotonic() + 30
        while not list(alive) and time.monotonic() < deadline:
            time.sleep(0.2)
            alive = session.liveliness().get("fleet/alive/recorder", timeout=1.0)
        time.sleep(0.5)
        pub = session.declare_publisher("fleet/auv1/state")
        sent = []
        started = time.monotonic()
        k = 0
        while time.monotonic() - started < seconds:           # 200 Hz
            pub.put(encode(_state(k), "auv1", k + 1, k))
            sent.append(time.monotonic())
            k += 1
            time.sleep(0.005)
        rec.send_signal(sig)
        signalled = time.monotonic()
        rec.wait(timeout=10)
    finally:
        session.close()
    return out, sent, signalled


@pytest.mark.slow
def test_a_recorder_killed_mid_run_loses_at_most_its_last_second(tmp_path):
    out, sent, killed = _record(tmp_path, 4.0)
    assert check_log(out) is not None                          # killed: no summary
    fixed = tmp_path / "fixed.mcap"
    recover(out, fixed)
    got = [decode(m.payload).message.plan_seq
           for m in read_log(fixed, lambda topic: topic.startswith("fleet/"))]
    assert got == list(range(len(got)))
    lost_from = sent[len(got)] if len(got) < len(sent) else killed
    assert killed - lost_from <= 1.0, (len(got), len(sent))
    assert len(got) >= 0.7 * len(sent)
    (tmp_path / "figures.json").write_text(json.dumps({"sent": len(sent), "kept": len(got),
                                                       "lost_s": killed - lost_from}))


@pytest.mark.slow
def test_a_recorder_splitting_every_second_writes_whole_files_and_a_kill_loses_its_last_second(
        tmp_path):
    stopped = tmp_path / "stopped"
    stopped.mkdir()
    out, sent, _ = _record(stopped, 3.5, ("--split-seconds", "1"), signal.SIGTERM)
    files = log_files(out)
    assert 3 <= len(files) <= 5, files
    counts = [check_mcap(f)["topics"]["fleet/auv1/state"] for f in files]
    got = [decode(m.payload).message.plan_seq
           for m in read_log_set(files, lambda topic: topic == "fleet/auv1/state")]
    assert got == list(range(len(sent))) and sum(counts) == len(sent)    # none lost or twice
    assert all(n >= 100 for n in counts[:-1]), counts                    # ~1 s each at 200 Hz
    killed_dir = tmp_path / "killed"
    killed_dir.mkdir()
    out, sent, killed = _record(killed_dir, 3.5, ("--split-seconds", "1"))
    files = log_files(out)
    assert [check_log(f) is None for f in files] == [True] * (len(files) - 1) + [False]
    fixed = killed_dir / "fixed.mcap"
    result = recover(out, fixed)
    assert len(result.files) == len(files)
    got = [decode(m.payload).message.plan_seq
           for m in read_log_set(log_files(fixed), lambda topic: topic == "fleet/auv1/state")]
    assert got == list(range(len(got)))
    lost_from = sent[len(got)] if len(got) < len(sent) else killed
    assert killed - lost_from <= 1.0, (len(got), len(sent))
