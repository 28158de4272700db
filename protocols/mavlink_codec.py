"""MAVLink 2 telemetry of one vehicle, encoded with pymavlink without a serial link.

Frames (one system id per vehicle, component 1): HEARTBEAT (MAV_TYPE_SUBMARINE for an AUV,
MAV_TYPE_SURFACE_BOAT for an ASV; custom_mode from :data:`CUSTOM_MODES`, numbered as ArduSub
and ArduRover number their modes so that a ground station names them), GLOBAL_POSITION_INT
(from the scenario's geodetic origin; ``hdg`` the vehicle's heading), GPS_RAW_INT (``cog`` the
course over ground; no fix under water), LOCAL_POSITION_NED, ATTITUDE, VFR_HUD (``climb``
positive up), SCALED_PRESSURE (depth as pressure, 1 dbar per metre), BATTERY_STATUS (energy
used, (5-9), in hJ with the drag constant K in J s^2/m^3), MISSION_CURRENT (the item of the
mission last sent that the vehicle is heading for), the plan as MISSION_COUNT +
MISSION_ITEM_INT waypoints, and planner figures as NAMED_VALUE_FLOAT. Frames conversion
between the local frame (x east, y north, z up, heading from east counter-clockwise) and NED
happens here only (DESIGN.md section 2).

Signing (MAVLink 2): with a 32-byte fleet key every outgoing frame is signed; a
:class:`MavlinkReceiver` holding the key rejects unsigned and wrongly signed frames and counts
them. A bare pymavlink ``MAVLink`` object has no ``setup_signing``: its ``signing`` fields are
set directly.
"""

from __future__ import annotations

import hashlib
import math
import os
import time
from collections import Counter
from dataclasses import dataclass

import numpy as np

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common as mav

from protocols.geodesy import GeodeticOrigin
from protocols.vehicles import VehicleKind

DEFAULT_ORIGIN = GeodeticOrigin(0.0, 0.0)
SIGNING_EPOCH = 1420070400  # 2015-01-01 00:00 UTC, MAVLink's signing timestamp origin
MAX_WAYPOINTS = 50
UNKNOWN_U16 = 0xFFFF     # MAVLink's "unknown" for a uint16 field (hdg, cog, eph, vel, ...)
UNKNOWN_U8 = 0xFF
SURFACE_Z = -0.5         # m: shallower than this an antenna is out of the water (GPS fix)
MIN_COURSE_SPEED = 0.01  # m/s over ground: slower than this the course is unknown

# Our modes as HEARTBEAT custom_mode numbers, per MAV_TYPE. The numbers are ArduSub's (AUV,
# MAV_TYPE_SUBMARINE) and ArduRover's (ASV, MAV_TYPE_SURFACE_BOAT), whose tables pymavlink and
# so MAVProxy (and QGroundControl's ArduPilot plugin) use to name a vehicle's mode: each of our
# modes takes the number of the ArduPilot mode that does what it does. Both tables are
# one-to-one, so :func:`fleet_mode` gives our mode back.
CUSTOM_MODES: dict[int, dict[str, tuple[int, str]]] = {
    mav.MAV_TYPE_SUBMARINE: {
        "idle": (19, "MANUAL"), "surveying": (0, "STABILIZE"), "waiting-plan": (4, "GUIDED"),
        "following": (3, "AUTO"), "holding": (16, "POSHOLD"), "surfacing": (9, "SURFACE"),
        "arrived": (7, "CIRCLE"), "lost-link": (2, "ALT_HOLD")},
    mav.MAV_TYPE_SURFACE_BOAT: {
        "idle": (16, "INITIALISING"), "surveying": (2, "LEARNING"), "waiting-plan": (15, "GUIDED"),
        "following": (10, "AUTO"), "holding": (5, "LOITER"), "surfacing": (11, "RTL"),
        "arrived": (9, "CIRCLE"), "lost-link": (4, "HOLD")},
}


def fleet_key(secret: str) -> bytes:
    """The 32-byte MAVLink signing key from a fleet passphrase.

    Parameters
    ----------
    secret : str
        The passphrase (``FLEET_MAVLINK_KEY``).

    Returns
    -------
    bytes
        Its SHA-256 digest.
    """
    return hashlib.sha256(secret.encode()).digest()


def mav_type(kind: str) -> int:
    """MAV_TYPE_SUBMARINE for an AUV, MAV_TYPE_SURFACE_BOAT for an ASV."""
    return mav.MAV_TYPE_SUBMARINE if kind == VehicleKind.AUV else mav.MAV_TYPE_SURFACE_BOAT


def custom_mode(kind: str, mode: str) -> int:
    """The HEARTBEAT custom_mode of one of our modes (:data:`CUSTOM_MODES`).

    Parameters
    ----------
    kind : str
        ``auv`` or ``asv``.
    mode : str
        One of :data:`protocols.messages.MODES`.

    Returns
    -------
    int
        The number.
    """
    return CUSTOM_MODES[mav_type(kind)][mode][0]


def fleet_mode(vehicle_type: int, number: int) -> str | None:
    """Our mode from a HEARTBEAT's type and custom_mode (None for a number not in the table)."""
    for mode, (n, _) in CUSTOM_MODES.get(vehicle_type, {}).items():
        if n == number:
            return mode
    return None


def mission_indices(n_points: int) -> np.ndarray:
    """Which of a plan's ``n_points`` points the mission sends: all of them, or
    :data:`MAX_WAYPOINTS` of them evenly spread, first and last included."""
    if n_points <= MAX_WAYPOINTS:
        return np.arange(n_points)
    return np.unique(np.linspace(0, n_points - 1, MAX_WAYPOINTS).round().astype(int))


def mission_seq(indices: np.ndarray, segment: int) -> int:
    """The mission item a vehicle on plan segment ``segment`` (from point ``segment`` to
    ``segment + 1``) is heading for: the first sent point at or after ``segment + 1``.

    Parameters
    ----------
    indices : ndarray of int
        The plan points the mission holds (:func:`mission_indices`), increasing.
    segment : int
        The segment of the plan being followed.

    Returns
    -------
    int
        The item's sequence number, in 0 .. len(indices) - 1.
    """
    k = int(np.searchsorted(indices, segment + 1, side="left"))
    return max(0, min(k, len(indices) - 1))


def system_id(index: int) -> int:
    """The MAVLink system id of a vehicle.

    Parameters
    ----------
    index : int
        The vehicle's number in the scenario, from 0.

    Returns
    -------
    int
        1 + index, in 1..250.

    Raises
    ------
    ValueError
        For more than 250 vehicles.
    """
    if not 0 <= index < 250:
        raise ValueError(f"MAVLink has system ids for 250 vehicles, not {index + 1}")
    return index + 1


@dataclass(frozen=True)
class Telemetry:
    """One sample of what a vehicle tells its ground station (local frame, SI units).

    Attributes
    ----------
    t : float
        Sim time, s.
    kind : str
        ``auv`` or ``asv``.
    mode : str
        The agent's mode, one of :data:`protocols.messages.MODES`.
    position, velocity : ndarray, shape (3,)
        m and m/s over ground, x east, y north, z up.
    heading : float
        rad, from east counter-clockwise.
    speed_water : float
        m/s through the water.
    energy : float
        Energy used so far, (5-9).
    segment : int
        The segment of the plan (the track whose points were last sent as the mission) being
        followed; MISSION_CURRENT reports the mission item it leads to.
    """

    t: float
    kind: str
    mode: str
    position: np.ndarray
    velocity: np.ndarray
    heading: float
    speed_water: float
    energy: float
    segment: int = 0


class MavlinkSender:
    """Encodes one vehicle's telemetry as MAVLink 2 frames (bytes), optionally signed.

    Parameters
    ----------
    system : int
        Its system id (:func:`system_id`).
    origin : GeodeticOrigin, optional
        Where local x = y = 0 is (0 N, 0 E when None).
    key : bytes, optional
        The 32-byte signing key (:func:`fleet_key`); frames go unsigned without one.
    link_id : int
        The signing link id.
    """

    def __init__(self, system: int, origin: GeodeticOrigin | None = None,
                 key: bytes | None = None, link_id: int = 0) -> None:
        self.origin = origin or DEFAULT_ORIGIN
        self.link = mav.MAVLink(None, srcSystem=system, srcComponent=1)
        self.link.robust_parsing = True
        self.mission_points: np.ndarray | None = None   # plan points of the mission last sent
        if key is not None:
            if len(key) != 32:
                raise ValueError("a MAVLink signing key has 32 bytes")
            s = self.link.signing
            s.secret_key = key
            s.link_id = link_id
            s.sign_outgoing = True
            s.timestamp = int((time.time() - SIGNING_EPOCH) * 1e5)

    def _pack(self, message) -> bytes:
        return message.pack(self.link)

    def _latlon(self, position: np.ndarray) -> tuple[int, int]:
        lat, lon = self.origin.to_geodetic(position[0], position[1])
        return int(round(float(lat) * 1e7)), int(round(float(lon) * 1e7))

    def telemetry(self, s: Telemetry) -> list[bytes]:
        """The periodic frames for one sample.

        Parameters
        ----------
        s : Telemetry
            The sample.

        Returns
        -------
        list of bytes
            HEARTBEAT, GLOBAL_POSITION_INT, GPS_RAW_INT, LOCAL_POSITION_NED, ATTITUDE,
            VFR_HUD, SCALED_PRESSURE, BATTERY_STATUS and MISSION_CURRENT frames.
        """
        ms = int(s.t * 1000) & 0xFFFFFFFF
        x, y, z = (float(v) for v in s.position)
        vx, vy, vz = (float(v) for v in s.velocity)
        yaw = (math.pi / 2 - s.heading + math.pi) % (2 * math.pi) - math.pi   # NED yaw
        heading_cdeg = int(round(math.degrees(yaw % (2 * math.pi)) * 100)) % 36000
        lat, lon = self._latlon(s.position)
        ground = math.hypot(vx, vy)
        course_cdeg = (int(round(math.degrees(math.atan2(vx, vy) % (2 * math.pi)) * 100)) % 36000
                       if ground >= MIN_COURSE_SPEED else UNKNOWN_U16)
        status = {"following": mav.MAV_STATE_ACTIVE, "arrived": mav.MAV_STATE_STANDBY,
                  "lost-link": mav.MAV_STATE_CRITICAL}.get(s.mode, mav.MAV_STATE_STANDBY)
        base = mav.MAV_MODE_FLAG_AUTO_ENABLED | mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        depth = max(0.0, -z)
        fixed = z >= SURFACE_Z
        return [
            self._pack(mav.MAVLink_heartbeat_message(
                mav_type(s.kind), mav.MAV_AUTOPILOT_GENERIC, base, custom_mode(s.kind, s.mode),
                status, 3)),
            self._pack(mav.MAVLink_global_position_int_message(
                ms, lat, lon, int(round(z * 1000)), int(round(z * 1000)),
                _cm(vy), _cm(vx), _cm(-vz), heading_cdeg)),
            self._pack(mav.MAVLink_gps_raw_int_message(
                int(s.t * 1e6), mav.GPS_FIX_TYPE_3D_FIX if fixed else mav.GPS_FIX_TYPE_NO_FIX,
                lat if fixed else 0, lon if fixed else 0, int(round(z * 1000)) if fixed else 0,
                UNKNOWN_U16, UNKNOWN_U16,
                min(int(round(ground * 100)), UNKNOWN_U16 - 1) if fixed else UNKNOWN_U16,
                course_cdeg if fixed else UNKNOWN_U16, UNKNOWN_U8)),
            self._pack(mav.MAVLink_local_position_ned_message(ms, y, x, -z, vy, vx, -vz)),
            self._pack(mav.MAVLink_attitude_message(ms, 0.0, 0.0, yaw, 0.0, 0.0, 0.0)),
            self._pack(mav.MAVLink_vfr_hud_message(s.speed_water, ground,
                                                   int(round(math.degrees(yaw))) % 360,
                                                   0, z, vz)),
            self._pack(mav.MAVLink_scaled_pressure_message(ms, 1013.25 + 100.0 * depth, 0.0,
                                                           1500)),
            self._pack(mav.MAVLink_battery_status_message(
                0, mav.MAV_BATTERY_FUNCTION_PROPULSION, mav.MAV_BATTERY_TYPE_LION, 1500,
                [65535] * 10, -1, -1, int(min(s.energy / 100.0, 2**31 - 1)), -1)),
            self._pack(self._mission_current(s)),
        ]

    def _mission_current(self, s: Telemetry):
        """MISSION_CURRENT against the mission last sent: ``seq`` the item being flown to,
        ``total`` the items after the first (the plan's start, where the vehicle is when the
        plan begins, counted as ArduPilot counts its home item: on the last item
        seq == total), ``mission_state`` from the mode."""
        if self.mission_points is None:
            return mav.MAVLink_mission_current_message(0, UNKNOWN_U16,
                                                       mav.MISSION_STATE_NO_MISSION)
        state = {"following": mav.MISSION_STATE_ACTIVE, "holding": mav.MISSION_STATE_PAUSED,
                 "lost-link": mav.MISSION_STATE_PAUSED,
                 "arrived": mav.MISSION_STATE_COMPLETE}.get(s.mode, mav.MISSION_STATE_UNKNOWN)
        last = len(self.mission_points) - 1
        seq = last if s.mode == "arrived" else mission_seq(self.mission_points, s.segment)
        return mav.MAVLink_mission_current_message(seq, last, state)

    def mission(self, waypoints: np.ndarray, segment: int = 0) -> list[bytes]:
        """The plan as MISSION_COUNT and MISSION_ITEM_INT (global frame, depth as altitude).
        Later MISSION_CURRENT frames refer to this mission.

        Parameters
        ----------
        waypoints : ndarray, shape (K, 3)
            Plan points, m; more than :data:`MAX_WAYPOINTS` are thinned evenly
            (:func:`mission_indices`).
        segment : int
            The plan segment being followed now: the item it leads to is marked current.

        Returns
        -------
        list of bytes
            The frames.
        """
        pts = np.asarray(waypoints, float)
        self.mission_points = mission_indices(len(pts))
        pts = pts[self.mission_points]
        now = mission_seq(self.mission_points, segment)
        frames = [self._pack(mav.MAVLink_mission_count_message(0, 0, len(pts)))]
        for k, p in enumerate(pts):
            lat, lon = self._latlon(p)
            frames.append(self._pack(mav.MAVLink_mission_item_int_message(
                0, 0, k, mav.MAV_FRAME_GLOBAL_INT, mav.MAV_CMD_NAV_WAYPOINT, int(k == now), 1,
                0.0, 0.0, 0.0, float("nan"), lat, lon, float(p[2]))))
        return frames

    def named(self, t: float, values: dict[str, float]) -> list[bytes]:
        """Planner figures as NAMED_VALUE_FLOAT.

        Parameters
        ----------
        t : float
            Sim time, s.
        values : dict of str to float
            The figures; names are cut to MAVLink's 10 characters, non-finite values dropped.

        Returns
        -------
        list of bytes
            The frames.
        """
        ms = int(t * 1000) & 0xFFFFFFFF
        return [self._pack(mav.MAVLink_named_value_float_message(ms, name[:10].encode(),
                                                                 float(v)))
                for name, v in values.items() if math.isfinite(v)]


def _cm(v: float) -> int:
    return int(max(-32768, min(32767, round(v * 100))))


class MavlinkReceiver:
    """Parses MAVLink frames; with a key, only correctly signed frames pass. Never raises:
    bytes that do not parse, and frames refused for their signature, are counted.

    Parameters
    ----------
    key : bytes, optional
        The 32-byte signing key; without one every well-formed frame passes.
    """

    def __init__(self, key: bytes | None = None) -> None:
        self.link = mav.MAVLink(None)
        self.link.robust_parsing = True
        self.key = key
        if key is not None:
            self.link.signing.secret_key = key
            self.link.signing.allow_unsigned_callback = None
        self.counts: Counter[str] = Counter()

    def parse(self, data: bytes) -> list:
        """The messages that pass; the rest counted in ``counts`` by reason.

        Parameters
        ----------
        data : bytes
            One bus sample: whole frames, usually one.

        Returns
        -------
        list of pymavlink messages
            Those that parsed (and, with a key, were correctly signed).
        """
        data = bytes(data)
        # Each bus sample holds whole frames: a truncated one must not swallow the next sample.
        self.link.buf = bytearray()
        self.link.buf_index = 0
        self.link.expected_length = mav.HEADER_LEN_V1 + 2
        try:
            messages = self.link.parse_buffer(data) or []
        except Exception:  # pymavlink raises on some malformed input despite robust parsing
            self.counts["unparsable"] += 1
            return []
        good = []
        for m in messages:
            kind = m.get_type()
            if kind.startswith("UNKNOWN_"):     # an id outside the dialect: no CRC to check
                self.counts["unknown-message"] += 1
            elif kind != "BAD_DATA":
                good.append(m)
            elif "signature" in str(getattr(m, "reason", "")):
                signed = len(data) > 2 and data[0] == 0xFD and data[2] & 0x01
                self.counts["bad-signature" if signed else "unsigned"] += 1
            else:
                self.counts["unparsable"] += 1
        if data and not messages:   # nothing whole in it: a truncated or foreign frame
            self.counts["unparsable"] += 1
        self.counts["accepted"] += len(good)
        return good
