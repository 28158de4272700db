"""The planner core: B-splines, decompositions, the travel-time cost and QPSO."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coordinator.planning.bspline import path_points, subdivision_band, subdivision_matrix
from coordinator.planning.convergence import converged, weighted_change
from coordinator.planning.cost import (PENALTY, evaluate_paths, evaluate_points, evaluate_polygons,
                                       fitness)
from coordinator.planning.decomposition import decompose
from coordinator.planning.path import PathProblem, PathSettings, plan_path
from coordinator.planning.qpso import QPSOSettings, minimise, position_check, quantum_move
from sim_ocean.model.grid import CurrentGrid, uniform_grid
from sim_ocean.model.obstacles import Obstacles
from sim_ocean.model.world import World


def line(start, goal, n=200):
    return np.linspace(np.asarray(start, float), np.asarray(goal, float), n)


# -- cost: the closed forms of (2-16) with (2-17)..(2-19) ---------------------------------------

@pytest.mark.parametrize("c", [0.0, 0.4, -0.7, 1.2])
def test_along_track_current_gives_length_over_v_plus_c(c):
    world = World(uniform_grid((20000.0, 20000.0), (c, 0.0)))
    length, v = 15000.0, 2.0
    t = evaluate_points(line([1000, 5000], [1000 + length, 5000]), v, world).time[0]
    assert t == pytest.approx(length / (v + c), rel=1e-12)


@pytest.mark.parametrize("c", [0.3, 1.0, 1.9])
def test_cross_current_gives_length_over_sqrt(c):
    world = World(uniform_grid((20000.0, 20000.0), (0.0, c)))
    length, v = 12000.0, 2.0
    t = evaluate_points(line([1000, 3000], [1000 + length, 3000]), v, world).time[0]
    assert t == pytest.approx(length / math.sqrt(v * v - c * c), rel=1e-12)


def test_oblique_uniform_current_matches_the_ground_speed_solution():
    cu, cv = 0.6, -0.5
    world = World(uniform_grid((20000.0, 20000.0), (cu, cv)))
    start, goal, v = np.array([2000.0, 3000.0]), np.array([15000.0, 11000.0]), 1.5
    e = (goal - start) / np.linalg.norm(goal - start)
    along = cu * e[0] + cv * e[1]
    cross = cu * -e[1] + cv * e[0]
    expected = np.linalg.norm(goal - start) / (along + math.sqrt(v * v - cross * cross))
    time = evaluate_points(line(start, goal), v, world).time[0]
    assert time == pytest.approx(expected, rel=1e-12)


def test_3d_uniform_current_along_the_dive():
    world = World(uniform_grid((5000.0, 5000.0, 500.0), (0.1, 0.0, -0.05)))
    start, goal, v = np.array([100.0, 100.0, -10.0]), np.array([4000.0, 100.0, -400.0]), 1.5
    d = goal - start
    e = d / np.linalg.norm(d)
    c = np.array([0.1, 0.0, -0.05])
    along = c @ e
    cross2 = c @ c - along ** 2
    expected = np.linalg.norm(d) / (along + math.sqrt(v * v - cross2))
    time = evaluate_points(line(start, goal), v, world).time[0]
    assert time == pytest.approx(expected, rel=1e-12)


def test_a_current_the_vehicle_cannot_stem_is_a_violation():
    world = World(uniform_grid((20000.0, 20000.0), (-2.5, 0.0)))
    costs = evaluate_points(line([1000, 5000], [11000, 5000]), 2.0, world)
    assert costs.violation[0] == pytest.approx(10000.0)
    assert costs.time[0] == pytest.approx(10000.0 / 2.0)      # timed at still-water speed
    f = fitness(costs, 10000.0, 2.0)[0]
    assert f == pytest.approx(5000.0 + PENALTY * 5000.0 * 2.0)


def test_obstacle_on_the_line_is_a_violation_only_while_it_is_there():
    grid = uniform_grid((20000.0, 20000.0), (0.0, 0.0))
    # Moves away north at 0.05 m/s: a vehicle at 0.5 m/s arrives after it has gone.
    obstacles = Obstacles(np.array([[10000.0, 5000.0]]), np.array([[0.0, 0.05]]),
                          np.array([200.0]), np.array([0.0]))
    world = World(grid, obstacles)
    fast = evaluate_points(line([1000, 5000], [19000, 5000], 1000), 4.0, world)
    slow = evaluate_points(line([1000, 5000], [19000, 5000], 1000), 0.5, world)
    assert fast.violation[0] > 0
    assert slow.violation[0] == 0


def test_growing_uncertainty_catches_a_late_vehicle():
    grid = uniform_grid((20000.0, 20000.0), (0.0, 0.0))
    # Passes 1 km from the centre; sigma grows 0.05 m/s: keep-out 2 sigma reaches 1 km at 8000 s.
    obstacles = Obstacles(np.array([[10000.0, 6000.0]]), np.zeros((1, 2)), np.array([100.0]),
                          np.array([0.05]))
    world = World(grid, obstacles)
    path = line([1000, 5000], [19000, 5000], 2000)
    assert evaluate_points(path, 2.0, world).violation[0] == 0        # there at 4500 s
    assert evaluate_points(path, 0.5, world).violation[0] > 0         # there at 18000 s


def test_leaving_the_operating_area_is_a_violation(calm_world):
    path = np.array([[1000.0, 1000.0], [1000.0, -500.0], [3000.0, 1000.0]])
    assert evaluate_points(path, 1.0, calm_world).violation[0] > 0


def test_time_varying_current_is_taken_when_the_vehicle_is_there():
    x = np.linspace(0, 20000.0, 3)
    full = np.ones((2, 1, 3, 3))
    # Along-track current 0 at t = 0, 1 m/s from t = 10000 s on (linear in between).
    grid = CurrentGrid(x, x, np.zeros(1), np.array([0.0, 10000.0]),
                       full * np.array([0.0, 1.0])[:, None, None, None], full * 0.0, full * 0.0)
    world = World(grid)
    path = line([0.0, 5000.0], [10000.0, 5000.0], 20001)
    # dx/dt = 1 + t/10000 -> x(t) = t + t^2/20000; x = 10000 at t = 10000 (sqrt(3) - 1).
    expected = 10000.0 * (math.sqrt(3.0) - 1.0)
    assert evaluate_points(path, 1.0, world).time[0] == pytest.approx(expected, rel=1e-4)


def test_segment_time_is_length_over_ground_speed():
    # The kernel's form (one root, one division) against |d| / ground_speed(e, c, V).
    from sim_ocean.model.kinematics import ground_speed, segment_time
    rng = np.random.default_rng(4)
    followed = 0
    for _ in range(2000):
        d = rng.normal(0.0, 100.0, 3) * (rng.random() < 0.5, 1.0, 1.0)
        c = rng.normal(0.0, 1.0, 3) * (1.0, 1.0, rng.random() < 0.5)
        v = rng.uniform(0.5, 2.0)
        length = float(np.linalg.norm(d))
        gs = ground_speed(*(d / length), *c, v)
        tau, ok = segment_time(*d, *c, v)
        assert ok == (gs > 0.0)
        if ok:
            followed += 1
            assert tau == pytest.approx(length / gs, rel=1e-12)
        else:
            assert tau == 0.0
    assert 500 < followed < 1900                     # both verdicts are exercised
    assert segment_time(0.0, 0.0, 0.0, 0.3, 0.1, 0.0, 1.0) == (0.0, False)


def test_keep_out_skipping_finds_every_blocked_sample():
    # The kernel tests a static disc only when some path can have reached it since its last
    # test; the violations must equal those of testing every sample.
    rng = np.random.default_rng(8)
    discs = np.array([[12.0, 18.0, 1.5], [20.0, 24.0, 1.0], [27.0, 38.0, 2.0], [36.0, 44.0, 1.2],
                      [40.0, 58.0, 1.8], [50.0, 62.0, 1.0], [52.0, 74.0, 1.4]]) * 1000.0
    obstacles = Obstacles(discs[:, :2], np.zeros((7, 2)), discs[:, 2], np.zeros(7))
    world = World(uniform_grid((99000.0, 99000.0), (0.3, -0.2), (11, 11)), obstacles)
    start, goal = np.array([1000.0, 1000.0]), np.array([60000.0, 80000.0])
    dec = decompose("ssd", start, goal, 6)
    polygons = dec.polygons(dec.initial(300, rng))        # three chunks, on both threads
    band = subdivision_band(8, 4, 1152)
    costs = evaluate_polygons(polygons, band, 2.0, world)
    samples = path_points(polygons, 4, 1152)
    steps = np.linalg.norm(np.diff(samples, axis=1), axis=2)
    ends = samples[:, 1:, None, :] - discs[None, None, :, :2]
    inside = (np.linalg.norm(ends, axis=3) < 2.0 * discs[:, 2]).any(axis=2)   # 2 sigma
    outside = ((samples[:, 1:] < world.lower) | (samples[:, 1:] > world.upper)).any(axis=2)
    expected = (steps * (inside | outside)).sum(axis=1)
    assert 20 < np.count_nonzero(expected) < len(polygons)    # hits and misses
    np.testing.assert_allclose(costs.violation, expected, rtol=1e-9, atol=1e-9)


def test_polygon_kernel_equals_evaluating_the_sampled_paths(eddy_world):
    rng = np.random.default_rng(1)
    dec = decompose("ssd", np.array([1000.0, 2000.0]), np.array([26000.0, 27000.0]), 6)
    polygons = dec.polygons(dec.initial(37, rng))
    band = subdivision_band(8, 4, 300)
    fast = evaluate_polygons(polygons, band, 1.5, eddy_world)
    slow = evaluate_paths(path_points(polygons, 4, 300), 1.5, eddy_world)
    np.testing.assert_allclose(fast.time, slow.time, rtol=1e-12)
    np.testing.assert_allclose(fast.violation, slow.violation, rtol=1e-12)


# -- B-spline by uniform subdivision (2-28)..(2-35) ---------------------------------------------

@pytest.mark.parametrize("order", [2, 3, 4, 5])
@pytest.mark.parametrize("samples", [50, 1152])
def test_bspline_starts_at_start_and_ends_at_goal(order, samples):
    rng = np.random.default_rng(order)
    poly = rng.uniform(-1000, 1000, size=(8, 2))
    p = path_points(poly, order, samples)
    assert p.shape == (samples, 2)
    np.testing.assert_array_equal(p[0], poly[0])
    np.testing.assert_array_equal(p[-1], poly[-1])


def test_subdivision_reproduces_the_cubic_bspline_of_a_straight_polygon():
    poly = np.column_stack([np.linspace(0, 7, 8), np.zeros(8)])
    p = path_points(poly, 4, 500)
    assert np.all(np.diff(p[:, 0]) > 0)
    np.testing.assert_allclose(p[:, 1], 0.0)


def test_subdivision_matrix_is_a_partition_of_unity_with_local_support():
    s = subdivision_matrix(10, 4, 1152)
    np.testing.assert_allclose(s.sum(axis=1), 1.0, rtol=1e-12)
    assert np.all(s >= -1e-15)
    band = subdivision_band(10, 4, 1152)
    assert band.weights.shape[1] <= 5


def test_subdivision_without_forcing_already_hits_the_end_points():
    # The end-point multiplicity epsilon - 1 is kept by every round: the end rows are unit
    # vectors before they are pinned.
    from coordinator.planning.bspline import _subdivide
    for order in (3, 4, 5):
        eye = np.eye(6)
        mult = order - 1
        poly = np.vstack([eye[:1]] * (mult - 1) + [eye] + [eye[-1:]] * (mult - 1))
        for _ in range(4):
            poly = _subdivide(poly, order)
        np.testing.assert_allclose(poly[0], eye[0], atol=1e-15)
        np.testing.assert_allclose(poly[-1], eye[-1], atol=1e-15)


# -- decompositions (3-1)..(3-36) -----------------------------------------------------------------

points2 = st.tuples(st.floats(-5e4, 5e4), st.floats(-5e4, 5e4))


@settings(max_examples=60, deadline=None)
@given(start=points2, goal=points2, m=st.sampled_from([1, 2, 3, 4, 6, 8, 12]),
       angle=st.floats(0.1, math.pi), seed=st.integers(0, 2 ** 31))
def test_ssd_keeps_every_control_point_inside_its_shell(start, goal, m, angle, seed):
    start, goal = np.array(start), np.array(goal)
    length = np.linalg.norm(goal - start)
    if length < 1.0:
        return
    per_shell = 2 if m % 2 == 0 else 1
    dec = decompose("ssd", start, goal, m, per_shell, angle)
    particles = dec.initial(50, np.random.default_rng(seed))
    assert dec.within(particles).all()
    ctrl = dec.decode(particles)
    r = np.linalg.norm(ctrl - start, axis=2)
    shell = np.arange(m) // per_shell
    omega = m // per_shell
    assert np.all(r >= shell / omega * length - 1e-6 * length)
    assert np.all(r <= (shell + 1) / omega * length + 1e-6 * length)
    heading = np.arctan2(goal[1] - start[1], goal[0] - start[0])
    bearing = np.arctan2(ctrl[..., 1] - start[1], ctrl[..., 0] - start[0])
    off = (bearing - heading + np.pi) % (2 * np.pi) - np.pi
    assert np.all(np.abs(off) <= angle + 1e-9)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2 ** 31), beta=st.floats(0.5, 1.0))
def test_position_check_keeps_qpso_moves_inside_the_shells(seed, beta):
    rng = np.random.default_rng(seed)
    dec = decompose("ssd", np.zeros(3), np.array([3000.0, 2000.0, -800.0]), 6, 1, 0.6)
    pos = dec.initial(40, rng)
    pbest = dec.initial(40, rng)
    gbest = pbest[0]
    moved = quantum_move(pos, pbest, gbest, pbest.mean(axis=0), beta * 5, rng)
    checked = position_check(moved, pos, pbest, gbest, pbest.mean(axis=0), beta * 5,
                             dec.flat_lower, dec.flat_upper, rng)
    assert dec.within(checked).all()
    ctrl = dec.decode(checked)
    assert np.all(np.linalg.norm(ctrl, axis=2) <= dec.length * (1 + 1e-9))


def test_concentric_circles_fix_the_radius():
    dec = decompose("cc", np.zeros(2), np.array([7000.0, 0.0]), 6)
    ctrl = dec.decode(dec.initial(20, np.random.default_rng(0)))
    r = np.linalg.norm(ctrl, axis=2)
    np.testing.assert_allclose(r, np.broadcast_to(np.arange(1, 7) * 1000.0, r.shape))


def test_full_space_spans_the_quarter_plane_about_the_goal_heading():
    dec = decompose("fs", np.zeros(2), np.array([0.0, 5000.0]), 4)
    np.testing.assert_allclose(dec.lower[:, 0], 0.0)
    np.testing.assert_allclose(dec.upper[:, 0], 5000.0)
    np.testing.assert_allclose(dec.upper[:, 1] - dec.lower[:, 1], math.pi / 2)


def test_encode_inverts_decode():
    dec = decompose("ssd", np.array([10.0, 20.0, -5.0]), np.array([900.0, 700.0, -300.0]), 6)
    particles = dec.initial(10, np.random.default_rng(3))
    np.testing.assert_allclose(dec.encode(dec.decode(particles)), particles, atol=1e-9)


def test_bad_decomposition_input():
    with pytest.raises(ValueError, match="valid: fs, cc, ssd"):
        decompose("grid", np.zeros(2), np.ones(2), 6)
    with pytest.raises(ValueError, match="divide"):
        decompose("ssd", np.zeros(2), np.ones(2), 6, per_shell=4)
    with pytest.raises(ValueError, match="coincide"):
        decompose("ssd", np.ones(2), np.ones(2), 6)


# -- QPSO (2-43)..(2-48) and the stopping rule (3-41) --------------------------------------------

def sphere(x, bound=None):
    return np.sum((x - 0.3) ** 2, axis=1)


def test_qpso_best_fitness_never_increases_and_finds_the_minimum():
    lower, upper = np.full(5, -2.0), np.full(5, 2.0)
    rng = np.random.default_rng(0)
    res = minimise(sphere, lower, upper, lower + rng.random((60, 5)) * 4, QPSOSettings(60, 150),
                   rng)
    assert np.all(np.diff(res.history) <= 0)
    assert res.best_fitness < 1e-6
    np.testing.assert_allclose(res.best, 0.3, atol=1e-3)
    assert res.iterations == 150


def test_qpso_is_reproducible_from_its_generator():
    lower, upper = np.full(3, -1.0), np.full(3, 1.0)
    runs = []
    for _ in range(2):
        rng = np.random.default_rng(42)
        runs.append(minimise(sphere, lower, upper, lower + rng.random((20, 3)) * 2,
                             QPSOSettings(20, 30), rng).history)
    np.testing.assert_array_equal(runs[0], runs[1])


def test_stopping_rule_fires_on_a_flat_history_and_not_before():
    history = [100.0 - i for i in range(30)] + [70.0] * 25
    assert weighted_change(history[:10]) is None
    assert not converged(history[:31])
    assert converged(history)
    lower, upper = np.full(2, -1.0), np.full(2, 1.0)
    rng = np.random.default_rng(1)
    res = minimise(sphere, lower, upper, lower + rng.random((30, 2)) * 2,
                   QPSOSettings(30, 500, stop_tolerance=1e-6), rng)
    assert 21 <= res.iterations < 500


def test_weighted_change_matches_equation_3_41():
    h = [10.0, 9.0, 8.5, 8.4] + [8.4] * 18
    e = weighted_change(h, window=20)
    expected = sum(abs((h[-i] - h[-i - 1]) / h[-i]) * 0.5 ** (i - 1) for i in range(1, 21))
    assert e == pytest.approx(expected)


# -- the planner end to end on the core -----------------------------------------------------------

def test_planner_finds_the_straight_line_in_a_uniform_current():
    world = World(uniform_grid((30000.0, 30000.0), (0.5, 0.5)))
    problem = PathProblem(world, np.array([2000.0, 2000.0]), np.array([25000.0, 25000.0]), 2.0)
    plan = plan_path(problem, PathSettings(6, 400), QPSOSettings(200, 60), np.random.default_rng(0))
    best = problem.length / (2.0 + 0.5 * math.sqrt(2))
    assert plan.feasible
    assert best * (1 - 1e-9) <= plan.travel_time <= best * 1.002


def test_planner_goes_round_an_obstacle():
    grid = uniform_grid((30000.0, 30000.0), (0.0, 0.0))
    obstacles = Obstacles(np.array([[15000.0, 15000.0]]), np.zeros((1, 2)), np.array([1500.0]),
                          np.zeros(1))
    world = World(grid, obstacles)
    problem = PathProblem(world, np.array([3000.0, 3000.0]), np.array([27000.0, 27000.0]), 2.0)
    plan = plan_path(problem, PathSettings(6, 600), QPSOSettings(300, 80), np.random.default_rng(2))
    assert plan.feasible
    d = np.linalg.norm(plan.path - [15000.0, 15000.0], axis=1)
    assert d.min() >= 3000.0
    assert plan.travel_time > problem.length / 2.0


def test_planner_reports_a_start_inside_an_obstacle():
    grid = uniform_grid((30000.0, 30000.0), (0.0, 0.0))
    obstacles = Obstacles(np.array([[3000.0, 3000.0]]), np.zeros((1, 2)), np.array([500.0]),
                          np.zeros(1))
    problem = PathProblem(World(grid, obstacles), np.array([3100.0, 3000.0]),
                          np.array([27000.0, 27000.0]), 2.0)
    plan = plan_path(problem, PathSettings(), QPSOSettings(10, 2), np.random.default_rng(0))
    assert not plan.feasible
    assert plan.reason.startswith("start:") and "obstacle" in plan.reason


def test_planner_beats_the_straight_line_in_eddies(eddy_world):
    problem = PathProblem(eddy_world, np.array([1000.0, 1500.0]), np.array([28000.0, 27000.0]), 1.0)
    plan = plan_path(problem, PathSettings(6, 500), QPSOSettings(300, 60), np.random.default_rng(4))
    straight = evaluate_points(line(problem.start, problem.goal, 500), 1.0, eddy_world)
    assert plan.feasible
    assert plan.travel_time < straight.time[0] * 0.97
    assert np.all(np.diff(plan.history) <= 0)


def test_early_abandoning_leaves_the_swarm_trajectory_unchanged(eddy_world):
    # Paths that cannot beat their personal best are dropped part-way; QPSO only compares
    # against personal bests (2-44), so the run must be identical to one with exact fitness.
    from coordinator.planning.path import path_objective
    problem = PathProblem(eddy_world, np.array([1000.0, 1500.0]), np.array([28000.0, 27000.0]), 1.0)
    settings = PathSettings(6, 400)
    dec = decompose("ssd", problem.start, problem.goal, 6)
    bounded = path_objective(problem, dec, settings)
    abandoned = []

    def exact(particles, bound=None):
        f = bounded(particles, None)
        if bound is not None:
            lazy = bounded(particles, bound)
            finite = np.isfinite(lazy)
            np.testing.assert_array_equal(lazy[finite], f[finite])
            assert np.all(f[~finite] >= bound[~finite])
            abandoned.append(np.mean(~finite))
        return f

    runs = []
    for objective in (bounded, exact):
        rng = np.random.default_rng(9)
        runs.append(minimise(objective, dec.flat_lower, dec.flat_upper, dec.initial(120, rng),
                             QPSOSettings(120, 25), rng))
    np.testing.assert_array_equal(runs[0].history, runs[1].history)
    np.testing.assert_array_equal(runs[0].best, runs[1].best)
    assert np.mean(abandoned) > 0.2


def test_cost_kernel_applies_the_world_point_rule():
    # The kernel writes sim_ocean.model.world.point_blocked out over many paths; both must agree.
    from sim_ocean.model.terrain import fbm_terrain
    from sim_ocean.model.world import point_blocked
    rng = np.random.default_rng(3)
    grid = uniform_grid((20000.0, 20000.0, 300.0), (0.0, 0.0, 0.0))
    obstacles = Obstacles(rng.uniform(2000, 18000, (6, 3)) * [1, 1, -0.01],
                          rng.normal(0, 0.1, (6, 3)),
                          rng.uniform(300, 1500, 6), rng.uniform(0, 0.05, 6))
    terrain = fbm_terrain(grid.x, grid.y, rng, land_fraction=0.1, max_depth=250.0)
    world = World(grid, obstacles, terrain, terrain_clearance=5.0)
    starts = rng.uniform([0, 0, -300], [20000, 20000, 0], (400, 3))
    ends = starts + rng.normal(0, 300, (400, 3))
    speed = 1.5
    for a, b in zip(starts, ends, strict=False):
        costs = evaluate_points(np.stack([a, b]), speed, world, t0=100.0)
        arrival = 100.0 + costs.time[0]
        blocked = point_blocked(b[0], b[1], b[2], arrival, True, obstacles.kernel_args(),
                                terrain.kernel_args(), True, world.lower, world.upper, 5.0)
        assert (costs.violation[0] > 0) == blocked
