"""A rendezvous on real currents: the NorKyst-800 3D subset fetched by `make data`."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fleet.offline import plan_scenario
from fleet.scenario.reader import load_scenario
from fleet.scenario.world import build_world

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / ".cache" / "norkyst" / "NorKyst-800m_ZDEPTHS_his_00_3Dsubset.nc"
SCENARIO = ROOT / "scenarios" / "norkyst-rendezvous.toml"

needs_data = pytest.mark.skipif(
    not DATA.exists(),
    reason="NorKyst data not fetched: run `make data` (it fetches the opendrift "
    f"1.14.12 source archive from PyPI into {DATA.parent})")


@needs_data
def test_norkyst_world_has_real_currents_depths_and_coast():
    world = build_world(load_scenario(SCENARIO))
    c = world.currents
    assert (c.x.size, c.y.size, c.z.size, c.t.size) == (401, 251, 12, 3)
    np.testing.assert_allclose(c.z, [-300, -250, -200, -150, -100, -75, -50, -25, -15, -10, -3, 0])
    np.testing.assert_allclose(c.t, [0.0, 3600.0, 7200.0])
    assert np.isclose(c.x[1] - c.x[0], 800.0) and np.isclose(c.y[1] - c.y[0], 800.0)
    assert 1.0 < c.max_speed() < 2.0
    land = world.terrain.elevation > 0
    assert 0.2 < land.mean() < 0.3                       # the coast, where the model has no water
    assert world.terrain.elevation.min() < -1000.0       # the deep water to the north


@needs_data
def test_rendezvous_on_norkyst_is_feasible_at_the_surface_with_bounded_waits():
    fleet = plan_scenario(load_scenario(SCENARIO))
    assert fleet.feasible, fleet.reason()
    # The coast makes this hard. With each vehicle planning to its own slot, seeds 1-8 at
    # 600 x 100 gave S/M = 0.0, 7.7, 22.4, 7.4, 0.1, 0.0, 0.0, 0.1 % (`fleet plan --seed`, see
    # docs/rendezvous.md): in the good optima the fast ASV spends its wait travelling (5-2), a
    # ~120 km path; in the local optima it takes a ~50 km path and waits. Seed 3, the
    # scenario's, is the worst of the eight: the bound is what it is, not the thesis's 0.5 %.
    assert fleet.S <= 0.25 * fleet.M
    assert fleet.S < fleet.M
    assert fleet.rendezvous_point[2] == 0.0              # an ASV in the fleet: meet at the surface
    for vid, plan in fleet.plans.items():
        z = plan.path[:, 2]
        assert z.max() <= 0.0 and z.min() >= -300.0, vid
    np.testing.assert_array_equal(fleet.plans["asv1"].path[:, 2], 0.0)


@needs_data
def test_norkyst_with_an_origin_turns_its_grid_currents_to_east_and_north():
    """NorKyst's u/v are along its polar-stereographic grid (lon_0 = 70 E), about 65 degrees
    off east/north here. With a geographic origin the reader places the nodes and turns the
    currents: at sea nodes, the regular field points where the closed-form turn of the file's
    own u/v by the meridian convergence (lon - 70 deg) does."""
    import xarray as xr

    from protocols.geodesy import GeodeticOrigin
    from sim_ocean.model.netcdf import gridded_from_dataset
    with xr.open_dataset(DATA, decode_times=False) as ds:
        lat, lon = ds.lat.values, ds.lon.values
        origin = GeodeticOrigin(float(lat.min()), float(lon.min()))
        grid, _ = gridded_from_dataset(ds, origin)
        surface = int(np.argmin(np.abs(ds.depth.values)))
        u = ds.u.isel(time=0, depth=surface).values
        v = ds.v.isel(time=0, depth=surface).values
    # The bounding box of the turned 401 x 251 grid, at the grid's 800 m (819 m in local metres).
    assert (grid.x.size, grid.y.size, grid.z.size, grid.t.size) == (416, 464, 12, 3)
    assert grid.x[1] - grid.x[0] == pytest.approx(819.3, abs=0.1)
    convergence = np.radians(lon - 70.0)
    east = u * np.cos(convergence) + v * np.sin(convergence)
    north = -u * np.sin(convergence) + v * np.cos(convergence)
    sea = np.isfinite(u) & (np.hypot(u, v) > 0.2)
    sea[[0, -1]] = sea[:, [0, -1]] = False
    pick = np.random.default_rng(0).choice(np.flatnonzero(sea), 2000, replace=False)
    x, y = origin.to_local(lat.ravel()[pick], lon.ravel()[pick])
    c = grid.sample(np.column_stack([x, y, np.zeros_like(x)]), 0.0)

    def turn(a, b):
        return np.degrees(np.angle(np.exp(1j * (a - b))))

    got = np.arctan2(c[:, 0], c[:, 1])
    true = np.arctan2(east.ravel()[pick], north.ravel()[pick])
    along_grid = np.arctan2(u.ravel()[pick], v.ravel()[pick])
    assert np.median(np.abs(turn(got, true))) < 1.0
    assert 55.0 < np.median(np.abs(turn(along_grid, true))) < 75.0
