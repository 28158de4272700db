"""MAVLink 2 telemetry: real pymavlink bytes, signing, and a real mavutil ground station."""

from __future__ import annotations

import math
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil

from protocols.geodesy import GeodeticOrigin
from protocols.mavlink_codec import MavlinkReceiver, MavlinkSender, Telemetry, fleet_key, system_id
from protocols.messages import MODES

MINI = Path(__file__).parents[1] / "data" / "mini-fleet.toml"
SAMPLE = Telemetry(100.0, "auv", "following", np.array([1000.0, 2000.0, -30.0]),
                   np.array([1.0, 0.5, 0.0]), math.radians(30.0), 1.4, 5000.0, 2)


def _decode(frames, key=None):
    rx = MavlinkReceiver(key)
    return {m.get_type(): m for f in frames for m in rx.parse(f)}, rx


def test_telemetry_frames_carry_position_attitude_depth_and_energy_in_mavlink_frames():
    origin = GeodeticOrigin(60.25, 4.90)
    frames = MavlinkSender(system_id(2), origin).telemetry(SAMPLE)
    got, rx = _decode(frames)
    assert rx.counts == {"accepted": 8}
    assert set(got) == {"HEARTBEAT", "GLOBAL_POSITION_INT", "LOCAL_POSITION_NED", "ATTITUDE",
                        "VFR_HUD", "SCALED_PRESSURE", "BATTERY_STATUS", "MISSION_CURRENT"}
    hb = got["HEARTBEAT"]
    assert hb.get_srcSystem() == 3 and hb.type == mavutil.mavlink.MAV_TYPE_SUBMARINE
    assert MODES[hb.custom_mode] == "following"
    lat, lon = origin.to_geodetic(1000.0, 2000.0)
    gp = got["GLOBAL_POSITION_INT"]
    assert gp.lat == round(float(lat) * 1e7) and gp.lon == round(float(lon) * 1e7)
    assert gp.alt == -30000 and (gp.vx, gp.vy) == (50, 100)     # NED: north 0.5, east 1.0 m/s
    ned = got["LOCAL_POSITION_NED"]
    assert (ned.x, ned.y, ned.z) == pytest.approx((2000.0, 1000.0, 30.0))
    assert got["ATTITUDE"].yaw == pytest.approx(math.radians(60.0))   # 30 deg from east = 060
    assert got["SCALED_PRESSURE"].press_abs == pytest.approx(1013.25 + 3000.0)
    assert got["BATTERY_STATUS"].energy_consumed == 50
    assert got["MISSION_CURRENT"].seq == 2


def test_an_asv_reports_as_a_surface_boat_and_the_plan_as_a_mission():
    tx = MavlinkSender(1)
    hb, _ = _decode(tx.telemetry(Telemetry(**{**SAMPLE.__dict__, "kind": "asv"})))
    assert hb["HEARTBEAT"].type == mavutil.mavlink.MAV_TYPE_SURFACE_BOAT
    path = np.column_stack([np.linspace(0, 5000, 300), np.zeros(300), np.zeros(300)])
    rx = MavlinkReceiver()
    msgs = [m for f in tx.mission(path) for m in rx.parse(f)]
    assert msgs[0].get_type() == "MISSION_COUNT" and msgs[0].count == 50
    items = [m for m in msgs if m.get_type() == "MISSION_ITEM_INT"]
    assert [m.seq for m in items] == list(range(50)) and items[0].current == 1


def test_signing_rejects_unsigned_and_wrongly_signed_frames():
    key = fleet_key("fleet secret")
    signed = MavlinkSender(5, key=key).telemetry(SAMPLE)
    got, rx = _decode(signed, key)
    assert rx.counts["accepted"] == 8 and "HEARTBEAT" in got
    _, wrong = _decode(signed, fleet_key("another fleet"))
    assert wrong.counts == {"bad-signature": 8, "accepted": 0}
    _, unsigned = _decode(MavlinkSender(5).telemetry(SAMPLE), key)
    assert unsigned.counts == {"unsigned": 8, "accepted": 0}


def test_bytes_that_are_not_mavlink_are_counted_not_fatal():
    rx = MavlinkReceiver()
    for junk in (b"", b"\x00" * 40, b"\xfd\xff" + bytes(range(200)), b"hello"):
        rx.parse(junk)
    assert rx.counts["accepted"] == 0 and rx.counts["unparsable"] >= 3
    assert rx.parse(MavlinkSender(1).telemetry(SAMPLE)[0])[0].get_type() == "HEARTBEAT"


@pytest.mark.slow
def test_a_mavutil_ground_station_sees_every_vehicle_of_a_live_run(tmp_path):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}")
    seen: dict[int, set] = {}
    done = threading.Event()

    def listen():
        while not done.is_set():
            m = gcs.recv_match(blocking=True, timeout=0.5)
            if m is not None and m.get_type() != "BAD_DATA":
                seen.setdefault(m.get_srcSystem(), set()).add(m.get_type())
    thread = threading.Thread(target=listen, daemon=True)
    thread.start()
    proc = subprocess.run([sys.executable, "-m", "fleet", "run", str(MINI), "--out", str(tmp_path),
                           "--mavlink-udp", f"127.0.0.1:{port}"],
                          capture_output=True, text=True, timeout=300)
    time.sleep(0.5)
    done.set()
    thread.join(timeout=5)
    gcs.close()
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert set(seen) == {1, 2, 3}                                  # asv1, auv1, auv2
    for types in seen.values():
        assert {"HEARTBEAT", "GLOBAL_POSITION_INT", "BATTERY_STATUS", "MISSION_ITEM_INT",
                "NAMED_VALUE_FLOAT"} <= types


MAVPROXY = Path(sys.executable).parent / "mavproxy.py"


@pytest.mark.slow
@pytest.mark.skipif(not MAVPROXY.exists(), reason="MAVProxy not installed (make install adds it)")
def test_mavproxy_headless_detects_every_vehicle(tmp_path):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    gcs = subprocess.Popen([sys.executable, str(MAVPROXY), "--master", f"udpin:127.0.0.1:{port}",
                            "--daemon", "--non-interactive", "--state-basedir", str(tmp_path)],
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                           cwd=tmp_path)
    try:
        time.sleep(2.0)
        run = subprocess.run([sys.executable, "-m", "fleet", "run", str(MINI), "--out",
                              str(tmp_path / "run"), "--mavlink-udp", f"127.0.0.1:{port}"],
                             capture_output=True, text=True, timeout=300)
        time.sleep(1.0)
    finally:
        gcs.terminate()
        out, _ = gcs.communicate(timeout=30)
    assert run.returncode == 0, run.stderr[-1500:]
    for sysid in (1, 2, 3):
        assert f"Detected vehicle {sysid}:1" in out, out[-2000:]
