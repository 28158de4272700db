"""The time-optimal reference (level set, optimal path, polish) against Zermelo's closed forms.

Every field is written to a NetCDF file and loaded through a scenario, as users supply
currents. Goal: within 0.05 % of the closed form (measured: within 0.006 %).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from benchmarks.zermelo import (case_scenario, cases, disc_time, shear_time, shear_trajectory,
                                uniform_time, write_case)
from coordinator.planning.bspline import subdivision_band
from coordinator.planning.cost import evaluate_polygons
from coordinator.planning.graph import grid32_plan
from coordinator.planning.levelset import arrival_field, backtrack
from coordinator.planning.path import PathProblem
from coordinator.planning.planners import Algorithm, Budget, plan
from coordinator.planning.polish import PolishSettings, _Objective, polish_polygon
from coordinator.planning.reference import ReferenceSettings, reference_plan, reference_solve
from fleet.scenario.reader import parse_scenario
from fleet.scenario.world import build_world
from sim_ocean.model.grid import uniform_grid
from sim_ocean.model.obstacles import Obstacles
from sim_ocean.model.ocean import VortexOcean, vortex_ocean
from sim_ocean.model.vortices import VortexDrift
from sim_ocean.model.world import World

CASES = {c.name: c for c in cases()}


def case_problem(case, folder) -> PathProblem:
    scenario = parse_scenario(case_scenario(case, write_case(case, folder)), "test")
    return PathProblem(build_world(scenario), np.array(case.start), np.array(case.goal),
                       case.speed)


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    """The reference's solve of a closed-form case (problem, result), each solved once for the
    module: several tests look at the same solves."""
    folder = tmp_path_factory.mktemp("cases")
    cache: dict = {}

    def solve(name: str):
        if name not in cache:
            problem = case_problem(CASES[name], folder)
            cache[name] = (problem, reference_solve(problem))
        return cache[name]
    return solve


# --------------------------------------------------------------------------- the closed forms

def test_uniform_closed_form_is_the_straight_line_time():
    d, c, v = np.array([12000.0, 5000.0]), np.array([0.4, -0.7]), 1.3
    t = uniform_time(d, c, v)
    assert np.linalg.norm(d - c * t) == pytest.approx(v * t, rel=1e-12)


def test_shear_closed_form_matches_the_integrated_heading_law():
    """x(p), y(p) of the module docstring against solve_ivp of x' = V cos + a y, y' = V sin."""
    a, speed, start = 5e-5, 1.5, np.array([2000.0, 3000.0])
    for p0, sign in ((0.7, 1.0), (-0.4, -1.0)):
        def rhs(t, z, p0=p0, sign=sign):
            theta = math.atan(p0 - a * t) + (0.0 if sign > 0 else math.pi)
            return [speed * math.cos(theta) + a * z[1], speed * math.sin(theta)]
        times = np.linspace(0.0, 9000.0, 7)
        ivp = solve_ivp(rhs, (0.0, 9000.0), start, t_eval=times, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(shear_trajectory(p0, sign, a, speed, start, times), ivp.y.T,
                                   atol=1e-5)


def test_shear_shooting_ends_at_the_goal():
    a, speed, start, goal = 5e-5, 1.5, np.array([2000.0, 3000.0]), np.array([18000.0, 3000.0])
    sol = shear_time(start, goal, a, speed)
    end = shear_trajectory(sol.p0, sol.sign, a, speed, start, np.array([sol.time]))[0]
    np.testing.assert_allclose(end, goal, atol=1e-6)
    # Faster than the straight line in the slowest water along it (u = a * 3 km).
    assert sol.time < np.linalg.norm(goal - start) / (speed + a * 3000.0)


def test_disc_closed_form_in_still_water():
    # Tangent, arc, tangent round a unit disc from (-2, 0) to (2, 0).
    t = disc_time(np.array([-2.0, 0.0]), np.array([2.0, 0.0]), np.zeros(2), 1.0, 1.0)
    assert t == pytest.approx(2 * math.sqrt(3.0) + (math.pi - 2 * math.acos(0.5)), rel=1e-12)


# --------------------------------------------------------------------------- the reference

@pytest.mark.parametrize("name", list(CASES))
def test_reference_within_five_hundredths_of_a_percent_of_the_closed_form(name, solved):
    case = CASES[name]
    _, result = solved(name)
    ref = result.plan
    assert ref.feasible, ref.reason
    gap = ref.travel_time / case.truth - 1.0
    assert abs(gap) <= 5e-4, (name, gap)
    # Its own error estimate is there, and it is not fooled: the change between the two
    # solves bounds the distance to the truth (with the truth's own 1e-7 margin).
    assert ref.error_estimate is not None
    assert abs(ref.travel_time - case.truth) <= ref.error_estimate + 1e-6 * case.truth, name
    np.testing.assert_allclose(ref.path[0], case.start, atol=1e-9)
    np.testing.assert_allclose(ref.path[-1], case.goal, atol=1e-9)
    assert len(result.levels) == 2
    fine, coarse = result.levels[1].front, result.levels[0].front
    assert fine.nodes > 3 * coarse.nodes


def test_the_old_32_heading_search_is_further_from_the_truth(solved):
    case = CASES["uniform-with"]
    problem, result = solved("uniform-with")
    grid = grid32_plan(problem)
    ref = result.plan
    assert grid.travel_time / case.truth - 1.0 > 1e-3      # +0.22 % here
    assert abs(ref.travel_time / case.truth - 1.0) < 1e-6


def test_the_faster_way_round_a_disc_is_found():
    """A disc just off the line: the level-set front alone takes either side; the detour
    polish of the far side keeps the faster one (here: round the north)."""
    world = World(uniform_grid((20000.0, 20000.0), (0.0, -0.3), (3, 3)),
                  Obstacles(np.array([[10000.0, 9800.0]]), np.zeros((1, 2)), np.array([1500.0]),
                            np.zeros(1)))
    problem = PathProblem(world, np.array([2000.0, 10000.0]), np.array([18000.0, 10000.0]), 1.0)
    result = reference_solve(problem)
    assert result.plan.feasible
    times = {}
    for side in (1.0, -1.0):
        route = np.array([problem.start, [10000.0, 9800.0 + side * 4200.0], problem.goal])
        from coordinator.planning.reference import fit_polygon
        polished = polish_polygon(world, fit_polygon(route, 16, 4, 1152), 1.0, 0.0,
                                  PolishSettings(samples=1152))
        times[side] = polished.travel_time
    assert result.plan.travel_time <= min(times.values()) * (1 + 1e-5)
    side = 1.0 if times[1.0] < times[-1.0] else -1.0
    middle = result.plan.path[len(result.plan.path) // 2]
    assert (middle[1] - 9800.0) * side > 0


def test_planner_names(tmp_path):
    problem = case_problem(CASES["shear-across"], tmp_path)
    rng = np.random.default_rng(0)
    ref = plan(Algorithm.REFERENCE, problem, None, Budget(), rng)   # type: ignore[arg-type]
    old = plan(Algorithm.GRID32, problem, None, Budget(), rng)      # type: ignore[arg-type]
    assert ref.error_estimate is not None and old.error_estimate is None
    assert ref.travel_time < old.travel_time
    assert Algorithm("grid32") is Algorithm.GRID32
    assert Algorithm("reference") is Algorithm.REFERENCE


def test_one_level_has_no_estimate(tmp_path):
    problem = case_problem(CASES["uniform-across"], tmp_path)
    ref = reference_plan(problem, ReferenceSettings(levels=1))
    assert ref.feasible and ref.error_estimate is None
    assert ref.travel_time == pytest.approx(CASES["uniform-across"].truth, rel=1e-6)


def test_refuses_3d_and_reports_an_infeasible_start():
    world3 = World(uniform_grid((1000.0, 1000.0, 100.0), (0.0, 0.0, 0.0)))
    problem = PathProblem(world3, np.array([100.0, 100.0, -50.0]),
                          np.array([900.0, 900.0, -50.0]), 1.0)
    with pytest.raises(ValueError, match="2D"):
        reference_plan(problem)
    world = World(uniform_grid((10000.0, 10000.0), (0.0, 0.0)),
                  Obstacles(np.array([[1000.0, 1000.0]]), np.zeros((1, 2)), np.array([500.0]),
                            np.zeros(1)))
    plan_ = reference_plan(PathProblem(world, np.array([1100.0, 1000.0]),
                                       np.array([9000.0, 9000.0]), 1.0))
    assert not plan_.feasible and "start" in plan_.reason


def test_no_path_when_the_current_cannot_be_stemmed():
    # The front marches to its horizon (ten still-water crossings) at both spacings: a coarse
    # grid keeps that to a second (the default spacing of 78 m takes minutes).
    world = World(uniform_grid((10000.0, 10000.0), (-3.0, 0.0)))
    plan_ = reference_plan(PathProblem(world, np.array([1000.0, 5000.0]),
                                       np.array([9000.0, 5000.0]), 2.0),
                           ReferenceSettings(spacing=500.0))
    assert not plan_.feasible and "front never reached" in plan_.reason


# --------------------------------------------------------------------------- the level set

def test_the_front_converges_to_the_uniform_closed_form():
    world = World(uniform_grid((100000.0, 100000.0), (0.5, 0.3), (11, 11)))
    start, goal, speed = np.array([10000.0, 10000.0]), np.array([80000.0, 60000.0]), 2.0
    truth = uniform_time(goal - start, np.array([0.5, 0.3]), speed)
    gaps = {}
    for order in (1, 2):
        for h in (1000.0, 500.0):
            f = arrival_field(world, start, goal, speed, 0.0, h, order=order)
            gaps[order, h] = f.goal_time / truth - 1.0
    # Both orders converge from above; the second-order scheme is ~15x closer (0.07 % at 1 km).
    for order in (1, 2):
        assert 0.0 < gaps[order, 500.0] < gaps[order, 1000.0]
    assert gaps[2, 1000.0] < 1e-3 < gaps[1, 1000.0]


def test_the_front_never_enters_a_moving_growing_disc():
    """Exact keep-out: no node is reached while it is inside the disc as it is then."""
    grid = vortex_ocean(VortexOcean((20000.0, 20000.0), (21, 21), 10,
                                    drift=VortexDrift(centre=0.05, circulation=2e-5),
                                    time_step=1800.0, horizon=40000.0), np.random.default_rng(4))
    obstacles = Obstacles(np.array([[9000.0, 9000.0]]), np.array([[0.15, 0.1]]),
                          np.array([700.0]), np.array([0.02]))
    world = World(grid, obstacles)
    start, goal = np.array([2000.0, 2000.0]), np.array([18000.0, 17000.0])
    f = arrival_field(world, start, goal, 1.2, 300.0, 200.0)
    assert f.reached
    xx, yy = np.meshgrid(f.x, f.y)
    reached = np.isfinite(f.arrival)
    t = f.arrival[reached]
    centre = obstacles.position[0, :2] + (t - obstacles.t0)[:, None] * obstacles.velocity[0, :2]
    radius = 2.0 * (obstacles.sigma[0] + np.maximum(t - obstacles.t0, 0.0)
                    * obstacles.sigma_growth[0])
    dist = np.hypot(xx[reached] - centre[:, 0], yy[reached] - centre[:, 1])
    # The discs are applied at the step's end, the crossing time is interpolated within the
    # step: at most the disc's motion in part of a step (measured: 1 mm; bound 1 cm).
    assert np.all(dist >= radius - 0.01)
    route = backtrack(f, world, start, goal, 1.2)
    np.testing.assert_allclose(route[0], start)
    np.testing.assert_allclose(route[-1], goal)
    ref = reference_plan(PathProblem(world, start, goal, 1.2, t0=300.0))
    assert ref.feasible
    assert ref.travel_time <= grid32_plan(PathProblem(world, start, goal, 1.2, t0=300.0)
                                          ).travel_time


# --------------------------------------------------------------------------- the polish

def test_the_adjoint_gradient_matches_finite_differences_of_the_cost():
    grid = vortex_ocean(VortexOcean((20000.0, 20000.0), (21, 21), 12,
                                    drift=VortexDrift(centre=0.05, circulation=2e-5),
                                    time_step=1800.0, horizon=40000.0), np.random.default_rng(11))
    obstacles = Obstacles(np.array([[9000.0, 11000.0]]), np.array([[0.1, -0.1]]),
                          np.array([600.0]), np.array([0.01]))
    world = World(grid, obstacles)
    rng = np.random.default_rng(0)
    polygon = np.linspace([1500.0, 2500.0], [17300.0, 18100.0], 12)
    polygon[1:-1] += rng.normal(0.0, 800.0, (10, 2))
    settings = PolishSettings(samples=1152)
    objective = _Objective(world, polygon, 1.2, 500.0, settings, 100.0)
    band = subdivision_band(12, 4, 1152)
    z = polygon[1:-1].reshape(-1) / 100.0
    objective.weight = 0.0
    f, grad = objective(z)
    assert f == pytest.approx(evaluate_polygons(polygon[None], band, 1.2, world, 500.0).time[0],
                              rel=1e-12)
    step = 1e-4                     # 1 cm in units of 100 m
    fd = []
    for k in range(z.size):
        e = np.zeros_like(z)
        e[k] = step
        plus = evaluate_polygons(objective.polygons(z + e)[None], band, 1.2, world, 500.0)
        minus = evaluate_polygons(objective.polygons(z - e)[None], band, 1.2, world, 500.0)
        fd.append((plus.time[0] - minus.time[0]) / (2 * step))
    np.testing.assert_allclose(grad, fd, rtol=1e-5, atol=1e-6 * np.abs(fd).max())
    # With the keep-out penalty (a margin so wide that the path is inside the disc).
    objective.weight, objective.margin = 1.0, 2000.0
    f, grad = objective(z)
    fd = [(objective(z + step * np.eye(z.size)[k])[0] - objective(z - step * np.eye(z.size)[k])[0])
          / (2 * step) for k in range(z.size)]
    np.testing.assert_allclose(grad, fd, rtol=1e-5, atol=1e-6 * np.abs(fd).max())


def test_the_keep_out_factor_of_the_scenario_is_kept():
    """k = keep_out_sigmas = 3: the path stays 3 sigma clear, and pays for it."""
    times = {}
    for k in (2.0, 3.0):
        world = World(uniform_grid((10000.0, 10000.0), (0.2, 0.0), (3, 3)),
                      Obstacles(np.array([[5000.0, 5000.0]]), np.zeros((1, 2)),
                                np.array([600.0]), np.zeros(1), keep_out_sigmas=k))
        problem = PathProblem(world, np.array([1000.0, 5200.0]), np.array([9000.0, 5000.0]),
                              1.0)
        ref = reference_plan(problem)
        assert ref.feasible
        assert np.linalg.norm(ref.path - [5000.0, 5000.0], axis=1).min() >= k * 600.0
        times[k] = ref.travel_time
    assert times[3.0] > times[2.0]
