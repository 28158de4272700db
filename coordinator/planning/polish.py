"""Local optimisation of a B-spline path: the travel time (2-16) by L-BFGS on the control points.

The objective is the common cost of :func:`~coordinator.planning.cost.evaluate_polygons` (the
same travel time every planner is scored by) plus an exterior penalty for the constraints,

    f(P) = T(P) + w sum_i [ sum_k max(0, r_k(t_i) + margin - |x_i - o_k(t_i)|)^2
                            + max(0, h(x_i) + clearance + margin)^2 ],

over the path samples x_i at the times t_i the vehicle reaches them (obstacle k's keep-out
disc as it is then; h the 2D terrain elevation, land where h + clearance > 0). The operating
area is a box bound on the control points (the samples are convex combinations of them).

The gradient is exact (up to rounding) and costs about one more pass over the path: a forward
pass times the samples exactly as the cost does, an adjoint pass carries the sensitivity of the
arrival time back from the goal through every segment's dependence on its end points and on
the time the vehicle sets out on it (a time-varying field, moving or growing discs). The
current's partial derivatives are central differences of
:func:`~sim_ocean.model.grid.sample_current` itself (exact inside a cell: the interpolant is
bilinear in space and linear in time), so there is still one current formula.

The penalty weight rises over a few rounds (w = 1e-3, 1e-1, 1 s/m^2 times (1 / V)), each
round continuing from the last; a round whose result the cost still finds infeasible widens
the margin tenfold and runs again. The result is the best feasible polygon seen (by the cost's
own verdict), or the start if none was.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from coordinator.planning.bspline import subdivision_band
from coordinator.planning.cost import evaluate_polygons
from sim_ocean.model.grid import sample_current
from sim_ocean.model.kinematics import ground_speed
from sim_ocean.model.terrain import terrain_height
from sim_ocean.model.world import NO_TERRAIN, World

__all__ = ["PolishResult", "PolishSettings", "polish_polygon"]


@dataclass(frozen=True)
class PolishSettings:
    """How hard to polish.

    Attributes
    ----------
    order : int
        The B-spline order epsilon.
    samples : int
        Path samples N the cost is evaluated at.
    iterations : int
        L-BFGS iterations per penalty round.
    weights : tuple of float
        The penalty weights of the rounds, times 1 / V (s/m^2).
    margin : float
        Metres kept clear of every keep-out disc and of land, as a fraction of the
        start-goal distance (at least 0.05 m).
    """

    order: int = 4
    samples: int = 2304
    iterations: int = 400
    weights: tuple[float, ...] = (1e-3, 1e-1, 1.0)
    margin: float = 1e-6


@dataclass(frozen=True, eq=False)
class PolishResult:
    """The polished polygon and its figures.

    Attributes
    ----------
    polygon : numpy.ndarray
        (n, d) the whole control polygon, start and goal included.
    travel_time : float
        Its travel time by the cost (s).
    feasible : bool
        The cost finds no violation.
    iterations : int
        L-BFGS iterations over all rounds.
    evaluations : int
        Paths evaluated (the finite differences included).
    history : numpy.ndarray
        The objective after each round.
    """

    polygon: np.ndarray
    travel_time: float
    feasible: bool
    iterations: int
    evaluations: int
    history: np.ndarray


@numba.njit(cache=True, inline="always")
def _current_and_slopes(field: tuple, x: float, y: float, t: float, dx: float,
                        dt: float) -> tuple[float, float, float, float, float, float, float,
                                            float]:
    """c = (u, v) at (x, y, t) by sample_current, and its partials by central differences
    (exact inside a cell: the interpolant is bilinear in space and linear in time)."""
    u, v, _w = sample_current(field, x, y, 0.0, t)
    u1, v1, _w = sample_current(field, x + dx, y, 0.0, t)
    u0, v0, _w = sample_current(field, x - dx, y, 0.0, t)
    ux = (u1 - u0) / (2.0 * dx)
    vx = (v1 - v0) / (2.0 * dx)
    u1, v1, _w = sample_current(field, x, y + dx, 0.0, t)
    u0, v0, _w = sample_current(field, x, y - dx, 0.0, t)
    uy = (u1 - u0) / (2.0 * dx)
    vy = (v1 - v0) / (2.0 * dx)
    ut = 0.0
    vt = 0.0
    if dt > 0.0:
        u1, v1, _w = sample_current(field, x, y, 0.0, t + dt)
        u0, v0, _w = sample_current(field, x, y, 0.0, t - dt)
        ut = (u1 - u0) / (2.0 * dt)
        vt = (v1 - v0) / (2.0 * dt)
    return u, v, ux, uy, vx, vy, ut, vt


@numba.njit(cache=True)
def _objective(polygon: np.ndarray,  # noqa: C901 (a numba kernel: forward and adjoint pass)
               first: np.ndarray, weights: np.ndarray, speed: float, t0: float,
               field: tuple, dx: float, dt: float, obstacles: tuple, terrain: tuple,
               use_terrain: bool, clearance: float, margin: float, weight: float,
               grad: np.ndarray) -> tuple[float, float]:
    """f = T + weight * penalty of one 2D B-spline path and df/dpolygon (into ``grad``).

    The forward pass times the samples as the common cost does (the current at each
    segment's midpoint when the vehicle sets out on it, the ground speed of (2-17)); the
    adjoint pass carries G = df/dt_i back from the goal: t_{i+1} = t_i + tau_i(x_i, x_{i+1},
    t_i) gives G_i = G_{i+1} (1 + dtau_i/dt_i) + weight dP_i/dt_i.
    """
    n_samples = first.size
    band = weights.shape[1]
    xs = np.zeros(n_samples)
    ys = np.zeros(n_samples)
    for i in range(n_samples):
        for b in range(band):
            w = weights[i, b]
            xs[i] += w * polygon[first[i] + b, 0]
            ys[i] += w * polygon[first[i] + b, 1]
    # Per segment: dtau/da (= -dtau/dd + dtau/dm / 2), dtau/db, dtau/dt.
    ga = np.zeros((n_samples, 2))
    gb = np.zeros((n_samples, 2))
    gt = np.zeros(n_samples)
    # Per sample: dP/dx, dP/dt.
    px = np.zeros((n_samples, 2))
    pt = np.zeros(n_samples)
    position, velocity, radius, growth, t_obs = obstacles   # keep-out radius k sigma, k d_U
    t = t0
    penalty = 0.0
    for i in range(n_samples - 1):
        ddx = xs[i + 1] - xs[i]
        ddy = ys[i + 1] - ys[i]
        length = math.sqrt(ddx * ddx + ddy * ddy)
        if length > 0.0:
            ex = ddx / length
            ey = ddy / length
            u, v, ux, uy, vx, vy, ut, vt = _current_and_slopes(
                field, 0.5 * (xs[i] + xs[i + 1]), 0.5 * (ys[i] + ys[i + 1]), t, dx, dt)
            gs = ground_speed(ex, ey, 0.0, u, v, 0.0, speed)
            ce = u * ex + v * ey
            disc = speed * speed - (u * u + v * v) + ce * ce
            if gs > 0.0 and disc > 0.0:
                q = math.sqrt(disc)
                tau = length / gs
                # d ce/d d = (c - ce e) / l; d gs/d d = d ce/d d (1 + ce / q);
                # d gs/d c = e + (ce e - c) / q.
                k = (1.0 + ce / q) / length
                gdx = (u - ce * ex) * k
                gdy = (v - ce * ey) * k
                gcx = ex + (ce * ex - u) / q
                gcy = ey + (ce * ey - v) / q
                s2 = length / (gs * gs)
                td_x = ex / gs - s2 * gdx          # dtau/dd
                td_y = ey / gs - s2 * gdy
                tc_x = -s2 * gcx                    # dtau/dc
                tc_y = -s2 * gcy
                tm_x = tc_x * ux + tc_y * vx        # dtau/dm = J^T dtau/dc
                tm_y = tc_x * uy + tc_y * vy
                ga[i, 0] = -td_x + 0.5 * tm_x
                ga[i, 1] = -td_y + 0.5 * tm_y
                gb[i, 0] = td_x + 0.5 * tm_x
                gb[i, 1] = td_y + 0.5 * tm_y
                gt[i] = tc_x * ut + tc_y * vt
            else:
                # No headway: the cost times the segment at V (and calls it a violation).
                tau = length / speed
                ga[i, 0] = -ex / speed
                ga[i, 1] = -ey / speed
                gb[i, 0] = ex / speed
                gb[i, 1] = ey / speed
            t += tau
        if weight <= 0.0:
            continue
        # The keep-out discs and land at the segment's end, when the vehicle gets there.
        x = xs[i + 1]
        y = ys[i + 1]
        elapsed = t - t_obs
        ahead = max(elapsed, 0.0)
        for k in range(radius.size):
            ox = x - (position[k, 0] + elapsed * velocity[k, 0])
            oy = y - (position[k, 1] + elapsed * velocity[k, 1])
            r = radius[k] + ahead * growth[k] + margin
            dist = math.sqrt(ox * ox + oy * oy)
            depth = r - dist
            if depth > 0.0 and dist > 0.0:
                penalty += depth * depth
                px[i + 1, 0] -= 2.0 * depth * ox / dist
                px[i + 1, 1] -= 2.0 * depth * oy / dist
                rate = growth[k] if elapsed > 0.0 else 0.0
                pt[i + 1] += 2.0 * depth * (rate + (ox * velocity[k, 0] + oy * velocity[k, 1])
                                            / dist)
        if use_terrain:
            depth = terrain_height(terrain, x, y) + clearance + margin
            if depth > 0.0:
                penalty += depth * depth
                hx = (terrain_height(terrain, x + dx, y) - terrain_height(terrain, x - dx, y))
                hy = (terrain_height(terrain, x, y + dx) - terrain_height(terrain, x, y - dx))
                px[i + 1, 0] += 2.0 * depth * hx / (2.0 * dx)
                px[i + 1, 1] += 2.0 * depth * hy / (2.0 * dx)
    travel = t - t0
    # Adjoint pass.
    gxs = np.zeros((n_samples, 2))
    big_g = 1.0 + weight * pt[n_samples - 1]
    gxs[n_samples - 1, 0] += weight * px[n_samples - 1, 0]
    gxs[n_samples - 1, 1] += weight * px[n_samples - 1, 1]
    for i in range(n_samples - 2, -1, -1):
        for a in range(2):
            gxs[i, a] += big_g * ga[i, a]
            gxs[i + 1, a] += big_g * gb[i, a]
        big_g = big_g * (1.0 + gt[i])
        if i > 0:
            big_g += weight * pt[i]
            gxs[i, 0] += weight * px[i, 0]
            gxs[i, 1] += weight * px[i, 1]
    for k in range(grad.shape[0]):
        grad[k, 0] = 0.0
        grad[k, 1] = 0.0
    for i in range(n_samples):
        for b in range(band):
            w = weights[i, b]
            grad[first[i] + b, 0] += w * gxs[i, 0]
            grad[first[i] + b, 1] += w * gxs[i, 1]
    return travel + weight * penalty, travel


class _Objective:
    """T + w penalty of polygons whose interior points are the variables, with its gradient."""

    def __init__(self, world: World, polygon: np.ndarray, speed: float, t0: float,
                 settings: PolishSettings, scale: float) -> None:
        self.world = world
        self.polygon = polygon.copy()
        self.n = len(polygon)
        self.band = subdivision_band(self.n, settings.order, settings.samples)
        self.speed = speed
        self.t0 = t0
        self.scale = scale
        self.weight = 0.0
        self.margin = 0.0
        self.evaluations = 0
        currents = world.currents
        self.dx = 1e-6 * min(currents.spacing)
        self.dt = 1e-6 * float(np.diff(currents.t).min()) if currents.t.size > 1 else 0.0
        terrain = world.terrain.kernel_args() if world.terrain is not None else NO_TERRAIN
        self.args = (currents.kernel_args(), self.dx, self.dt, world.obstacles.kernel_args(),
                     terrain, world.terrain is not None, float(world.terrain_clearance))
        self.constrained = len(world.obstacles) > 0 or world.terrain is not None
        self.grad = np.zeros_like(self.polygon)

    def polygons(self, z: np.ndarray) -> np.ndarray:
        """(n, d) polygon of a variable vector z ((n - 2) d, in units of ``scale``)."""
        out = self.polygon.copy()
        out[1:-1] = z.reshape(self.n - 2, 2) * self.scale
        return out

    def verdict(self, z: np.ndarray) -> tuple[float, float]:
        """The common cost's travel time and violation of z's path."""
        costs = evaluate_polygons(self.polygons(z)[None], self.band, self.speed, self.world,
                                  self.t0)
        self.evaluations += 1
        return float(costs.time[0]), float(costs.violation[0])

    def __call__(self, z: np.ndarray) -> tuple[float, np.ndarray]:
        self.evaluations += 1
        f, _ = _objective(self.polygons(z), self.band.first, self.band.weights, self.speed,
                          self.t0, *self.args, self.margin, self.weight, self.grad)
        return f, self.grad[1:-1].reshape(-1) * self.scale


@dataclass(frozen=True)
class _Minimum:
    x: np.ndarray
    f: float
    iterations: int


def _lbfgs(fun, x: np.ndarray, lo: np.ndarray, hi: np.ndarray,  # noqa: C901 (one loop)
           iterations: int, memory: int = 20, ftol: float = 1e-13,
           gtol: float = 1e-10) -> _Minimum:
    """Projected L-BFGS with a backtracking (Armijo) line search inside the box [lo, hi].

    Variables at a bound with the gradient pushing outward are held there for the step. Our
    own loop of numpy vector operations: scipy's L-BFGS-B calls BLAS for its small products
    and, with OpenBLAS's threads on a busy 2-core machine, spent 7 ms per iteration there.
    """
    x = np.clip(x, lo, hi)
    f, g = fun(x)
    s_list: list[np.ndarray] = []
    y_list: list[np.ndarray] = []
    stalls = 0
    it = 0
    for it in range(1, iterations + 1):  # noqa: B007 (the count is returned)
        held = ((x <= lo) & (g > 0)) | ((x >= hi) & (g < 0))
        free_g = np.where(held, 0.0, g)
        if np.abs(free_g).max() <= gtol:
            break
        # Two-loop recursion.
        q = free_g.copy()
        alphas = []
        for s_k, y_k in zip(reversed(s_list), reversed(y_list), strict=True):
            a = (s_k @ q) / (y_k @ s_k)
            alphas.append(a)
            q -= a * y_k
        if s_list:
            q *= (s_list[-1] @ y_list[-1]) / (y_list[-1] @ y_list[-1])
        else:
            q /= max(np.abs(q).max(), 1e-300)    # first step: at most one unit per variable
        for (s_k, y_k), a in zip(zip(s_list, y_list, strict=True), reversed(alphas),
                                 strict=True):
            q += (a - (y_k @ q) / (y_k @ s_k)) * s_k
        d = np.where(held, 0.0, -q)
        slope = g @ d
        if not slope < 0.0:
            s_list.clear()
            y_list.clear()
            d = -free_g / max(np.abs(free_g).max(), 1e-300)
            slope = g @ d
        step = 1.0
        while True:
            x_new = np.clip(x + step * d, lo, hi)
            f_new, g_new = fun(x_new)
            if f_new <= f + 1e-4 * (g @ (x_new - x)) or step < 1e-10:
                break
            step *= 0.5
        if not f_new <= f:
            break
        s_k = x_new - x
        y_k = g_new - g
        if s_k @ y_k > 1e-12 * np.linalg.norm(s_k) * np.linalg.norm(y_k):
            s_list.append(s_k)
            y_list.append(y_k)
            if len(s_list) > memory:
                s_list.pop(0)
                y_list.pop(0)
        small = f - f_new <= ftol * max(abs(f), abs(f_new), 1.0)
        x, f, g = x_new, f_new, g_new
        stalls = stalls + 1 if small else 0
        if stalls >= 3:
            break
    return _Minimum(x, float(f), it)


def polish_polygon(world: World, polygon: np.ndarray, speed: float, t0: float = 0.0,
                   settings: PolishSettings | None = None) -> PolishResult:
    """Minimise the travel time of a B-spline path over its interior control points.

    Parameters
    ----------
    world : World
        Currents, obstacles, terrain and the operating area (2D or 3D).
    polygon : numpy.ndarray
        (n, d) the whole control polygon, start and goal first and last (held fixed).
    speed : float
        Water speed V (m/s).
    t0 : float
        Departure time (s).
    settings : PolishSettings, optional
        The effort and the path representation.

    Returns
    -------
    PolishResult
        The best feasible polygon found (the given one when none was feasible).
    """
    settings = settings or PolishSettings()
    polygon = np.asarray(polygon, dtype=float)
    if polygon.ndim != 2 or len(polygon) < 3 or polygon.shape[1] != 2:
        raise ValueError(f"a 2D polygon of at least 3 points is needed, got shape "
                         f"{polygon.shape}")
    if world.dims != 2:
        raise ValueError(f"the polish works in 2D worlds only; this world is {world.dims}D")
    length = float(np.linalg.norm(polygon[-1] - polygon[0]))
    scale = max(length, 1.0) / 100.0
    objective = _Objective(world, polygon, float(speed), float(t0), settings, scale)
    assert world.lower is not None and world.upper is not None   # set by World
    lo = np.tile(world.lower, len(polygon) - 2) / scale
    hi = np.tile(world.upper, len(polygon) - 2) / scale
    z = np.clip(polygon[1:-1].reshape(-1) / scale, lo, hi)
    time0, violation0 = objective.verdict(z)
    best_z, best_t = (z.copy(), time0) if violation0 <= 0.0 else (None, np.inf)
    margin = max(settings.margin * length, 0.05)
    rounds = settings.weights if objective.constrained else settings.weights[-1:]
    history = []
    iterations = 0
    pending = list(rounds)
    widened = 0
    while pending:
        objective.weight = pending.pop(0) / speed
        objective.margin = margin
        result = _lbfgs(objective, z, lo, hi, settings.iterations)
        iterations += result.iterations
        z = result.x
        time, violation = objective.verdict(z)
        history.append(time)
        if violation <= 0.0 and time < best_t:
            best_z, best_t = z.copy(), time
        if violation > 0.0 and not pending and widened < 3 and objective.constrained:
            margin *= 10.0     # the penalty's optimum still cuts a corner: keep further clear
            widened += 1
            pending.append(rounds[-1])
    if best_z is None:
        return PolishResult(polygon, time0, False, iterations, objective.evaluations,
                            np.array(history))
    return PolishResult(objective.polygons(best_z), best_t, True, iterations,
                        objective.evaluations, np.array(history))
