"""Foxglove-viewable mirrors of the bus traffic, as JSON with JSON Schema.

The recorder writes, beside the raw channels: ``foxglove/<id>/location`` (foxglove.LocationFix
from each vehicle's state and the scenario's geodetic origin), ``foxglove/<id>/plan``
(foxglove.PosesInFrame: the planned path in the local frame ``map``, x east, y north) and
``foxglove/obstacles`` (foxglove.SceneUpdate: a sphere per obstacle, its keep-out radius).
The schemas below are the subsets of Foxglove's published schemas these messages use; Foxglove
Studio matches channels by schema name and reads the JSON.
"""

from __future__ import annotations

import json

import numpy as np

from protocols.geodesy import GeodeticOrigin
from protocols.messages import ObstacleReport, Plan, VehicleState

MAX_POSES = 200

_TIME = {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}}
_VEC3 = {"type": "object", "properties": {k: {"type": "number"} for k in "xyz"}}
_QUAT = {"type": "object", "properties": {k: {"type": "number"} for k in "xyzw"}}
_POSE = {"type": "object", "properties": {"position": _VEC3, "orientation": _QUAT}}
_COLOR = {"type": "object", "properties": {k: {"type": "number"} for k in "rgba"}}

SCHEMAS: dict[str, dict] = {
    "foxglove.LocationFix": {
        "title": "foxglove.LocationFix", "type": "object",
        "properties": {"timestamp": _TIME, "frame_id": {"type": "string"},
                       "latitude": {"type": "number"}, "longitude": {"type": "number"},
                       "altitude": {"type": "number"},
                       "position_covariance": {"type": "array", "items": {"type": "number"}},
                       "position_covariance_type": {"type": "integer"}}},
    "foxglove.PosesInFrame": {
        "title": "foxglove.PosesInFrame", "type": "object",
        "properties": {"timestamp": _TIME, "frame_id": {"type": "string"},
                       "poses": {"type": "array", "items": _POSE}}},
    "foxglove.SceneUpdate": {
        "title": "foxglove.SceneUpdate", "type": "object",
        "properties": {
            "deletions": {"type": "array", "items": {"type": "object"}},
            "entities": {"type": "array", "items": {
                "type": "object",
                "properties": {
                    "timestamp": _TIME, "frame_id": {"type": "string"}, "id": {"type": "string"},
                    "lifetime": _TIME, "frame_locked": {"type": "boolean"},
                    "spheres": {"type": "array", "items": {
                        "type": "object",
                        "properties": {"pose": _POSE, "size": _VEC3, "color": _COLOR}}}}}}}},
}


def schema_bytes(name: str) -> bytes:
    """The JSON Schema of a Foxglove message type, as the MCAP schema record's data.

    Parameters
    ----------
    name : str
        A key of :data:`SCHEMAS`, e.g. ``foxglove.LocationFix``.

    Returns
    -------
    bytes
        The schema as JSON.
    """
    return json.dumps(SCHEMAS[name]).encode()


def _time(stamp_ns: int) -> dict:
    return {"sec": int(stamp_ns // 1_000_000_000), "nsec": int(stamp_ns % 1_000_000_000)}


def _pose(p) -> dict:
    return {"position": {"x": float(p[0]), "y": float(p[1]), "z": float(p[2])},
            "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}


def location_fix(state: VehicleState, origin: GeodeticOrigin, stamp_ns: int) -> bytes:
    """A vehicle's position as a foxglove.LocationFix.

    Parameters
    ----------
    state : VehicleState
        The vehicle's report.
    origin : GeodeticOrigin
        Where local x = y = 0 is.
    stamp_ns : int
        Its sim-time stamp.

    Returns
    -------
    bytes
        The message as JSON.
    """
    lat, lon = origin.to_geodetic(state.position[0], state.position[1])
    return json.dumps({"timestamp": _time(stamp_ns), "frame_id": state.vehicle,
                       "latitude": float(lat), "longitude": float(lon),
                       "altitude": float(state.position[2]),
                       "position_covariance": [0.0] * 9, "position_covariance_type": 0}).encode()


def plan_poses(plan: Plan, stamp_ns: int) -> bytes:
    """A planned path as a foxglove.PosesInFrame in the local frame ``map``.

    Parameters
    ----------
    plan : Plan
        The plan; paths longer than :data:`MAX_POSES` are thinned evenly.
    stamp_ns : int
        Its sim-time stamp.

    Returns
    -------
    bytes
        The message as JSON.
    """
    path = np.asarray(plan.path)
    if len(path) > MAX_POSES:
        path = path[np.linspace(0, len(path) - 1, MAX_POSES).round().astype(int)]
    return json.dumps({"timestamp": _time(stamp_ns), "frame_id": "map",
                       "poses": [_pose(p) for p in path]}).encode()


def obstacle_scene(report: ObstacleReport, stamp_ns: int, keep_out_sigmas: float) -> bytes:
    """Obstacles as a foxglove.SceneUpdate: one sphere each, the keep-out region.

    Parameters
    ----------
    report : ObstacleReport
        The obstacles.
    stamp_ns : int
        Its sim-time stamp.
    keep_out_sigmas : float
        The keep-out radius in sigmas (the world model's rule).

    Returns
    -------
    bytes
        The message as JSON.
    """
    entities = []
    for oid, p, s in zip(report.ids, report.positions, report.sigmas, strict=False):
        d = 2.0 * keep_out_sigmas * float(s)
        entities.append({"timestamp": _time(stamp_ns), "frame_id": "map", "id": oid,
                         "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": False,
                         "spheres": [{"pose": _pose(p), "size": {"x": d, "y": d, "z": d},
                                      "color": {"r": 0.9, "g": 0.2, "b": 0.1, "a": 0.4}}]})
    return json.dumps({"deletions": [], "entities": entities}).encode()
