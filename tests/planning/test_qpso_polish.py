"""qpso-polish: QPSO swarms, the right way round every disc, then a polish of the control points.

Against truths: Zermelo's closed form round a disc (still and drifting) and the level-set
reference on the Table 3.2 workload and seeded fields (goal: within 0.1 %, where QPSO-ASD is
+0.3 to +0.9 %).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from benchmarks.planning import TABLE_3_2_2D, optimality_problem
from benchmarks.zermelo import case_scenario, cases, write_case
from coordinator.planning.bspline import path_points
from coordinator.planning.path import PathProblem, PathSettings, plan_path
from coordinator.planning.planners import PLANAR, Algorithm, Budget, plan
from coordinator.planning.qpso import QPSOSettings
from coordinator.planning.qpso_polish import (QPSOPolishSettings, _swarm_budget,
                                              qpso_polish_plan)
from coordinator.planning.reference import reference_plan
from fleet.errors import ScenarioError
from fleet.offline import plan_report, plan_scenario
from fleet.scenario.reader import parse_scenario
from fleet.scenario.world import build_world
from sim_ocean.model.grid import uniform_grid
from sim_ocean.model.obstacles import Obstacles
from sim_ocean.model.world import World

CASES = {c.name: c for c in cases()}
PATH = PathSettings(6, 1152)
SMALL = QPSOSettings(200, 30)


def _case_problem(name, folder) -> PathProblem:
    case = CASES[name]
    scenario = parse_scenario(case_scenario(case, write_case(case, folder)), "test")
    return PathProblem(build_world(scenario), np.array(case.start), np.array(case.goal),
                       case.speed)


def _winding(path: np.ndarray, centre: np.ndarray) -> float:
    """The angle the path sweeps round ``centre`` (rad): its sign says which way round."""
    rel = path - centre
    turns = np.diff(np.arctan2(rel[:, 1], rel[:, 0]))
    return float(((turns + np.pi) % (2 * np.pi) - np.pi).sum())


def _two_disc_world() -> World:
    """Still water, 20 x 20 km, two discs on the line from (2, 10) to (18, 10) km."""
    currents = uniform_grid((20000.0, 20000.0), (0.0, 0.0), (21, 21))
    obstacles = Obstacles(np.array([[7000.0, 10300.0], [13000.0, 9500.0]]), np.zeros((2, 2)),
                          np.array([600.0, 500.0]), np.zeros(2))
    return World(currents, obstacles)


# ------------------------------------------------------------------------- against the truth

@pytest.mark.parametrize("name", ["disc-still", "disc-drifting"])
def test_hugs_the_disc_within_two_hundredths_of_a_percent_of_the_closed_form(name, tmp_path):
    problem = _case_problem(name, tmp_path)
    truth = CASES[name].truth
    qpso = plan(Algorithm.QPSO, problem, PATH, Budget(), np.random.default_rng(0))
    polished = plan(Algorithm.QPSO_POLISH, problem, PATH, Budget(), np.random.default_rng(0))
    assert polished.feasible and polished.violation == 0.0
    assert truth * (1 - 1e-6) <= polished.travel_time <= truth * 1.0002, (name, polished)
    # QPSO-ASD's 6 control points do not hug: +0.04 % and +0.33 % on these.
    assert polished.travel_time < qpso.travel_time
    assert len(polished.control_points) == QPSOPolishSettings().control_points


@pytest.mark.slow
def test_table_3_2_goes_east_of_both_discs_within_a_tenth_of_a_percent():
    scenario = parse_scenario(TABLE_3_2_2D, "bench")
    v = scenario.vehicles[0]
    problem = PathProblem(build_world(scenario), np.array(v.start),
                          np.array(scenario.rendezvous.point), v.speed)
    truth = reference_plan(problem)
    for seed in range(2):
        qpso = plan(Algorithm.QPSO, problem, scenario.planner.path, scenario.planner.budget,
                    np.random.default_rng(seed))
        polished = plan(Algorithm.QPSO_POLISH, problem, scenario.planner.path,
                        scenario.planner.budget, np.random.default_rng(seed))
        assert polished.feasible
        assert polished.travel_time <= truth.travel_time * 1.001, seed
        assert qpso.travel_time > truth.travel_time * 1.004, seed    # QPSO: +0.48-0.55 %
        # The optimum passes the (40, 58) and (52, 74) km discs with them on its left, as
        # the reference does; QPSO seed 0 has both on its right.
        for centre in ((40000.0, 58000.0), (52000.0, 74000.0)):
            assert _winding(polished.path, np.array(centre)) > 0, (seed, centre)
            assert _winding(truth.path, np.array(centre)) > 0, centre


@pytest.mark.slow
def test_within_a_tenth_of_a_percent_of_the_reference_on_seeded_fields():
    gaps, qpso_gaps = [], []
    for field in (1, 3, 4, 5, 7):       # QPSO-ASD is +0.2 to +0.9 % on these
        problem = optimality_problem(field)
        truth = reference_plan(problem).travel_time
        for seed in (0,):            # seed 1 too in `fleet bench optimality` (suite time)
            polished = plan(Algorithm.QPSO_POLISH, problem, PATH, Budget(),
                            np.random.default_rng(seed))
            qpso = plan(Algorithm.QPSO, problem, PATH, Budget(), np.random.default_rng(seed))
            assert polished.feasible
            gaps.append(polished.travel_time / truth - 1.0)
            qpso_gaps.append(qpso.travel_time / truth - 1.0)
    assert max(gaps) <= 1e-3, gaps
    assert max(qpso_gaps) > 4e-3, qpso_gaps


# ------------------------------------------------------------------------------ the planner

def test_finds_the_faster_side_of_two_discs_in_still_water():
    # The straight line cuts both keep-out discs (radii 1.2 and 1.0 km); the short way round
    # is south of the first (centre 300 m north of the line) and north of the second (500 m
    # south of it).
    world = _two_disc_world()
    problem = PathProblem(world, np.array([2000.0, 10000.0]), np.array([18000.0, 10000.0]),
                          1.5)
    truth = reference_plan(problem)
    result = qpso_polish_plan(problem, PATH, SMALL, np.random.default_rng(0))
    qpso = plan_path(problem, PATH, SMALL, np.random.default_rng(0))
    first, second = np.array([7000.0, 10300.0]), np.array([13000.0, 9500.0])
    for plan_ in (truth, result):
        assert _winding(plan_.path, first) > 0        # south of the first
        assert _winding(plan_.path, second) < 0       # north of the second
    assert _winding(qpso.path, second) > 0             # QPSO: the long way round it
    assert qpso.travel_time > truth.travel_time * 1.004
    assert result.feasible
    assert truth.travel_time * (1 - 1e-6) <= result.travel_time <= truth.travel_time * 1.0002


def test_never_worse_than_its_own_swarms():
    problem = optimality_problem(4)
    settings = QPSOPolishSettings(front_cells=0)
    count, each = _swarm_budget(SMALL, settings)
    rng = np.random.default_rng(5)
    swarms = [plan_path(problem, PATH, each, rng) for _ in range(count)]
    result = qpso_polish_plan(problem, PATH, SMALL, np.random.default_rng(5), settings=settings)
    assert count == 2 and each.population == 100 and each.iterations == 10
    assert result.feasible
    assert result.travel_time <= min(s.travel_time for s in swarms)
    # It reports the swarms' work and its own.
    assert result.evaluations > sum(s.evaluations for s in swarms)
    assert result.iterations > sum(s.iterations for s in swarms)


def test_is_seeded_and_reports_its_progress():
    problem = optimality_problem(2)
    seen: list[tuple[int, float]] = []
    a = qpso_polish_plan(problem, PATH, SMALL, np.random.default_rng(3),
                         lambda it, best: seen.append((it, best)))
    b = qpso_polish_plan(problem, PATH, SMALL, np.random.default_rng(3))
    np.testing.assert_array_equal(a.path, b.path)
    assert a.travel_time == b.travel_time
    # The history never rises and ends at the plan's fitness; the last report is the plan.
    assert np.all(np.diff(a.history) <= 0)
    assert a.history[-1] == a.fitness
    assert seen[-1] == (SMALL.iterations, a.fitness)
    swarm_reports = [it for it, _ in seen[:-1]]
    assert swarm_reports == list(range(1, 21))     # 2 swarms x 10 iterations, numbered on
    # The plan is the B-spline of its control points.
    polygon = np.vstack([problem.start, a.control_points, problem.goal])
    np.testing.assert_allclose(path_points(polygon, PATH.order, PATH.samples), a.path)


def test_open_water_without_the_front_and_without_detours():
    world = World(uniform_grid((10000.0, 10000.0), (0.3, -0.2), (11, 11)))
    problem = PathProblem(world, np.array([500.0, 500.0]), np.array([9000.0, 8000.0]), 1.2)
    settings = QPSOPolishSettings(swarms=1, front_cells=0, passes=0)
    result = qpso_polish_plan(problem, PATH, SMALL, np.random.default_rng(0), settings=settings)
    d = problem.goal - problem.start
    c = np.array([0.3, -0.2])
    # Uniform current: the straight line, |d - c T| = V T.
    a, b = 1.2 ** 2 - c @ c, d @ c
    truth = (-b + np.sqrt(b * b + a * (d @ d))) / a
    assert result.feasible
    assert abs(result.travel_time / truth - 1.0) < 1e-6


def test_infeasible_ends_and_bad_settings():
    world = _two_disc_world()
    problem = PathProblem(world, np.array([7000.0, 10300.0]), np.array([18000.0, 10000.0]),
                          1.5)
    result = qpso_polish_plan(problem, PATH, SMALL, np.random.default_rng(0))
    assert not result.feasible and "start" in result.reason
    for bad in ({"swarms": 0}, {"swarm_share": 0.0}, {"swarm_share": 1.5}, {"front_cells": 1},
                {"control_points": 0}, {"passes": -1}):
        with pytest.raises(ValueError):
            QPSOPolishSettings(**bad)
    # A population too small for two swarms runs one.
    count, each = _swarm_budget(QPSOSettings(3, 10), QPSOPolishSettings())
    assert count == 1 and each.population == 3


def test_refuses_3d():
    world = World(uniform_grid((1000.0, 1000.0, 100.0), (0.0, 0.0, 0.0)))
    problem = PathProblem(world, np.array([100.0, 100.0, -50.0]), np.array([900.0, 900.0, -50.0]),
                          1.0)
    with pytest.raises(ValueError, match="2D"):
        qpso_polish_plan(problem, PATH, SMALL, np.random.default_rng(0))


# ---------------------------------------------------------------------------- the scenario

SCENARIO = {
    "name": "polish", "seed": 4, "dims": 2,
    "ocean": {"size": [20000.0, 20000.0], "grid": [21, 21], "vortices": 6},
    "obstacles": [{"position": [10000.0, 10500.0], "sigma": 400.0}],
    "vehicles": [{"id": "auv1", "start": [2000.0, 2000.0], "speed": 1.5}],
    "rendezvous": {"scheme": "fixed", "point": [18000.0, 17000.0]},
    "planner": {"algorithm": "qpso-polish", "population": 200, "iterations": 30},
}


def test_fleet_plan_with_qpso_polish():
    scenario = parse_scenario(SCENARIO, "test")
    assert scenario.planner.algorithm == Algorithm.QPSO_POLISH
    assert Algorithm.QPSO_POLISH in PLANAR
    fleet = plan_scenario(scenario)
    report = plan_report(fleet)
    assert report["feasible"] and report["algorithm"] == "qpso-polish"
    assert report["decomposition"] == "ssd"
    qpso = plan_scenario(parse_scenario({**SCENARIO, "planner": {
        **SCENARIO["planner"], "algorithm": "qpso"}}, "test"))
    assert report["vehicles"]["auv1"]["travel_time_s"] < qpso.plans["auv1"].travel_time


def test_the_reader_refuses_what_it_cannot_plan():
    three = {**SCENARIO, "dims": 3, "ocean": {"size": [20000.0, 20000.0, 300.0],
                                              "grid": [11, 11, 3], "vortices": 4},
             "obstacles": [], "vehicles": [{"id": "auv1", "start": [2000.0, 2000.0, -50.0],
                                            "speed": 1.5}],
             "rendezvous": {"scheme": "fixed", "point": [18000.0, 17000.0, -50.0]}}
    with pytest.raises(ScenarioError, match="qpso-polish planners plan in 2D"):
        parse_scenario(three, "test")
    fleet = {**SCENARIO, "vehicles": SCENARIO["vehicles"] + [
        {"id": "auv2", "start": [2000.0, 15000.0], "speed": 1.5}],
        "rendezvous": {"scheme": "optimized-mass-centre"}}
    with pytest.raises(ScenarioError, match="population optimiser"):
        parse_scenario(fleet, "test")
    # A fleet to a fixed point: each vehicle planned on its own.
    fixed = {**fleet, "rendezvous": {"scheme": "fixed", "point": [18000.0, 17000.0]}}
    plans = plan_scenario(parse_scenario(fixed, "test")).plans
    assert set(plans) == {"auv1", "auv2"} and all(p.feasible for p in plans.values())
    assert replace(parse_scenario(fixed, "test").planner).algorithm == "qpso-polish"
