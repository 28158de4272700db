"""Local current measurements blended into the forecast (thesis 4.1, 4.4.2: the H-ADCP).

A horizontal acoustic Doppler current profiler measures the current in range bins ahead of the
vehicle (a long-range 75 kHz unit reaches about 1000 m). :func:`hadcp_profile` simulates such a
profile from a field (with the manufacturer's error model, +/- 1 % of the magnitude +/- 5 mm/s,
when given a generator); :func:`blend_profile` corrects a forecast with it; :func:`assimilate`
does so behind the validity check, keeping the last good forecast and counting what it rejects.

Blending (a successive-correction / optimal-interpolation analysis with a Gaussian kernel):
with innovations d_k = measured_k - forecast(p_k, t_m) at the bins p_k, every grid node n gets

    c_n = sum_k g_nk d_k / (sum_k g_nk + r),    g_nk = exp(-|x_n - p_k|^2 / (2 L^2)),

so the analysed field equals the measurement to within r / (1 + r) at a bin and relaxes to the
forecast a few L away; r is the measurement noise relative to the forecast's error variance.
Forecast times other than t_m get the correction scaled by exp(-|t_i - t_m| / persistence).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from sim_ocean.model.grid import CurrentGrid

#: Range of a long-range (75 kHz) H-ADCP, m (thesis 4.1).
HADCP_RANGE = 1000.0


@dataclass(frozen=True, eq=False)
class CurrentProfile:
    """Currents measured at a few points at one time (an H-ADCP profile).

    Attributes
    ----------
    time : float
        Sim time of the measurement, s.
    points : ndarray, shape (K, 2) or (K, 3)
        The profiler's cells, m.
    velocity : ndarray, shape (K, 2) or (K, 3)
        The current measured in each, m/s.
    """

    time: float
    points: np.ndarray
    velocity: np.ndarray


@dataclass(frozen=True)
class BlendSettings:
    """How a profile corrects the forecast (the analysis of the module docstring).

    Attributes
    ----------
    length_scale : float, optional
        Influence length L, m; None: twice the larger of the bin spacing and the grid spacing.
    vertical_scale : float
        Vertical influence length (3D), m.
    noise_ratio : float
        Measurement noise relative to the forecast's error variance, r.
    persistence : float
        How long a correction lasts in forecast time, s (infinite: for ever).
    max_speed : float
        The largest plausible current, m/s; faster measurements are rejected.
    """

    length_scale: float | None = None
    vertical_scale: float = 50.0
    noise_ratio: float = 0.05
    persistence: float = math.inf
    max_speed: float = 10.0


@dataclass(frozen=True, eq=False)
class Forecast:
    """The forecast the planner uses, the count of rejected inputs and their reasons.

    Attributes
    ----------
    currents : CurrentGrid
        The last good field.
    rejected : int
        Inputs (forecasts, measurements) rejected so far.
    warnings : tuple of str
        Why each was rejected.
    """

    currents: CurrentGrid
    rejected: int = 0
    warnings: tuple[str, ...] = ()

    def reject(self, why: str) -> Forecast:
        """The same forecast with one more rejection counted.

        Parameters
        ----------
        why : str
            The reason, kept in ``warnings``.

        Returns
        -------
        Forecast
            The updated record.
        """
        return replace(self, rejected=self.rejected + 1, warnings=self.warnings + (why,))


def hadcp_profile(currents: CurrentGrid, position: np.ndarray, direction: np.ndarray,
                  time: float, range_m: float = HADCP_RANGE, bins: int = 20,
                  rng: np.random.Generator | None = None, relative_error: float = 0.01,
                  absolute_error: float = 0.005) -> CurrentProfile:
    """A simulated H-ADCP profile ahead of a vehicle (4.1).

    Parameters
    ----------
    currents : CurrentGrid
        The field measured.
    position : ndarray, shape (2,) or (3,)
        The vehicle, m.
    direction : ndarray
        Where the profiler looks (need not be unit length; zero: along x).
    time : float
        Sim time, s.
    range_m : float
        The farthest cell, m.
    bins : int
        Range cells, evenly spaced out to ``range_m``.
    rng : numpy.random.Generator, optional
        With it, each component takes Gaussian error of relative_error * |c| +
        absolute_error (the thesis's +/-1 % +/-5 mm/s); without it, the exact field.
    relative_error, absolute_error : float
        The error model.

    Returns
    -------
    CurrentProfile
        The cells (clipped to the grid) and their currents.

    Raises
    ------
    ValueError
        When ``range_m`` <= 0 or ``bins`` < 1.
    """
    if not range_m > 0 or bins < 1:
        raise ValueError(f"an H-ADCP needs range > 0 and bins >= 1, got {range_m}, {bins}")
    p = np.asarray(position, dtype=float)
    e = np.asarray(direction, dtype=float)
    n = float(np.linalg.norm(e))
    e = e / n if n > 0 else np.eye(p.size)[0]
    dist = (np.arange(bins) + 1.0) / bins * range_m
    points = p[None] + dist[:, None] * e[None]
    lo = np.array([currents.x[0], currents.y[0]])
    hi = np.array([currents.x[-1], currents.y[-1]])
    points[:, :2] = np.clip(points[:, :2], lo, hi)
    c = currents.sample(points, time)[:, :p.size]
    if rng is not None:
        sigma = relative_error * np.linalg.norm(c, axis=1, keepdims=True) + absolute_error
        c = c + rng.normal(0.0, 1.0, size=c.shape) * sigma
    return CurrentProfile(float(time), points, c)


def profile_problem(currents: CurrentGrid, profile: CurrentProfile,
                    max_speed: float = BlendSettings.max_speed) -> str | None:
    """Why a profile cannot be used with a forecast.

    Parameters
    ----------
    currents : CurrentGrid
        The forecast.
    profile : CurrentProfile
        The measurement.
    max_speed : float
        The largest plausible current, m/s.

    Returns
    -------
    str or None
        The reason (malformed, NaN, implausibly fast, outside the grid), or None when it can be
        used.
    """
    pts = np.asarray(profile.points, dtype=float)
    vel = np.asarray(profile.velocity, dtype=float)
    dims = currents.dims
    if pts.ndim != 2 or pts.shape[0] < 1 or pts.shape[1] not in (2, 3):
        return f"measurement points must be (K >= 1, 2|3), got shape {pts.shape}"
    if vel.shape[0] != pts.shape[0] or vel.ndim != 2 or vel.shape[1] not in (2, 3):
        return f"measurement velocities must be (K, 2|3) for K = {pts.shape[0]}, got {vel.shape}"
    if dims == 3 and pts.shape[1] != 3:
        return "a 3D forecast needs 3D measurement points"
    if not math.isfinite(profile.time):
        return f"measurement time {profile.time} is not finite"
    if not np.all(np.isfinite(pts)):
        return "measurement points hold NaN or infinite values"
    if not np.all(np.isfinite(vel)):
        return "measured currents hold NaN or infinite values"
    speed = float(np.linalg.norm(vel, axis=1).max())
    if speed > max_speed:
        return f"measured current {speed:.2f} m/s exceeds the plausible {max_speed:g} m/s"
    lo = np.array([currents.x[0], currents.y[0]])
    hi = np.array([currents.x[-1], currents.y[-1]])
    if np.any(pts[:, :2] < lo) or np.any(pts[:, :2] > hi):
        return "measurement points lie outside the forecast grid"
    return None


def blend_profile(currents: CurrentGrid, profile: CurrentProfile,
                  settings: BlendSettings = BlendSettings()) -> CurrentGrid:
    """The forecast corrected by a valid profile: the analysis of the module docstring.

    Parameters
    ----------
    currents : CurrentGrid
        The forecast.
    profile : CurrentProfile
        The measurement (see :func:`profile_problem`).
    settings : BlendSettings
        How it corrects the forecast.

    Returns
    -------
    CurrentGrid
        The analysed field.
    """
    pts = np.asarray(profile.points, dtype=float)
    vel = np.asarray(profile.velocity, dtype=float)
    forecast = currents.sample(pts, profile.time)
    k = min(vel.shape[1], 3 if currents.dims == 3 else 2)
    innovation = vel[:, :k] - forecast[:, :k]                           # (K, k)
    dx, dy = currents.spacing
    length = settings.length_scale
    if length is None:
        bin_step = (float(np.linalg.norm(np.diff(pts[:, :2], axis=0), axis=1).mean())
                    if len(pts) > 1 else 0.0)
        length = 2.0 * max(bin_step, dx, dy)
    # Only nodes within 4 L of a bin are touched.
    lo = pts[:, :2].min(axis=0) - 4 * length
    hi = pts[:, :2].max(axis=0) + 4 * length
    ix = np.nonzero((currents.x >= lo[0]) & (currents.x <= hi[0]))[0]
    iy = np.nonzero((currents.y >= lo[1]) & (currents.y <= hi[1]))[0]
    if ix.size == 0 or iy.size == 0:
        return currents
    xx, yy = np.meshgrid(currents.x[ix], currents.y[iy])                # (ny', nx')
    d2 = (xx[..., None] - pts[:, 0]) ** 2 + (yy[..., None] - pts[:, 1]) ** 2   # (ny', nx', K)
    d2 = np.broadcast_to(d2, (currents.z.size,) + d2.shape) / length ** 2
    if currents.dims == 3:
        dz = (currents.z[:, None] - pts[None, :, 2]) / settings.vertical_scale
        d2 = d2 + dz[:, None, None, :] ** 2
    g = np.exp(-0.5 * d2)                                               # (nz, ny', nx', K)
    norm = g.sum(axis=-1) + settings.noise_ratio
    decay = np.exp(-np.abs(currents.t - profile.time) / settings.persistence) \
        if math.isfinite(settings.persistence) else np.ones(currents.t.size)
    arrays = [np.array(currents.u), np.array(currents.v), np.array(currents.w)]
    block = np.ix_(np.arange(currents.t.size), np.arange(currents.z.size), iy, ix)
    for c in range(k):
        corr = (g @ innovation[:, c]) / norm                            # (nz, ny', nx')
        arrays[c][block] += decay[:, None, None, None] * corr[None]
    return CurrentGrid(currents.x, currents.y, currents.z, currents.t, *arrays)


def assimilate(forecast: Forecast, profile: CurrentProfile,
               settings: BlendSettings = BlendSettings()) -> Forecast:
    """Blend a profile into the forecast behind the validity check (4.4.2).

    Parameters
    ----------
    forecast : Forecast
        The forecast held.
    profile : CurrentProfile
        The measurement.
    settings : BlendSettings
        How it corrects the forecast.

    Returns
    -------
    Forecast
        The corrected forecast, or the last good one with the rejection counted when the
        profile holds NaN or out-of-range values.
    """
    why = profile_problem(forecast.currents, profile, settings.max_speed)
    if why:
        return forecast.reject(f"measurement at t = {profile.time:g} s rejected: {why}")
    return replace(forecast, currents=blend_profile(forecast.currents, profile, settings))


def refresh_forecast(forecast: Forecast, x: np.ndarray, y: np.ndarray, z: np.ndarray,
                     t: np.ndarray, u: np.ndarray, v: np.ndarray, w: np.ndarray,
                     max_speed: float = BlendSettings.max_speed) -> Forecast:
    """Replace the forecast with a new one given as arrays (as received).

    Parameters
    ----------
    forecast : Forecast
        The forecast held.
    x, y, z, t, u, v, w : ndarray
        The new field, as :class:`CurrentGrid` takes it.
    max_speed : float
        The largest plausible current, m/s.

    Returns
    -------
    Forecast
        The new forecast, or the last good one with the rejection counted when the arrays are
        malformed, hold NaN or exceed ``max_speed``.
    """
    try:
        grid = CurrentGrid(x, y, z, t, u, v, w)
    except ValueError as err:
        return forecast.reject(f"forecast rejected: {err}")
    if grid.max_speed() > max_speed:
        return forecast.reject(f"forecast rejected: current {grid.max_speed():.2f} m/s exceeds "
                               f"the plausible {max_speed:g} m/s")
    return replace(forecast, currents=grid)


def snapshot(currents: CurrentGrid, t: float) -> CurrentGrid:
    """The field at one time held constant (a persistence forecast).

    Parameters
    ----------
    currents : CurrentGrid
        The field.
    t : float
        The time, s: linear between the bracketing snapshots, as the interpolation of
        :mod:`sim_ocean.model.grid`.

    Returns
    -------
    CurrentGrid
        A static field.
    """
    ts = currents.t
    if ts.size == 1:
        return currents
    k = int(np.clip(np.searchsorted(ts, t, side="right") - 1, 0, ts.size - 2))
    f = float(np.clip((t - ts[k]) / (ts[k + 1] - ts[k]), 0.0, 1.0))
    mix = [(1.0 - f) * a[k:k + 1] + f * a[k + 1:k + 2]
           for a in (currents.u, currents.v, currents.w)]
    return CurrentGrid(currents.x, currents.y, currents.z, np.zeros(1), *mix)
