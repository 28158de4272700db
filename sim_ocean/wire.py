"""The world model on the wire: world-model objects to bus messages and back, in one place.

The simulator sends the world (a forecast, obstacle reports, current profiles, navigation
samples) and the coordinator its plans; the coordinator and the agents' local planners read
them back into the model objects their planners take. Every such conversion is here, both
directions, so that the shells never pick message fields apart themselves.

This module sits in a layer of its own, between the shells (``sim_ocean.service``,
``coordinator.service``, ``agents``) and ``coordinator.planning``: the shells are siblings and
may not import one another, and the pure layers may not import :mod:`protocols.messages`
(its codec is I/O).

On the wire every vector is 3-D (z = 0 in a 2-D world), times are integer nanoseconds and
current fields float32; in the model, vectors have the world's dimension, times are seconds
and arrays float64.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from protocols.messages import (CurrentForecast, CurrentProfile, NavSample, ObstacleReport, Plan,
                                TargetState)
from protocols.units import NS
from sim_ocean.model.grid import CurrentGrid
from sim_ocean.model.measurement import CurrentProfile as Measurement
from sim_ocean.model.measurement import Forecast, refresh_forecast
from sim_ocean.model.obstacles import Obstacles
from sim_ocean.model.target import MovingTarget
from sim_ocean.model.vessel import VesselState, current_at, ground_velocity


def to_3d(points: np.ndarray) -> np.ndarray:
    """Points as 3-vectors, the wire's frame.

    Parameters
    ----------
    points : ndarray, shape (K, 2) or (K, 3)
        Positions (m) in the world's dimension.

    Returns
    -------
    ndarray, shape (K, 3)
        The same points, with z = 0 for 2-D input.
    """
    points = np.asarray(points, dtype=float)
    out = np.zeros((len(points), 3))
    out[:, :points.shape[1]] = points
    return out


# ---- currents --------------------------------------------------------------------------------

def forecast_message(currents: CurrentGrid, issued: float) -> CurrentForecast:
    """A current field as the ``ocean/currents`` forecast.

    Parameters
    ----------
    currents : CurrentGrid
        The field to send.
    issued : float
        When the forecast was issued, s of sim time.

    Returns
    -------
    CurrentForecast
        The grid's axes and its u, v, w as float32.
    """
    f32 = np.float32
    return CurrentForecast(int(issued * NS), currents.x, currents.y, currents.z, currents.t,
                           currents.u.astype(f32), currents.v.astype(f32), currents.w.astype(f32))


def current_grid(message: CurrentForecast) -> CurrentGrid:
    """The current field a forecast carries.

    Parameters
    ----------
    message : CurrentForecast
        A received forecast.

    Returns
    -------
    CurrentGrid
        Its field in float64.

    Raises
    ------
    ValueError
        When the arrays do not make a grid (irregular axes, mismatched shapes).
    """
    return CurrentGrid(message.x, message.y, message.z, message.t, message.u.astype(float),
                       message.v.astype(float), message.w.astype(float))


def refreshed_forecast(forecast: Forecast, message: CurrentForecast) -> Forecast:
    """A vehicle's forecast replaced by a received one, or kept with the rejection counted.

    Parameters
    ----------
    forecast : Forecast
        The forecast held so far.
    message : CurrentForecast
        The forecast received.

    Returns
    -------
    Forecast
        See :func:`sim_ocean.model.measurement.refresh_forecast`.
    """
    return refresh_forecast(forecast, message.x, message.y, message.z, message.t,
                            message.u.astype(float), message.v.astype(float),
                            message.w.astype(float))


# ---- obstacles -------------------------------------------------------------------------------

def obstacle_report(obstacles: Obstacles, index: np.ndarray | None = None) -> ObstacleReport:
    """Obstacles as an ``ocean/obstacles`` or ``sim/<id>/detections`` report, (2-8)..(2-11).

    Parameters
    ----------
    obstacles : Obstacles
        The obstacles, as at the report's stamp.
    index : ndarray of int, optional
        Which of them to report (all when None); obstacle k is named ``obstacle<k>``.

    Returns
    -------
    ObstacleReport
        Their ids, positions, velocities, sigmas and sigma growth.
    """
    idx = np.arange(len(obstacles)) if index is None else index
    return ObstacleReport(tuple(f"obstacle{k}" for k in idx), obstacles.position[idx],
                          obstacles.velocity[idx], obstacles.sigma[idx],
                          obstacles.sigma_growth[idx])


def obstacles_of(report: ObstacleReport, t0: float) -> Obstacles:
    """The obstacles a report describes.

    Parameters
    ----------
    report : ObstacleReport
        A received report.
    t0 : float
        Its stamp, s of sim time: the time its positions and sigmas hold at.

    Returns
    -------
    Obstacles
        The reported obstacles, predicted from ``t0``.

    Raises
    ------
    ValueError
        When the report's arrays do not have one entry per obstacle.
    """
    return Obstacles(report.positions, report.velocities, report.sigmas, report.sigma_growth,
                     t0)


# ---- the moving rendezvous target --------------------------------------------------------------

TARGET_NAME = "target"


def target_message(target: MovingTarget) -> TargetState:
    """A moving target's state (2-13) as its ``ocean/target`` report (heading wrapped into
    [-pi, pi); the message's stamp is the time it holds at).

    Parameters
    ----------
    target : MovingTarget
        The target as at the report's stamp.

    Returns
    -------
    TargetState
        Its position (z = 0), speed, heading and rate of turn.
    """
    heading = (target.heading + np.pi) % (2 * np.pi) - np.pi
    x, y = target.position
    return TargetState(TARGET_NAME, np.array([x, y, 0.0]), float(target.speed), float(heading),
                       float(target.turn_rate))


def target_of(report: TargetState, t0: float) -> MovingTarget:
    """The target a report describes, for prediction (2-12..2-15; no disturbances: the
    predictor holds the speed and the rate of turn).

    Parameters
    ----------
    report : TargetState
        A received report.
    t0 : float
        Its stamp, s of sim time.

    Returns
    -------
    MovingTarget
        The target as at ``t0``.
    """
    return MovingTarget((float(report.position[0]), float(report.position[1])),
                        float(report.speed), float(report.heading), float(report.turn_rate),
                        t0=t0)


# ---- measurements ----------------------------------------------------------------------------

def profile_message(vehicle: str, profile: Measurement) -> CurrentProfile:
    """A current profile measured ahead of a vehicle as its ``sim/<id>/adcp`` message.

    Parameters
    ----------
    vehicle : str
        The vehicle that measured it.
    profile : sim_ocean.model.measurement.CurrentProfile
        Bins (K, 3) m and currents (K, 3) m/s; its time travels as the message's stamp.

    Returns
    -------
    CurrentProfile
        The message.
    """
    return CurrentProfile(vehicle, profile.points, profile.velocity)


def measured_profile(message: CurrentProfile, time: float, dims: int) -> Measurement:
    """The measurement an ADCP message carries, in the world's dimension.

    Parameters
    ----------
    message : CurrentProfile
        A received profile.
    time : float
        Its stamp, s of sim time.
    dims : int
        2 or 3, the world's dimension.

    Returns
    -------
    sim_ocean.model.measurement.CurrentProfile
        Bins (K, dims) m and currents (K, dims) m/s at ``time``.
    """
    return Measurement(time, message.points[:, :dims], message.velocities[:, :dims])


# ---- vehicles --------------------------------------------------------------------------------

def nav_sample(vehicle: str, tick: int, vessel: VesselState, currents: CurrentGrid,
               t: float, detections: bool = False, target: bool = False,
               peers: dict[str, int] | None = None) -> NavSample:
    """A vehicle's navigation solution as its sensors would give it, at time t.

    Parameters
    ----------
    vehicle : str
        The vehicle's id.
    tick : int
        The lockstep tick the sample belongs to.
    vessel : VesselState
        Its true state.
    currents : CurrentGrid
        The true current field.
    t : float
        Sim time, s.
    detections : bool
        Whether an obstacle report of this tick went out before it.
    target : bool
        Whether the moving target's report of this tick went out before it.
    peers : dict of str to int, optional
        The other vehicles' newest state reports the simulator holds: id to stamp (sim ns).

    Returns
    -------
    NavSample
        Position, ground velocity, heading, the current at the vehicle, energy used (5-9)
        and water speed.
    """
    return NavSample(vehicle, tick, vessel.position, ground_velocity(vessel, currents, t),
                     vessel.heading, current_at(currents, vessel.position, t), vessel.energy,
                     float(np.linalg.norm(vessel.water_velocity())), detections, target,
                     tuple(sorted(peers or {})),
                     np.array([(peers or {})[p] for p in sorted(peers or {})], dtype=np.int64))


def plan_message(vehicle: str, plan_id: str, epoch: int, sequence: int, valid_from_ns: int,
                 path: np.ndarray, times: np.ndarray, speed: float,
                 rendezvous_point: np.ndarray, rendezvous_time: float,
                 fleet: Sequence[str]) -> Plan:
    """A vehicle's path and schedule as its ``fleet/<id>/plan`` message.

    Parameters
    ----------
    vehicle, plan_id : str
        Whose plan, and the plan's name.
    epoch, sequence : int
        The coordinator's term and the plan's number within it.
    valid_from_ns : int
        Sim time (ns) from which the plan holds.
    path : ndarray, shape (K, 2) or (K, 3)
        Points to pass, m.
    times : ndarray, shape (K,)
        When to pass them, s of sim time.
    speed : float
        The planned water speed, m/s.
    rendezvous_point : ndarray, shape (2,) or (3,)
        The fleet's meeting point, m.
    rendezvous_time : float
        The fleet's meeting time, s of sim time.
    fleet : sequence of str
        The vehicles the plan is for.

    Returns
    -------
    Plan
        The path and point in 3-D, the times in integer ns.
    """
    return Plan(vehicle, plan_id, epoch, sequence, valid_from_ns, to_3d(path),
                np.round(np.asarray(times, dtype=float) * NS).astype(np.int64), float(speed),
                to_3d(np.asarray(rendezvous_point)[None])[0], round(float(rendezvous_time) * NS),
                tuple(fleet))
