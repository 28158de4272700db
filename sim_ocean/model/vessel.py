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
from dataclasses import dataclass, replace

import numpy as np

from sim_ocean.model.grid import CurrentGrid

MOTIONS = ("kinematic", "dynamic")


@dataclass(frozen=True)
class DynamicParams:
    """Limits of the 3-DOF model (REMUS-100-like defaults)."""

    surge_time_constant: float = 6.0     # s, first-order surge response
    max_acceleration: float = 0.15       # m/s^2
    yaw_time_constant: float = 2.0       # s, first-order heading response
    max_turn_rate: float = math.radians(15.0)  # rad/s
    sway_damping_time: float = 4.0       # s
    sway_coupling: float = 0.15          # sway velocity per (surge x yaw rate), s
    substep: float = 0.5                 # s, integration step inside one tick


@dataclass(frozen=True, eq=False)
class VesselState:
    """A vehicle's true state: position (3,) m, heading (rad, of the water velocity, from east
    counter-clockwise), surge and sway water speeds (m/s), vertical speed (m/s), energy used."""

    position: np.ndarray
    heading: float = 0.0
    surge: float = 0.0
    sway: float = 0.0
    heave: float = 0.0
    energy: float = 0.0

    def water_velocity(self) -> np.ndarray:
        c, s = math.cos(self.heading), math.sin(self.heading)
        return np.array([self.surge * c - self.sway * s, self.surge * s + self.sway * c, self.heave])


def current_at(currents: CurrentGrid, position: np.ndarray, t: float) -> np.ndarray:
    """The current (3,) m/s at a 3-vector position (z ignored in 2D)."""
    return currents.sample(np.asarray(position, float)[None, :currents.dims], t)[0]


def _cap(v: np.ndarray, limit: float) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v if n <= limit or n == 0.0 else v * (limit / n)


def _keep_in_water(p: np.ndarray, dims: int) -> np.ndarray:
    if dims == 3 and p[2] > 0.0:
        p = p.copy()
        p[2] = 0.0
    return p


def step_kinematic(state: VesselState, command: np.ndarray, full_speed: float,
                   currents: CurrentGrid, t: float, dt: float, drag_constant: float = 1.0,
                   surface: bool = False) -> VesselState:
    """Advance the point mass by dt: water velocity = command capped at full speed."""
    water = _cap(np.asarray(command, float), full_speed)
    if surface or currents.dims == 2:
        water = np.array([water[0], water[1], 0.0])
    p = state.position
    mid = p + 0.5 * dt * (water + current_at(currents, p, t))
    ground = water + current_at(currents, mid, t + 0.5 * dt)
    if surface or currents.dims == 2:
        ground[2] = 0.0
    speed = float(np.linalg.norm(water))
    heading = math.atan2(water[1], water[0]) if speed > 1e-9 else state.heading
    return VesselState(_keep_in_water(p + dt * ground, currents.dims), heading,
                       float(math.hypot(water[0], water[1])), 0.0, float(water[2]),
                       state.energy + speed ** 3 * drag_constant * dt)


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def step_dynamic(state: VesselState, command: np.ndarray, full_speed: float,
                 currents: CurrentGrid, t: float, dt: float, drag_constant: float = 1.0,
                 surface: bool = False, params: DynamicParams = DynamicParams()) -> VesselState:
    """Advance the 3-DOF surge-sway-yaw model by dt in substeps of ``params.substep``."""
    cmd = _cap(np.asarray(command, float), full_speed)
    want_speed = float(math.hypot(cmd[0], cmd[1]))
    want_heading = math.atan2(cmd[1], cmd[0]) if want_speed > 1e-9 else state.heading
    heave = 0.0 if (surface or currents.dims == 2) else float(cmd[2])
    p = state.position.copy()
    psi, u, v, energy = state.heading, state.surge, state.sway, state.energy
    steps = max(1, int(math.ceil(dt / params.substep)))
    h = dt / steps
    for k in range(steps):
        tk = t + k * h
        r = max(-params.max_turn_rate,
                min(params.max_turn_rate, _wrap(want_heading - psi) / params.yaw_time_constant))
        du = max(-params.max_acceleration,
                 min(params.max_acceleration, (want_speed - u) / params.surge_time_constant))
        dv = -v / params.sway_damping_time - params.sway_coupling * u * r / params.sway_damping_time
        psi = _wrap(psi + r * h)
        u = min(max(u + du * h, 0.0), full_speed)
        v = v + dv * h
        c, s = math.cos(psi), math.sin(psi)
        water = np.array([u * c - v * s, u * s + v * c, heave])
        ground = water + current_at(currents, p + 0.5 * h * water, tk + 0.5 * h)
        if surface or currents.dims == 2:
            ground[2] = 0.0
        p = _keep_in_water(p + h * ground, currents.dims)
        energy += float(np.linalg.norm(water)) ** 3 * drag_constant * h
    return replace(state, position=p, heading=psi, surge=u, sway=v, heave=heave, energy=energy)


def step_vessel(motion: str, state: VesselState, command: np.ndarray, full_speed: float,
                currents: CurrentGrid, t: float, dt: float, drag_constant: float = 1.0,
                surface: bool = False, params: DynamicParams = DynamicParams()) -> VesselState:
    """One tick of the chosen motion model."""
    if motion == "dynamic":
        return step_dynamic(state, command, full_speed, currents, t, dt, drag_constant, surface,
                            params)
    if motion != "kinematic":
        raise ValueError(f"unknown motion model {motion!r}; valid: {', '.join(MOTIONS)}")
    return step_kinematic(state, command, full_speed, currents, t, dt, drag_constant, surface)


def ground_velocity(state: VesselState, currents: CurrentGrid, t: float) -> np.ndarray:
    """Velocity over ground (3,) m/s: water velocity plus the current at the vehicle."""
    g = state.water_velocity() + current_at(currents, state.position, t)
    if currents.dims == 2:
        g[2] = 0.0
    return g
