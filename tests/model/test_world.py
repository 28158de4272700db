"""Obstacles (2-8)..(2-11), the moving target (2-12)..(2-15), fBm terrain, the World and geodesy."""

from __future__ import annotations

import math

import numpy as np
import pytest

from protocols.geodesy import GeodeticOrigin
from sim_ocean.model.grid import uniform_grid
from sim_ocean.model.obstacles import KEEP_OUT_SIGMAS, Obstacles, propagate
from sim_ocean.model.target import MovingTarget, step
from sim_ocean.model.terrain import Terrain, fbm_terrain, flat_seabed
from sim_ocean.model.world import World


# --------------------------------------------------------------------------------------------
# Obstacles
# --------------------------------------------------------------------------------------------

def some_obstacles(t0=100.0) -> Obstacles:
    position = np.array([[1000.0, 2000.0, 0.0], [5000.0, -300.0, -20.0], [0.0, 0.0, 0.0]])
    velocity = np.array([[0.5, -0.25, 0.0], [0.0, 0.0, 0.0], [-1.0, 2.0, 0.1]])
    sigma = np.array([100.0, 250.0, 0.0])
    growth = np.array([0.1, 0.0, 0.5])
    return Obstacles(position, velocity, sigma, growth, t0=t0)


def test_obstacle_prediction():
    obs = some_obstacles()
    assert len(obs) == 3
    for t in (100.0, 160.0, 1100.0):
        dt = t - 100.0
        np.testing.assert_allclose(obs.centres(t), obs.position + dt * obs.velocity)
        np.testing.assert_allclose(obs.sigmas(t), [100.0 + 0.1 * dt, 250.0, 0.5 * dt])
        np.testing.assert_allclose(obs.keep_out_radius(t), 2.0 * obs.sigmas(t))
    assert KEEP_OUT_SIGMAS == 2.0
    np.testing.assert_allclose(obs.centres(1100.0)[0], [1500.0, 1750.0, 0.0])
    # Uncertainty does not shrink before t0.
    np.testing.assert_allclose(obs.sigmas(0.0), obs.sigma)


def test_obstacle_contains():
    obs = some_obstacles()
    t = 1100.0                       # obstacle 0 at (1500, 1750), radius 2 * 200 = 400 m
    centre = obs.centres(t)[0]
    radius = obs.keep_out_radius(t)[0]
    assert radius == pytest.approx(400.0)
    d = np.array([[1.0, 0.0], [0.0, 1.0], [0.6, 0.8]])
    inside = centre[:2] + 0.99 * radius * d
    outside = centre[:2] + 1.01 * radius * d
    assert obs.contains(inside, t).tolist() == [True, True, True]
    assert obs.contains(outside, t).tolist() == [False, False, False]
    # At t0 the keep-out is smaller (radius 200) and centred at the start position.
    assert obs.contains(np.array([[1000.0, 2250.0]]), 100.0).tolist() == [False]
    assert obs.contains(np.array([[1000.0, 2190.0]]), 100.0).tolist() == [True]
    # 3D: obstacle 1 sits at z = -20 with radius 500.
    assert obs.contains(np.array([[5000.0, -300.0, -510.0]]), t).tolist() == [True]
    assert obs.contains(np.array([[5000.0, -300.0, -530.0]]), t).tolist() == [False]
    assert Obstacles.none().contains(np.zeros((4, 2)), 0.0).tolist() == [False] * 4


def test_obstacles_accept_2d_vectors_and_validate():
    obs = Obstacles(np.array([[1.0, 2.0]]), np.array([[0.1, 0.2]]), [3.0], [0.0])
    np.testing.assert_array_equal(obs.position, [[1.0, 2.0, 0.0]])
    with pytest.raises(ValueError):
        Obstacles(np.zeros((2, 3)), np.zeros((2, 3)), [1.0, -1.0], [0.0, 0.0])
    with pytest.raises(ValueError):
        Obstacles(np.zeros((2, 3)), np.zeros((1, 3)), [1.0, 1.0], [0.0, 0.0])
    with pytest.raises(ValueError):
        Obstacles(np.array([[np.nan, 0.0, 0.0]]), np.zeros((1, 3)), [1.0], [0.0])


def test_propagate_deterministic_part():
    obs = some_obstacles()
    dt = 60.0
    nxt = propagate(obs, dt, 0.0, np.random.default_rng(0))
    np.testing.assert_allclose(nxt.position, obs.position + dt * obs.velocity)
    np.testing.assert_allclose(nxt.velocity, obs.velocity)
    np.testing.assert_allclose(nxt.sigma, obs.sigma + dt * obs.sigma_growth)
    assert nxt.t0 == pytest.approx(obs.t0 + dt)
    # Without noise the truth stays on the planner's prediction.
    for t in (nxt.t0, nxt.t0 + 500.0):
        np.testing.assert_allclose(nxt.centres(t), obs.centres(t))
        np.testing.assert_allclose(nxt.sigmas(t), obs.sigmas(t))
    # Many steps: still on the prediction.
    cur = obs
    for _ in range(10):
        cur = propagate(cur, dt, 0.0, np.random.default_rng(1))
    np.testing.assert_allclose(cur.position, obs.centres(obs.t0 + 600.0), atol=1e-9)
    np.testing.assert_allclose(cur.sigma, obs.sigmas(obs.t0 + 600.0), atol=1e-9)


def test_propagate_velocity_noise():
    n = 5000
    obs = Obstacles(np.zeros((n, 3)), np.zeros((n, 3)), np.ones(n), np.zeros(n))
    nxt = propagate(obs, 10.0, 0.2, np.random.default_rng(2))
    assert np.std(nxt.velocity[:, 0]) == pytest.approx(0.2, rel=0.1)
    assert np.std(nxt.velocity[:, 1]) == pytest.approx(0.2, rel=0.1)
    # Surface obstacles (no vertical velocity) stay at their depth.
    np.testing.assert_array_equal(nxt.velocity[:, 2], 0.0)
    # The position moves by the old velocity (zero here).
    np.testing.assert_array_equal(nxt.position, 0.0)


# --------------------------------------------------------------------------------------------
# Moving target
# --------------------------------------------------------------------------------------------

def test_target_straight_motion():
    tgt = MovingTarget((100.0, -50.0), 3.0, math.radians(30.0), t0=20.0)
    for t in (20.0, 80.0, 1020.0):
        dt = t - 20.0
        np.testing.assert_allclose(tgt.predict(t), [100.0 + 3.0 * dt * math.cos(math.pi / 6),
                                                    -50.0 + 3.0 * dt * 0.5], atol=1e-9)


def test_target_constant_turn():
    speed, rate = 2.5, 0.01
    tgt = MovingTarget((300.0, 400.0), speed, 0.7, turn_rate=rate, t0=5.0)
    period = 2 * math.pi / rate
    np.testing.assert_allclose(tgt.predict(5.0), [300.0, 400.0], atol=1e-9)
    np.testing.assert_allclose(tgt.predict(5.0 + period), [300.0, 400.0], atol=1e-6)
    np.testing.assert_allclose(tgt.predict(5.0 + 3 * period), [300.0, 400.0], atol=1e-6)
    # After half a turn it is a diameter 2 V / rate away, on the left of its heading.
    half = tgt.predict(5.0 + period / 2)
    assert np.linalg.norm(half - [300.0, 400.0]) == pytest.approx(2 * speed / rate, rel=1e-9)
    left = np.array([-math.sin(0.7), math.cos(0.7)])
    np.testing.assert_allclose((half - [300.0, 400.0]) / (2 * speed / rate), left, atol=1e-9)
    # A turn of a quarter circle to the right (negative rate) from heading east.
    right = MovingTarget((0.0, 0.0), 1.0, 0.0, turn_rate=-0.001)
    np.testing.assert_allclose(right.predict(math.pi / 2 / 0.001), [1000.0, -1000.0], atol=1e-6)
    # Very small rates agree with the straight line.
    slow = MovingTarget((0.0, 0.0), 2.0, 0.3, turn_rate=1e-9)
    straight = MovingTarget((0.0, 0.0), 2.0, 0.3)
    np.testing.assert_allclose(slow.predict(100.0), straight.predict(100.0), atol=1e-4)


def _run(tgt: MovingTarget, dt: float, steps: int) -> MovingTarget:
    rng = np.random.default_rng(3)
    for _ in range(steps):
        tgt = step(tgt, dt, rng)
    return tgt


def test_noise_free_step_converges_to_predict():
    tgt = MovingTarget((0.0, 0.0), 2.0, 0.4, turn_rate=2e-3)
    horizon = 1000.0
    errors = []
    for dt in (1.0, 0.5):
        end = _run(tgt, dt, int(horizon / dt))
        assert end.t0 == pytest.approx(horizon)
        assert end.heading == pytest.approx(0.4 + 2e-3 * horizon, rel=1e-9)
        assert end.speed == 2.0
        err = float(np.linalg.norm(np.array(end.position) - tgt.predict(horizon)))
        assert err < tgt.speed * dt        # Euler: O(dt) global error
        errors.append(err)
    # First order: halving dt halves the error.
    assert errors[1] / errors[0] == pytest.approx(0.5, rel=0.05)
    # Straight motion is exact.
    line = MovingTarget((5.0, 5.0), 1.5, -1.0)
    end = _run(line, 2.0, 200)
    np.testing.assert_allclose(end.position, line.predict(400.0), atol=1e-9)


def test_step_noise_statistics():
    rng = np.random.default_rng(4)
    tgt = MovingTarget((0.0, 0.0), 5.0, 0.0, speed_noise=0.1, heading_noise=0.02)
    dt = 4.0
    nxt = [step(tgt, dt, rng) for _ in range(3000)]
    speeds = np.array([n.speed for n in nxt])
    headings = np.array([n.heading for n in nxt])
    assert np.std(speeds) == pytest.approx(0.1 * math.sqrt(dt), rel=0.1)
    assert np.std(headings) == pytest.approx(0.02 * math.sqrt(dt), rel=0.1)
    # The position step uses the old speed and heading.
    np.testing.assert_allclose([n.position for n in nxt[:5]], [[20.0, 0.0]] * 5)
    slow = MovingTarget((0.0, 0.0), 0.01, 0.0, speed_noise=1.0)
    assert min(step(slow, 1.0, rng).speed for _ in range(200)) == 0.0


# --------------------------------------------------------------------------------------------
# Terrain
# --------------------------------------------------------------------------------------------

GX = np.linspace(0.0, 99000.0, 100)
GY = np.linspace(0.0, 79000.0, 80)


@pytest.mark.parametrize("seed,fraction", [(0, 0.1), (1, 0.1), (2, 0.3), (3, 0.05)])
def test_fbm_land_fraction_and_depth(seed, fraction):
    terrain = fbm_terrain(GX, GY, np.random.default_rng(seed), land_fraction=fraction,
                          max_depth=150.0, max_height=12.0)
    h = terrain.elevation
    assert h.shape == (80, 100)
    assert abs(np.mean(h > 0.0) - fraction) <= 0.02
    assert h.min() == pytest.approx(-150.0, abs=1e-9)
    assert h.max() == pytest.approx(12.0, abs=1e-9)


def test_fbm_without_land_and_validation():
    terrain = fbm_terrain(GX, GY, np.random.default_rng(5), land_fraction=0.0, max_depth=80.0)
    assert np.all(terrain.elevation <= 0.0)
    assert terrain.elevation.min() == pytest.approx(-80.0)
    with pytest.raises(ValueError):
        fbm_terrain(GX, GY, np.random.default_rng(0), hurst=1.0)
    with pytest.raises(ValueError):
        fbm_terrain(GX, GY, np.random.default_rng(0), land_fraction=1.0)


def test_fbm_is_deterministic_per_seed():
    a = fbm_terrain(GX, GY, np.random.default_rng(6))
    b = fbm_terrain(GX, GY, np.random.default_rng(6))
    c = fbm_terrain(GX, GY, np.random.default_rng(7))
    np.testing.assert_array_equal(a.elevation, b.elevation)
    assert np.mean(np.abs(a.elevation - c.elevation)) > 1.0


def test_fbm_hurst_controls_smoothness():
    """A larger Hurst exponent gives a smoother surface: smaller neighbour differences."""
    def roughness(hurst):
        vals = []
        for seed in range(4):
            h = fbm_terrain(GX, GY, np.random.default_rng(seed), hurst=hurst,
                            max_depth=100.0).elevation
            vals.append(np.mean(np.abs(np.diff(h, axis=1))))
        return np.mean(vals)
    assert roughness(0.9) < 0.7 * roughness(0.2)


def test_flat_seabed():
    terrain = flat_seabed(GX, GY, 75.0)
    np.testing.assert_array_equal(terrain.elevation, -75.0)
    rng = np.random.default_rng(8)
    px, py = rng.uniform(-1e4, 1.1e5, 100), rng.uniform(-1e4, 9e4, 100)
    np.testing.assert_allclose(terrain.height(px, py), -75.0, atol=1e-12)
    assert not terrain.is_land(px, py).any()


def test_terrain_height_is_bilinear():
    terrain = fbm_terrain(GX, GY, np.random.default_rng(9), land_fraction=0.2)
    xx, yy = np.meshgrid(GX, GY)
    np.testing.assert_allclose(terrain.height(xx, yy), terrain.elevation, atol=1e-9)
    assert terrain.height(xx, yy).shape == (80, 100)
    # Cell centres: the mean of the four corners.
    h = terrain.elevation
    mid = terrain.height(GX[:-1] + 500.0, np.full(99, GY[10] + 500.0))
    np.testing.assert_allclose(mid, 0.25 * (h[10, :-1] + h[10, 1:] + h[11, :-1] + h[11, 1:]),
                               atol=1e-9)
    # Held at the edge outside.
    np.testing.assert_allclose(terrain.height(np.array([-5e3, 2e5]), np.array([GY[3], GY[3]])),
                               [h[3, 0], h[3, -1]], atol=1e-9)
    np.testing.assert_array_equal(terrain.is_land(xx, yy), terrain.elevation > 0)


def test_terrain_validation():
    with pytest.raises(ValueError):
        Terrain(GX, GY, np.zeros((100, 80)))
    with pytest.raises(ValueError):
        Terrain(GX, GY, np.full((80, 100), np.nan))


# --------------------------------------------------------------------------------------------
# World
# --------------------------------------------------------------------------------------------

def island_terrain() -> Terrain:
    """Sea 50 m deep with a square island (20 m high) over x, y in [4000, 6000]."""
    x = np.linspace(0.0, 10000.0, 11)
    y = np.linspace(0.0, 10000.0, 11)
    h = np.full((11, 11), -50.0)
    h[4:7, 4:7] = 20.0
    return Terrain(x, y, h)


def world_2d(**kwargs) -> World:
    return World(uniform_grid((10000.0, 10000.0), (0.1, 0.0), (11, 11)), **kwargs)


def test_world_default_bounds():
    w = world_2d()
    np.testing.assert_array_equal(w.lower, [0.0, 0.0])
    np.testing.assert_array_equal(w.upper, [10000.0, 10000.0])
    w3 = World(uniform_grid((10000.0, 8000.0, 300.0), (0.0, 0.0), (11, 9)))
    assert w3.dims == 3
    np.testing.assert_array_equal(w3.lower, [0.0, 0.0, -300.0])
    np.testing.assert_array_equal(w3.upper, [10000.0, 8000.0, 0.0])
    with pytest.raises(ValueError):
        World(uniform_grid((100.0, 100.0), (0.0, 0.0)), lower=np.zeros(2),
              upper=np.array([1.0, 0.0]))


def test_point_problem_open_water_without_terrain():
    w = world_2d()
    assert w.point_problem(np.array([5000.0, 5000.0])) is None
    assert w.point_problem(np.array([0.0, 10000.0])) is None      # on the boundary


def test_point_problem_outside_area():
    w = world_2d()
    for p in ([-1.0, 5000.0], [5000.0, 10000.5], [2e4, 2e4]):
        why = w.point_problem(np.array(p))
        assert why is not None and "outside" in why
    why = w.point_problem(np.array([1.0, 2.0, 3.0]))
    assert why is not None and "coordinates" in why


def test_point_problem_water_with_terrain():
    w = world_2d(terrain=island_terrain())
    assert w.point_problem(np.array([1500.0, 8200.0])) is None


def test_point_problem_on_land():
    w = world_2d(terrain=island_terrain())
    why = w.point_problem(np.array([5000.0, 5000.0]))
    assert why is not None and "land" in why


def test_point_problem_below_seabed_3d():
    grid = uniform_grid((10000.0, 10000.0, 100.0), (0.0, 0.0), (11, 11))
    w = World(grid, terrain=island_terrain(), terrain_clearance=5.0)
    assert w.point_problem(np.array([1000.0, 1000.0, -40.0])) is None
    why = w.point_problem(np.array([1000.0, 1000.0, -47.0]))   # within the 5 m clearance
    assert why is not None and "seabed" in why


def test_point_problem_inside_obstacle():
    obs = Obstacles(np.array([[2000.0, 2000.0], [7000.0, 3000.0]]),
                    np.array([[10.0, 0.0], [0.0, 0.0]]),
                    np.array([300.0, 200.0]), np.array([0.0, 1.0]))
    w = world_2d(obstacles=obs)
    assert w.point_problem(np.array([7000.0, 3450.0])) is None         # radius 400 m at t = 0
    why = w.point_problem(np.array([7000.0, 3450.0]), t=100.0)   # radius 600 m at t = 100 s
    assert why is not None and "obstacle 1" in why
    why = w.point_problem(np.array([2100.0, 2000.0]))
    assert why is not None and "obstacle 0" in why
    # Obstacle 0 moves away east at 10 m/s.
    assert w.point_problem(np.array([2000.0, 2000.0]), t=100.0) is None


# --------------------------------------------------------------------------------------------
# Geodesy
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("lat0,lon0", [(45.0, 5.0), (-33.9, 151.2), (0.0, 179.9), (63.4, 10.4),
                                       (10.0, 350.0)])
def test_geodesy_round_trip(lat0, lon0):
    origin = GeodeticOrigin(lat0, lon0)
    rng = np.random.default_rng(10)
    x = rng.uniform(-100e3, 100e3, 500)
    y = rng.uniform(-100e3, 100e3, 500)
    lat, lon = origin.to_geodetic(x, y)
    assert np.all((lon >= -180.0) & (lon < 180.0))
    x2, y2 = origin.to_local(lat, lon)
    np.testing.assert_allclose(x2, x, atol=1e-6)
    np.testing.assert_allclose(y2, y, atol=1e-6)


def test_geodesy_scale():
    origin = GeodeticOrigin(45.0, 5.0)
    x, y = origin.to_local(np.array([45.0, 46.0]), np.array([6.0, 5.0]))
    # One degree of longitude at 45 deg: N cos(lat) pi / 180 = 78 847 m; of latitude: 111 132 m.
    assert x[0] == pytest.approx(78_847.0, rel=1e-4)
    assert y[1] == pytest.approx(111_132.0, rel=1e-4)
    assert x[1] == 0.0 and y[0] == 0.0
    with pytest.raises(ValueError):
        GeodeticOrigin(90.0, 0.0)


def test_point_problem_names_the_obstacle_that_contains_the_point():
    # Obstacle 0: a large keep-out (radius 1000 m) at the origin; obstacle 1: a small one
    # (radius 100 m) at (600, 0). The point (450, 0) lies inside obstacle 0 only, though it is
    # nearer to obstacle 1's centre.
    obs = Obstacles(np.array([[0.0, 0.0], [600.0, 0.0]]), np.zeros((2, 2)),
                    np.array([500.0, 50.0]), np.zeros(2))
    w = World(uniform_grid((2000.0, 2000.0), (0.0, 0.0)), obstacles=obs,
              lower=np.array([-2000.0, -2000.0]), upper=np.array([2000.0, 2000.0]))
    assert obs.contains(np.array([[450.0, 0.0]]), 0.0).tolist() == [True]
    why = w.point_problem(np.array([450.0, 0.0]))
    assert why is not None
    assert "obstacle 0" in why and "1000 m" in why, why
