"""Currents from NetCDF (CF conventions): sim_ocean.model.netcdf.currents_from_dataset.

Every dataset is written to pytest's tmp_path with xarray and read back with xr.open_dataset,
so the test goes through the real NetCDF encoding (times, fill values, attributes).
"""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from protocols.geodesy import GeodeticOrigin
from sim_ocean.model.netcdf import CurrentDataError, currents_from_dataset

MS = {"units": "m s-1"}
TIMES = np.array(["2024-03-01T00:00", "2024-03-01T03:00", "2024-03-01T09:00"],
                 dtype="datetime64[ns]")


def roundtrip(ds: xr.Dataset, tmp_path, name="currents.nc", **kwargs):
    path = tmp_path / name
    ds.to_netcdf(path)
    with xr.open_dataset(path) as opened:
        return currents_from_dataset(opened, **kwargs)


def xyzt_dataset(rng, dims=("time", "depth", "y", "x"), u_name="u", v_name="v"):
    x = 1000.0 + 500.0 * np.arange(6)
    y = -2000.0 + 800.0 * np.arange(4)
    depth = np.array([0.0, 10.0, 50.0, 100.0])
    sizes = {"time": 3, "depth": 4, "y": 4, "x": 6}
    canonical = ("time", "depth", "y", "x")
    u = rng.normal(0.0, 0.5, size=(3, 4, 4, 6))
    v = rng.normal(0.0, 0.5, size=(3, 4, 4, 6))
    order = [canonical.index(d) for d in dims]
    ds = xr.Dataset(
        {u_name: (dims, np.transpose(u, order), MS), v_name: (dims, np.transpose(v, order), MS)},
        coords={"time": TIMES, "depth": ("depth", depth, {"positive": "down", "units": "m"}),
                "y": ("y", y, {"units": "m"}), "x": ("x", x, {"units": "m"})})
    assert all(ds[u_name].sizes[d] == sizes[d] for d in dims)
    return ds, x, y, depth, u, v


@pytest.mark.parametrize("dims", [("time", "depth", "y", "x"), ("x", "y", "depth", "time")])
def test_projected_axes_depth_and_time(tmp_path, dims):
    ds, x, y, _depth, u, v = xyzt_dataset(np.random.default_rng(0), dims)
    grid = roundtrip(ds, tmp_path)
    assert grid.dims == 3
    # x/y metres shifted to start at 0 (no origin given).
    np.testing.assert_allclose(grid.x, x - 1000.0)
    np.testing.assert_allclose(grid.y, y + 2000.0)
    # depth positive down -> z ascending, negative.
    np.testing.assert_array_equal(grid.z, [-100.0, -50.0, -10.0, 0.0])
    # seconds from the first time.
    np.testing.assert_allclose(grid.t, [0.0, 3 * 3600.0, 9 * 3600.0])
    assert grid.u.shape == (3, 4, 4, 6)
    # A specific element: time 1, depth 10 m (grid level 2: z = -10), y index 3, x index 5.
    assert grid.z[2] == -10.0
    assert grid.u[1, 2, 3, 5] == u[1, 1, 3, 5]
    assert grid.v[2, 0, 1, 4] == v[2, 3, 1, 4]
    np.testing.assert_array_equal(grid.u, u[:, ::-1])
    np.testing.assert_array_equal(grid.v, v[:, ::-1])
    np.testing.assert_array_equal(grid.w, 0.0)
    # Sampling a node gives the stored value.
    c = grid.sample(np.array([[grid.x[5], grid.y[3], -10.0]]), 3 * 3600.0)
    assert c[0, 0] == pytest.approx(u[1, 1, 3, 5], abs=1e-12)


def test_projected_axes_with_origin_are_kept(tmp_path):
    ds, x, y, _, _, _ = xyzt_dataset(np.random.default_rng(1))
    grid = roundtrip(ds, tmp_path, origin=GeodeticOrigin(45.0, 5.0))
    np.testing.assert_allclose(grid.x, x)
    np.testing.assert_allclose(grid.y, y)


def test_kilometre_axes_are_scaled(tmp_path):
    x = np.arange(5) * 2.5
    y = np.arange(3) * 4.0
    u = np.random.default_rng(2).normal(size=(3, 5))
    ds = xr.Dataset({"u": (("y", "x"), u, MS), "v": (("y", "x"), -u, MS)},
                    coords={"x": ("x", x, {"units": "km"}), "y": ("y", y, {"units": "km"})})
    grid = roundtrip(ds, tmp_path)
    np.testing.assert_allclose(grid.x, x * 1000.0)
    np.testing.assert_allclose(grid.y, y * 1000.0)
    assert grid.dims == 2 and grid.u.shape == (1, 1, 3, 5)
    np.testing.assert_array_equal(grid.z, [0.0])
    np.testing.assert_array_equal(grid.t, [0.0])
    np.testing.assert_array_equal(grid.u[0, 0], u)
    np.testing.assert_array_equal(grid.v[0, 0], -u)


@pytest.mark.parametrize("names", [("uo", "vo"), ("cur_e", "cur_n")])
def test_cf_standard_names_and_lon_lat(tmp_path, names):
    rng = np.random.default_rng(3)
    lon = 10.0 + 0.05 * np.arange(9)
    lat = 44.2 + 0.05 * np.arange(7)
    u = rng.normal(0.0, 0.3, size=(2, 7, 9))
    v = rng.normal(0.0, 0.3, size=(2, 7, 9))
    ds = xr.Dataset(
        {names[0]: (("time", "lat", "lon"), u, {"standard_name": "eastward_sea_water_velocity",
                                                 "units": "m s-1"}),
         names[1]: (("time", "lat", "lon"), v, {"standard_name": "northward_sea_water_velocity",
                                                 "units": "m s-1"}),
         # A decoy that must not be taken for a current.
         "temp": (("time", "lat", "lon"), rng.normal(size=(2, 7, 9)),
                  {"standard_name": "sea_water_temperature"})},
        coords={"time": TIMES[:2],
                "lon": ("lon", lon, {"units": "degrees_east", "standard_name": "longitude"}),
                "lat": ("lat", lat, {"units": "degrees_north", "standard_name": "latitude"})})
    lat0, lon0 = 44.0, 9.5
    grid = roundtrip(ds, tmp_path, origin=GeodeticOrigin(lat0, lon0))
    expected_x = (lon - lon0) * 111_320.0 * np.cos(np.radians(lat0))
    np.testing.assert_allclose(grid.x, expected_x, rtol=5e-3)
    np.testing.assert_allclose(grid.y, (lat - lat0) * 111_000.0, rtol=5e-3)
    # Regular spacing and not shifted to 0 (the origin lies outside the data).
    assert grid.x[0] > 30_000.0 and grid.y[0] > 20_000.0
    np.testing.assert_allclose(np.diff(grid.x), np.diff(grid.x)[0], rtol=1e-9)
    np.testing.assert_array_equal(grid.u[:, 0], u)
    np.testing.assert_array_equal(grid.v[:, 0], v)
    np.testing.assert_allclose(grid.t, [0.0, 10800.0])


def test_lon_lat_without_origin_start_at_south_west_corner(tmp_path):
    lon = -70.0 + 0.1 * np.arange(5)
    lat = 40.0 + 0.1 * np.arange(4)
    u = np.arange(20, dtype=float).reshape(4, 5)
    ds = xr.Dataset({"water_u": (("latitude", "longitude"), u, MS),
                     "water_v": (("latitude", "longitude"), 2 * u, MS)},
                    coords={"longitude": lon, "latitude": lat})
    grid = roundtrip(ds, tmp_path)
    assert grid.x[0] == pytest.approx(0.0, abs=1e-6)
    assert grid.y[0] == pytest.approx(0.0, abs=1e-6)
    assert grid.x[-1] == pytest.approx(0.4 * 111_320.0 * np.cos(np.radians(40.0)), rel=5e-3)
    assert grid.y[-1] == pytest.approx(0.3 * 111_000.0, rel=5e-3)
    np.testing.assert_array_equal(grid.u[0, 0], u)


def test_descending_latitude_is_flipped(tmp_path):
    lon = 5.0 + 0.1 * np.arange(4)
    lat = 50.0 - 0.1 * np.arange(3)       # north to south, as many products store it
    u = np.arange(12, dtype=float).reshape(3, 4)
    ds = xr.Dataset({"u": (("lat", "lon"), u, MS), "v": (("lat", "lon"), -u, MS)},
                    coords={"lon": lon, "lat": lat})
    grid = roundtrip(ds, tmp_path)
    assert np.all(np.diff(grid.y) > 0)
    np.testing.assert_array_equal(grid.u[0, 0], u[::-1])
    # The southernmost row (lat 49.8) is y = 0.
    assert grid.u[0, 0, 0, 2] == u[2, 2]


def test_nan_land_cells_become_zero(tmp_path):
    ds, _, _, _, u, v = xyzt_dataset(np.random.default_rng(4))
    u_nan = ds["u"].values.copy()
    v_nan = ds["v"].values.copy()
    u_nan[:, :, 0, 0] = np.nan            # a land column in every time and depth
    u_nan[0, 3, 2, 4] = np.nan            # one deep cell
    v_nan[:, :, 0, 0] = np.nan
    ds["u"] = (ds["u"].dims, u_nan, MS)
    ds["v"] = (ds["v"].dims, v_nan, MS)
    grid = roundtrip(ds, tmp_path)
    assert np.all(np.isfinite(grid.u)) and np.all(np.isfinite(grid.v))
    np.testing.assert_array_equal(grid.u[:, :, 0, 0], 0.0)
    np.testing.assert_array_equal(grid.v[:, :, 0, 0], 0.0)
    # depth index 3 (100 m) is grid level 0.
    assert grid.u[0, 0, 2, 4] == 0.0
    # Everything else is untouched.
    assert grid.u[1, 0, 2, 4] == u[1, 3, 2, 4]
    assert grid.u[0, 1, 2, 4] == u[0, 2, 2, 4]
    assert grid.v[0, 0, 2, 4] == v[0, 3, 2, 4]


def test_masked_fill_values_become_zero(tmp_path):
    u = np.array([[0.5, -9999.0, 0.25], [0.1, 0.2, -9999.0]])
    ds = xr.Dataset({"u": (("y", "x"), u, MS), "v": (("y", "x"), u, MS)},
                    coords={"x": [0.0, 10.0, 20.0], "y": [0.0, 10.0]})
    path = tmp_path / "fill.nc"
    ds.to_netcdf(path, encoding={"u": {"_FillValue": -9999.0}, "v": {"_FillValue": -9999.0}})
    with xr.open_dataset(path) as opened:
        grid = currents_from_dataset(opened)
    np.testing.assert_array_equal(grid.u[0, 0], [[0.5, 0.0, 0.25], [0.1, 0.2, 0.0]])


def test_no_current_variables_names_what_was_found(tmp_path):
    ds = xr.Dataset({"temp": (("y", "x"), np.ones((3, 4)), {"units": "degC"})},
                    coords={"x": np.arange(4.0), "y": np.arange(3.0)})
    path = tmp_path / "temp.nc"
    ds.to_netcdf(path)
    with xr.open_dataset(path) as opened, pytest.raises(CurrentDataError, match="temp") as err:
        currents_from_dataset(opened)
    assert isinstance(err.value, ValueError)


def test_unknown_dimension_is_rejected(tmp_path):
    ds = xr.Dataset({"u": (("member", "y", "x"), np.zeros((2, 3, 4))),
                     "v": (("member", "y", "x"), np.zeros((2, 3, 4)))},
                    coords={"x": np.arange(4.0), "y": np.arange(3.0)})
    with pytest.raises(CurrentDataError, match="member"):
        roundtrip(ds, tmp_path)


def test_irregular_x_is_resampled_onto_a_regular_axis(tmp_path):
    x = np.array([0.0, 1000.0, 3000.0, 4000.0, 7000.0])
    y = np.array([0.0, 500.0, 1000.0])
    xx, yy = np.meshgrid(x, y)
    u = 2.0 + 1e-3 * xx + 1e-4 * yy              # linear in x: resampling is exact
    v = (xx / 1000.0) ** 2                       # curved: resampling is piecewise linear
    ds = xr.Dataset({"u": (("y", "x"), u, MS), "v": (("y", "x"), v, MS)},
                    coords={"x": x, "y": y})
    grid = roundtrip(ds, tmp_path)
    regular = np.linspace(0.0, 7000.0, 5)
    np.testing.assert_allclose(grid.x, regular)
    np.testing.assert_allclose(grid.u[0, 0], 2.0 + 1e-3 * regular[None] + 1e-4 * y[:, None],
                               rtol=1e-12)
    # x = 1750 lies between 1000 (v = 1) and 3000 (v = 9): 1 + 0.375 * 8 = 4.
    assert grid.v[0, 0, 1, 1] == pytest.approx(4.0, rel=1e-12)
    np.testing.assert_allclose(grid.v[0, 0, 2], np.interp(regular, x, (x / 1000.0) ** 2))


def test_vertical_velocity_and_height_axis(tmp_path):
    rng = np.random.default_rng(5)
    z = np.array([-30.0, -10.0, 0.0])      # a height axis, already positive up
    u = rng.normal(size=(3, 2, 2))
    w = rng.normal(0.0, 0.01, size=(3, 2, 2))
    ds = xr.Dataset({"u": (("z", "y", "x"), u, MS), "v": (("z", "y", "x"), u, MS),
                     "w": (("z", "y", "x"), w, MS)},
                    coords={"z": ("z", z, {"positive": "up", "units": "m"}), "x": [0.0, 100.0],
                            "y": [0.0, 100.0]})
    grid = roundtrip(ds, tmp_path)
    np.testing.assert_array_equal(grid.z, z)
    np.testing.assert_array_equal(grid.u[0], u)
    np.testing.assert_array_equal(grid.w[0], w)


def test_depth_without_positive_attribute_defaults_to_down(tmp_path):
    depth = np.array([5.0, 20.0])
    u = np.stack([np.full((2, 2), 1.0), np.full((2, 2), 3.0)])
    ds = xr.Dataset({"u": (("depth", "y", "x"), u, MS), "v": (("depth", "y", "x"), u, MS)},
                    coords={"depth": ("depth", depth, {"units": "m"}), "x": [0.0, 1.0],
                            "y": [0.0, 1.0]})
    grid = roundtrip(ds, tmp_path)
    np.testing.assert_array_equal(grid.z, [-20.0, -5.0])
    np.testing.assert_array_equal(grid.u[0, :, 0, 0], [3.0, 1.0])
