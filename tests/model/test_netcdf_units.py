"""Units of NetCDF currents, depths and times through cf-units: sim_ocean.model.netcdf_units.

The tables of docs/ocean-data.md (accepted and refused unit strings) are these parameter lists.
"""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from sim_ocean.model.netcdf import (AssumedUnits, CurrentDataError, currents_from_dataset,
                                    gridded_from_dataset)

U = np.array([[0.5, -1.0, 2.0], [0.25, 0.0, -0.75]])

# unit string -> metres per second for one unit of it
ACCEPTED_VELOCITY = {"m s-1": 1.0, "m/s": 1.0, "meter second-1": 1.0, "metre/second": 1.0,
                     "cm s-1": 0.01, "cm/s": 0.01, "mm s-1": 0.001, "knots": 1852.0 / 3600.0,
                     "knot": 1852.0 / 3600.0, "kt": 1852.0 / 3600.0, "km h-1": 1.0 / 3.6}
REFUSED_VELOCITY = ["banana", "m", "degC", "1", "s", " "]
ACCEPTED_DEPTH = {"m": 1.0, "meter": 1.0, "metres": 1.0, "km": 1000.0, "cm": 0.01,
                  "ft": 0.3048}
REFUSED_DEPTH = ["dbar", "sigma_level", "m s-1", "level"]
ACCEPTED_TIME = {"s": 1.0, "seconds": 1.0, "minutes": 60.0, "hours": 3600.0, "h": 3600.0,
                 "days": 86400.0, "hours since 2016-01-14 00:00:00": 3600.0,
                 "seconds since 1970-01-01": 1.0, "days since 2000-1-1": 86400.0}
REFUSED_TIME = ["m", "fortnights since", "yesterday"]


def dataset(u_units=None, depth_units="m", time_units=None, u=U) -> xr.Dataset:
    speed = {} if u_units is None else {"units": u_units}
    data = np.stack([np.stack([u, u])] * 2)            # (time 2, depth 2, y 2, x 3)
    dims = ("time", "depth", "y", "x")
    depth = {"positive": "down"} | ({} if depth_units is None else {"units": depth_units})
    times = {} if time_units is None else {"units": time_units}
    return xr.Dataset({"u": (dims, data, speed), "v": (dims, -data, speed)},
                      coords={"x": ("x", [0.0, 100.0, 200.0], {"units": "m"}),
                              "y": ("y", [0.0, 100.0], {"units": "m"}),
                              "depth": ("depth", [0.0, 20.0], depth),
                              "time": ("time", [0.0, 3.0], times)})


def read(ds: xr.Dataset, tmp_path, units=None):
    path = tmp_path / "units.nc"
    ds.to_netcdf(path)
    with xr.open_dataset(path, decode_times=False) as opened:
        return currents_from_dataset(opened, units=units)


OK_TIME = "hours since 2024-01-01"


@pytest.mark.parametrize(("unit", "factor"), list(ACCEPTED_VELOCITY.items()))
def test_accepted_velocity_units_convert_to_metres_per_second(tmp_path, unit, factor):
    grid = read(dataset(unit, time_units=OK_TIME), tmp_path)
    np.testing.assert_allclose(grid.u[0, 0], U * factor, rtol=1e-12)
    np.testing.assert_allclose(grid.v[1, 1], -U * factor, rtol=1e-12)


def test_centimetres_per_second_load_a_hundred_times_weaker(tmp_path):
    metres = read(dataset("m s-1", time_units=OK_TIME), tmp_path)
    centi = read(dataset("cm s-1", time_units=OK_TIME), tmp_path)
    np.testing.assert_allclose(centi.u * 100.0, metres.u, rtol=1e-12)
    assert metres.max_speed() == pytest.approx(100.0 * centi.max_speed(), rel=1e-12)


@pytest.mark.parametrize("unit", REFUSED_VELOCITY)
def test_refused_velocity_units_name_the_variable_and_the_unit(tmp_path, unit):
    with pytest.raises(CurrentDataError) as err:
        read(dataset(unit, time_units=OK_TIME), tmp_path)
    message = str(err.value)
    assert message.startswith("variable 'u' has ") and "assume_units.velocity" in message
    if unit.strip():
        assert f"unit {unit!r}" in message


def test_missing_velocity_units_are_refused_unless_assumed(tmp_path):
    with pytest.raises(CurrentDataError, match="variable 'u' has no units"):
        read(dataset(None, time_units=OK_TIME), tmp_path)
    grid = read(dataset(None, time_units=OK_TIME), tmp_path, AssumedUnits(velocity="cm s-1"))
    np.testing.assert_allclose(grid.u[0, 0], U / 100.0, rtol=1e-12)


def test_assumed_units_replace_the_files(tmp_path):
    grid = read(dataset("furlongs", time_units=OK_TIME), tmp_path, AssumedUnits(velocity="kt"))
    np.testing.assert_allclose(grid.u[0, 0], U * 1852.0 / 3600.0, rtol=1e-12)
    grid = read(dataset("m s-1", depth_units="fathoms?", time_units="ticks"), tmp_path,
                AssumedUnits(depth="km", time="minutes"))
    np.testing.assert_allclose(grid.z, [-20_000.0, 0.0])
    np.testing.assert_allclose(grid.t, [0.0, 180.0])


@pytest.mark.parametrize(("unit", "factor"), list(ACCEPTED_DEPTH.items()))
def test_accepted_depth_units(tmp_path, unit, factor):
    grid = read(dataset("m s-1", depth_units=unit, time_units=OK_TIME), tmp_path)
    np.testing.assert_allclose(grid.z, [-20.0 * factor, 0.0], rtol=1e-12)


@pytest.mark.parametrize("unit", [*REFUSED_DEPTH, None])
def test_refused_depth_units(tmp_path, unit):
    with pytest.raises(CurrentDataError, match=r"variable 'depth' has .*assume_units\.depth"):
        read(dataset("m s-1", depth_units=unit, time_units=OK_TIME), tmp_path)


@pytest.mark.parametrize(("unit", "factor"), list(ACCEPTED_TIME.items()))
def test_accepted_time_units(tmp_path, unit, factor):
    grid = read(dataset("m s-1", time_units=unit), tmp_path)
    np.testing.assert_allclose(grid.t, [0.0, 3.0 * factor], rtol=1e-12)


@pytest.mark.parametrize("unit", [*REFUSED_TIME, None])
def test_refused_time_units(tmp_path, unit):
    with pytest.raises(CurrentDataError, match=r"variable 'time' has .*assume_units\.time"):
        read(dataset("m s-1", time_units=unit), tmp_path)


def test_bathymetry_units_convert(tmp_path):
    ds = dataset("m s-1", time_units=OK_TIME)
    ds["h"] = (("y", "x"), np.full((2, 3), 0.5),
               {"units": "km", "standard_name": "sea_floor_depth_below_sea_level"})
    path = tmp_path / "h.nc"
    ds.to_netcdf(path)
    with xr.open_dataset(path, decode_times=False) as opened:
        _, terrain = gridded_from_dataset(opened)
    np.testing.assert_allclose(terrain.elevation, -500.0)
