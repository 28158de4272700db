"""A real outside client: zenoh-cli prints the fleet's messages through our decoder plugin."""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import zenoh

from protocols.mavlink_codec import MavlinkSender, Telemetry
from protocols.messages import VehicleState, encode
from protocols.zenoh_bus import Endpoints, zenoh_config

ZENOH = shutil.which("zenoh") or str(Path(sys.executable).parent / "zenoh")


def _wait(condition, what: str, timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.05)


def _connect(port: int, cli: subprocess.Popen) -> zenoh.Session:
    """A session to the CLI's peer, retried until it listens (or the CLI exits)."""
    deadline = time.monotonic() + 30.0
    while True:
        try:
            return zenoh.open(zenoh_config(Endpoints(connect=(f"tcp/127.0.0.1:{port}",),
                                                     connect_timeout_s=1.0)))
        except zenoh.ZError:
            assert cli.poll() is None and time.monotonic() < deadline, "the CLI never listened"


@pytest.mark.slow
def test_zenoh_cli_subscribe_prints_readable_fleet_messages():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    cli = subprocess.Popen([ZENOH, "--mode", "peer", "--listen", f"tcp/127.0.0.1:{port}",
                            "--cfg", "scouting/multicast/enabled:false", "subscribe",
                            "-k", "fleet/**", "--decoder", "fleet"],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                           env={**os.environ, "PYTHONUNBUFFERED": "1"})
    printed: list[str] = []
    reader = threading.Thread(target=lambda: printed.extend(iter(cli.stdout.readline, "")),
                              daemon=True)
    reader.start()
    try:
        session = _connect(port, cli)
        publisher = session.declare_publisher("fleet/auv1/state")
        _wait(lambda: publisher.matching_status.matching, "the CLI's subscription to arrive")
        p = np.array([10.0, 20.0, -5.0])
        state = VehicleState("auv1", "auv", p, p * 0, 0.2, 1.5, 42.0, "following", 1, 3)
        publisher.put(encode(state, "auv1", 7, 5 * 10**9))
        frame = MavlinkSender(2).telemetry(Telemetry(5.0, "auv", "following", p, p * 0, 0.2,
                                                     1.5, 42.0))[0]
        session.put("fleet/auv1/mavlink", frame)
        publisher.put(b"\x00garbage")
        session.close()
        _wait(lambda: len([x for x in printed if x.strip()]) >= 3, "the CLI to print three lines")
    finally:
        cli.terminate()
        cli.wait(timeout=20)
        reader.join(timeout=5)
        err = cli.stderr.read()
    out = "".join(printed)
    lines = [json.loads(line) for line in out.splitlines() if line.strip()]
    assert len(lines) == 3, (out, err[-1000:])
    assert lines[0]["kind"] == "state" and lines[0]["body"]["position"] == [10.0, 20.0, -5.0]
    assert lines[0]["sender"] == "auv1" and lines[0]["stamp_ns"] == 5 * 10**9
    assert lines[1]["mavlink"] == "HEARTBEAT" and lines[1]["system"] == 2
    assert "invalid" in lines[2]
