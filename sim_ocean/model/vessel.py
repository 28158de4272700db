"""How a vehicle moves through the true current when it holds a commanded water velocity.

Two motion models, chosen per vehicle:

- ``kinematic``: the point mass of the thesis (2-17..2-24): the vehicle's water velocity is the
  command (capped at its full speed) at once, and it moves over ground at water velocity plus
  current, sampled at the midpoint of the step.
- ``dynamic``: a horizontal 3-DOF surge-sway-yaw model with inertia, so that plans are executed
  by a vehicle that cannot turn or accelerate instantly (3.4.2, Table 3.1). Surge follows the
  commanded speed with a first-order lag and an acceleration limit; yaw follows the commanded
  heading with a first-order lag and a turn-rate limit; sway is excited by turning and damped.
  The defaults are REMUS-100-like (Prestero 2001: 1.5 m/s cruise, about 2.5 m/s top speed,
  turn rates near 15 deg/s at speed, surge time constant of several seconds).

Depth (z) is kinematic in both: the vertical component of the command is followed at once.
Energy integrates V^3 K dt (5-9) with V the water speed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

import numba
import numpy as np

from sim_ocean.model.grid import CurrentGrid, sample_current


class MotionModel(StrEnum):
    """How a vehicle answers its command (the module docstring)."""

    KINEMATIC = "kinematic"
    DYNAMIC = "dynamic"


@dataclass(frozen=True)
class DynamicParams:
    """Limits of the 3-DOF model (REMUS-100-like defaults).

    Attributes
    ----------
    surge_time_constant : float
        s, first-order surge response.
    max_acceleration : float
        m/s^2.
    yaw_time_constant : float
        s, first-order heading response.
    max_turn_rate : float
        rad/s.
    sway_damping_time : float
        s.
    sway_coupling : float
        Sway velocity per (surge x yaw rate), s.
    substep : float
        Integration step inside one tick, s.
    """

    surge_time_constant: float = 6.0     # s, first-order surge response
    max_acceleration: float = 0.15       # m/s^2
    yaw_time_constant: float = 2.0       # s, first-order heading response
    max_turn_rate: float = math.radians(15.0)  # rad/s
    sway_damping_time: float = 4.0       # s
    sway_coupling: float = 0.15          # sway velocity per (surge x yaw rate), s
    substep: float = 0.5                 # s, integration step inside one tick


@dataclass(frozen=True, eq=False)
class VesselState:
    """A vehicle's true state.

    Attributes
    ----------
    position : ndarray, shape (3,)
        m.
    heading : float
        Of the water velocity, rad from east, counter-clockwise.
    surge, sway : float
        Water speeds along and across the heading, m/s.
    heave : float
        Vertical speed, m/s.
    energy : float
        Energy used so far, (5-9).
    """

    position: np.ndarray
    heading: float = 0.0
    surge: float = 0.0
    sway: float = 0.0
    heave: float = 0.0
    energy: float = 0.0

    def water_velocity(self) -> np.ndarray:
        """The water-referenced velocity (3,), m/s."""
        c, s = math.cos(self.heading), math.sin(self.heading)
        return np.array([self.surge * c - self.sway * s, self.surge * s + self.sway * c,
                         self.heave])


def current_at(currents: CurrentGrid, position: np.ndarray, t: float) -> np.ndarray:
    """The current at one position.

    Parameters
    ----------
    currents : CurrentGrid
        The field.
    position : ndarray, shape (2,) or (3,)
        m (z ignored in 2D).
    t : float
        Time, s.

    Returns
    -------
    ndarray, shape (3,)
        m/s.
    """
    p = position
    return np.array(sample_current(currents.kernel_args(), float(p[0]), float(p[1]),
                                   float(p[2]) if len(p) > 2 else 0.0, float(t)))


@numba.njit(cache=True)
def _kinematic(px: float, py: float, pz: float, wx: float, wy: float, wz: float, field: tuple,
               t: float, dt: float, flat: bool) -> tuple[float, float, float]:
    """Midpoint step of the point mass: ground velocity = water velocity + current."""
    cu, cv, cw = sample_current(field, px, py, pz, t)
    mz = pz + 0.5 * dt * (wz + cw)
    mu, mv, mw = sample_current(field, px + 0.5 * dt * (wx + cu), py + 0.5 * dt * (wy + cv),
                                mz, t + 0.5 * dt)
    nz = pz if flat else min(pz + dt * (wz + mw), 0.0)
    return px + dt * (wx + mu), py + dt * (wy + mv), nz


@numba.njit(cache=True)
def _dynamic(px: float, py: float, pz: float, psi: float, u: float, v: float,
             want_speed: float, want_heading: float, heave: float, full_speed: float,
             field: tuple, t: float, dt: float, flat: bool, drag: float,
             tu: float, amax: float, tpsi: float, rmax: float, tv: float, cv_coupling: float,
             substep: float) -> tuple[float, float, float, float, float, float, float]:
    """Substeps of the surge-sway-yaw model; returns position, heading, surge, sway, energy."""
    steps = max(1, int(math.ceil(dt / substep)))
    h = dt / steps
    energy = 0.0
    two_pi = 2.0 * math.pi
    for k in range(steps):
        tk = t + k * h
        err = (want_heading - psi + math.pi) % two_pi - math.pi
        r = max(-rmax, min(rmax, err / tpsi))
        du = max(-amax, min(amax, (want_speed - u) / tu))
        dv = -v / tv - cv_coupling * u * r / tv
        psi = (psi + r * h + math.pi) % two_pi - math.pi
        u = min(max(u + du * h, 0.0), full_speed)
        v = v + dv * h
        c, s = math.cos(psi), math.sin(psi)
        wx, wy = u * c - v * s, u * s + v * c
        cu, cvv, cw = sample_current(field, px + 0.5 * h * wx, py + 0.5 * h * wy, pz, tk + 0.5 * h)
        px += h * (wx + cu)
        py += h * (wy + cvv)
        if not flat:
            pz = min(pz + h * (heave + cw), 0.0)
        energy += (wx * wx + wy * wy + heave * heave) ** 1.5 * drag * h
    return px, py, pz, psi, u, v, energy


def _cap(v: np.ndarray, limit: float) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v if n <= limit or n == 0.0 else v * (limit / n)


def step_kinematic(state: VesselState, command: np.ndarray, full_speed: float,
                   currents: CurrentGrid, t: float, dt: float, drag_constant: float = 1.0,
                   surface: bool = False) -> VesselState:
    """Advance the point mass by dt: water velocity = command capped at full speed.

    Parameters
    ----------
    state : VesselState
        The vehicle at time t.
    command : ndarray, shape (3,)
        Commanded water velocity, m/s (capped at ``full_speed``).
    full_speed : float
        m/s.
    currents : CurrentGrid
        The true field.
    t, dt : float
        Time and step, s.
    drag_constant : float
        K of the energy V^3 K dt (5-9).
    surface : bool
        Stay at z = 0 (an ASV; always so in a 2D field).

    Returns
    -------
    VesselState
        The vehicle at t + dt, its energy increased.
    """
    flat = surface or currents.dims == 2
    water = _cap(np.asarray(command, float), full_speed)
    if flat:
        water = np.array([water[0], water[1], 0.0])
    p = state.position
    x, y, z = _kinematic(float(p[0]), float(p[1]), float(p[2]), float(water[0]), float(water[1]),
                         float(water[2]), currents.kernel_args(), float(t), float(dt), flat)
    speed = float(np.linalg.norm(water))
    heading = math.atan2(water[1], water[0]) if speed > 1e-9 else state.heading
    return VesselState(np.array([x, y, z]), heading, float(math.hypot(water[0], water[1])), 0.0,
                       float(water[2]), state.energy + speed ** 3 * drag_constant * dt)


def step_dynamic(state: VesselState, command: np.ndarray, full_speed: float,
                 currents: CurrentGrid, t: float, dt: float, drag_constant: float = 1.0,
                 surface: bool = False, params: DynamicParams = DynamicParams()) -> VesselState:
    """Advance the 3-DOF surge-sway-yaw model by dt in substeps of ``params.substep``.

    Parameters
    ----------
    state : VesselState
        The vehicle at time t.
    command : ndarray, shape (3,)
        Commanded water velocity, m/s (capped at ``full_speed``).
    full_speed : float
        m/s.
    currents : CurrentGrid
        The true field.
    t, dt : float
        Time and step, s.
    drag_constant : float
        K of the energy V^3 K dt (5-9).
    surface : bool
        Stay at z = 0 (an ASV; always so in a 2D field).
    params : DynamicParams
        The model's limits.

    Returns
    -------
    VesselState
        The vehicle at t + dt, its energy increased.
    """
    flat = surface or currents.dims == 2
    cmd = _cap(np.asarray(command, float), full_speed)
    want_speed = float(math.hypot(cmd[0], cmd[1]))
    want_heading = math.atan2(cmd[1], cmd[0]) if want_speed > 1e-9 else state.heading
    heave = 0.0 if flat else float(cmd[2])
    p = state.position
    q = params
    x, y, z, psi, u, v, used = _dynamic(
        float(p[0]), float(p[1]), float(p[2]), float(state.heading), float(state.surge),
        float(state.sway), want_speed, want_heading, heave, float(full_speed),
        currents.kernel_args(), float(t), float(dt), flat, float(drag_constant),
        q.surge_time_constant, q.max_acceleration, q.yaw_time_constant, q.max_turn_rate,
        q.sway_damping_time, q.sway_coupling, q.substep)
    return VesselState(np.array([x, y, z]), psi, u, v, heave, state.energy + used)


def step_vessel(motion: MotionModel, state: VesselState, command: np.ndarray, full_speed: float,
                currents: CurrentGrid, t: float, dt: float, drag_constant: float = 1.0,
                surface: bool = False, params: DynamicParams = DynamicParams()) -> VesselState:
    """One tick of the chosen motion model.

    Parameters
    ----------
    motion : MotionModel
        ``kinematic`` or ``dynamic``.
    state, command, full_speed, currents, t, dt, drag_constant, surface, params
        As :func:`step_dynamic` takes them (``params`` is unused by the kinematic model).

    Returns
    -------
    VesselState
        The vehicle at t + dt.

    Raises
    ------
    ValueError
        For an unknown motion model.
    """
    if motion == MotionModel.DYNAMIC:
        return step_dynamic(state, command, full_speed, currents, t, dt, drag_constant, surface,
                            params)
    if motion != MotionModel.KINEMATIC:
        raise ValueError(f"unknown motion model {motion!r}; valid: {', '.join(MotionModel)}")
    return step_kinematic(state, command, full_speed, currents, t, dt, drag_constant, surface)


def ground_velocity(state: VesselState, currents: CurrentGrid, t: float) -> np.ndarray:
    """Velocity over ground: water velocity plus the current at the vehicle.

    Parameters
    ----------
    state : VesselState
        The vehicle.
    currents : CurrentGrid
        The true field.
    t : float
        Time, s.

    Returns
    -------
    ndarray, shape (3,)
        m/s (z = 0 in a 2D field).
    """
    g = state.water_velocity() + current_at(currents, state.position, t)
    if currents.dims == 2:
        g[2] = 0.0
    return g
