"""RRT and RRT* with the current-driven growth of (2-27) (coordinator.planning.sampling)."""

from __future__ import annotations

import numpy as np
import pytest

from coordinator.planning.cost import evaluate_points
from coordinator.planning.path import PathProblem
from coordinator.planning.sampling import RRTSettings, _search, rrt, rrt_plan, rrt_star
from sim_ocean.model.grid import uniform_grid
from sim_ocean.model.obstacles import Obstacles
from sim_ocean.model.ocean import VortexOcean, vortex_ocean
from sim_ocean.model.vortices import VortexDrift
from sim_ocean.model.world import World

EXTENT = (20000.0, 20000.0)
SPEED = 2.0
START = np.array([2000.0, 2000.0])
GOAL = np.array([18000.0, 18000.0])


def calm(current=(0.0, 0.0), obstacles: Obstacles | None = None) -> World:
    grid = uniform_grid(EXTENT, current)
    return World(grid) if obstacles is None else World(grid, obstacles)


def discs(centres, radii, velocity=None, growth=None) -> Obstacles:
    """Keep-out discs of the given radii (sigma = radius / 2) at t = 0."""
    c = np.asarray(centres, dtype=float)
    k = len(c)
    v = np.zeros((k, 2)) if velocity is None else np.asarray(velocity, dtype=float)
    g = np.zeros(k) if growth is None else np.asarray(growth, dtype=float)
    return Obstacles(c, v, np.asarray(radii, dtype=float) / 2.0, g)


def eddies(drift: VortexDrift | None = None) -> World:
    if drift is None:
        ocean = VortexOcean((30000.0, 30000.0), (31, 31), 12)
    else:
        ocean = VortexOcean((30000.0, 30000.0), (31, 31), 12, drift=drift, time_step=1800.0,
                            horizon=40000.0)
    return World(vortex_ocean(ocean, np.random.default_rng(5)))


def arrival_times(path: np.ndarray, world: World, t0: float = 0.0) -> np.ndarray:
    """When the vehicle reaches each point of ``path`` (the common cost on prefixes)."""
    times = [t0]
    for k in range(2, len(path) + 1):
        times.append(t0 + float(evaluate_points(path[:k], SPEED, world, t0).time[0]))
    return np.array(times)


# --------------------------------------------------------------------------- free space

def test_free_space_paths_reach_the_goal_and_rrt_star_is_near_optimal():
    problem = PathProblem(calm(), START, GOAL, SPEED)
    straight = problem.length / SPEED
    plain, star = [], []
    for seed in range(4):
        a = rrt(problem, np.random.default_rng(seed))
        b = rrt_star(problem, np.random.default_rng(seed))
        for plan in (a, b):
            assert plan.feasible, plan.reason
            np.testing.assert_array_equal(plan.path[0], START)
            np.testing.assert_array_equal(plan.path[-1], GOAL)
            assert plan.travel_time >= straight * (1 - 1e-12)
            assert plan.iterations == 200 and plan.evaluations > 0
            assert plan.control_points.shape == (0, 2) and plan.history.size == 0
        plain.append(a.travel_time)
        star.append(b.travel_time)
    assert np.mean(star) <= np.mean(plain)
    assert max(star) < 1.10 * straight  # RRT* already within 10 % at 200 iterations
    best = rrt_star(problem, np.random.default_rng(11), iterations=1000)
    assert best.feasible
    assert straight <= best.travel_time < 1.15 * straight
    assert best.travel_time < 1.02 * straight  # observed ~0.4 % over L / V


def test_following_current_is_faster_than_still_water():
    problem = PathProblem(calm((0.5, 0.5)), START, GOAL, SPEED)
    plan = rrt_star(problem, np.random.default_rng(3), iterations=600)
    assert plan.feasible
    # No path can beat the straight line at V + |c| along it.
    assert plan.travel_time >= problem.length / (SPEED + np.sqrt(0.5)) * (1 - 1e-12)
    assert plan.travel_time < problem.length / SPEED


# --------------------------------------------------------------------------- obstacles

FIELD = discs([[6500, 6500], [10000, 10000], [13500, 13500], [7500, 12500], [12500, 7500]],
              [1800, 1500, 1800, 1400, 1400])


@pytest.mark.parametrize("star", [False, True])
def test_paths_never_cross_obstacles(star):
    world = calm((0.2, -0.1), FIELD)
    problem = PathProblem(world, START, GOAL, SPEED)
    centres = FIELD.centres(0.0)[:, :2]
    radii = FIELD.keep_out_radius(0.0)
    found = 0
    for seed in range(12):
        plan = rrt_plan(problem, RRTSettings(iterations=400, star=star),
                        np.random.default_rng(seed))
        if not plan.feasible:
            assert "no path" in plan.reason
            continue
        found += 1
        assert plan.violation == 0.0
        times = arrival_times(plan.path, world)
        assert times[-1] == pytest.approx(plan.travel_time, rel=1e-9)
        for point, t in zip(plan.path, times, strict=False):
            assert not world.obstacles.contains(point[None], t)[0]
        # Between the points too: the chords may only graze a disc (pieces are ~180 m).
        f = np.linspace(0.0, 1.0, 21)[:, None, None]
        fine = (plan.path[:-1][None] + f * np.diff(plan.path, axis=0)[None]).reshape(-1, 2)
        d = np.linalg.norm(fine[:, None] - centres[None], axis=2)
        assert np.all(d >= radii[None] - 10.0)
        # A straight start-goal line would cross the central disc.
        assert plan.length > problem.length
    assert found >= 10


def test_moving_obstacle_avoided_at_arrival_time():
    # A growing obstacle sweeps across the straight line while the vehicle travels.
    obstacles = discs([[16000, 4000]], [1500], velocity=[[-0.8, 0.8]], growth=[0.02])
    world = calm((0.0, 0.0), obstacles)
    problem = PathProblem(world, START, GOAL, SPEED)
    for seed in range(4):
        plan = rrt_star(problem, np.random.default_rng(seed), iterations=500)
        assert plan.feasible, plan.reason
        times = arrival_times(plan.path, world)
        for point, t in zip(plan.path, times, strict=False):
            assert not obstacles.contains(point[None], t)[0]


# --------------------------------------------------------------------------- exact timing

@pytest.mark.parametrize("world_name", ["uniform", "vortex", "evolving"])
@pytest.mark.parametrize("star", [False, True])
def test_tree_time_is_the_common_cost_time(world_name, star):
    if world_name == "uniform":
        world = calm((0.4, -0.3))
        start, goal = START, GOAL
    else:
        drift = VortexDrift(centre=0.05, circulation=2e-5) if world_name == "evolving" else None
        obstacles = discs([[15000, 15000]], [2500], velocity=[[0.3, -0.2]], growth=[0.01])
        world = World(eddies(drift).currents, obstacles)
        start, goal = np.array([3000.0, 3000.0]), np.array([27000.0, 27000.0])
    assert (world.currents.t.size > 1) == (world_name == "evolving")
    problem = PathProblem(world, start, goal, SPEED, t0=600.0)
    settings = RRTSettings(iterations=600, star=star)
    path, tree_time, evaluations, nodes = _search(problem, settings, np.random.default_rng(2))
    assert path is not None
    assert len(nodes) > 100 and evaluations > 0
    costs = evaluate_points(path, SPEED, world, problem.t0)
    assert costs.violation[0] == 0.0
    assert costs.time[0] == pytest.approx(tree_time, rel=1e-9)
    plan = rrt_plan(problem, settings, np.random.default_rng(2))
    np.testing.assert_array_equal(plan.path, path)
    assert plan.feasible
    assert plan.travel_time == pytest.approx(tree_time, rel=1e-9)
    assert plan.travel_time == pytest.approx(
        evaluate_points(plan.path, SPEED, world, problem.t0).time[0], rel=1e-9)


def test_step_length_follows_delta_t():
    # In still water each growth step is V * Delta_t long (or stops at p_rand / the goal).
    problem = PathProblem(calm(), START, GOAL, SPEED)
    step_time = 150.0
    settings = RRTSettings(iterations=300, step_time=step_time, substeps=4)
    path, _, _, _nodes = _search(problem, settings, np.random.default_rng(4))
    assert path is not None
    pieces = np.linalg.norm(np.diff(path, axis=0), axis=1)
    assert pieces.max() <= SPEED * step_time / 4 * (1 + 1e-9) + 1e-9
    full = np.isclose(pieces, SPEED * step_time / 4, rtol=1e-9)
    assert full.mean() > 0.8


# --------------------------------------------------------------------------- infeasible

def test_start_inside_obstacle():
    world = calm((0.0, 0.0), discs([[2000, 2500]], [1500]))
    plan = rrt(PathProblem(world, START, GOAL, SPEED), np.random.default_rng(0))
    assert not plan.feasible
    assert "start" in plan.reason
    assert np.isinf(plan.fitness)


def test_opposing_current_stronger_than_the_vehicle():
    world = calm((-3.0, -3.0))
    for plan in (rrt(PathProblem(world, START, GOAL, SPEED), np.random.default_rng(0)),
                 rrt_star(PathProblem(world, START, GOAL, SPEED), np.random.default_rng(0))):
        assert not plan.feasible
        assert "no path" in plan.reason and "200 iterations" in plan.reason


def test_goal_walled_off():
    angles = np.linspace(0.0, 2 * np.pi, 40, endpoint=False)
    ring = np.column_stack([14000 + 3000 * np.cos(angles), 14000 + 3000 * np.sin(angles)])
    world = calm((0.0, 0.0), discs(ring, np.full(40, 700.0)))
    problem = PathProblem(world, START, np.array([14000.0, 14000.0]), SPEED)
    assert problem.endpoint_problem() is None
    plan = rrt_star(problem, np.random.default_rng(1), iterations=1000)
    assert not plan.feasible
    assert "no path to the goal in 1000 iterations" in plan.reason


def test_three_d_and_bad_settings_rejected():
    world = World(uniform_grid((2000.0, 2000.0, 100.0), (0.0, 0.0, 0.0)))
    problem = PathProblem(world, np.array([100.0, 100.0, -50.0]),
                          np.array([1900.0, 1900.0, -50.0]), SPEED)
    with pytest.raises(ValueError, match="2D"):
        rrt(problem, np.random.default_rng(0))
    for bad in ({"iterations": 0}, {"step_time": -1.0}, {"goal_bias": 1.5},
                {"rewire_radius": 0.0}, {"goal_tolerance": -1.0}, {"substeps": 0}):
        with pytest.raises(ValueError):
            RRTSettings(**bad)


# --------------------------------------------------------------------------- determinism

@pytest.mark.parametrize("star", [False, True])
def test_same_seed_same_path(star):
    world = World(eddies().currents, FIELD)
    problem = PathProblem(world, np.array([3000.0, 3000.0]), np.array([27000.0, 27000.0]), SPEED)
    settings = RRTSettings(iterations=300, star=star)
    a = rrt_plan(problem, settings, np.random.default_rng(42))
    b = rrt_plan(problem, settings, np.random.default_rng(42))
    c = rrt_plan(problem, settings, np.random.default_rng(43))
    assert a.feasible
    np.testing.assert_array_equal(a.path, b.path)
    assert a.travel_time == b.travel_time and a.evaluations == b.evaluations
    assert not (a.path.shape == c.path.shape and np.array_equal(a.path, c.path))
