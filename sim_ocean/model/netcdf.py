"""Gridded currents from NetCDF (CF conventions) through xarray.

:func:`currents_from_dataset` is pure: it takes an opened ``xarray.Dataset`` (the front door
opens the file) and recognises the variables by CF ``standard_name`` or by the usual names
(u/v, uo/vo, water_u/water_v, ...), the horizontal axes as projected x/y metres or as
longitude/latitude (mapped to local metres about a geodetic origin), and optional depth and
time. Masked (land) cells become zero current. Irregular horizontal axes are resampled onto a
regular grid with the same number of points.

Units are read from the ``units`` attributes and converted to SI with cf-units
(:mod:`sim_ocean.model.netcdf_units`); a missing or unknown unit is refused. Grids that are not
plain lon/lat (a CF ``grid_mapping`` with a scenario origin, 2-D curvilinear lat/lon) are
placed node by node, their grid-relative velocities turned to east/north and regridded onto a
regular local grid (:mod:`sim_ocean.model.netcdf_geo`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import xarray as xr

from protocols.geodesy import GeodeticOrigin
from sim_ocean.model.grid import CurrentGrid
from sim_ocean.model.netcdf_geo import (Placement, grid_mapping, lat_lon_2d, place, regrid,
                                        to_east_north)
from sim_ocean.model.netcdf_units import (DEPTH, HORIZONTAL, TIME, VELOCITY, AssumedUnits,
                                          CurrentDataError, to_si)
from sim_ocean.model.terrain import Terrain

U_NAMES = ("u", "uo", "water_u", "ucur", "u_eastward", "eastward_velocity", "east_vel")
V_NAMES = ("v", "vo", "water_v", "vcur", "v_northward", "northward_velocity", "north_vel")
W_NAMES = ("w", "wo", "water_w", "upward_velocity")
U_STANDARD = ("eastward_sea_water_velocity", "surface_eastward_sea_water_velocity",
              "x_sea_water_velocity", "sea_water_x_velocity",
              "baroclinic_eastward_sea_water_velocity")
V_STANDARD = ("northward_sea_water_velocity", "surface_northward_sea_water_velocity",
              "y_sea_water_velocity", "sea_water_y_velocity",
              "baroclinic_northward_sea_water_velocity")
W_STANDARD = ("upward_sea_water_velocity",)
X_NAMES = ("x", "X", "xc", "easting", "xi_rho", "xi", "i", "ni", "nx", "rlon")
Y_NAMES = ("y", "Y", "yc", "northing", "eta_rho", "eta", "j", "nj", "ny", "rlat")
GRID_STANDARD = ("x_sea_water_velocity", "sea_water_x_velocity",
                 "y_sea_water_velocity", "sea_water_y_velocity")
EAST_NORTH_STANDARD = tuple(n for n in U_STANDARD + V_STANDARD if n not in GRID_STANDARD)
LON_NAMES = ("lon", "longitude", "nav_lon", "LON", "Longitude")
LAT_NAMES = ("lat", "latitude", "nav_lat", "LAT", "Latitude")
DEPTH_NAMES = ("depth", "z", "deptht", "lev", "level", "Depth")
TIME_NAMES = ("time", "ocean_time", "t", "Time")


BATHY_NAMES = ("h", "bathymetry", "bathy", "deptho", "sea_floor_depth")
BATHY_STANDARD = ("sea_floor_depth_below_sea_level", "sea_floor_depth_below_geoid",
                  "sea_floor_depth", "sea_floor_depth_below_mean_sea_level")
ELEVATION_NAMES = ("elevation", "topo", "topography")
ELEVATION_STANDARD = ("height_above_mean_sea_level", "surface_altitude", "altitude")


__all__ = ["AssumedUnits", "CurrentDataError", "currents_from_dataset", "gridded_from_dataset"]


def _find(ds: xr.Dataset, names: tuple[str, ...], standard: tuple[str, ...] = ()) -> str | None:
    for name, var in ds.variables.items():
        if var.attrs.get("standard_name") in standard:
            return str(name)
    for name in names:
        if name in ds.variables:
            return name
    return None


def _axis_name(ds: xr.Dataset, var: xr.DataArray, names: tuple[str, ...],
               standard: tuple[str, ...], axis_attr: str) -> str | None:
    for dim in var.dims:
        coord = ds[dim] if dim in ds.variables else None
        if coord is not None and (coord.attrs.get("standard_name") in standard
                                  or coord.attrs.get("axis") == axis_attr):
            return str(dim)
    for dim in var.dims:
        if dim in names:
            return str(dim)
    return None


def currents_from_dataset(ds: xr.Dataset, origin: GeodeticOrigin | None = None,
                          units: AssumedUnits | None = None) -> CurrentGrid:
    """A current field from an opened CF dataset.

    Parameters
    ----------
    ds : xarray.Dataset
        The opened file.
    origin : GeodeticOrigin, optional
        The scenario's geodetic origin (see :func:`gridded_from_dataset`).
    units : AssumedUnits, optional
        Units stated in place of the file's attributes.

    Returns
    -------
    CurrentGrid
        The currents on a regular grid, in local metres.

    Raises
    ------
    CurrentDataError
        When the dataset holds no recognisable currents or they cannot be gridded.
    """
    return gridded_from_dataset(ds, origin, units)[0]


@dataclass(frozen=True)
class _Dims:
    """The dataset dimensions of the current variables: x, y and optional depth and time."""

    x: str
    y: str
    z: str | None
    t: str | None

    def arrange(self, da: xr.DataArray, keep_nan: bool = False) -> np.ndarray:
        """``da`` as a float array (nt, nz, ny, nx), missing values 0 unless ``keep_nan``."""
        order = [d for d in (self.t, self.z, self.y, self.x) if d in da.dims]
        a = da.transpose(*order).values.astype(float)
        if self.t is None or self.t not in da.dims:
            a = a[None]
        if self.z is None or self.z not in da.dims:
            a = a[:, None]
        return a if keep_nan else np.where(np.isfinite(a), a, 0.0)


def _current_names(ds: xr.Dataset) -> tuple[str, str]:
    """The names of the eastward and northward current variables."""
    u_name = _find(ds, U_NAMES, U_STANDARD)
    v_name = _find(ds, V_NAMES, V_STANDARD)
    if u_name is None or v_name is None:
        found = ", ".join(f"{n} ({ds[n].attrs.get('standard_name', 'no standard_name')})"
                          for n in ds.data_vars) or "no data variables"
        raise CurrentDataError(
            "no recognisable current variables (expected u/v, uo/vo, water_u/water_v or CF "
            f"standard names such as eastward_sea_water_velocity); found: {found}")
    if ds[u_name].dims != ds[v_name].dims:
        raise CurrentDataError(f"{u_name} has dims {ds[u_name].dims} but {v_name} has "
                               f"{ds[v_name].dims}")
    return u_name, v_name


def _dims_of(ds: xr.Dataset, u_name: str) -> _Dims:
    """Which of the eastward current's dimensions is x, y, depth and time."""
    u = ds[u_name]
    x_dim = _axis_name(ds, u, X_NAMES + LON_NAMES,
                       ("projection_x_coordinate", "longitude", "grid_longitude"), "X")
    y_dim = _axis_name(ds, u, Y_NAMES + LAT_NAMES,
                       ("projection_y_coordinate", "latitude", "grid_latitude"), "Y")
    if x_dim is None or y_dim is None:
        raise CurrentDataError(f"cannot tell the horizontal axes of {u_name} from its dims "
                               f"{u.dims} (expected x/y or lon/lat)")
    z_dim = _axis_name(ds, u, DEPTH_NAMES, ("depth", "height", "altitude"), "Z")
    t_dim = _axis_name(ds, u, TIME_NAMES, ("time",), "T")
    extra = set(u.dims) - {d for d in (x_dim, y_dim, z_dim, t_dim) if d}
    if extra:
        raise CurrentDataError(f"{u_name} has dimensions {sorted(map(str, extra))} that are "
                               "not x, y, depth or time")
    return _Dims(x_dim, y_dim, z_dim, t_dim)


def _relief(ds: xr.Dataset, dims: _Dims, units: AssumedUnits | None) -> np.ndarray | None:
    """Terrain elevation (1, 1, ny, nx), m: minus the sea-floor depth, or an elevation."""
    bathy_name = _find(ds, BATHY_NAMES, BATHY_STANDARD)
    elev_name = None if bathy_name else _find(ds, ELEVATION_NAMES, ELEVATION_STANDARD)
    relief_var = bathy_name or elev_name
    if relief_var is None or set(ds[relief_var].dims) != {dims.y, dims.x}:
        return None
    metres = to_si(dims.arrange(ds[relief_var]), relief_var, ds[relief_var].attrs, DEPTH, units)
    return metres * (-1.0 if bathy_name else 1.0)


def _is_lon_lat(ds: xr.Dataset, dims: _Dims) -> bool:
    """Whether the 1-D horizontal axes are plain longitude/latitude degrees."""
    if dims.x not in ds.variables:
        return False
    attrs = ds[dims.x].attrs
    return (dims.x in LON_NAMES or attrs.get("standard_name") == "longitude"
            or str(attrs.get("units", "")).startswith("degree"))


def _projected(ds: xr.Dataset, dim: str, units: AssumedUnits | None) -> np.ndarray:
    """A 1-D projection axis in metres (metres when it has no units)."""
    return to_si(ds[dim].values, dim, ds[dim].attrs, HORIZONTAL, units, missing="m")


def _placement(ds: xr.Dataset, u: xr.DataArray, dims: _Dims, origin: GeodeticOrigin | None,
               units: AssumedUnits | None) -> Placement | None:
    """Each node's position when the grid must be placed node by node (module docstring of
    :mod:`sim_ocean.model.netcdf_geo`), None when its 1-D axes are used as they are."""
    crs = grid_mapping(ds, u)
    has_axes = dims.x in ds.variables and dims.y in ds.variables
    rotated = crs is not None and crs.is_geographic
    if not rotated and has_axes and _is_lon_lat(ds, dims):
        return None
    if has_axes and origin is None and not rotated:
        return None                          # projected metres, kept as the local frame
    if crs is not None and has_axes:
        if rotated:
            xs, ys = (np.asarray(ds[d].values, dtype=float) for d in (dims.x, dims.y))
        else:
            xs, ys = _projected(ds, dims.x, units), _projected(ds, dims.y, units)
        return place(crs, xs, ys, None, origin)
    latlon = lat_lon_2d(ds, u, dims.y, dims.x)
    if latlon is not None:
        return place(None, None, None, latlon, origin)
    return None


def _grid_relative(ds: xr.Dataset, u_name: str) -> bool:
    """Whether u/v are along the grid's axes (on a grid placed node by node)."""
    standard = ds[u_name].attrs.get("standard_name")
    return standard not in EAST_NORTH_STANDARD


def _roms_angle(ds: xr.Dataset, dims: _Dims) -> np.ndarray | None:
    """ROMS's ``angle`` (radians, east to the grid's i axis) as (ny, nx), if the file has it."""
    if "angle" not in ds.variables or set(ds["angle"].dims) != {dims.y, dims.x}:
        return None
    a = ds["angle"]
    deg = str(a.attrs.get("units", "radians")).lower().startswith("deg")
    values = a.transpose(dims.y, dims.x).values.astype(float)
    return np.radians(values) if deg else values


def _horizontal_axes(ds: xr.Dataset, u: xr.DataArray, dims: _Dims,
                     origin: GeodeticOrigin | None,
                     units: AssumedUnits | None) -> tuple[np.ndarray, np.ndarray]:
    """The x and y axes in local metres (module docstring of :func:`gridded_from_dataset`)."""
    if _is_lon_lat(ds, dims):
        xs, ys = (np.asarray(ds[d].values, dtype=float) for d in (dims.x, dims.y))
        o = origin or GeodeticOrigin(float(ys.min()), float(xs.min()))
        lat_mid = np.full_like(xs, o.lat_deg)
        xs, _ = o.to_local(lat_mid, xs)
        _, ys = o.to_local(ys, np.full_like(ys, o.lon_deg))
        return xs, ys
    def values(dim: str) -> np.ndarray:
        if dim in ds.variables:
            return _projected(ds, dim, units)
        return np.arange(u.sizes[dim], dtype=float)

    xs, ys = values(dims.x), values(dims.y)
    if origin is None:
        xs = xs - xs.min()
        ys = ys - ys.min()
    return xs, ys


def _depth_axis(ds: xr.Dataset, z_dim: str | None, fields: list[np.ndarray],
                units: AssumedUnits | None) -> tuple[np.ndarray, list[np.ndarray]]:
    """z (m, up, increasing) and the first four fields reordered to match."""
    if z_dim is None:
        return np.zeros(1), fields
    zc = ds[z_dim]
    if z_dim not in ds.variables:
        raise CurrentDataError(f"the depth dimension {z_dim!r} has no coordinate variable "
                               "(the depths of the levels)")
    zs = to_si(zc.values, z_dim, zc.attrs, DEPTH, units)
    down = zc.attrs.get("standard_name") == "depth" or z_dim in ("depth", "deptht", "Depth")
    positive = str(zc.attrs.get("positive", "down" if down else "up")).lower()
    if positive == "down":
        zs = -zs
    order = np.argsort(zs)
    return zs[order], [a[:, order] for a in fields[:4]] + fields[4:]


def _time_axis(ds: xr.Dataset, t_dim: str | None, units: AssumedUnits | None) -> np.ndarray:
    """Forecast times, s after the first (decoded datetimes, or numbers in their units)."""
    if t_dim is None:
        return np.zeros(1)
    if t_dim not in ds.variables:
        if ds.sizes[t_dim] == 1:
            return np.zeros(1)
        raise CurrentDataError(f"the time dimension {t_dim!r} has no coordinate variable (the "
                               "times of the fields)")
    tv = ds[t_dim].values
    if np.issubdtype(tv.dtype, np.datetime64) or np.issubdtype(tv.dtype, np.timedelta64):
        return (tv - tv[0]).astype("timedelta64[ns]").astype(np.int64) / 1e9
    attrs = dict(ds[t_dim].attrs)
    attrs.setdefault("units", ds[t_dim].encoding.get("units"))
    seconds = to_si(tv, t_dim, attrs, TIME, units)
    return seconds - seconds[0]



def gridded_from_dataset(ds: xr.Dataset, origin: GeodeticOrigin | None = None,
                         units: AssumedUnits | None = None
                         ) -> tuple[CurrentGrid, Terrain | None]:
    """Currents, and terrain when the dataset has bathymetry, from an opened CF dataset.

    The terrain's elevation is minus the sea-floor depth (standard_name
    sea_floor_depth_below_sea_level, or a variable h / bathymetry / deptho), or an elevation
    variable as it is; cells where the surface current is missing (the land mask) are land.

    Longitude/latitude axes need ``origin`` (the scenario's geodetic origin); without one the
    south-west corner of the data is used. Projected x/y axes keep their metres, shifted so that
    the first grid point is x = y = 0 unless ``origin`` is given, in which case they are used
    as they are. With ``origin``, a grid with a CF ``grid_mapping`` (or 2-D lat/lon) is placed
    node by node instead, its grid-relative velocities turned to east/north and the field
    regridded onto a regular local grid (:mod:`sim_ocean.model.netcdf_geo`); a rotated-pole
    mapping or a grid with only 2-D lat/lon is placed so with or without ``origin``.

    Parameters
    ----------
    ds : xarray.Dataset
        The opened file.
    origin : GeodeticOrigin, optional
        The scenario's geodetic origin.
    units : AssumedUnits, optional
        Units stated in place of the file's attributes (:mod:`sim_ocean.model.netcdf_units`).

    Returns
    -------
    tuple of (CurrentGrid, Terrain or None)
        The currents on a regular grid in local metres, and the terrain on the same x/y axes.

    Raises
    ------
    CurrentDataError
        When the dataset holds no recognisable currents or they cannot be gridded.
    """
    u_name, v_name = _current_names(ds)
    u = ds[u_name]
    dims = _dims_of(ds, u_name)
    w_name = _find(ds, W_NAMES, W_STANDARD)
    if w_name and ds[w_name].dims != u.dims:
        w_name = None

    def speed(name: str) -> np.ndarray:
        return to_si(dims.arrange(ds[name]), name, ds[name].attrs, VELOCITY, units)

    ua, va = speed(u_name), speed(v_name)
    wa = speed(w_name) if w_name else np.zeros_like(ua)
    # The land mask (missing surface currents at the first time) and the bathymetry travel
    # with the currents through every flip and resampling below.
    missing = (~np.isfinite(dims.arrange(u, keep_nan=True))).astype(float)
    relief = _relief(ds, dims, units)
    fields = [ua, va, wa, missing] + ([relief] if relief is not None else [])
    placed = _placement(ds, u, dims, origin, units)
    zs, fields = _depth_axis(ds, dims.z, fields, units)
    ts = _time_axis(ds, dims.t, units)
    if placed is not None:
        if _grid_relative(ds, u_name):
            fields[0], fields[1] = to_east_north(fields[0], fields[1], placed,
                                                 _roms_angle(ds, dims))
        xs, ys, fields = regrid(placed, fields, [0.0, 0.0, 0.0, 1.0, 1.0][:len(fields)])
        return _assemble(xs, ys, zs, ts, fields)
    xs, ys = _horizontal_axes(ds, u, dims, origin, units)
    if xs[0] > xs[-1]:
        xs, fields = xs[::-1], [a[..., ::-1] for a in fields]
    if ys[0] > ys[-1]:
        ys, fields = ys[::-1], [a[..., ::-1, :] for a in fields]
    xs, regular = _regularise(xs, tuple(fields), axis=3)
    ys, regular = _regularise(ys, regular, axis=2)
    return _assemble(xs, ys, zs, ts, list(regular))


def _assemble(xs: np.ndarray, ys: np.ndarray, zs: np.ndarray, ts: np.ndarray,
              regular: list[np.ndarray]) -> tuple[CurrentGrid, Terrain | None]:
    """The grid and terrain from the regular fields u, v, w, missing[, relief]."""
    ua, va, wa, missing = regular[:4]
    relief = regular[4] if len(regular) > 4 else None
    try:
        grid = CurrentGrid(xs, ys, zs, ts, ua, va, wa)
    except ValueError as err:
        raise CurrentDataError(str(err)) from err
    terrain = None
    if relief is not None:
        floor = regular[4][0, 0]
        elevation = np.where(missing[0, -1] > 0.5, np.maximum(floor, 1.0), floor)
        terrain = Terrain(xs, ys, elevation)
    return grid, terrain


def _regularise(coords: np.ndarray, arrays: tuple[np.ndarray, ...],
                axis: int) -> tuple[np.ndarray, tuple[np.ndarray, ...]]:
    """Resample arrays onto a regular axis with the same count when ``coords`` is irregular."""
    step = np.diff(coords)
    if step.size == 0 or np.allclose(step, step[0], rtol=1e-6):
        return coords, arrays
    regular = np.linspace(coords[0], coords[-1], coords.size)
    out = []
    for a in arrays:
        moved = np.moveaxis(a, axis, -1)
        flat = moved.reshape(-1, coords.size)
        resampled = np.array([np.interp(regular, coords, row) for row in flat])
        out.append(np.moveaxis(resampled.reshape(moved.shape), -1, axis))
    return regular, tuple(out)
