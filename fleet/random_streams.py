"""Every random stream of a run or a study, in one registry.

Each draw derives from the scenario seed through its own stream id, so that adding a draw to
one part never shifts another's numbers: ``stream(seed, Stream.PLANNER, vehicle_index)``.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np


class Stream(IntEnum):
    """The stream ids; a new consumer takes a new id, never one that is in use."""

    OCEAN = 1        # the Lamb vortices of the field (2-2)
    TERRAIN = 2      # the fBm seabed
    PLANNER = 3      # the planners' swarms, one sub-stream per vehicle or run
    INSTANCE = 4     # fleet montecarlo: the re-drawn instance of each run
    AGENT = 5        # each agent's local planner, one sub-stream per vehicle
    SIM = 6          # the simulator: the obstacles' random walk (2-10)
    MISSION = 40     # the re-planning study: world, sensors and planner of each mission


def stream(seed: int, *path: int) -> np.random.Generator:
    """The generator of one stream of the scenario seed.

    Parameters
    ----------
    seed : int
        The scenario's seed.
    *path : int
        The stream id (a :class:`Stream`) followed by any sub-stream indices.

    Returns
    -------
    numpy.random.Generator
        A generator that depends on ``seed`` and ``path`` only.
    """
    return np.random.default_rng([seed, *(int(p) for p in path)])
