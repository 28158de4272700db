"""Placing a NetCDF grid on the Earth: CF grid mappings, curvilinear lat/lon, rotation, regridding.

A file's grid is placed node by node when its horizontal axes are not plain longitude/latitude:

- a CF ``grid_mapping`` (polar stereographic, rotated pole, Lambert, ...) with 1-D projection
  axes: pyproj (``CRS.from_cf``) gives each node's latitude and longitude on the mapping's own
  ellipsoid or sphere;
- otherwise 2-D ``lat``/``lon`` coordinate variables (a curvilinear grid) give them directly.

The nodes are then put in the scenario's local frame (:meth:`GeodeticOrigin.to_local`).
Grid-relative velocities (CF ``x_``/``y_sea_water_velocity``, or any u/v of a file with a ROMS
``angle``) are turned to east/north with the grid's own axis directions at each node: from the
ROMS ``angle`` when there is one, else from the geodesic azimuths to the neighbouring nodes
(pyproj ``Geod.inv``, on the mapping's ellipsoid), averaged over both sides.

The planners and the simulator sample a regular grid (:class:`CurrentGrid`), so the placed,
curvilinear field is interpolated onto one with scipy's ``LinearNDInterpolator`` over a single
Delaunay triangulation of the nodes (shared by every field, time and depth): piecewise linear,
exact for fields linear in x and y, and NaN outside the nodes' convex hull, where the regular
cell is marked as having no data (zero current; land for ``terrain.kind = "netcdf"``). The
regular spacing is the smaller of the median node spacings along the grid's two axes, and the
regular grid spans the nodes' bounding box. Linear interpolation was chosen over nearest
(discontinuous currents) and cubic (overshoot at the land mask, where currents drop to zero).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import xarray as xr
from pyproj import CRS, Geod, Transformer
from scipy.interpolate import LinearNDInterpolator
from scipy.spatial import Delaunay

from protocols.geodesy import GeodeticOrigin
from sim_ocean.model.netcdf_units import CurrentDataError

WGS84 = Geod(ellps="WGS84")


@dataclass(frozen=True)
class Placement:
    """Where each node of a (ny, nx) grid is: latitude, longitude and local metres."""

    lat: np.ndarray
    lon: np.ndarray
    x: np.ndarray
    y: np.ndarray
    geod: Geod


def grid_mapping(ds: xr.Dataset, var: xr.DataArray) -> CRS | None:
    """The CRS of ``var``'s CF ``grid_mapping`` (None without one, or for plain lon/lat)."""
    name = var.attrs.get("grid_mapping") or var.encoding.get("grid_mapping")
    if not name or name not in ds.variables:
        return None
    attrs = dict(ds[name].attrs)
    if attrs.get("grid_mapping_name") in (None, "latitude_longitude"):
        return None
    try:
        return CRS.from_cf(attrs)
    except Exception as err:   # pyproj raises its own CRSError and KeyError for bad mappings
        raise CurrentDataError(f"grid_mapping variable {name!r} is not a CF grid mapping pyproj "
                               f"understands ({err})") from err


def _is_coordinate(c: xr.DataArray, standard: str, suffix: str) -> bool:
    """Whether ``c`` is a latitude (``suffix`` "n") or longitude ("e") by CF attributes or name."""
    units = str(c.attrs.get("units", "")).lower()
    if c.attrs.get("standard_name") == standard or units.startswith((f"degree_{suffix}",
                                                                     f"degrees_{suffix}")):
        return True
    short = standard[:3]
    return str(c.name).lower() in (short, standard, f"nav_{short}", f"{short}_rho")


def lat_lon_2d(ds: xr.Dataset, var: xr.DataArray, y_dim: str, x_dim: str
               ) -> tuple[np.ndarray, np.ndarray] | None:
    """2-D latitude and longitude coordinates of ``var`` as (ny, nx) arrays, if it has them."""
    listed = str(var.attrs.get("coordinates") or var.encoding.get("coordinates") or "").split()
    names = sorted((str(n) for n, c in ds.variables.items() if set(c.dims) == {y_dim, x_dim}),
                   key=lambda n: n not in listed)
    lat_name = next((n for n in names if _is_coordinate(ds[n], "latitude", "n")), None)
    lon_name = next((n for n in names if _is_coordinate(ds[n], "longitude", "e")), None)
    if lat_name is None or lon_name is None:
        return None
    lat = ds[lat_name].transpose(y_dim, x_dim).values.astype(float)
    lon = ds[lon_name].transpose(y_dim, x_dim).values.astype(float)
    if not (np.all(np.isfinite(lat)) and np.all(np.isfinite(lon))):
        raise CurrentDataError(f"{lat_name}/{lon_name} have missing values: every node needs "
                               "a position")
    return lat, lon


def _lon_lat_on(crs: CRS) -> CRS:
    """Plain longitude/latitude on ``crs``'s own ellipsoid (or sphere); for a rotated pole the
    geodetic CRS pyproj reports is the rotated one itself, so it is built from the ellipsoid."""
    ell = crs.ellipsoid
    if ell is None:
        return CRS.from_epsg(4326)
    return CRS.from_dict({"proj": "longlat", "a": ell.semi_major_metre,
                          "b": ell.semi_minor_metre, "no_defs": True})


def place(crs: CRS | None, xs: np.ndarray | None, ys: np.ndarray | None,
          latlon: tuple[np.ndarray, np.ndarray] | None,
          origin: GeodeticOrigin | None) -> Placement:
    """Each node's latitude/longitude (from ``crs`` on the 1-D axes, else ``latlon``) and its
    local metres about ``origin`` (the nodes' south-west extreme when None)."""
    if crs is not None and xs is not None and ys is not None:
        gx, gy = np.meshgrid(xs, ys)
        to_geo = Transformer.from_crs(crs, _lon_lat_on(crs), always_xy=True)
        lon, lat = to_geo.transform(gx, gy)
        geod = crs.get_geod() or WGS84
    elif latlon is not None:
        lat, lon = latlon
        geod = WGS84
    else:
        raise CurrentDataError("cannot place the grid: no grid_mapping and no 2-D lat/lon")
    lat, lon = np.asarray(lat, dtype=float), np.asarray(lon, dtype=float)
    if origin is None:
        origin = GeodeticOrigin(float(lat.min()), float(((lon + 180.0) % 360.0 - 180.0).min()))
    x, y = origin.to_local(lat, lon)
    return Placement(lat, lon, np.asarray(x), np.asarray(y), geod)


def _azimuths(p: Placement, axis: int) -> np.ndarray:
    """Azimuth (radians from north, clockwise) of the grid's ``axis`` (1: i, 0: j) at each node:
    the circular mean of the geodesic azimuths towards the next node and from the previous."""
    n = p.lat.shape[axis]
    if n < 2:
        raise CurrentDataError("a curvilinear grid needs at least 2 nodes along each axis")
    lat, lon = np.moveaxis(p.lat, axis, 0), np.moveaxis(p.lon, axis, 0)
    east = np.zeros(lat.shape)
    north = np.zeros(lat.shape)
    fwd, _, _ = p.geod.inv(lon[:-1], lat[:-1], lon[1:], lat[1:])       # at k towards k + 1
    back, _, _ = p.geod.inv(lon[1:], lat[1:], lon[:-1], lat[:-1])      # at k + 1 towards k
    fwd, back = np.radians(fwd), np.radians(back) + np.pi
    east[:-1] += np.sin(fwd)
    north[:-1] += np.cos(fwd)
    east[1:] += np.sin(back)
    north[1:] += np.cos(back)
    return np.moveaxis(np.arctan2(east, north), 0, axis)


def to_east_north(u: np.ndarray, v: np.ndarray, p: Placement,
                  angle: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Grid-relative (u along i, v along j) components turned to (east, north).

    The grid is taken as orthogonal (CF x/y velocities are given on orthogonal grids: ROMS,
    NEMO, rotated poles, conformal projections), so the turn is a rotation and keeps the speed.
    ``angle`` is ROMS's: radians from east to the grid's i axis, anticlockwise; without it the
    i axis's azimuth comes from the node positions (:func:`_azimuths`), as the circular mean of
    the i axis's and the j axis's plus 90 degrees.
    """
    if angle is not None:
        az = np.pi / 2 - angle
    else:
        az_i, az_j = _azimuths(p, 1), _azimuths(p, 0) + np.pi / 2
        az = np.arctan2(np.sin(az_i) + np.sin(az_j), np.cos(az_i) + np.cos(az_j))
    east = u * np.sin(az) - v * np.cos(az)
    north = u * np.cos(az) + v * np.sin(az)
    return east, north


def _spacing(p: Placement) -> float:
    along_i = np.hypot(np.diff(p.x, axis=1), np.diff(p.y, axis=1))
    along_j = np.hypot(np.diff(p.x, axis=0), np.diff(p.y, axis=0))
    step = min(float(np.median(along_i)), float(np.median(along_j)))
    if not step > 0.0:
        raise CurrentDataError("the grid's nodes coincide: cannot regrid")
    return step


def regrid(p: Placement, fields: list[np.ndarray], fills: list[float]
           ) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """Fields (..., ny, nx) on the placed nodes, interpolated onto a regular local grid.

    Returns the regular x and y axes and each field (..., ny', nx'), ``fills[k]`` where the
    regular node lies outside the data (see the module docstring).
    """
    step = _spacing(p)
    counts = [int(np.floor((float(c.max()) - float(c.min())) / step + 1e-9)) + 1
              for c in (p.x, p.y)]
    xs = float(p.x.min()) + step * np.arange(max(counts[0], 2))
    ys = float(p.y.min()) + step * np.arange(max(counts[1], 2))
    try:
        tri = Delaunay(np.column_stack([p.x.ravel(), p.y.ravel()]))
    except Exception as err:   # scipy's QhullError: degenerate (collinear) nodes
        raise CurrentDataError(f"cannot triangulate the grid's nodes ({err})") from err
    gx, gy = np.meshgrid(xs, ys)
    query = np.column_stack([gx.ravel(), gy.ravel()])
    out = []
    for a, fill in zip(fields, fills, strict=True):
        lead = a.shape[:-2]
        columns = a.reshape(-1, a.shape[-2] * a.shape[-1]).T
        values = LinearNDInterpolator(tri, columns)(query)
        values = np.where(np.isfinite(values), values, fill)
        out.append(values.T.reshape(*lead, ys.size, xs.size))
    return xs, ys, out
