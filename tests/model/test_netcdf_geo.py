"""Grids that are not plain lon/lat, placed on the Earth: sim_ocean.model.netcdf_geo.

Synthetic files, written with xarray and read back, whose nodes' latitude/longitude and whose
true east/north currents are known in closed form: a polar-stereographic grid (NorKyst's
mapping, on a sphere) and a rotated-pole grid (given by its CF grid mapping, or only by 2-D
lat/lon), with grid-relative velocities. The tests check that the regular local grid puts the
data where it is (to a metre, found through ``GeodeticOrigin.to_geodetic`` as the tracks,
MAVLink and Foxglove fixes are) and that the velocities point the true way.
"""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr
from pyproj import Geod

from protocols.geodesy import GeodeticOrigin
from sim_ocean.model.netcdf import CurrentDataError, currents_from_dataset

R = 6_371_000.0
SPHERE = Geod(a=R, b=R)
MS = {"units": "m s-1"}
ORIGIN = GeodeticOrigin(60.0, 5.0)
POINT = (60.13, 5.21)          # where the linear test field is zero: the known place


def read(ds: xr.Dataset, tmp_path, origin=ORIGIN):
    path = tmp_path / "grid.nc"
    ds.to_netcdf(path)
    with xr.open_dataset(path) as opened:
        return currents_from_dataset(opened, origin)


def linear_east_north(lat, lon):
    """True (east, north) m/s, zero at POINT and linear in latitude and longitude."""
    return 0.9 * (lon - POINT[1]), 2.0 * (lat - POINT[0])


def uniform_east_north(lat, _lon, speed=0.5, azimuth_deg=30.0):
    a = np.radians(azimuth_deg)
    return np.full_like(lat, speed * np.sin(a)), np.full_like(lat, speed * np.cos(a))


# --- polar stereographic (north pole, lon_0 = 70 E, sphere), as NorKyst-800 ---------------------
LON0, K0 = 70.0, 0.933012701892219


def stereographic(field, step=3000.0, n=(25, 21)):
    phi, lam = np.radians(60.1), np.radians(5.1 - LON0)
    rho = 2 * R * K0 * np.tan(np.pi / 4 - phi / 2)
    x = rho * np.sin(lam) + step * (np.arange(n[0]) - n[0] // 2)
    y = -rho * np.cos(lam) + step * (np.arange(n[1]) - n[1] // 2)
    gx, gy = np.meshgrid(x, y)
    rho = np.hypot(gx, gy)
    lat = np.degrees(np.pi / 2 - 2 * np.arctan(rho / (2 * R * K0)))
    dlam = np.arctan2(gx, -gy)
    lon = LON0 + np.degrees(dlam)
    east, north = field(lat, lon)
    # East is (cos dlam, sin dlam) on the grid, north (-sin dlam, cos dlam).
    u = east * np.cos(dlam) - north * np.sin(dlam)
    v = east * np.sin(dlam) + north * np.cos(dlam)
    mapping = {"grid_mapping_name": "polar_stereographic", "latitude_of_projection_origin": 90.0,
               "straight_vertical_longitude_from_pole": LON0,
               "scale_factor_at_projection_origin": K0, "earth_radius": R,
               "false_easting": 0.0, "false_northing": 0.0}
    grid = {"grid_mapping": "projection_stere"}
    ds = xr.Dataset(
        {"u": (("Y", "X"), u, MS | grid | {"standard_name": "x_sea_water_velocity"}),
         "v": (("Y", "X"), v, MS | grid | {"standard_name": "y_sea_water_velocity"}),
         "projection_stere": ((), 0, mapping)},
        coords={"X": ("X", x, {"units": "m", "standard_name": "projection_x_coordinate"}),
                "Y": ("Y", y, {"units": "m", "standard_name": "projection_y_coordinate"})})
    return ds, lat, lon


# --- rotated pole (grid north pole 39.25 N, 162 W: CORDEX EUR-11's) -----------------------------
POLE = (39.25, -162.0)


def _rz(a):
    return np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])


def _ry(a):
    return np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])


def _frame(lat, lon):
    """Unit position, east and north vectors (..., 3) at latitude/longitude (radians)."""
    cl, sl, co, so = np.cos(lat), np.sin(lat), np.cos(lon), np.sin(lon)
    pos = np.stack([cl * co, cl * so, sl], -1)
    east = np.stack([-so, co, np.zeros_like(lat)], -1)
    north = np.stack([-sl * co, -sl * so, cl], -1)
    return pos, east, north


def rotated(field, with_mapping=True, step=0.04, n=(23, 19)):
    # Geographic = Rz(lon_p + pi) Ry(-(90 - lat_p)) rotated: the grid pole goes to POLE and the
    # grid's (0, 0) to (90 - lat_p, lon_p + 180), as CF's rotated_latitude_longitude has it.
    rot = _rz(np.radians(POLE[1]) + np.pi) @ _ry(-np.radians(90.0 - POLE[0]))
    rlon = -8.0 + step * (np.arange(n[0]) - n[0] // 2)       # about 60 N, 5 E
    rlat = 9.2 + step * (np.arange(n[1]) - n[1] // 2)
    glon, glat = np.meshgrid(np.radians(rlon), np.radians(rlat))
    rpos, reast, rnorth = (a @ rot.T for a in _frame(glat, glon))
    lat = np.degrees(np.arcsin(rpos[..., 2]))
    lon = np.degrees(np.arctan2(rpos[..., 1], rpos[..., 0]))
    _, east_v, north_v = _frame(np.radians(lat), np.radians(lon))
    east, north = field(lat, lon)
    true = east[..., None] * east_v + north[..., None] * north_v
    u, v = (true * reast).sum(-1), (true * rnorth).sum(-1)
    attrs = {"coordinates": "lat lon"}
    data = {"u": (("rlat", "rlon"), u, MS | attrs | {"standard_name": "x_sea_water_velocity"}),
            "v": (("rlat", "rlon"), v, MS | attrs | {"standard_name": "y_sea_water_velocity"}),
            "lat": (("rlat", "rlon"), lat, {"units": "degrees_north", "standard_name": "latitude"}),
            "lon": (("rlat", "rlon"), lon, {"units": "degrees_east", "standard_name": "longitude"})}
    coords = {}
    if with_mapping:
        for name in ("u", "v"):
            data[name][2]["grid_mapping"] = "rotated_pole"
        data["rotated_pole"] = ((), 0, {"grid_mapping_name": "rotated_latitude_longitude",
                                        "grid_north_pole_latitude": POLE[0],
                                        "grid_north_pole_longitude": POLE[1],
                                        "earth_radius": R})
        coords = {"rlon": ("rlon", rlon, {"units": "degrees", "standard_name": "grid_longitude"}),
                  "rlat": ("rlat", rlat, {"units": "degrees", "standard_name": "grid_latitude"})}
    return xr.Dataset(data, coords=coords), lat, lon


GRIDS = {"polar-stereographic": lambda f: stereographic(f),
         "rotated-pole-mapping": lambda f: rotated(f, True),
         "rotated-pole-2d-lat-lon": lambda f: rotated(f, False)}


def inside(grid):
    """Regular nodes well inside the data (the convex hull's margin is cut by 3 nodes)."""
    speed = np.hypot(grid.u[0, 0], grid.v[0, 0])
    keep = speed > 0
    for _ in range(3):
        keep[1:-1, 1:-1] &= keep[:-2, 1:-1] & keep[2:, 1:-1] & keep[1:-1, :-2] & keep[1:-1, 2:]
        keep[[0, -1]] = False
        keep[:, [0, -1]] = False
    gx, gy = np.meshgrid(grid.x, grid.y)
    return keep, gx, gy


@pytest.mark.parametrize("kind", list(GRIDS))
def test_the_data_lands_where_its_latitude_and_longitude_say(tmp_path, kind):
    ds, lat, lon = GRIDS[kind](linear_east_north)
    grid = read(ds, tmp_path)
    keep, gx, gy = inside(grid)
    assert keep.sum() > 100
    # The true field is linear in lat/lon, so in local x/y: fit it and find its zero.
    a = np.column_stack([gx[keep], gy[keep], np.ones(keep.sum())])
    (eu, *_), (ev, *_) = (np.linalg.lstsq(a, c[0, 0][keep], rcond=None) for c in (grid.u,
                                                                                    grid.v))
    assert np.abs(a @ eu - grid.u[0, 0][keep]).max() < 1e-6
    assert np.abs(a @ ev - grid.v[0, 0][keep]).max() < 1e-6
    x0, y0 = np.linalg.solve([eu[:2], ev[:2]], [-eu[2], -ev[2]])
    lat0, lon0 = ORIGIN.to_geodetic(x0, y0)
    _, _, miss = SPHERE.inv(lon0, lat0, POINT[1], POINT[0])
    assert miss < 1.0, f"the field's zero is {miss:.2f} m from where the data puts it"
    # Every regular node's velocity is the true one at that node's latitude/longitude.
    nlat, nlon = ORIGIN.to_geodetic(gx[keep], gy[keep])
    east, north = linear_east_north(nlat, nlon)
    np.testing.assert_allclose(grid.u[0, 0][keep], east, atol=2e-5)
    np.testing.assert_allclose(grid.v[0, 0][keep], north, atol=2e-5)
    # The local grid covers the nodes' places.
    x, y = ORIGIN.to_local(lat, lon)
    assert grid.x[0] == pytest.approx(x.min()) and grid.x[-1] <= x.max() + 1e-6
    assert grid.y[0] == pytest.approx(y.min()) and grid.y[-1] <= y.max() + 1e-6


@pytest.mark.parametrize("kind", list(GRIDS))
def test_grid_relative_velocities_point_east_and_north(tmp_path, kind):
    ds, _, _ = GRIDS[kind](uniform_east_north)
    grid = read(ds, tmp_path)
    keep, _, _ = inside(grid)
    azimuth = np.degrees(np.arctan2(grid.u[0, 0][keep], grid.v[0, 0][keep]))
    assert np.abs(azimuth - 30.0).max() < 0.01
    np.testing.assert_allclose(np.hypot(grid.u[0, 0][keep], grid.v[0, 0][keep]), 0.5,
                               rtol=1e-6)
    # Along the grid the same current is far from 30 degrees: the turn is not a no-op.
    raw = np.degrees(np.arctan2(ds["u"].values, ds["v"].values))
    assert np.abs(raw - 30.0).min() > 10.0


def test_without_an_origin_a_projected_grid_stays_in_its_own_metres(tmp_path):
    ds, _, _ = stereographic(uniform_east_north)
    grid = read(ds, tmp_path, origin=None)
    np.testing.assert_allclose(grid.x, ds["X"].values - ds["X"].values[0])
    np.testing.assert_array_equal(grid.u[0, 0], ds["u"].values)


def test_roms_angle_turns_u_and_v(tmp_path):
    lat = 60.0 + 0.02 * np.arange(6)[:, None] + 0.0 * np.arange(7)
    lon = 5.0 + 0.04 * np.arange(7)[None, :] + 0.0 * lat
    angle = np.full(lat.shape, np.radians(40.0))     # the grid's i axis 40 deg north of east
    ds = xr.Dataset({"u": (("eta_rho", "xi_rho"), np.ones(lat.shape), MS),
                     "v": (("eta_rho", "xi_rho"), np.zeros(lat.shape), MS),
                     "angle": (("eta_rho", "xi_rho"), angle, {"units": "radians"}),
                     "lat_rho": (("eta_rho", "xi_rho"), lat, {"units": "degree_north"}),
                     "lon_rho": (("eta_rho", "xi_rho"), lon, {"units": "degree_east"})})
    grid = read(ds, tmp_path)
    keep, _, _ = inside(grid)
    np.testing.assert_allclose(grid.u[0, 0][keep], np.cos(np.radians(40.0)), atol=1e-9)
    np.testing.assert_allclose(grid.v[0, 0][keep], np.sin(np.radians(40.0)), atol=1e-9)


def test_a_bad_grid_mapping_is_refused(tmp_path):
    ds, _, _ = stereographic(uniform_east_north)
    ds["projection_stere"].attrs = {"grid_mapping_name": "no_such_projection"}
    with pytest.raises(CurrentDataError, match="projection_stere"):
        read(ds, tmp_path)
