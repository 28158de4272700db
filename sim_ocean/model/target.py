"""A moving rendezvous target (a mother ship, an ASV), (2-12)..(2-15).

State G = [position; speed; heading]: the position advances along the heading at the speed,
the speed and heading take Gaussian disturbances X ~ N(0, sigma_G) (Z_G = [0; 1; 1]), and the
heading turns at the constant rate d_a (L_a = [0; 0; dt]). :meth:`MovingTarget.predict` is the
deterministic part the planner uses; :func:`step` is the truth the simulator draws.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np


@dataclass(frozen=True)
class MovingTarget:
    """A target's state G at time ``t0`` and its disturbances.

    Attributes
    ----------
    position : tuple of float
        (x, y), m.
    speed : float
        m/s.
    heading : float
        rad, counter-clockwise from east (x).
    turn_rate : float
        d_a, rad/s.
    speed_noise : float
        m/s per sqrt(s) of the speed disturbance.
    heading_noise : float
        rad per sqrt(s) of the heading disturbance.
    t0 : float
        The time the state holds at, s.
    """

    position: tuple[float, float]
    speed: float
    heading: float          # radians, counter-clockwise from east (x)
    turn_rate: float = 0.0  # d_a, rad/s
    speed_noise: float = 0.0    # m/s per sqrt(s) of the velocity disturbance
    heading_noise: float = 0.0  # rad per sqrt(s) of the heading disturbance
    t0: float = 0.0

    def predict(self, t: float) -> np.ndarray:
        """Expected position under constant speed and turn rate.

        Parameters
        ----------
        t : float
            Time, s.

        Returns
        -------
        ndarray, shape (2,)
            m.
        """
        dt = t - self.t0
        x0, y0 = self.position
        if abs(self.turn_rate) < 1e-12:
            return np.array([x0 + self.speed * dt * np.cos(self.heading),
                             y0 + self.speed * dt * np.sin(self.heading)])
        h1 = self.heading + self.turn_rate * dt
        r = self.speed / self.turn_rate
        return np.array([x0 + r * (np.sin(h1) - np.sin(self.heading)),
                         y0 - r * (np.cos(h1) - np.cos(self.heading))])

    def velocity(self, t: float) -> np.ndarray:
        """Expected velocity at time t, the derivative of :meth:`predict`: the speed along the
        heading turned at the constant rate.

        Parameters
        ----------
        t : float
            Time, s.

        Returns
        -------
        ndarray, shape (2,)
            m/s.
        """
        h1 = self.heading + self.turn_rate * (t - self.t0)
        return self.speed * np.array([np.cos(h1), np.sin(h1)])


def step(target: MovingTarget, dt: float, rng: np.random.Generator) -> MovingTarget:
    """One step of (2-14): G_i = H_G G_{i-1} + Z_G X_{i-1} + L_a d_a.

    Parameters
    ----------
    target : MovingTarget
        The state at ``t0``.
    dt : float
        Step, s.
    rng : numpy.random.Generator
        The simulator's stream.

    Returns
    -------
    MovingTarget
        The state at ``t0 + dt`` (speed held >= 0).
    """
    x0, y0 = target.position
    position = (x0 + dt * target.speed * np.cos(target.heading),
                y0 + dt * target.speed * np.sin(target.heading))
    speed = max(0.0, target.speed + rng.normal(0.0, target.speed_noise) * np.sqrt(dt))
    heading = (target.heading + dt * target.turn_rate
               + rng.normal(0.0, target.heading_noise) * np.sqrt(dt))
    return replace(target, position=(float(position[0]), float(position[1])), speed=float(speed),
                   heading=float(heading), t0=target.t0 + dt)
