"""The 32-heading grid planner (grid32) and the 8-connected baseline (planning.graph)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from sim_ocean.model.world import NO_TERRAIN
from coordinator.planning.graph import (_edge_time, _search, grid8_plan, grid_search,
                                        grid32_plan, stencil)
from coordinator.planning.path import PathProblem
from sim_ocean.model.grid import uniform_grid
from sim_ocean.model.obstacles import Obstacles
from sim_ocean.model.ocean import VortexOcean, vortex_ocean
from sim_ocean.model.vortices import VortexDrift
from sim_ocean.model.world import World

EXTENT = (10000.0, 10000.0)


def calm_world(current=(0.0, 0.0), obstacles: Obstacles | None = None) -> World:
    grid = uniform_grid(EXTENT, current, (11, 11))
    return World(grid) if obstacles is None else World(grid, obstacles)


def disc(centre, radius) -> Obstacles:
    return Obstacles(np.array([[centre[0], centre[1], 0.0]]), np.zeros((1, 3)),
                     np.array([radius / 2.0]), np.zeros(1))


def test_stencil_headings():
    assert [len(stencil(r)) for r in (1, 2, 3)] == [8, 16, 32]
    for r in (1, 2, 3):
        offsets = stencil(r)
        assert np.abs(offsets).max() == r
        assert all(math.gcd(abs(int(a)), abs(int(b))) == 1 for a, b in offsets)


def test_zero_current_diagonal_is_exact():
    problem = PathProblem(calm_world(), np.array([1000.0, 1000.0]), np.array([9000.0, 9000.0]), 1.5)
    for plan in (grid32_plan(problem), grid8_plan(problem)):
        assert plan.feasible, plan.reason
        np.testing.assert_array_equal(plan.path[0], problem.start)
        np.testing.assert_array_equal(plan.path[-1], problem.goal)
        assert plan.travel_time == pytest.approx(problem.length / 1.5, rel=1e-9)
        assert plan.length == pytest.approx(problem.length, rel=1e-9)
        assert plan.evaluations > 0
        assert plan.iterations == 0 and plan.control_points.shape == (0, 2)


def test_following_current_along_x():
    speed, c = 2.0, 0.5
    problem = PathProblem(calm_world((c, 0.0)), np.array([1000.0, 5000.0]),
                          np.array([9000.0, 5000.0]), speed)
    for plan in (grid32_plan(problem), grid8_plan(problem)):
        assert plan.feasible, plan.reason
        assert plan.travel_time == pytest.approx(problem.length / (speed + c), rel=1e-9)


def test_reference_close_to_straight_line_and_beats_grid8():
    speed = 1.0
    problem = PathProblem(calm_world(), np.array([1234.5, 2345.6]), np.array([8765.4, 8012.3]),
                          speed)
    ref = grid32_plan(problem)
    g8 = grid8_plan(problem)
    assert ref.feasible and g8.feasible
    straight = problem.length / speed
    assert straight <= ref.travel_time <= 1.006 * straight
    assert ref.travel_time <= g8.travel_time
    np.testing.assert_array_equal(ref.path[0], problem.start)
    np.testing.assert_array_equal(ref.path[-1], problem.goal)


def test_reference_worst_heading_gap():
    # Halfway between the x axis and the (3, 1) heading: the widest gap of the 32-stencil.
    angle = 0.5 * math.atan2(1.0, 3.0)
    start = np.array([1000.0, 1000.0])
    goal = start + 8000.0 * np.array([math.cos(angle), math.sin(angle)])
    problem = PathProblem(calm_world(), start, goal, 1.0)
    ratio = grid32_plan(problem).travel_time / problem.length
    # Two headings angle either side: 1 / cos(angle) = 1.3 % longer, less the free end links.
    assert 1.005 < ratio <= 1.0 / math.cos(angle)


def test_obstacle_on_the_line_is_avoided():
    centre, radius = (5000.0, 5000.0), 1000.0
    problem = PathProblem(calm_world(obstacles=disc(centre, radius)), np.array([1000.0, 1000.0]),
                          np.array([9000.0, 9000.0]), 1.0)
    for plan in (grid32_plan(problem), grid8_plan(problem)):
        assert plan.feasible, plan.reason
        assert plan.length > problem.length * (1 + 1e-6)
        assert np.all(np.linalg.norm(plan.path - np.array(centre), axis=1) >= radius)


def test_start_inside_obstacle_is_infeasible():
    problem = PathProblem(calm_world(obstacles=disc((1000.0, 1000.0), 500.0)),
                          np.array([1100.0, 1000.0]), np.array([9000.0, 9000.0]), 1.0)
    plan = grid32_plan(problem)
    assert not plan.feasible
    assert "start" in plan.reason


def test_no_headway_means_no_path():
    problem = PathProblem(calm_world((-3.0, 0.0)), np.array([1000.0, 5000.0]),
                          np.array([9000.0, 5000.0]), 2.0)
    plan = grid8_plan(problem)
    assert not plan.feasible
    assert "no path on the search grid" in plan.reason


def test_three_dimensional_world_is_rejected():
    world = World(uniform_grid((1000.0, 1000.0, 100.0), (0.0, 0.0, 0.0)))
    problem = PathProblem(world, np.array([100.0, 100.0, -50.0]), np.array([900.0, 900.0, -50.0]),
                          1.0)
    with pytest.raises(ValueError, match="2D"):
        grid_search(problem)


def test_search_time_matches_the_cost_function():
    """Time-varying field and a moving, growing obstacle: Dijkstra's time is the cost's time."""
    ocean = VortexOcean((20000.0, 20000.0), (21, 21), 12,
                        drift=VortexDrift(centre=0.05, circulation=2e-5),
                        time_step=1800.0, horizon=40000.0)
    grid = vortex_ocean(ocean, np.random.default_rng(11))
    obstacles = Obstacles(np.array([[9000.0, 11000.0, 0.0]]), np.array([[0.1, -0.1, 0.0]]),
                          np.array([600.0]), np.array([0.01]))
    problem = PathProblem(World(grid, obstacles), np.array([1500.0, 2500.0]),
                          np.array([17300.0, 18100.0]), 1.2, t0=500.0)
    path, time, evaluations = _search(problem, 2, 3, 4)
    plan = grid_search(problem, refinement=2, stencil_radius=3, edge_samples=4)
    assert plan.feasible, plan.reason
    assert plan.evaluations == evaluations
    np.testing.assert_array_equal(plan.path, path)
    assert plan.travel_time == pytest.approx(time, rel=1e-9)
    assert grid32_plan(problem).travel_time <= grid8_plan(problem).travel_time


def test_heap_agrees_with_scipy_dijkstra():
    """In a static field edge times are fixed: compare with scipy's Dijkstra on the same graph."""
    grid = vortex_ocean(VortexOcean((20000.0, 20000.0), (11, 11), 8), np.random.default_rng(3))
    world = World(grid)
    start, goal = np.array([1000.0, 3000.0]), np.array([18000.0, 16000.0])
    problem = PathProblem(world, start, goal, 1.0)
    radius, pieces = 2, 3
    _path, time, _ = _search(problem, 1, radius, pieces)
    xs, ys = grid.x, grid.y
    nx, ny = xs.size, ys.size
    n = nx * ny
    args = (pieces, 1.0, grid.kernel_args(), world.obstacles.kernel_args(), NO_TERRAIN, False,
            world.lower, world.upper, 0.0)
    rows, cols, weights = [], [], []

    def link(a, b, pa, pb):
        dt = _edge_time(pa[0], pa[1], pb[0], pb[1], 0.0, *args)
        if dt >= 0:
            rows.append(a)
            cols.append(b)
            weights.append(max(dt, 1e-12))
    for j in range(ny):
        for i in range(nx):
            for di, dj in stencil(radius):
                vi, vj = i + di, j + dj
                if 0 <= vi < nx and 0 <= vj < ny:
                    link(j * nx + i, vj * nx + vi, (xs[i], ys[j]), (xs[vi], ys[vj]))
    si, sj = np.rint((start - [xs[0], ys[0]]) / grid.spacing).astype(int)
    gi, gj = np.rint((goal - [xs[0], ys[0]]) / grid.spacing).astype(int)
    for j in range(max(sj - radius, 0), min(sj + radius, ny - 1) + 1):
        for i in range(max(si - radius, 0), min(si + radius, nx - 1) + 1):
            link(n, j * nx + i, start, (xs[i], ys[j]))
    for j in range(max(gj - radius, 0), min(gj + radius, ny - 1) + 1):
        for i in range(max(gi - radius, 0), min(gi + radius, nx - 1) + 1):
            link(j * nx + i, n + 1, (xs[i], ys[j]), goal)
    graph = csr_matrix((weights, (rows, cols)), shape=(n + 2, n + 2))
    expected = dijkstra(graph, indices=n)[n + 1]
    assert time == pytest.approx(expected, rel=1e-9)
    assert grid_search(problem, 1, radius, pieces).travel_time == pytest.approx(expected, rel=1e-9)
