"""What a vehicle's sensors see of the true world: a current profile ahead, nearby obstacles.

An H-ADCP-like profiler measures the current in ``bins`` cells along the vehicle's heading out to
``range_m`` (4.4.5's local measurements); the obstacle sensor reports every obstacle whose
keep-out region comes within ``range_m`` of the vehicle (obstacles known only inside the sensor
range).
"""

from __future__ import annotations

import math

import numpy as np

from sim_ocean.model.grid import CurrentGrid
from sim_ocean.model.obstacles import Obstacles


def profile_points(position: np.ndarray, heading: float, range_m: float, bins: int) -> np.ndarray:
    """Cell centres of a horizontal profile ahead of a vehicle.

    Parameters
    ----------
    position : ndarray, shape (3,)
        The vehicle, m.
    heading : float
        Where it points, rad from east, counter-clockwise.
    range_m : float
        The profile's length, m.
    bins : int
        Its cells, evenly spaced.

    Returns
    -------
    ndarray, shape (bins, 3)
        The centres, m, at the vehicle's depth.
    """
    r = (np.arange(bins) + 0.5) * (range_m / bins)
    out = np.repeat(np.asarray(position, float)[None, :3], bins, axis=0)
    out[:, 0] += r * math.cos(heading)
    out[:, 1] += r * math.sin(heading)
    return out


def current_profile(currents: CurrentGrid, position: np.ndarray, heading: float, t: float,
                    range_m: float, bins: int) -> tuple[np.ndarray, np.ndarray]:
    """The true current in the profiler's cells.

    Parameters
    ----------
    currents : CurrentGrid
        The true field.
    position : ndarray, shape (3,)
        The vehicle, m.
    heading : float
        Where it points, rad.
    t : float
        Sim time, s.
    range_m : float
        The profile's length, m.
    bins : int
        Its cells.

    Returns
    -------
    points, velocities : ndarray, shape (bins, 3)
        The cells (m) and the current in each (m/s).
    """
    points = profile_points(position, heading, range_m, bins)
    return points, currents.sample(points[:, :currents.dims], t)


def visible_obstacles(obstacles: Obstacles, position: np.ndarray, t: float,
                      range_m: float) -> np.ndarray:
    """What the obstacle sensor sees.

    Parameters
    ----------
    obstacles : Obstacles
        The truth.
    position : ndarray, shape (2,) or (3,)
        The vehicle, m.
    t : float
        Sim time, s.
    range_m : float
        The sensor's range, m.

    Returns
    -------
    ndarray of int
        Indices of the obstacles whose keep-out region at t comes within ``range_m``.
    """
    if len(obstacles) == 0:
        return np.zeros(0, dtype=int)
    return np.flatnonzero(obstacles.clearance(np.asarray(position, float)[None], t)[0] <= range_m)
