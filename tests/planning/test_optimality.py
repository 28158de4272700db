"""How far QPSO-ASD is from time-optimal: against the level-set reference on seeded fields.

The reference (:mod:`coordinator.planning.reference`) is the level-set solve, its optimal path
and a polish; ``grid32`` (the old reference, time-dependent Dijkstra on a 4x grid with 32
headings) and the 8-connected search are the grid baselines. Target: QPSO-ASD within 0.5 %
of the reference on average and 1 % on every field, and the reference at or below both grid
searches (`fleet bench optimality` measures all of it).
"""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks.planning import optimality_problem as seeded_problem
from coordinator.planning.graph import grid8_plan, grid32_plan
from coordinator.planning.path import PathSettings, plan_path
from coordinator.planning.qpso import QPSOSettings
from coordinator.planning.reference import reference_plan

SEEDS = range(6)


@pytest.mark.slow
def test_qpso_asd_is_near_time_optimal_and_the_reference_beats_the_grids():
    vs_reference = []
    for seed in SEEDS:
        problem = seeded_problem(seed)
        ref = reference_plan(problem)
        grid32 = grid32_plan(problem)
        grid8 = grid8_plan(problem)
        qpso = plan_path(problem, PathSettings(6, 1152), QPSOSettings(1000, 100),
                         np.random.default_rng(seed))
        assert ref.feasible and grid32.feasible and grid8.feasible and qpso.feasible, seed
        # The reference is at least as fast as every other planner here.
        assert ref.travel_time <= grid32.travel_time <= grid8.travel_time, seed
        assert ref.travel_time <= qpso.travel_time * (1 + 1e-6), seed
        assert ref.error_estimate is not None and ref.error_estimate < 1e-3 * ref.travel_time
        vs_reference.append(qpso.travel_time / ref.travel_time - 1.0)
    assert np.mean(vs_reference) <= 0.005, vs_reference
    assert max(vs_reference) <= 0.01, vs_reference
