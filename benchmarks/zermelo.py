"""Closed forms of Zermelo's navigation problem, the truths the reference planner is tested on.

A vehicle of water speed V steers its heading theta(t) in a current c(x, t); the minimum time
to go from A to B (Zermelo 1931; Bryson and Ho, *Applied Optimal Control*, 1975, 2.7):

- **Uniform current c.** The path is straight; T solves |d - c T| = V T, d = B - A.
- **Uniform current varying linearly in time, c(t) = c0 + c1 t.** The Hamiltonian does not
  depend on x, so the heading is constant and B = A + V e T + c0 T + c1 T^2 / 2: T is the
  least root of |d - c0 T - c1 T^2 / 2| = V T, and the ground track is a parabola.
- **Linear shear u = a y, v = 0.** lambda_x is constant and lambda_y' = -a lambda_x, so the
  heading law is tan theta = p0 - a t. With p = tan theta and sec theta = s sqrt(1 + p^2)
  (s = sign cos theta, fixed along the path):

      y(p) = y0 + (V / a) (sec theta0 - sec theta),
      x(p) = x0 + F(p) - F(p0),
      F(p) = (V / 2a) (sec theta p - ln|sec theta + p|) - (y0 + (V / a) sec theta0) p,

  and p0, T are shot for so that the path ends at B (p = p0 - a T there).
- **A disc of radius R in still water**, when the straight line crosses it: the tangent,
  the arc and the tangent, T = (sqrt(|A-O|^2 - R^2) + sqrt(|B-O|^2 - R^2) + R psi) / V, psi
  the angle AOB less the two tangent angles.
- **A disc drifting with a uniform current c.** In the frame drifting with the water the disc
  is still and the goal moves at -c: T is the root of L(A, B - c T) = V T with L the
  shortest length round the still disc.

:func:`write_netcdf` writes a field to a NetCDF file the way a user supplies one (CF names,
x / y in metres, an optional time axis), so tests and the bench load it like any scenario.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.optimize import brentq, least_squares


def uniform_time(d: np.ndarray, c: np.ndarray, speed: float) -> float:
    """Least T > 0 with |d - c T| = V T (inf when there is none)."""
    d = np.asarray(d, dtype=float)
    c = np.asarray(c, dtype=float)
    a = speed ** 2 - c @ c
    b = d @ c
    dd = d @ d
    if dd == 0.0:
        return 0.0
    if abs(a) < 1e-14:
        return dd / (2.0 * b) if b > 0 else math.inf
    disc = b * b + a * dd
    if disc < 0:
        return math.inf
    roots = [(-b + s * math.sqrt(disc)) / -a for s in (-1.0, 1.0)] if a < 0 else [
        (math.sqrt(disc) - b) / a]
    positive = [r for r in roots if r > 0]
    return min(positive) if positive else math.inf


def linear_in_time_time(d: np.ndarray, c0: np.ndarray, c1: np.ndarray, speed: float,
                        horizon: float) -> float:
    """Least T in (0, horizon] with |d - c0 T - c1 T^2 / 2| = V T."""
    d, c0, c1 = (np.asarray(a, dtype=float) for a in (d, c0, c1))

    def gap(t: float) -> float:
        return float(np.linalg.norm(d - c0 * t - 0.5 * c1 * t * t) - speed * t)

    grid = np.linspace(0.0, horizon, 4001)[1:]
    values = [gap(t) for t in grid]
    for k, v in enumerate(values):
        if v <= 0.0:
            lo = grid[k - 1] if k else 1e-9
            return float(brentq(gap, lo, grid[k], xtol=1e-12, rtol=1e-15))
    return math.inf


def _shear_xy(p: np.ndarray, p0: float, sign: float, a: float, speed: float,
              start: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    sec0 = sign * math.sqrt(1.0 + p0 * p0)
    sec = sign * np.sqrt(1.0 + p * p)
    y_top = start[1] + speed / a * sec0

    def big_f(q, s):
        return speed / (2.0 * a) * (s * q - np.log(np.abs(s + q))) - y_top * q

    x = start[0] + big_f(p, sec) - big_f(p0, sec0)
    y = start[1] + speed / a * (sec0 - sec)
    return x, y


def shear_trajectory(p0: float, sign: float, a: float, speed: float, start: np.ndarray,
                     times: np.ndarray) -> np.ndarray:
    """(n, 2) positions at ``times`` after departure on the extremal with tan theta0 = p0."""
    x, y = _shear_xy(p0 - a * np.asarray(times, dtype=float), p0, sign, a, speed, start)
    return np.column_stack([x, y])


@dataclass(frozen=True)
class ShearSolution:
    """The time-optimal extremal of the linear shear u = a y."""

    time: float
    p0: float
    sign: float


def shear_time(start: np.ndarray, goal: np.ndarray, a: float, speed: float,
               guesses: int = 24) -> ShearSolution:
    """Shoot for (p0, T): the fastest extremal from ``start`` that ends at ``goal``."""
    start = np.asarray(start, dtype=float)
    goal = np.asarray(goal, dtype=float)
    scale = float(np.linalg.norm(goal - start))
    best: ShearSolution | None = None
    straight = scale / speed
    for sign in (1.0, -1.0):
        for angle in np.linspace(-1.45, 1.45, guesses):
            for t_guess in (0.6 * straight, straight, 1.6 * straight):
                def miss(z, sign=sign):
                    p0, t = z
                    xy = shear_trajectory(p0, sign, a, speed, start, np.array([t]))[0]
                    return (xy - goal) / scale
                r = least_squares(miss, [math.tan(angle), t_guess], xtol=1e-15, ftol=1e-15,
                                  gtol=1e-15, bounds=([-1e3, 1e-6], [1e3, 1e9]))
                if r.cost * 2 > 1e-22 or r.x[1] <= 0:
                    continue
                if best is None or r.x[1] < best.time:
                    best = ShearSolution(float(r.x[1]), float(r.x[0]), sign)
    if best is None:
        raise ValueError("no extremal reaches the goal")
    return best


def _round_length(a: np.ndarray, b: np.ndarray, centre: np.ndarray, radius: float) -> float:
    """Shortest length from a to b round the disc (straight when the chord misses it)."""
    ab = b - a
    u = float(np.clip((centre - a) @ ab / (ab @ ab), 0.0, 1.0))
    if np.linalg.norm(a + u * ab - centre) >= radius:
        return float(np.linalg.norm(ab))
    da = float(np.linalg.norm(a - centre))
    db = float(np.linalg.norm(b - centre))
    cos_aob = float((a - centre) @ (b - centre)) / (da * db)
    angle = math.acos(max(-1.0, min(1.0, cos_aob)))
    arc = angle - math.acos(radius / da) - math.acos(radius / db)
    return math.sqrt(da * da - radius * radius) + math.sqrt(db * db - radius * radius) + (
        radius * arc)


def disc_time(start: np.ndarray, goal: np.ndarray, centre: np.ndarray, radius: float,
              speed: float, current: np.ndarray | None = None) -> float:
    """Minimum time round a disc that drifts with the uniform ``current`` (still water: None)."""
    start, goal, centre = (np.asarray(v, dtype=float) for v in (start, goal, centre))
    if current is None:
        return _round_length(start, goal, centre, radius) / speed
    c = np.asarray(current, dtype=float)

    def gap(t: float) -> float:
        return _round_length(start, goal - c * t, centre, radius) - speed * t

    hi = 1.0
    while gap(hi) > 0.0:
        hi *= 2.0
    return float(brentq(gap, 1e-9, hi, xtol=1e-12, rtol=1e-15))


def write_netcdf(path: Path, x: np.ndarray, y: np.ndarray, u: np.ndarray, v: np.ndarray,
                 times: np.ndarray | None = None) -> Path:
    """Write currents as a user supplies them: CF variables on x / y metres (and time, s).

    u, v are (ny, nx), or (nt, ny, nx) with ``times``.
    """
    import xarray as xr
    dims = ("y", "x") if times is None else ("time", "y", "x")
    coords: dict = {"x": ("x", np.asarray(x, float), {"units": "m", "axis": "X"}),
                    "y": ("y", np.asarray(y, float), {"units": "m", "axis": "Y"})}
    if times is not None:
        coords["time"] = ("time", np.asarray(times, float),
                          {"axis": "T", "units": "seconds since 2000-01-01 00:00:00"})
    ds = xr.Dataset(
        {"uo": (dims, np.asarray(u, float), {"standard_name": "eastward_sea_water_velocity",
                                             "units": "m s-1"}),
         "vo": (dims, np.asarray(v, float), {"standard_name": "northward_sea_water_velocity",
                                             "units": "m s-1"})},
        coords=coords)
    ds.to_netcdf(path)
    return path


@dataclass(frozen=True)
class Case:
    """One closed-form case: a field written to NetCDF, the ends, the speed, the truth."""

    name: str
    kind: str
    start: tuple[float, float]
    goal: tuple[float, float]
    speed: float
    truth: float
    extent: float
    netcdf: dict = field(repr=False, default_factory=dict)
    obstacle: tuple[float, float, float, float, float] | None = None  # x, y, sigma, vx, vy


def cases() -> list[Case]:
    """The closed-form cases of the tests and of ``fleet bench optimality``."""
    out = []
    extent = 20000.0
    x = np.linspace(0.0, extent, 21)
    y = np.linspace(0.0, extent, 21)
    ones = np.ones((y.size, x.size))
    # Uniform currents: straight paths.
    for name, c, s, g in (("uniform-with", (0.8, 0.3), (2000.0, 3000.0), (18000.0, 12000.0)),
                          ("uniform-across", (0.0, 0.9), (3000.0, 16000.0), (17000.0, 9000.0))):
        truth = uniform_time(np.subtract(g, s), np.array(c), 1.2)
        out.append(Case(name, "uniform", s, g, 1.2, truth, extent,
                        {"x": x, "y": y, "u": ones * c[0], "v": ones * c[1]}))
    # Linear shear u = a y: curved extremals.
    a = 5e-5
    for name, s, g in (("shear-downstream", (2000.0, 3000.0), (18000.0, 3000.0)),
                       ("shear-upstream", (18000.0, 12000.0), (2000.0, 12000.0)),
                       ("shear-across", (4000.0, 2000.0), (8000.0, 18000.0)),
                       ("shear-diagonal", (2000.0, 16000.0), (18000.0, 4000.0))):
        sol = shear_time(np.array(s), np.array(g), a, 1.5)
        out.append(Case(name, "shear", s, g, 1.5, sol.time, extent,
                        {"x": x, "y": y, "u": a * y[:, None] * ones, "v": 0.0 * ones}))
    # A uniform current changing linearly in time: constant heading, parabolic track.
    c0, c1 = np.array([0.6, 0.3]), np.array([-3e-5, -6e-5])
    times = np.arange(0.0, 40001.0, 3600.0)
    s, g = (2000.0, 17000.0), (17000.0, 4000.0)
    truth = linear_in_time_time(np.subtract(g, s), c0, c1, 1.0, 40000.0)
    u = (c0[0] + c1[0] * times)[:, None, None] * ones
    v = (c0[1] + c1[1] * times)[:, None, None] * ones
    out.append(Case("time-varying", "linear-in-time", s, g, 1.0, truth, extent,
                    {"x": x, "y": y, "u": u, "v": v, "times": times}))
    # A disc in still water, and one drifting with a uniform current.
    s, g = (2000.0, 9000.0), (18000.0, 11000.0)
    centre, sigma = (10000.0, 10300.0), 1500.0
    out.append(Case("disc-still", "disc", s, g, 1.0,
                    disc_time(np.array(s), np.array(g), np.array(centre), 2 * sigma, 1.0),
                    extent, {"x": x, "y": y, "u": 0.0 * ones, "v": 0.0 * ones},
                    (*centre, sigma, 0.0, 0.0)))
    c = np.array([0.3, -0.2])
    centre = (9000.0, 12000.0)
    out.append(Case("disc-drifting", "disc", s, g, 1.0,
                    disc_time(np.array(s), np.array(g), np.array(centre), 2 * sigma, 1.0, c),
                    extent, {"x": x, "y": y, "u": c[0] * ones, "v": c[1] * ones},
                    (*centre, sigma, float(c[0]), float(c[1]))))
    return out


def case_scenario(case: Case, netcdf: Path, planner: str = "reference") -> dict:
    """The scenario (as the reader takes it) of a case whose field is in ``netcdf``."""
    data: dict = {
        "name": case.name, "seed": 1, "dims": 2,
        "ocean": {"file": str(netcdf)},
        "vehicles": [{"id": "auv1", "kind": "auv", "start": list(case.start),
                      "speed": case.speed}],
        "rendezvous": {"scheme": "fixed", "point": list(case.goal)},
        "planner": {"algorithm": planner},
    }
    if case.obstacle is not None:
        ox, oy, sigma, vx, vy = case.obstacle
        data["obstacles"] = [{"position": [ox, oy], "sigma": sigma, "velocity": [vx, vy]}]
    return data


def write_case(case: Case, folder: Path) -> Path:
    """The case's field as ``folder / <name>.nc``."""
    n = case.netcdf
    return write_netcdf(Path(folder) / f"{case.name}.nc", n["x"], n["y"], n["u"], n["v"],
                        n.get("times"))
