"""How far QPSO-ASD is from time-optimal: against the reference planner on seeded fields.

The reference is time-dependent Dijkstra on a grid 4x finer than the field with 32 headings;
the 8-connected search on the field grid is the A*-like baseline. Target: QPSO-ASD
within 0.5 % of the reference and at least 2 % better than the 8-connected path. Measured over
12 fields x 2 seeds (docs/planner.md): mean -0.13 % against the reference, 23 of 24 runs within
0.5 % (worst +0.62 %: a local optimum), -3.8 % against the 8-connected path
(`fleet bench optimality`).
"""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks.planning import optimality_problem as seeded_problem
from coordinator.planning.graph import grid8_plan, reference_plan
from coordinator.planning.path import PathSettings, plan_path
from coordinator.planning.qpso import QPSOSettings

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
