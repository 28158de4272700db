"""MAVLink 2 telemetry of one vehicle, encoded with pymavlink without a serial link.

Frames (one system id per vehicle, component 1): HEARTBEAT (MAV_TYPE_SUBMARINE for an AUV,
MAV_TYPE_SURFACE_BOAT for an ASV; custom_mode = the agent's mode index in
:data:`protocols.messages.MODES`), GLOBAL_POSITION_INT (from the scenario's geodetic origin),
LOCAL_POSITION_NED, ATTITUDE, VFR_HUD, SCALED_PRESSURE (depth as pressure, 1 dbar per metre),
BATTERY_STATUS (energy used, (5-9), in hJ with the drag constant K in J s^2/m^3),
MISSION_CURRENT, the plan as MISSION_COUNT + MISSION_ITEM_INT waypoints, and planner figures
as NAMED_VALUE_FLOAT. Frames conversion between the local frame (x east, y north, z up,
heading from east counter-clockwise) and NED happens here only (DESIGN.md section 2).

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
from protocols.messages import MODES
from protocols.vehicles import VehicleKind

DEFAULT_ORIGIN = GeodeticOrigin(0.0, 0.0)
SIGNING_EPOCH = 1420070400  # 2015-01-01 00:00 UTC, MAVLink's signing timestamp origin
MAX_WAYPOINTS = 50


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
    waypoint : int
        The plan segment being followed (MISSION_CURRENT).
    """

    t: float
    kind: str
    mode: str
    position: np.ndarray
    velocity: np.ndarray
    heading: float
    speed_water: float
    energy: float
    waypoint: int = 0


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
            HEARTBEAT, GLOBAL_POSITION_INT, LOCAL_POSITION_NED, ATTITUDE, VFR_HUD,
            SCALED_PRESSURE, BATTERY_STATUS and MISSION_CURRENT frames.
        """
        ms = int(s.t * 1000) & 0xFFFFFFFF
        x, y, z = (float(v) for v in s.position)
        vx, vy, vz = (float(v) for v in s.velocity)
        yaw = (math.pi / 2 - s.heading + math.pi) % (2 * math.pi) - math.pi   # NED yaw
        lat, lon = self._latlon(s.position)
        ground = math.hypot(vx, vy)
        course = (math.degrees(math.atan2(vx, vy)) + 360.0) % 360.0
        status = {"following": mav.MAV_STATE_ACTIVE, "arrived": mav.MAV_STATE_STANDBY,
                  "lost-link": mav.MAV_STATE_CRITICAL}.get(s.mode, mav.MAV_STATE_STANDBY)
        vehicle_type = mav.MAV_TYPE_SUBMARINE if s.kind == VehicleKind.AUV \
            else mav.MAV_TYPE_SURFACE_BOAT
        base = mav.MAV_MODE_FLAG_AUTO_ENABLED | mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        depth = max(0.0, -z)
        return [
            self._pack(mav.MAVLink_heartbeat_message(
                vehicle_type, mav.MAV_AUTOPILOT_GENERIC, base, MODES.index(s.mode), status, 3)),
            self._pack(mav.MAVLink_global_position_int_message(
                ms, lat, lon, int(round(z * 1000)), int(round(z * 1000)),
                _cm(vy), _cm(vx), _cm(-vz), int(round(course * 100)) % 36000)),
            self._pack(mav.MAVLink_local_position_ned_message(ms, y, x, -z, vy, vx, -vz)),
            self._pack(mav.MAVLink_attitude_message(ms, 0.0, 0.0, yaw, 0.0, 0.0, 0.0)),
            self._pack(mav.MAVLink_vfr_hud_message(s.speed_water, ground,
                                                   int(round(math.degrees(yaw))) % 360,
                                                   0, z, -vz)),
            self._pack(mav.MAVLink_scaled_pressure_message(ms, 1013.25 + 100.0 * depth, 0.0,
                                                           1500)),
            self._pack(mav.MAVLink_battery_status_message(
                0, mav.MAV_BATTERY_FUNCTION_PROPULSION, mav.MAV_BATTERY_TYPE_LION, 1500,
                [65535] * 10, -1, -1, int(min(s.energy / 100.0, 2**31 - 1)), -1)),
            self._pack(mav.MAVLink_mission_current_message(s.waypoint)),
        ]

    def mission(self, waypoints: np.ndarray) -> list[bytes]:
        """The plan as MISSION_COUNT and MISSION_ITEM_INT (global frame, depth as altitude).

        Parameters
        ----------
        waypoints : ndarray, shape (K, 3)
            Plan points, m; more than :data:`MAX_WAYPOINTS` are thinned evenly.

        Returns
        -------
        list of bytes
            The frames.
        """
        pts = np.asarray(waypoints, float)
        if len(pts) > MAX_WAYPOINTS:
            pts = pts[np.linspace(0, len(pts) - 1, MAX_WAYPOINTS).round().astype(int)]
        sid = self.link.srcSystem
        frames = [self._pack(mav.MAVLink_mission_count_message(0, 0, len(pts)))]
        for k, p in enumerate(pts):
            lat, lon = self._latlon(p)
            frames.append(self._pack(mav.MAVLink_mission_item_int_message(
                sid, 1, k, mav.MAV_FRAME_GLOBAL_INT, mav.MAV_CMD_NAV_WAYPOINT, int(k == 0), 1,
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
