"""Lamb-vortex currents (2-2)..(2-7), the gridded field and its interpolation, and kinematics.

Covers sim_ocean.model.vortices, sim_ocean.model.ocean, sim_ocean.model.grid and
sim_ocean.model.kinematics.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim_ocean.model.grid import CurrentGrid, static_grid, uniform_grid
from sim_ocean.model.kinematics import ground_speeds, water_heading
from sim_ocean.model.ocean import VortexOcean, vortex_ocean
from sim_ocean.model.vortices import (LAMB_PEAK, LambVortices, LayerProfile, VortexDrift, evolve,
                                      layer_vortices, place_vortices)


def lamb_speed(r, eta, zeta):
    """|eta| / (2 pi r) (1 - exp(-r^2 / zeta^2)), the azimuthal speed of (2-2)."""
    return abs(eta) / (2.0 * np.pi * r) * (1.0 - np.exp(-(r * r) / (zeta * zeta)))


def one_vortex(centre=(1000.0, -2000.0), eta=5.0e4, zeta=3000.0) -> LambVortices:
    return LambVortices(np.array([centre]), np.array([eta]), np.array([zeta]))


# --------------------------------------------------------------------------------------------
# Lamb vortex (2-2)
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("eta", [5.0e4, -3.2e4])
def test_single_vortex_speed_follows_lamb_profile(eta):
    rng = np.random.default_rng(0)
    centre = np.array([1000.0, -2000.0])
    zeta = 3000.0
    vort = one_vortex(tuple(centre), eta, zeta)
    pts = centre + rng.uniform(-12000.0, 12000.0, size=(500, 2))
    u, v = vort.velocity(pts[:, 0], pts[:, 1])
    dx, dy = pts[:, 0] - centre[0], pts[:, 1] - centre[1]
    r = np.hypot(dx, dy)
    np.testing.assert_allclose(np.hypot(u, v), lamb_speed(r, eta, zeta), rtol=1e-12)
    # Tangential: no radial component.
    np.testing.assert_allclose(u * dx + v * dy, 0.0, atol=1e-9)
    # Sense of rotation: counter-clockwise (positive cross product r x c) iff eta > 0.
    cross = dx * v - dy * u
    assert np.all(np.sign(cross) == np.sign(eta))


def test_velocity_broadcasts_over_grid_shape():
    vort = one_vortex()
    xx, yy = np.meshgrid(np.linspace(-5000.0, 5000.0, 7), np.linspace(-9000.0, 3000.0, 5))
    u, v = vort.velocity(xx, yy)
    assert u.shape == v.shape == (5, 7)
    uf, vf = vort.velocity(xx.ravel(), yy.ravel())
    np.testing.assert_array_equal(u.ravel(), uf)
    np.testing.assert_array_equal(v.ravel(), vf)


def test_vortices_superpose_linearly():
    rng = np.random.default_rng(1)
    vort = place_vortices(6, (50000.0, 40000.0), rng)
    pts = rng.uniform(0.0, 50000.0, size=(200, 2))
    u, v = vort.velocity(pts[:, 0], pts[:, 1])
    us = np.zeros(200)
    vs = np.zeros(200)
    for k in range(len(vort)):
        single = LambVortices(vort.centres[k:k + 1], vort.circulation[k:k + 1],
                              vort.core_radius[k:k + 1])
        a, b = single.velocity(pts[:, 0], pts[:, 1])
        us += a
        vs += b
    np.testing.assert_allclose(u, us, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(v, vs, rtol=1e-12, atol=1e-15)


def test_place_vortices_peak_speed_matches_peak_speeds():
    rng = np.random.default_rng(2)
    vort = place_vortices(8, (99000.0, 99000.0), rng)
    peaks = vort.peak_speeds()
    # The drawn peak speeds lie in the documented default range (0.15, 0.45) m/s.
    assert np.all((peaks >= 0.15 - 1e-12) & (peaks <= 0.45 + 1e-12))
    for k in range(len(vort)):
        (x0, y0), eta, zeta = vort.centres[k], vort.circulation[k], vort.core_radius[k]
        single = LambVortices(vort.centres[k:k + 1], vort.circulation[k:k + 1],
                              vort.core_radius[k:k + 1])
        r = np.linspace(0.0, 4.0 * zeta, 40001)
        u, v = single.velocity(x0 + r, np.full_like(r, y0))
        speed = np.hypot(u, v)
        assert speed.max() == pytest.approx(LAMB_PEAK * abs(eta) / (2 * np.pi * zeta), rel=1e-3)
        assert speed.max() == pytest.approx(peaks[k], rel=1e-3)
        # ... reached at r = 1.1209 core radius.
        assert r[np.argmax(speed)] / zeta == pytest.approx(1.1209, abs=2e-3)


def test_lamb_peak_constant_is_the_true_maximum():
    """LAMB_PEAK should be max_x (1 - exp(-x^2)) / x = 0.638173 (at x = 1.120906)."""
    x = np.linspace(1.0, 1.25, 250001)
    true_peak = float(np.max(-np.expm1(-x * x) / x))
    assert true_peak == pytest.approx(0.6381727, abs=1e-6)
    assert pytest.approx(true_peak, rel=1e-5) == LAMB_PEAK


def test_velocity_at_exact_centre_is_zero_and_finite_nearby():
    eta, zeta = 4.0e4, 2500.0
    vort = one_vortex((0.0, 0.0), eta, zeta)
    with np.errstate(all="raise"):
        u, v = vort.velocity(np.array([0.0]), np.array([0.0]))
    assert u[0] == 0.0 and v[0] == 0.0
    # Very close to the centre: solid-body rotation, speed = eta r / (2 pi zeta^2).
    for r in (1e-9, 1e-6, 1e-3, 1.0):
        u, v = vort.velocity(np.array([r]), np.array([0.0]))
        assert np.isfinite(u[0]) and np.isfinite(v[0])
        assert abs(u[0]) < 1e-12 * max(r, 1.0)
        assert v[0] == pytest.approx(eta * r / (2 * np.pi * zeta ** 2), rel=1e-3)


def test_lamb_vortices_validation():
    with pytest.raises(ValueError):
        LambVortices(np.zeros((2, 2)), np.ones(3), np.ones(2))
    with pytest.raises(ValueError):
        LambVortices(np.zeros((1, 2)), np.ones(1), np.zeros(1))


# --------------------------------------------------------------------------------------------
# Vertical velocity (2-3)
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("eta", [6.0e4, -2.0e4])
def test_vertical_velocity_peak_at_centre(eta):
    zeta, gamma = 4000.0, 0.02
    centre = (5000.0, 7000.0)
    vort = one_vortex(centre, eta, zeta)
    peak = gamma * eta / (2 * np.pi * zeta)
    w0 = vort.vertical_velocity(np.array([centre[0]]), np.array([centre[1]]), gamma)
    assert w0[0] == pytest.approx(peak, rel=1e-12)
    # Gaussian fall-off, signed like eta, largest in magnitude at the centre.
    r = np.linspace(0.0, 5.0 * zeta, 1001)
    w = vort.vertical_velocity(centre[0] + r, np.full_like(r, centre[1]), gamma)
    np.testing.assert_allclose(w, peak * np.exp(-0.5 * r ** 2 / zeta ** 2), rtol=1e-12)
    assert np.argmax(np.abs(w)) == 0
    assert np.all(np.sign(w) == np.sign(eta))
    # gamma / LAMB_PEAK times the peak horizontal speed.
    assert abs(peak) == pytest.approx(gamma / LAMB_PEAK * vort.peak_speeds()[0], rel=1e-12)


# --------------------------------------------------------------------------------------------
# Default vortex ocean
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("seed", range(5))
def test_default_ocean_peak_current(seed):
    grid = vortex_ocean(VortexOcean((99000.0, 99000.0), (100, 100), 50),
                        np.random.default_rng(seed))
    assert grid.u.shape == (1, 1, 100, 100)
    assert grid.dims == 2
    speed = grid.max_speed()
    assert 0.5 < speed < 1.7, f"seed {seed}: max current {speed:.3f} m/s"


def test_vortex_ocean_grid_matches_analytic_field_and_orientation():
    # Non-square extent and grid: a transposed (x, y) would not fit.
    ocean = VortexOcean((60000.0, 40000.0), (31, 21), 7)
    grid = vortex_ocean(ocean, np.random.default_rng(3))
    vort = place_vortices(7, (60000.0, 40000.0), np.random.default_rng(3))
    np.testing.assert_allclose(grid.x, np.linspace(0.0, 60000.0, 31))
    np.testing.assert_allclose(grid.y, np.linspace(0.0, 40000.0, 21))
    assert grid.u.shape == (1, 1, 21, 31)
    j, i = 13, 22
    u, v = vort.velocity(np.array([grid.x[i]]), np.array([grid.y[j]]))
    assert grid.u[0, 0, j, i] == pytest.approx(u[0], rel=1e-12, abs=1e-15)
    assert grid.v[0, 0, j, i] == pytest.approx(v[0], rel=1e-12, abs=1e-15)
    xx, yy = np.meshgrid(grid.x, grid.y)
    uu, vv = vort.velocity(xx, yy)
    np.testing.assert_allclose(grid.u[0, 0], uu, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(grid.v[0, 0], vv, rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(grid.w, 0.0)


def test_vortex_ocean_is_deterministic_per_seed():
    ocean = VortexOcean((30000.0, 30000.0), (16, 16), 10)
    a = vortex_ocean(ocean, np.random.default_rng(11))
    b = vortex_ocean(ocean, np.random.default_rng(11))
    c = vortex_ocean(ocean, np.random.default_rng(12))
    np.testing.assert_array_equal(a.u, b.u)
    np.testing.assert_array_equal(a.v, b.v)
    assert np.max(np.abs(a.u - c.u)) > 1e-3


def test_vortex_ocean_validation():
    with pytest.raises(ValueError):
        VortexOcean((1000.0, 1000.0), (10, 10, 3))
    with pytest.raises(ValueError):
        VortexOcean((1000.0, -1.0), (10, 10))
    with pytest.raises(ValueError):
        VortexOcean((1000.0, 1000.0), (1, 10))
    with pytest.raises(ValueError):
        place_vortices(-1, (1000.0, 1000.0), np.random.default_rng(0))


# --------------------------------------------------------------------------------------------
# 3D layering
# --------------------------------------------------------------------------------------------

def test_layered_ocean_decays_with_depth_and_surface_equals_2d():
    profile = LayerProfile(decay_depth=100.0, shift=0.0, gamma=0.01)
    ocean3 = VortexOcean((20000.0, 20000.0, 200.0), (21, 21, 5), 5, profile=profile)
    grid3 = vortex_ocean(ocean3, np.random.default_rng(4))
    grid2 = vortex_ocean(VortexOcean((20000.0, 20000.0), (21, 21), 5), np.random.default_rng(4))
    np.testing.assert_allclose(grid3.z, [-200.0, -150.0, -100.0, -50.0, 0.0])
    assert grid3.dims == 3 and grid3.u.shape == (1, 5, 21, 21)
    # The surface layer (z = 0, the last level) is the 2D field of the same seed.
    np.testing.assert_allclose(grid3.u[0, -1], grid2.u[0, 0], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(grid3.v[0, -1], grid2.v[0, 0], rtol=1e-12, atol=1e-15)
    # Without shift, a layer at depth d is the surface scaled by exp(-d / decay_depth).
    for k, z in enumerate(grid3.z):
        scale = math.exp(z / 100.0)
        np.testing.assert_allclose(grid3.u[0, k], scale * grid3.u[0, -1], rtol=1e-10, atol=1e-14)
        np.testing.assert_allclose(grid3.v[0, k], scale * grid3.v[0, -1], rtol=1e-10, atol=1e-14)
    # Vertical current (2-3) of the surface vortices with gamma = 0.01.
    base = place_vortices(5, (20000.0, 20000.0), np.random.default_rng(4))
    xx, yy = np.meshgrid(grid3.x, grid3.y)
    np.testing.assert_allclose(grid3.w[0, -1], base.vertical_velocity(xx, yy, 0.01), rtol=1e-12,
                               atol=1e-16)
    assert np.abs(grid3.w).max() > 0.0


def test_layer_vortices_shift_is_a_random_walk_per_layer():
    rng = np.random.default_rng(5)
    base = place_vortices(4000, (1e5, 1e5), rng)
    layers = layer_vortices(base, np.array([0.0, 10.0, 20.0, 30.0]),
                            LayerProfile(decay_depth=50.0, shift=100.0), rng)
    np.testing.assert_array_equal(layers[0].centres, base.centres)
    for k in range(1, 4):
        step = layers[k].centres - layers[k - 1].centres
        assert np.std(step) == pytest.approx(100.0, rel=0.05)
        np.testing.assert_allclose(layers[k].circulation,
                                   base.circulation * np.exp(-10.0 * k / 50.0), rtol=1e-12)


# --------------------------------------------------------------------------------------------
# Random walk (2-4)..(2-7)
# --------------------------------------------------------------------------------------------

def test_static_drift_has_one_time():
    assert VortexDrift().is_static
    ocean = VortexOcean((10000.0, 10000.0), (5, 5), 3, horizon=36000.0)
    np.testing.assert_array_equal(ocean.times(), [0.0])
    grid = vortex_ocean(ocean, np.random.default_rng(0))
    assert grid.t.size == 1 and grid.u.shape[0] == 1
    # A drift without a horizon is static too.
    moving = VortexOcean((10000.0, 10000.0), (5, 5), 3, drift=VortexDrift(centre=0.1))
    np.testing.assert_array_equal(moving.times(), [0.0])


def test_drifting_ocean_snapshots():
    drift = VortexDrift(centre=0.2, circulation=1e-5, core_radius=0.01)
    ocean = VortexOcean((40000.0, 30000.0), (21, 16), 8, drift=drift, time_step=3600.0,
                        horizon=10 * 3600.0)
    static = VortexOcean((40000.0, 30000.0), (21, 16), 8)
    grid = vortex_ocean(ocean, np.random.default_rng(6))
    nt = int(ocean.horizon / ocean.time_step) + 1
    assert nt == 11
    np.testing.assert_allclose(grid.t, np.arange(nt) * 3600.0)
    assert grid.u.shape == (nt, 1, 16, 21)
    # The first snapshot is the static field of the same seed ...
    still = vortex_ocean(static, np.random.default_rng(6))
    np.testing.assert_array_equal(grid.u[0], still.u[0])
    np.testing.assert_array_equal(grid.v[0], still.v[0])
    first = grid.at_time_index(0)
    np.testing.assert_array_equal(first.u, still.u)
    np.testing.assert_array_equal(first.t, [0.0])
    # ... and the field then evolves.
    assert np.max(np.abs(grid.u[-1] - grid.u[0])) > 1e-3
    # Snapshot k is the k-th random-walk step of the vortices drawn from the same stream.
    rng = np.random.default_rng(6)
    ref = place_vortices(8, (40000.0, 30000.0), rng)
    cur = ref
    xx, yy = np.meshgrid(grid.x, grid.y)
    for k in range(1, nt):
        cur = evolve(cur, ref, drift, 3600.0, rng)
        if k in (1, 5, 10):
            u, v = cur.velocity(xx, yy)
            np.testing.assert_allclose(grid.u[k, 0], u, rtol=1e-12, atol=1e-15)
            np.testing.assert_allclose(grid.v[k, 0], v, rtol=1e-12, atol=1e-15)


def test_times_round_up_to_cover_the_horizon():
    ocean = VortexOcean((1000.0, 1000.0), (3, 3), 1, drift=VortexDrift(centre=0.1),
                        time_step=600.0, horizon=1500.0)
    np.testing.assert_allclose(ocean.times(), [0.0, 600.0, 1200.0, 1800.0])


def test_random_walk_step_statistics():
    rng = np.random.default_rng(7)
    ref = place_vortices(20000, (1e5, 1e5), rng)
    drift = VortexDrift(centre=0.5, circulation=2e-5, core_radius=0.05)
    dt = 600.0
    nxt = evolve(ref, ref, drift, dt, rng)
    step = nxt.centres - ref.centres
    for axis in range(2):
        assert np.std(step[:, axis]) == pytest.approx(drift.centre * dt, rel=0.1)
        assert abs(np.mean(step[:, axis])) < 0.05 * drift.centre * dt
    rel_eta = (nxt.circulation - ref.circulation) / np.abs(ref.circulation)
    assert np.std(rel_eta) == pytest.approx(drift.circulation * dt, rel=0.1)
    assert np.std(nxt.core_radius - ref.core_radius) == pytest.approx(drift.core_radius * dt,
                                                                      rel=0.1)


def test_random_walk_static_and_radius_floor():
    rng = np.random.default_rng(8)
    ref = place_vortices(50, (1e4, 1e4), rng)
    same = evolve(ref, ref, VortexDrift(), 3600.0, rng)
    np.testing.assert_array_equal(same.centres, ref.centres)
    np.testing.assert_array_equal(same.circulation, ref.circulation)
    np.testing.assert_array_equal(same.core_radius, ref.core_radius)
    # Huge radius noise: radii never fall below 10 % of the reference.
    wild = evolve(ref, ref, VortexDrift(core_radius=100.0), 3600.0, rng)
    assert np.all(wild.core_radius >= 0.1 * ref.core_radius - 1e-9)
    assert np.sum(np.isclose(wild.core_radius, 0.1 * ref.core_radius)) > 5


# --------------------------------------------------------------------------------------------
# CurrentGrid sampling
# --------------------------------------------------------------------------------------------

A, B, C, D = 0.3, 1.0e-4, -2.0e-4, 1.0e-8


def bilinear(x, y, a=A, b=B, c=C, d=D):
    return a + b * x + c * y + d * x * y


def bilinear_grid(nt=1):
    x = 500.0 + 250.0 * np.arange(41)        # 500 .. 10500
    y = -3000.0 + 400.0 * np.arange(26)      # -3000 .. 7000
    xx, yy = np.meshgrid(x, y)
    u = np.stack([bilinear(xx, yy) * (1 + k) for k in range(nt)])[:, None]
    v = np.stack([bilinear(xx, yy, -0.1, 2e-5, 3e-5, -4e-9) + k for k in range(nt)])[:, None]
    t = np.arange(nt) * 100.0
    return CurrentGrid(x, y, np.zeros(1), t, u, v, np.zeros_like(u))


def test_bilinear_reproduces_bilinear_field_exactly():
    grid = bilinear_grid()
    rng = np.random.default_rng(9)
    p = np.column_stack([rng.uniform(500.0, 10500.0, 2000), rng.uniform(-3000.0, 7000.0, 2000)])
    c = grid.sample(p)
    assert c.shape == (2000, 3)
    np.testing.assert_allclose(c[:, 0], bilinear(p[:, 0], p[:, 1]), rtol=0, atol=1e-9)
    np.testing.assert_allclose(c[:, 1], bilinear(p[:, 0], p[:, 1], -0.1, 2e-5, 3e-5, -4e-9),
                               rtol=0, atol=1e-9)
    np.testing.assert_array_equal(c[:, 2], 0.0)
    # (N, 3) points on a 2D field ignore z.
    c3 = grid.sample(np.column_stack([p, rng.uniform(-100.0, 0.0, 2000)]))
    np.testing.assert_allclose(c3, c, atol=1e-12)
    # At the nodes (including the far edges) the samples are the array values.
    xx, yy = np.meshgrid(grid.x, grid.y)
    nodes = grid.sample(np.column_stack([xx.ravel(), yy.ravel()]))
    np.testing.assert_allclose(nodes[:, 0], grid.u[0, 0].ravel(), atol=1e-12)


def test_outside_the_grid_holds_the_edge_value():
    grid = bilinear_grid()
    rng = np.random.default_rng(10)
    y_in = rng.uniform(-3000.0, 7000.0, 50)
    x_in = rng.uniform(500.0, 10500.0, 50)
    east = grid.sample(np.column_stack([np.full(50, 10500.0 + 3000.0), y_in]))
    west = grid.sample(np.column_stack([np.full(50, 500.0 - 20000.0), y_in]))
    north = grid.sample(np.column_stack([x_in, np.full(50, 7000.0 + 1.0)]))
    south = grid.sample(np.column_stack([x_in, np.full(50, -1e6)]))
    np.testing.assert_allclose(east[:, 0], bilinear(10500.0, y_in), atol=1e-9)
    np.testing.assert_allclose(west[:, 0], bilinear(500.0, y_in), atol=1e-9)
    np.testing.assert_allclose(north[:, 0], bilinear(x_in, 7000.0), atol=1e-9)
    np.testing.assert_allclose(south[:, 0], bilinear(x_in, -3000.0), atol=1e-9)
    corner = grid.sample(np.array([[1e7, 1e7], [-1e7, -1e7]]))
    np.testing.assert_allclose(corner[:, 0], [bilinear(10500.0, 7000.0), bilinear(500.0, -3000.0)],
                               atol=1e-9)


def test_linear_interpolation_in_time():
    grid = bilinear_grid(nt=2)   # t = 0, 100; u1 = 2 u0, v1 = v0 + 1
    rng = np.random.default_rng(11)
    p = np.column_stack([rng.uniform(500.0, 10500.0, 300), rng.uniform(-3000.0, 7000.0, 300)])
    ts = rng.uniform(0.0, 100.0, 300)
    c = grid.sample(p, ts)
    u0 = bilinear(p[:, 0], p[:, 1])
    v0 = bilinear(p[:, 0], p[:, 1], -0.1, 2e-5, 3e-5, -4e-9)
    f = ts / 100.0
    np.testing.assert_allclose(c[:, 0], u0 * (1 + f), atol=1e-9)
    np.testing.assert_allclose(c[:, 1], v0 + f, atol=1e-9)
    # Held at the first and last snapshot outside [t0, t1].
    np.testing.assert_allclose(grid.sample(p, -50.0)[:, 0], u0, atol=1e-9)
    np.testing.assert_allclose(grid.sample(p, 1e6)[:, 1], v0 + 1.0, atol=1e-9)


def test_irregular_forecast_times():
    x = np.linspace(0.0, 1000.0, 3)
    y = np.linspace(0.0, 1000.0, 3)
    t = np.array([0.0, 600.0, 3600.0])
    vals = np.array([1.0, -1.0, 4.0])
    u = vals[:, None, None, None] * np.ones((3, 1, 3, 3))
    grid = CurrentGrid(x, y, np.zeros(1), t, u, np.zeros_like(u), np.zeros_like(u))
    p = np.array([[300.0, 700.0]] * 4)
    c = grid.sample(p, np.array([300.0, 600.0, 2100.0, 3600.0]))
    np.testing.assert_allclose(c[:, 0], [0.0, -1.0, 1.5, 4.0], atol=1e-12)


def test_trilinear_with_irregular_depth_levels():
    x = np.linspace(0.0, 4000.0, 9)
    y = np.linspace(0.0, 3000.0, 7)
    z = np.array([-200.0, -120.0, -30.0, -10.0, 0.0])     # irregular levels
    xx, yy = np.meshgrid(x, y)

    def field(px, py, pz):
        return (0.2 + 1e-4 * px - 5e-5 * py + 1e-8 * px * py) * (1.0 + 0.003 * pz) + 0.001 * pz

    u = np.stack([field(xx, yy, zk) for zk in z])[None]
    v = np.stack([np.full_like(xx, 0.5 - 0.002 * zk) for zk in z])[None]
    w = np.stack([1e-3 * zk + 1e-7 * xx for zk in z])[None]
    grid = CurrentGrid(x, y, z, np.zeros(1), u, v, w)
    assert grid.dims == 3
    rng = np.random.default_rng(12)
    p = np.column_stack([rng.uniform(0.0, 4000.0, 1000), rng.uniform(0.0, 3000.0, 1000),
                         rng.uniform(-200.0, 0.0, 1000)])
    c = grid.sample(p)
    # field is trilinear (a product of a bilinear part and a linear one in z): reproduced exactly.
    np.testing.assert_allclose(c[:, 0], field(p[:, 0], p[:, 1], p[:, 2]), atol=1e-9)
    np.testing.assert_allclose(c[:, 1], 0.5 - 0.002 * p[:, 2], atol=1e-9)
    np.testing.assert_allclose(c[:, 2], 1e-3 * p[:, 2] + 1e-7 * p[:, 0], atol=1e-9)
    # Below the deepest and above the top level: held at the edge level.
    deep = grid.sample(np.array([[1000.0, 1000.0, -5000.0], [1000.0, 1000.0, 50.0]]))
    assert deep[0, 0] == pytest.approx(field(1000.0, 1000.0, -200.0), abs=1e-9)
    assert deep[1, 0] == pytest.approx(field(1000.0, 1000.0, 0.0), abs=1e-9)
    # (N, 2) points on a 3D field sample z = 0.
    np.testing.assert_allclose(grid.sample(p[:, :2])[:, 1], 0.5, atol=1e-12)


def test_trilinear_in_time_and_depth():
    x = np.linspace(0.0, 100.0, 2)
    y = np.linspace(0.0, 100.0, 2)
    z = np.array([-50.0, 0.0])
    t = np.array([0.0, 10.0])
    u = np.zeros((2, 2, 2, 2))
    u[0, 0] = 1.0   # t = 0, z = -50
    u[0, 1] = 2.0   # t = 0, z = 0
    u[1, 0] = 3.0
    u[1, 1] = 6.0
    grid = CurrentGrid(x, y, z, t, u, np.zeros_like(u), np.zeros_like(u))
    c = grid.sample(np.array([[50.0, 50.0, -25.0]]), 5.0)
    # Mean of the four corners in (t, z): (1 + 2 + 3 + 6) / 4.
    assert c[0, 0] == pytest.approx(3.0, abs=1e-12)
    c = grid.sample(np.array([[50.0, 50.0, -10.0]]), 2.5)
    expected = (0.75 * (0.2 * 1.0 + 0.8 * 2.0) + 0.25 * (0.2 * 3.0 + 0.8 * 6.0))
    assert c[0, 0] == pytest.approx(expected, abs=1e-12)


def test_constructor_rejects_bad_input():
    x = np.linspace(0.0, 1000.0, 5)
    y = np.linspace(0.0, 800.0, 4)
    good = np.zeros((1, 1, 4, 5))
    CurrentGrid(x, y, np.zeros(1), np.zeros(1), good, good, good)  # accepted
    bad_u = good.copy()
    bad_u[0, 0, 1, 2] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        CurrentGrid(x, y, np.zeros(1), np.zeros(1), bad_u, good, good)
    with pytest.raises(ValueError, match="non-finite"):
        CurrentGrid(x, y, np.zeros(1), np.zeros(1), good, good, np.full_like(good, np.inf))
    with pytest.raises(ValueError, match="shape"):
        CurrentGrid(x, y, np.zeros(1), np.zeros(1), np.zeros((1, 1, 5, 4)), good, good)
    with pytest.raises(ValueError, match="shape"):
        CurrentGrid(x, y, np.zeros(1), np.zeros(1), np.zeros((4, 5)), good, good)
    with pytest.raises(ValueError, match="regularly spaced"):
        CurrentGrid(np.array([0.0, 100.0, 250.0, 300.0, 400.0]), y, np.zeros(1), np.zeros(1),
                    good, good, good)
    with pytest.raises(ValueError, match="regularly spaced"):
        CurrentGrid(x, np.array([0.0, 100.0, 200.0, 350.0]), np.zeros(1), np.zeros(1),
                    good, good, good)
    with pytest.raises(ValueError, match="increasing"):
        CurrentGrid(x[::-1], y, np.zeros(1), np.zeros(1), good, good, good)
    with pytest.raises(ValueError, match="non-finite"):
        CurrentGrid(x, y, np.array([np.nan]), np.zeros(1), good, good, good)
    with pytest.raises(ValueError):
        CurrentGrid(np.array([0.0]), y, np.zeros(1), np.zeros(1), np.zeros((1, 1, 4, 1)),
                    np.zeros((1, 1, 4, 1)), np.zeros((1, 1, 4, 1)))
    # Irregular z levels and times are allowed.
    g = CurrentGrid(x, y, np.array([-100.0, -7.0, 0.0]), np.array([0.0, 5.0, 60.0]),
                    np.zeros((3, 3, 4, 5)), np.zeros((3, 3, 4, 5)), np.zeros((3, 3, 4, 5)))
    assert g.dims == 3


def test_grid_arrays_are_read_only_and_max_speed():
    x = np.linspace(0.0, 10.0, 3)
    u = np.zeros((3, 3))
    v = np.zeros((3, 3))
    u[1, 2] = 3.0
    v[1, 2] = 4.0
    grid = static_grid(x, x, u, v)
    assert grid.max_speed() == pytest.approx(5.0)
    with pytest.raises(ValueError):
        grid.u[0, 0, 0, 0] = 1.0
    g3 = uniform_grid((100.0, 100.0, 50.0), (0.0, 0.0, 2.0))
    assert g3.dims == 3 and g3.max_speed() == pytest.approx(2.0)
    np.testing.assert_allclose(g3.sample(np.array([[30.0, 40.0, -20.0]]))[0], [0.0, 0.0, 2.0])


# --------------------------------------------------------------------------------------------
# Kinematics: ground speed (2-17)..(2-24)
# --------------------------------------------------------------------------------------------

def random_units(rng, n, dim=2):
    d = rng.normal(size=(n, dim))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def perpendicular(e):
    return np.column_stack([-e[:, 1], e[:, 0]])


def test_ground_speed_zero_current():
    rng = np.random.default_rng(13)
    e = random_units(rng, 100) * rng.uniform(0.1, 10.0, (100, 1))   # not unit length
    np.testing.assert_allclose(ground_speeds(e, np.zeros((100, 2)), 1.7), 1.7, rtol=1e-12)


def test_ground_speed_along_and_cross_current():
    rng = np.random.default_rng(14)
    V = 2.0
    e = random_units(rng, 200)
    c = rng.uniform(-1.9, 3.0, 200)
    along = ground_speeds(e, e * c[:, None], V)
    np.testing.assert_allclose(along, np.maximum(V + c, 0.0), rtol=1e-12, atol=1e-12)
    cross_mag = rng.uniform(0.0, 1.99, 200)
    cross = ground_speeds(e, perpendicular(e) * cross_mag[:, None], V)
    np.testing.assert_allclose(cross, np.sqrt(V ** 2 - cross_mag ** 2), rtol=1e-9)
    # Cross current above V: the track cannot be held.
    too_strong = ground_speeds(e, perpendicular(e) * rng.uniform(2.01, 5.0, (200, 1)), V)
    np.testing.assert_array_equal(too_strong, 0.0)
    # Head current at or above V: no headway.
    head = ground_speeds(e, -e * rng.uniform(2.0, 5.0, (200, 1)), V)
    np.testing.assert_array_equal(head, 0.0)
    assert ground_speeds(np.array([[1.0, 0.0]]), np.array([[-2.0, 0.0]]), 2.0)[0] == 0.0
    # Mixed: along a and across b -> a + sqrt(V^2 - b^2).
    mixed = ground_speeds(np.array([[1.0, 0.0]]), np.array([[0.5, 1.2]]), 2.0)
    assert mixed[0] == pytest.approx(0.5 + math.sqrt(4.0 - 1.44), rel=1e-12)


def test_ground_speed_3d_with_vertical_current():
    V = 1.5
    dirs = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, 3.0, 4.0]])
    cur = np.tile([0.0, 0.0, 0.4], (4, 1))
    got = ground_speeds(dirs, cur, V)
    # Climb with the upwelling, dive against it, level across it, and a 4:3 slope.
    expected = [V + 0.4, V - 0.4, math.sqrt(V ** 2 - 0.16),
                0.8 * 0.4 + math.sqrt(V ** 2 - (0.6 * 0.4) ** 2)]
    np.testing.assert_allclose(got, expected, rtol=1e-12)
    assert ground_speeds(np.array([[0.0, 0.0, 0.0]]), np.array([[0.0, 0.0, 0.4]]), V)[0] == 0.0


def test_water_heading_closes_the_velocity_triangle():
    rng = np.random.default_rng(15)
    V = 2.0
    for _ in range(50):
        e = random_units(rng, 1, 3)[0]
        c = rng.normal(0.0, 0.6, 3)
        sog = ground_speeds(e[None], c[None], V)[0]
        wx, wy, wz = water_heading(e[0], e[1], e[2], c[0], c[1], c[2], V)
        wvec = np.array([wx, wy, wz])
        if sog > 0:
            assert np.linalg.norm(wvec) == pytest.approx(V, rel=1e-9)
            np.testing.assert_allclose(wvec + c, sog * e, atol=1e-9)
        else:
            np.testing.assert_allclose(wvec, V * e, atol=1e-12)
