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
from agents.telemetry import MavlinkTelemetry
from protocols.mavlink_codec import (CUSTOM_MODES, MavlinkReceiver, MavlinkSender, Telemetry,
                                     fleet_key, fleet_mode, mission_indices, system_id)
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
    assert rx.counts == {"accepted": 9}
    assert set(got) == {"HEARTBEAT", "GLOBAL_POSITION_INT", "GPS_RAW_INT", "LOCAL_POSITION_NED",
                        "ATTITUDE", "VFR_HUD", "SCALED_PRESSURE", "BATTERY_STATUS",
                        "MISSION_CURRENT"}
    hb = got["HEARTBEAT"]
    assert hb.get_srcSystem() == 3 and hb.type == mavutil.mavlink.MAV_TYPE_SUBMARINE
    assert fleet_mode(hb.type, hb.custom_mode) == "following"
    assert mavutil.mode_string_v10(hb) == "AUTO"
    lat, lon = origin.to_geodetic(1000.0, 2000.0)
    gp = got["GLOBAL_POSITION_INT"]
    assert gp.lat == round(float(lat) * 1e7) and gp.lon == round(float(lon) * 1e7)
    assert gp.alt == -30000 and (gp.vx, gp.vy) == (50, 100)     # NED: north 0.5, east 1.0 m/s
    ned = got["LOCAL_POSITION_NED"]
    assert (ned.x, ned.y, ned.z) == pytest.approx((2000.0, 1000.0, 30.0))
    assert got["ATTITUDE"].yaw == pytest.approx(math.radians(60.0))   # 30 deg from east = 060
    assert got["SCALED_PRESSURE"].press_abs == pytest.approx(1013.25 + 3000.0)
    assert got["BATTERY_STATUS"].energy_consumed == 50
    mc = got["MISSION_CURRENT"]            # no mission sent yet
    assert (mc.seq, mc.total, mc.mission_state) == (0, 65535,
                                                    mavutil.mavlink.MISSION_STATE_NO_MISSION)


def test_an_asv_reports_as_a_surface_boat_and_the_plan_as_a_mission():
    tx = MavlinkSender(1)
    hb, _ = _decode(tx.telemetry(Telemetry(**{**SAMPLE.__dict__, "kind": "asv"})))
    assert hb["HEARTBEAT"].type == mavutil.mavlink.MAV_TYPE_SURFACE_BOAT
    path = np.column_stack([np.linspace(0, 5000, 300), np.zeros(300), np.zeros(300)])
    rx = MavlinkReceiver()
    msgs = [m for f in tx.mission(path) for m in rx.parse(f)]
    assert msgs[0].get_type() == "MISSION_COUNT" and msgs[0].count == 50
    items = [m for m in msgs if m.get_type() == "MISSION_ITEM_INT"]
    assert [m.seq for m in items] == list(range(50))
    assert [m.current for m in items] == [0, 1] + [0] * 48    # on segment 0: heading for 1


def test_signing_rejects_unsigned_and_wrongly_signed_frames():
    key = fleet_key("fleet secret")
    signed = MavlinkSender(5, key=key).telemetry(SAMPLE)
    got, rx = _decode(signed, key)
    assert rx.counts["accepted"] == 9 and "HEARTBEAT" in got
    _, wrong = _decode(signed, fleet_key("another fleet"))
    assert wrong.counts == {"bad-signature": 9, "accepted": 0}
    _, unsigned = _decode(MavlinkSender(5).telemetry(SAMPLE), key)
    assert unsigned.counts == {"unsigned": 9, "accepted": 0}


def test_bytes_that_are_not_mavlink_are_counted_not_fatal():
    rx = MavlinkReceiver()
    for junk in (b"", b"\x00" * 40, b"\xfd\xff" + bytes(range(200)), b"hello"):
        rx.parse(junk)
    assert rx.counts["accepted"] == 0 and rx.counts["unparsable"] >= 3
    assert rx.parse(MavlinkSender(1).telemetry(SAMPLE)[0])[0].get_type() == "HEARTBEAT"


def _sample(**changes) -> Telemetry:
    return Telemetry(**{**SAMPLE.__dict__, **changes})


def test_climb_is_positive_when_the_vehicle_ascends():
    # z is up (DESIGN.md section 2): an AUV at 30 m rising at 0.5 m/s
    got, _ = _decode(MavlinkSender(1).telemetry(_sample(velocity=np.array([0.0, 0.0, 0.5]))))
    assert got["VFR_HUD"].climb == pytest.approx(0.5)             # MAVLink: climb rate, up
    assert got["VFR_HUD"].alt == pytest.approx(-30.0)
    assert got["GLOBAL_POSITION_INT"].vz == -50                   # cm/s, positive down
    assert got["LOCAL_POSITION_NED"].vz == pytest.approx(-0.5)    # NED: down
    sinking, _ = _decode(MavlinkSender(1).telemetry(_sample(velocity=np.array([0.0, 0.0, -0.2]))))
    assert sinking["VFR_HUD"].climb == pytest.approx(-0.2)
    assert sinking["GLOBAL_POSITION_INT"].vz == 20


def test_heading_and_course_over_ground_are_separate_fields():
    # an ASV at the surface heading north (90 deg from east), set east by the current
    north_east = _sample(kind="asv", position=np.array([0.0, 0.0, 0.0]),
                         heading=math.radians(90.0), velocity=np.array([1.0, 0.0, 0.0]))
    got, _ = _decode(MavlinkSender(1).telemetry(north_east))
    assert got["GLOBAL_POSITION_INT"].hdg == 0                    # vehicle heading, cdeg
    assert got["VFR_HUD"].heading == 0 and got["ATTITUDE"].yaw == pytest.approx(0.0)
    gps = got["GPS_RAW_INT"]
    assert gps.fix_type == mavutil.mavlink.GPS_FIX_TYPE_3D_FIX
    assert (gps.cog, gps.vel) == (9000, 100)                      # course over ground east
    # heading west, going south-south-west over ground
    west = _sample(kind="asv", position=np.array([0.0, 0.0, 0.0]), heading=math.pi,
                   velocity=np.array([-0.5, -1.0, 0.0]))
    got, _ = _decode(MavlinkSender(1).telemetry(west))
    assert got["GLOBAL_POSITION_INT"].hdg == 27000 and got["VFR_HUD"].heading == 270
    course = math.degrees(math.atan2(-0.5, -1.0)) + 360.0          # from north, clockwise
    assert got["GPS_RAW_INT"].cog == round(course * 100) == 20657
    # heading 30 deg east of north (60 deg from east): 3000 cdeg, never 36000
    got, _ = _decode(MavlinkSender(1).telemetry(_sample(heading=math.radians(60.0))))
    assert got["GLOBAL_POSITION_INT"].hdg == 3000
    got, _ = _decode(MavlinkSender(1).telemetry(_sample(heading=math.radians(90.0 + 1e-7))))
    assert got["GLOBAL_POSITION_INT"].hdg == 0


def test_course_is_unknown_when_still_and_there_is_no_fix_under_water():
    still = _sample(kind="asv", position=np.array([5.0, 5.0, 0.0]), velocity=np.zeros(3))
    got, _ = _decode(MavlinkSender(1).telemetry(still))
    assert got["GPS_RAW_INT"].cog == 65535 and got["GPS_RAW_INT"].vel == 0
    assert got["GLOBAL_POSITION_INT"].hdg == 6000                 # the heading stays known
    got, _ = _decode(MavlinkSender(1).telemetry(SAMPLE))          # an AUV at 30 m
    gps = got["GPS_RAW_INT"]
    assert gps.fix_type == mavutil.mavlink.GPS_FIX_TYPE_NO_FIX
    assert (gps.lat, gps.lon, gps.cog, gps.vel) == (0, 0, 65535, 65535)
    assert got["GLOBAL_POSITION_INT"].lat != 0                    # the navigation estimate


def _mission(tx: MavlinkSender, path: np.ndarray, segment: int = 0):
    rx = MavlinkReceiver()
    msgs = [m for f in tx.mission(path, segment) for m in rx.parse(f)]
    return msgs[0], [m for m in msgs if m.get_type() == "MISSION_ITEM_INT"]


def test_mission_current_indexes_the_item_being_flown_of_the_mission_sent():
    origin = GeodeticOrigin(60.0, 5.0)
    tx = MavlinkSender(1, origin)
    path = np.column_stack([np.linspace(0, 5000, 300), np.zeros(300), np.full(300, -20.0)])
    count, items = _mission(tx, path)
    assert count.count == len(items) == 50 and [m.seq for m in items] == list(range(50))
    assert [m.current for m in items].index(1) == 1               # heading for item 1

    def current(segment, mode="following"):
        got, _ = _decode(tx.telemetry(_sample(mode=mode, segment=segment)))
        return got["MISSION_CURRENT"]

    def x_of(item):
        return origin.to_local(item.x / 1e7, item.y / 1e7)[0]

    for segment in (0, 1, 57, 100, 297, 298):
        mc = current(segment)
        assert mc.total == 49 and mc.mission_state == mavutil.mavlink.MISSION_STATE_ACTIVE
        target = path[segment + 1, 0]                             # the end of the segment
        assert x_of(items[mc.seq]) >= target - 0.05                # the item is still ahead
        assert x_of(items[mc.seq - 1]) < target - 0.05             # and the one before is not
    assert current(100).seq == 17                                 # point 104 of 300
    assert current(298).seq == 49 == current(5, "arrived").seq
    assert current(5, "arrived").mission_state == mavutil.mavlink.MISSION_STATE_COMPLETE
    assert current(5, "holding").mission_state == mavutil.mavlink.MISSION_STATE_PAUSED
    # a short plan is sent whole: on segment k the vehicle heads for item k + 1
    count, items = _mission(tx, path[:7], segment=2)
    assert count.count == 7 and [m.current for m in items] == [0, 0, 0, 1, 0, 0, 0]
    assert (current(2).seq, current(2).total) == (3, 6)
    assert list(mission_indices(7)) == list(range(7))


class _Agent:
    """What :class:`MavlinkTelemetry` reads of a :class:`agents.agent.VehicleAgent`."""

    def __init__(self, track):
        self.track, self.mode, self.last_steer = track, "following", None
        self.state = type("State", (), {"hint": 0})()
        self.settings = type("Settings", (), {"kind": "auv"})()


class _Bus:
    def __init__(self):
        self.frames = []

    def publish(self, key, payload):
        self.frames.append(payload)


def test_the_agent_resends_the_mission_when_its_own_replanning_changes_the_track():
    from agents.guidance import Track
    from protocols.messages import NavSample

    def track(n):
        pts = np.column_stack([np.linspace(0, 1000, n), np.zeros(n), np.zeros(n)])
        return Track(pts, np.linspace(0, 1000, n), 1.0, pts[-1], 1000.0)
    bus = _Bus()
    sink = MavlinkTelemetry(MavlinkSender(1), bus, "auv1", 1.0)
    agent = _Agent(track(120))
    nav = NavSample("auv1", 0, np.zeros(3), np.zeros(3), 0.0, np.zeros(3), 0.0, 1.0)

    def tick(seconds):
        bus.frames.clear()
        sink(agent, nav, seconds * 10**9)
        rx = MavlinkReceiver()
        return [m for f in bus.frames for m in rx.parse(f)]
    agent.state.hint = 60
    first = tick(1)
    assert [m.count for m in first if m.get_type() == "MISSION_COUNT"] == [50]
    assert [m.seq for m in first if m.get_type() == "MISSION_CURRENT"] == [25]   # point 61
    assert not [m for m in tick(2) if m.get_type() == "MISSION_COUNT"]          # same track
    agent.track = track(9)                 # a local re-plan: no new coordinator plan applied
    agent.state.hint = 0
    again = tick(3)
    kinds = [m.get_type() for m in again]
    assert kinds.index("MISSION_COUNT") < kinds.index("MISSION_CURRENT")
    assert [m.count for m in again if m.get_type() == "MISSION_COUNT"] == [9]
    mc = next(m for m in again if m.get_type() == "MISSION_CURRENT")
    assert (mc.seq, mc.total) == (1, 8) and sink.missions == 2


def test_every_mode_has_a_one_to_one_number_that_pymavlink_names():
    for kind, vehicle_type in (("auv", mavutil.mavlink.MAV_TYPE_SUBMARINE),
                               ("asv", mavutil.mavlink.MAV_TYPE_SURFACE_BOAT)):
        table = CUSTOM_MODES[vehicle_type]
        assert set(table) == set(MODES)
        assert len({n for n, _ in table.values()}) == len(MODES)
        for mode, (number, name) in table.items():
            got, _ = _decode(MavlinkSender(1).telemetry(_sample(kind=kind, mode=mode)))
            hb = got["HEARTBEAT"]
            assert hb.custom_mode == number and fleet_mode(hb.type, hb.custom_mode) == mode
            assert mavutil.mode_string_v10(hb) == name
    assert fleet_mode(mavutil.mavlink.MAV_TYPE_SUBMARINE, 12345) is None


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


@pytest.mark.slow
@pytest.mark.skipif(not MAVPROXY.exists(), reason="MAVProxy not installed (make install adds it)")
def test_mavproxy_names_our_modes(tmp_path):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    gcs = subprocess.Popen([sys.executable, str(MAVPROXY), "--master", f"udpin:127.0.0.1:{port}",
                            "--daemon", "--non-interactive", "--state-basedir", str(tmp_path)],
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                           cwd=tmp_path)
    tx = MavlinkSender(1)
    try:
        time.sleep(2.0)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as out:
            # MAVProxy announces a mode at most every 2 s: each mode is held for 3 s
            for mode in ("following", "holding", "lost-link"):
                for _ in range(15):
                    out.sendto(tx.telemetry(_sample(mode=mode))[0], ("127.0.0.1", port))
                    time.sleep(0.2)
        time.sleep(0.5)
    finally:
        gcs.terminate()
        text, _ = gcs.communicate(timeout=30)
    for name in ("AUTO", "POSHOLD", "ALT_HOLD"):
        assert f"Mode {name}" in text, text[-2000:]
