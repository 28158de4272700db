"""How far QPSO-ASD is from time-optimal: against the reference planner on seeded fields.

The reference is time-dependent Dijkstra on a grid 4x finer than the field with 32 headings;
the 8-connected search on the field grid is the A*-like baseline. Target (issue 2): QPSO-ASD
within 0.5 % of the reference and at least 2 % better than the 8-connected path. Measured over
12 fields x 2 seeds (docs/planner.md): mean -0.13 % against the reference, 23 of 24 runs within
0.5 % (worst +0.62 %: a local optimum), -3.7 % against the 8-connected path.
"""

from __future__ import annotations

import numpy as np
import pytest

from coordinator.planning.graph import grid8_plan, reference_plan
from coordinator.planning.path import PathProblem, PathSettings, plan_path
from coordinator.planning.qpso import QPSOSettings
from sim_ocean.model.obstacles import Obstacles
from sim_ocean.model.ocean import VortexOcean, vortex_ocean
from sim_ocean.model.world import World


def seeded_problem(seed: int) -> PathProblem:
    rng = np.random.default_rng([seed, 99])
    grid = vortex_ocean(VortexOcean((49000.0, 49000.0), (50, 50), 15), rng)
    start = rng.uniform(1000.0, 12000.0, size=2)
    goal = rng.uniform(37000.0, 48000.0, size=2)
    # Two obstacles a third and two thirds of the way, off the straight line by up to 3 km.
    along = start + np.outer([0.35, 0.65], goal - start)
    normal = np.array([-(goal - start)[1], (goal - start)[0]]) / np.linalg.norm(goal - start)
    centres = along + np.outer(rng.uniform(-3000.0, 3000.0, size=2), normal)
    obstacles = Obstacles(centres, np.zeros((2, 2)), np.array([900.0, 700.0]), np.zeros(2))
    return PathProblem(World(grid, obstacles), start, goal, 1.5)


SEEDS = range(6)


@pytest.mark.slow
def test_qpso_asd_is_near_time_optimal_and_beats_the_8_connected_grid():
    vs_reference = []
    vs_grid8 = []
    for seed in SEEDS:
        problem = seeded_problem(seed)
        ref = reference_plan(problem)
        grid8 = grid8_plan(problem)
        qpso = plan_path(problem, PathSettings(6, 1152), QPSOSettings(1000, 100),
                         np.random.default_rng(seed))
        assert ref.feasible and grid8.feasible and qpso.feasible, seed
        vs_reference.append(qpso.travel_time / ref.travel_time - 1.0)
        vs_grid8.append(qpso.travel_time / grid8.travel_time - 1.0)
    # On average within 0.5 % of the reference and at least 2 % better than the 8-connected
    # path.
    assert np.mean(vs_reference) <= 0.005, vs_reference
    assert np.mean(vs_grid8) <= -0.02, vs_grid8
    # Every field: within 1 % of the reference and better than the 8-connected path.
    assert max(vs_reference) <= 0.01, vs_reference
    assert max(vs_grid8) <= -0.01, vs_grid8
