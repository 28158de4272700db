"""When a vehicle passes each point of its planned path: the plan's clock.

The same cost kernel that priced the path (2-16) integrates it once more with the per-sample
clock recorded, so the schedule a vehicle keeps is exactly the one the planner assumed.
"""

from __future__ import annotations

import numpy as np

from coordinator.planning.cost import evaluate_paths
from sim_ocean.model.world import World


def path_schedule(path: np.ndarray, speed: float, world: World, departure: float) -> np.ndarray:
    """Absolute times (N,) s at which a vehicle leaving ``path[0]`` at ``departure`` with water
    speed ``speed`` passes each point of ``path`` (N, d)."""
    p = np.asarray(path, dtype=float)[None]
    clock = evaluate_paths(p, speed, world, departure, record=True).clock[0]
    return departure + np.asarray(clock, dtype=float)
