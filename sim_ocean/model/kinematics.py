"""Vehicle kinematics in a current: the ground-speed solution, in one place.

The planner's cost, the graph planners and the simulator all call these functions, so the
vehicle moves in the simulation exactly as the planner assumed it would.
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True, inline="always")
def ground_speed(ex: float, ey: float, ez: float, cx: float, cy: float, cz: float,
                 water_speed: float) -> float:
    """Speed over ground along the unit direction e at water speed V in current c.

    Solves (2-17)..(2-19) in 2D and (2-20)..(2-24) in 3D (pass ez = cz = 0 for 2D): the water
    velocity cancels the cross-track current, and what is left of V pushes along e:

        |V_a| = c.e + sqrt(V^2 - |c - (c.e) e|^2).

    Parameters
    ----------
    ex, ey, ez : float
        The unit direction of travel e.
    cx, cy, cz : float
        The current c, m/s.
    water_speed : float
        The vehicle's water speed V, m/s.

    Returns
    -------
    float
        |V_a| in m/s; 0.0 when the vehicle cannot hold the track (cross current above V) or
        makes no headway along it (a segment that cannot be followed).
    """
    c_along = ex * cx + ey * cy + ez * cz
    cross2 = cx * cx + cy * cy + cz * cz - c_along * c_along
    disc = water_speed * water_speed - cross2
    speed = c_along + math.sqrt(max(disc, 0.0))
    # Branch-free so that compiled callers vectorise over many paths.
    return speed if (disc >= 0.0) & (speed > 0.0) else 0.0


@numba.njit(cache=True, inline="always")
def segment_time(dx: float, dy: float, dz: float, cx: float, cy: float, cz: float,
                 water_speed: float) -> tuple[float, bool]:
    """Time to cover the segment d at the ground speed of :func:`ground_speed` in current c.

    The same solution multiplied through by |d|, so that no unit vector is formed: with
    c.d = |d| c.e and |d|^2 disc = (V^2 - |c|^2) |d|^2 + (c.d)^2,

        |d| / |V_a| = |d|^2 / (c.d + sqrt((V^2 - |c|^2) |d|^2 + (c.d)^2)),

    one square root and one division (compiled loops over many segments vectorise it; the
    ground-speed form takes two of each). Equal to ``|d| / ground_speed(d / |d|, c, V)`` up to
    rounding, with the same verdict on whether the segment can be followed.

    Parameters
    ----------
    dx, dy, dz : float
        The segment d, m (dz = cz = 0 in 2D).
    cx, cy, cz : float
        The current c, m/s.
    water_speed : float
        The vehicle's water speed V, m/s.

    Returns
    -------
    tuple of (float, bool)
        The time (s) and whether the segment can be followed; (0.0, False) where
        :func:`ground_speed` is 0 (cross current above V, no headway) and for d = 0.
    """
    d2 = dx * dx + dy * dy + dz * dz
    cd = cx * dx + cy * dy + cz * dz
    disc = (water_speed * water_speed - (cx * cx + cy * cy + cz * cz)) * d2 + cd * cd
    along = cd + math.sqrt(max(disc, 0.0))      # |d| |V_a|
    ok = (disc >= 0.0) & (along > 0.0)
    # Branch-free so that compiled callers vectorise over many paths.
    return (d2 / along if ok else 0.0), ok


@numba.njit(cache=True)
def water_heading(ex: float, ey: float, ez: float, cx: float, cy: float, cz: float,
                  water_speed: float) -> tuple[float, float, float]:
    """The water-referenced velocity (m/s) that makes the vehicle track direction e in current c.

    This is V_a e - c, the vector whose yaw and pitch are psi_r and theta_r of (2-17)..(2-24).

    Parameters
    ----------
    ex, ey, ez : float
        The unit direction of travel e.
    cx, cy, cz : float
        The current c, m/s.
    water_speed : float
        The vehicle's water speed V, m/s.

    Returns
    -------
    tuple of float
        The water velocity; when no headway is possible it points straight along e at full
        water speed.
    """
    speed = ground_speed(ex, ey, ez, cx, cy, cz, water_speed)
    if speed <= 0.0:
        return water_speed * ex, water_speed * ey, water_speed * ez
    return speed * ex - cx, speed * ey - cy, speed * ez - cz


@numba.njit(cache=True)
def _ground_speeds(directions: np.ndarray, currents: np.ndarray, water_speed: float) -> np.ndarray:
    out = np.empty(directions.shape[0])
    for i in range(directions.shape[0]):
        out[i] = ground_speed(directions[i, 0], directions[i, 1], directions[i, 2],
                              currents[i, 0], currents[i, 1], currents[i, 2], water_speed)
    return out


def ground_speeds(directions: np.ndarray, currents: np.ndarray, water_speed: float) -> np.ndarray:
    """Vectorised :func:`ground_speed`.

    Parameters
    ----------
    directions : ndarray, shape (N, 2) or (N, 3)
        Directions of travel; they need not be unit length.
    currents : ndarray, shape (N, 2) or (N, 3)
        The current along each, m/s.
    water_speed : float
        The vehicle's water speed, m/s.

    Returns
    -------
    ndarray, shape (N,)
        Ground speeds, m/s; 0 for zero-length directions.
    """
    d = _as3(directions)
    c = _as3(currents)
    norm = np.linalg.norm(d, axis=1)
    unit = np.divide(d, norm[:, None], out=np.zeros_like(d), where=norm[:, None] > 0)
    speeds = _ground_speeds(unit, c, float(water_speed))
    speeds[norm == 0] = 0.0
    return speeds


def _as3(a: np.ndarray) -> np.ndarray:
    a = np.atleast_2d(np.asarray(a, dtype=float))
    if a.shape[1] == 3:
        return np.ascontiguousarray(a)
    if a.shape[1] == 2:
        return np.ascontiguousarray(np.column_stack([a, np.zeros(len(a))]))
    raise ValueError(f"expected (N, 2) or (N, 3) vectors, got shape {a.shape}")
