"""Minimum time to reach by the level-set method: the reachability front of Zermelo's problem.

A vehicle of water speed V in the current c(x, t) moves at dx/dt = V h + c(x, t) for any unit
heading h. The set it can reach from the start by time t is the inside of the zero level set of
phi(x, t), which obeys the level-set (Hamilton-Jacobi) equation of Lolla et al. (2012, 2014):

    phi_t + V |grad phi| + c(x, t) . grad phi = 0,

and the arrival-time field T(x) is the first time phi(x, .) reaches 0. The optimal heading
where the front passes is its outward normal, grad T / |grad T|: the optimal path follows
dx/dt = V grad T / |grad T| + c(x, t), and :func:`backtrack` walks it back from the goal by the
dynamic-programming principle on T.

The scheme is first-order, monotone and explicit on a regular grid of nodes spanning the
operating area: the normal-speed term by Osher and Sethian's upwind gradient for an outward
moving front, the advection term by upwind differences in the sign of each current component,
forward Euler in time at a CFL number below 1. A monotone consistent scheme converges to the
viscosity solution (Crandall and Lions 1984), which here is the minimum-time front.

- **Currents.** The current at a node is :func:`~sim_ocean.model.grid.sample_current` at the
  forecast's snapshot times, interpolated linearly in time between the two snapshots that
  bracket the step: exactly the planner's formula (bilinear in space, linear in time), one
  function in one place, without a lookup per node and step.
- **Keep-out.** At the end of every step a node inside an obstacle's keep-out disc of radius
  k sigma(t) at that time (moving centre, growing sigma: :mod:`sim_ocean.model.obstacles`) gets
  phi = max(phi, r(t) - |x - o(t)|), so the front never enters a disc as it is at the time the
  front gets there; land (2D terrain) is a static wall. The edges of the operating area are
  walls (zero normal gradient).
- **The start.** The front starts as the disc the vehicle reaches in tau0 = r0 / V in the
  start's current (exact for a locally uniform current), r0 two cells, and phi0 = V (tau(x) -
  tau0) with tau the arrival time in that uniform current.
- **Behind the front** phi is reset every step to V (T(x) - t), an exact solution of the
  equation there. Left to itself the scheme flattens phi behind the front to the depth of the
  starting disc (the viscosity solution does), and the smeared corner of that flat region
  catches up with the front: errors of several percent, converging like h^(1/2). phi0 above
  has the same slope as V (T - t), so the two meet without a kink at the front. A node
  covered by a keep-out disc drops out of this set until the front reaches it again.

The arrival time of a node is interpolated linearly in time between the two steps whose phi
straddle 0. Cost: every node every step, O(nodes x steps), with steps ~ the crossing time
(V + |c|max) (1/hx + 1/hy); halving the spacing costs 8x.

References: T. Lolla, M. P. Ueckermann, K. Yigit, P. J. Haley Jr., P. F. J. Lermusiaux, "Path
planning in time dependent flow fields using level set methods", IEEE ICRA 2012, 166-173;
T. Lolla, P. F. J. Lermusiaux, M. P. Ueckermann, P. J. Haley Jr., "Time-optimal path planning in
dynamic flows using level set equations: theory and schemes", Ocean Dynamics 64 (2014)
1373-1397; S. Osher, J. A. Sethian, J. Comput. Phys. 79 (1988) 12-49.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from sim_ocean.model.grid import sample_current
from sim_ocean.model.kinematics import ground_speed
from sim_ocean.model.terrain import terrain_height
from sim_ocean.model.world import NO_TERRAIN, World

__all__ = ["ArrivalField", "arrival_field", "backtrack", "node_axes"]

#: Radius of the starting disc, in cells.
START_CELLS = 2.0


@dataclass(frozen=True, eq=False)
class ArrivalField:
    """The arrival-time field of one solve.

    Attributes
    ----------
    x, y : numpy.ndarray
        The node axes, m.
    arrival : numpy.ndarray
        (ny, nx) first time the front reaches each node (s, absolute); inf where it never did
        before the march stopped.
    goal_time : float
        T(goal), s (absolute), bilinear between the goal's cell nodes' crossings; inf when the
        front never reached the goal.
    t0 : float
        Departure time, s.
    start_radius : float
        r0, the radius of the starting disc (m).
    steps : int
        Time steps marched.
    dt : float
        The time step, s.
    """

    x: np.ndarray
    y: np.ndarray
    arrival: np.ndarray
    goal_time: float
    t0: float
    start_radius: float
    steps: int
    dt: float

    @property
    def nodes(self) -> int:
        """Grid nodes."""
        return int(self.arrival.size)

    @property
    def spacing(self) -> tuple[float, float]:
        """Node spacing (hx, hy), m."""
        return float(self.x[1] - self.x[0]), float(self.y[1] - self.y[0])

    @property
    def reached(self) -> bool:
        """Whether the front reached the goal."""
        return math.isfinite(self.goal_time)


def node_axes(world: World, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Nodes spanning the operating area at about ``spacing`` (exactly spanning it).

    Parameters
    ----------
    world : World
        A 2D world.
    spacing : float
        The wanted node spacing, m.

    Returns
    -------
    tuple of numpy.ndarray
        The x and y axes.
    """
    assert world.lower is not None and world.upper is not None   # set by World
    axes = []
    for a in range(2):
        lo, hi = float(world.lower[a]), float(world.upper[a])
        count = max(int(math.ceil((hi - lo) / spacing - 1e-9)) + 1, 3)
        axes.append(np.linspace(lo, hi, count))
    return axes[0], axes[1]


# --------------------------------------------------------------------------- compiled kernels

@numba.njit(cache=True)
def _snapshot(field: tuple, xs: np.ndarray, ys: np.ndarray, t: float, cu: np.ndarray,
              cv: np.ndarray) -> None:
    """The current at every node at time t (the planner's sample_current)."""
    for j in range(ys.size):
        for i in range(xs.size):
            u, v, _w = sample_current(field, xs[i], ys[j], 0.0, t)
            cu[j, i] = u
            cv[j, i] = v


@numba.njit(cache=True)
def _blocked_nodes(xs: np.ndarray, ys: np.ndarray, terrain: tuple, use_terrain: bool,
                   clearance: float) -> np.ndarray:
    """Static walls: land, or seabed above z = 0 - clearance (2D)."""
    out = np.zeros((ys.size, xs.size), dtype=np.bool_)
    if not use_terrain:
        return out
    for j in range(ys.size):
        for i in range(xs.size):
            h = terrain_height(terrain, xs[i], ys[j])
            out[j, i] = (h > 0.0) | (h + clearance > 0.0)
    return out


@numba.njit(cache=True)
def _keep_out(phi: np.ndarray, xs: np.ndarray, ys: np.ndarray, t: float, obstacles: tuple,
              margin: float, blocked: np.ndarray) -> None:
    """phi = max(phi, r(t) + margin - |x - o(t)|) inside every keep-out disc at time t; the
    nodes inside are marked in ``blocked``."""
    position, velocity, radius, growth, t_obs = obstacles   # keep-out radius k sigma, k d_U
    elapsed = t - t_obs
    ahead = max(elapsed, 0.0)
    x0 = xs[0]
    y0 = ys[0]
    hx = xs[1] - xs[0]
    hy = ys[1] - ys[0]
    nx = xs.size
    ny = ys.size
    for k in range(radius.size):
        ox = position[k, 0] + elapsed * velocity[k, 0]
        oy = position[k, 1] + elapsed * velocity[k, 1]
        r = radius[k] + ahead * growth[k] + margin
        if r <= 0.0:
            continue
        i0 = max(int(math.floor((ox - r - x0) / hx)), 0)
        i1 = min(int(math.ceil((ox + r - x0) / hx)), nx - 1)
        j0 = max(int(math.floor((oy - r - y0) / hy)), 0)
        j1 = min(int(math.ceil((oy + r - y0) / hy)), ny - 1)
        for j in range(j0, j1 + 1):
            dy = ys[j] - oy
            for i in range(i0, i1 + 1):
                dx = xs[i] - ox
                inside = r - math.sqrt(dx * dx + dy * dy)
                if inside >= 0.0:
                    blocked[j, i] = True
                if inside > phi[j, i]:
                    phi[j, i] = inside


@numba.njit(cache=True, inline="always")
def _bilinear(a: np.ndarray, xs: np.ndarray, ys: np.ndarray, x: float,
              y: float) -> float:
    hx = xs[1] - xs[0]
    hy = ys[1] - ys[0]
    fx = min(max((x - xs[0]) / hx, 0.0), xs.size - 1.0)
    fy = min(max((y - ys[0]) / hy, 0.0), ys.size - 1.0)
    i = min(int(fx), xs.size - 2)
    j = min(int(fy), ys.size - 2)
    fx -= i
    fy -= j
    return ((1.0 - fy) * ((1.0 - fx) * a[j, i] + fx * a[j, i + 1])
            + fy * ((1.0 - fx) * a[j + 1, i] + fx * a[j + 1, i + 1]))


@numba.njit(cache=True)
def _uniform_time(dx: float, dy: float, cx: float, cy: float, speed: float) -> float:
    """Least tau with |d - c tau| = V tau (Zermelo in a uniform current); inf if none."""
    a = speed * speed - cx * cx - cy * cy
    b = dx * cx + dy * cy
    d2 = dx * dx + dy * dy
    if d2 == 0.0:
        return 0.0
    if abs(a) < 1e-12 * speed * speed:
        return d2 / (2.0 * b) if b > 0.0 else np.inf
    disc = b * b + a * d2
    if disc < 0.0:
        return np.inf
    root = math.sqrt(disc)
    if a > 0.0:
        return (root - b) / a
    tau = (-b + root) / a
    if tau > 0.0:
        return tau
    tau = (-b - root) / a
    return tau if tau > 0.0 else np.inf


@numba.njit(cache=True, inline="always")
def _minmod(a: float, b: float) -> float:
    m = a if abs(a) < abs(b) else b
    return 0.0 if a * b <= 0.0 else m


@numba.njit(cache=True, inline="always")
def _update(p: float, pxm: float, pxp: float, pym: float, pyp: float, pxmm: float,
            pxpp: float, pymm: float, pypp: float, free_x: bool, free_y: bool, u: float,
            v: float, dt: float, speed: float, ihx: float, ihy: float, second: bool) -> float:
    """phi - dt H(phi) at a node from its values and its neighbours' (docstring of _stage).

    Both second-order corrections are formed and then kept or not: no branches, so that the
    loop over a row vectorises."""
    dxm = (p - pxm) * ihx
    dxp = (pxp - p) * ihx
    dym = (p - pym) * ihy
    dyp = (pyp - p) * ihy
    if second:
        cx = pxp - 2.0 * p + pxm
        cxm = p - 2.0 * pxm + pxmm
        cxp = pxpp - 2.0 * pxp + p
        cy = pyp - 2.0 * p + pym
        cym = p - 2.0 * pym + pymm
        cyp = pypp - 2.0 * pyp + p
        dxm_2 = dxm + 0.5 * ihx * _minmod(cxm, cx)
        dxp_2 = dxp - 0.5 * ihx * _minmod(cx, cxp)
        dym_2 = dym + 0.5 * ihy * _minmod(cym, cy)
        dyp_2 = dyp - 0.5 * ihy * _minmod(cy, cyp)
        dxm = dxm_2 if free_x else dxm
        dxp = dxp_2 if free_x else dxp
        dym = dym_2 if free_y else dym
        dyp = dyp_2 if free_y else dyp
    a = max(dxm, 0.0)
    b = min(dxp, 0.0)
    c = max(dym, 0.0)
    d = min(dyp, 0.0)
    norm = math.sqrt(a * a + b * b + c * c + d * d)
    adv = (max(u, 0.0) * dxm + min(u, 0.0) * dxp
           + max(v, 0.0) * dym + min(v, 0.0) * dyp)
    return p - dt * (speed * norm + adv)


@numba.njit(cache=True)
def _interior(r0: np.ndarray, rm: np.ndarray, rp: np.ndarray, rmm: np.ndarray,
              rpp: np.ndarray, b0: np.ndarray, bm: np.ndarray, bp: np.ndarray,
              bmm: np.ndarray, bpp: np.ndarray, u0: np.ndarray, u1: np.ndarray,
              v0: np.ndarray, v1: np.ndarray, out: np.ndarray, f: float, g: float, dt: float,
              speed: float, ihx: float, ihy: float, second: bool) -> None:
    """:func:`_update` along one row, at the nodes two or more from its ends.

    r0 and b0 are the row's phi and blocked flags, rm / rp / rmm / rpp (bm ...) those of the
    rows one and two below and above, u0 ... the currents at the bracketing snapshots. The
    indices are unsigned (no negative-index wraparound code) and ``second`` is a constant
    of each call site: the loop vectorises.
    """
    one = np.uint64(1)
    two = np.uint64(2)
    for k in range(np.uint64(max(r0.size - 4, 0))):
        i = k + two
        free_x = not (b0[k] | b0[k + one] | b0[i] | b0[i + one] | b0[i + two])
        free_y = not (bmm[i] | bm[i] | b0[i] | bp[i] | bpp[i])
        out[i] = _update(r0[i], r0[k + one], r0[i + one], rm[i], rp[i], r0[k], r0[i + two],
                         rmm[i], rpp[i], free_x, free_y, g * u0[i] + f * u1[i],
                         g * v0[i] + f * v1[i], dt, speed, ihx, ihy, second)


@numba.njit(cache=True)
def _stage(phi: np.ndarray,
           out: np.ndarray, blocked: np.ndarray, cu0: np.ndarray, cv0: np.ndarray,
           cu1: np.ndarray, cv1: np.ndarray, f: float, dt: float, speed: float, ihx: float,
           ihy: float, second: bool) -> None:
    """out = phi - dt H(phi), H = V |grad phi| + c . grad phi, c = (1 - f) c0 + f c1.

    One-sided differences D-, D+ per axis: first order, or second-order ENO (Osher and Shu
    1991: the smaller of the two second differences corrects each); |grad phi| by Osher and
    Sethian's upwind rule for an outward-moving front, c . grad phi upwind in the sign of
    each current component. Indices are held at the edges (walls). Next to a blocked node
    (keep-out disc, land) an axis keeps its first-order differences: phi jumps there, and
    the second differences across the jump would let the front run past the disc.

    The nodes two or more from a row's ends take a loop without the edge rule, which
    vectorises; the four at the ends the same update with their indices held.
    """
    ny, nx = phi.shape
    g = 1.0 - f
    for j in range(ny):
        jm = j - 1 if j > 0 else 0
        jp = j + 1 if j < ny - 1 else ny - 1
        jmm = jm - 1 if jm > 0 else 0
        jpp = jp + 1 if jp < ny - 1 else ny - 1
        r0 = phi[j]
        rm = phi[jm]
        rp = phi[jp]
        rmm = phi[jmm]
        rpp = phi[jpp]
        b0 = blocked[j]
        bm = blocked[jm]
        bp = blocked[jp]
        bmm = blocked[jmm]
        bpp = blocked[jpp]
        u0 = cu0[j]
        u1 = cu1[j]
        v0 = cv0[j]
        v1 = cv1[j]
        o = out[j]
        if second:
            _interior(r0, rm, rp, rmm, rpp, b0, bm, bp, bmm, bpp, u0, u1, v0, v1, o, f, g, dt,
                      speed, ihx, ihy, True)
        else:
            _interior(r0, rm, rp, rmm, rpp, b0, bm, bp, bmm, bpp, u0, u1, v0, v1, o, f, g, dt,
                      speed, ihx, ihy, False)
        for e in range(4):
            i = e if e < 2 else nx - 4 + e
            if e >= 2 and i < 2:
                continue           # three nodes a row: node 1 is done already
            im = i - 1 if i > 0 else 0
            ip = i + 1 if i < nx - 1 else nx - 1
            imm = im - 1 if im > 0 else 0
            ipp = ip + 1 if ip < nx - 1 else nx - 1
            free_x = not (blocked[j, imm] | blocked[j, im] | blocked[j, i] | blocked[j, ip]
                          | blocked[j, ipp])
            free_y = not (blocked[jmm, i] | blocked[jm, i] | blocked[j, i] | blocked[jp, i]
                          | blocked[jpp, i])
            out[j, i] = _update(phi[j, i], phi[j, im], phi[j, ip], phi[jm, i], phi[jp, i],
                                phi[j, imm], phi[j, ipp], phi[jmm, i], phi[jpp, i], free_x,
                                free_y, g * cu0[j, i] + f * cu1[j, i],
                                g * cv0[j, i] + f * cv1[j, i], dt, speed, ihx, ihy, second)


@numba.njit(cache=True)
def _constrain(phi: np.ndarray, live: np.ndarray, walls: np.ndarray, blocked: np.ndarray,
               xs: np.ndarray, ys: np.ndarray, t: float, speed: float, obstacles: tuple,
               margin: float, wall_phi: float) -> None:
    """phi at time t: V (T - t) behind the front, then the keep-out discs and the walls;
    ``blocked`` marks the nodes in a disc or a wall at t."""
    ny, nx = phi.shape
    for j in range(ny):
        for i in range(nx):
            blocked[j, i] = walls[j, i]
            if live[j, i] < np.inf:
                phi[j, i] = speed * (live[j, i] - t)
    _keep_out(phi, xs, ys, t, obstacles, margin, blocked)
    for j in range(ny):
        for i in range(nx):
            if walls[j, i] and phi[j, i] < wall_phi:
                phi[j, i] = wall_phi


@numba.njit(cache=True)
def _march(xs: np.ndarray,  # noqa: C901 (a numba kernel: the time loop)
           ys: np.ndarray, sx: float, sy: float, gx: float, gy: float, t0: float,
           speed: float, top_current: float, field: tuple, obstacles: tuple, terrain: tuple,
           use_terrain: bool, clearance: float, margin: float, cfl: float, t_limit: float,
           second: bool, arrival: np.ndarray) -> tuple[float, int, float]:
    """March the front from the start until it has passed the goal (module docstring).

    Fills ``arrival`` (ny, nx) and returns (T(goal) or inf, steps, dt).
    """
    nx = xs.size
    ny = ys.size
    hx = xs[1] - xs[0]
    hy = ys[1] - ys[0]
    ihx = 1.0 / hx
    ihy = 1.0 / hy
    dt = cfl / ((speed + top_current) * (ihx + ihy))
    walls = _blocked_nodes(xs, ys, terrain, use_terrain, clearance)
    wall_phi = max(hx, hy)
    # The snapshots that bracket the current time.
    ts = field[8]
    nt = ts.size
    cu0 = np.empty((ny, nx))
    cv0 = np.empty((ny, nx))
    cu1 = np.empty((ny, nx))
    cv1 = np.empty((ny, nx))
    # The start: the disc reached in tau0 in the start's current (exact in a uniform one).
    r0 = START_CELLS * max(hx, hy)
    tau0 = r0 / speed
    scu, scv, _scw = sample_current(field, sx, sy, 0.0, t0)
    cx0 = sx + scu * tau0
    cy0 = sy + scv * tau0
    phi = np.empty((ny, nx))
    new = np.empty((ny, nx))
    mid = np.empty((ny, nx))
    blocked = walls.copy()      # in a keep-out disc or a wall at the current time
    blocked_mid = walls.copy()
    live = np.empty((ny, nx))   # the crossing time behind the front, inf where not reached now
    t = t0 + tau0
    for j in range(ny):
        for i in range(nx):
            # phi0 = V (tau(x) - tau0) with tau the arrival time in the start's (uniform)
            # current: its level sets are fronts, phi ~ V (T - t) ahead of the front as behind.
            tau = _uniform_time(xs[i] - sx, ys[j] - sy, scu, scv, speed)
            d = math.sqrt((xs[i] - cx0) ** 2 + (ys[j] - cy0) ** 2) - speed * tau0
            if tau < np.inf:
                d = speed * (tau - tau0)
            phi[j, i] = d
            arrival[j, i] = np.inf
            if d <= 0.0:
                arrival[j, i] = t0 + tau
    _keep_out(phi, xs, ys, t, obstacles, margin, blocked)
    for j in range(ny):
        for i in range(nx):
            if walls[j, i]:
                phi[j, i] = max(phi[j, i], wall_phi)
            if phi[j, i] > 0.0:
                arrival[j, i] = np.inf
            live[j, i] = arrival[j, i]
    k = 0           # bracket index: ts[k] <= t < ts[k + 1]
    while k + 1 < nt and ts[k + 1] <= t:
        k += 1
    _snapshot(field, xs, ys, ts[k], cu0, cv0)
    if k + 1 < nt:
        _snapshot(field, xs, ys, ts[k + 1], cu1, cv1)
    else:
        cu1[:] = cu0
        cv1[:] = cv0
    goal_time = np.inf
    # The goal's cell, for the stopping rule: its nodes and a ring around them.
    gi = min(max(int((gx - xs[0]) * ihx), 0), nx - 2)
    gj = min(max(int((gy - ys[0]) * ihy), 0), ny - 2)
    phi_goal = _bilinear(phi, xs, ys, gx, gy)
    if phi_goal <= 0.0:
        goal_time = t0 + _uniform_time(gx - sx, gy - sy, scu, scv, speed)
    steps = 0
    while t < t_limit:
        while k + 1 < nt and ts[k + 1] <= t:
            k += 1
            for j in range(ny):
                for i in range(nx):
                    cu0[j, i] = cu1[j, i]
                    cv0[j, i] = cv1[j, i]
            if k + 1 < nt:
                _snapshot(field, xs, ys, ts[k + 1], cu1, cv1)
        f0 = 0.0
        f1 = 0.0
        if k + 1 < nt and t > ts[0]:
            f0 = (t - ts[k]) / (ts[k + 1] - ts[k])
            f1 = min((t + dt - ts[k]) / (ts[k + 1] - ts[k]), 1.0)
        t_next = t + dt
        if second:
            # Heun's method (second-order TVD Runge-Kutta): the average of phi and of two
            # Euler steps, the second from t + dt.
            _stage(phi, mid, blocked, cu0, cv0, cu1, cv1, f0, dt, speed, ihx, ihy, True)
            _constrain(mid, live, walls, blocked_mid, xs, ys, t_next, speed, obstacles, margin,
                       wall_phi)
            _stage(mid, new, blocked_mid, cu0, cv0, cu1, cv1, f1, dt, speed, ihx, ihy, True)
            for j in range(ny):
                for i in range(nx):
                    new[j, i] = 0.5 * (phi[j, i] + new[j, i])
        else:
            _stage(phi, new, blocked, cu0, cv0, cu1, cv1, f0, dt, speed, ihx, ihy, False)
        # Behind the front phi is V (T - t), an exact solution there (|grad phi| = V / F):
        # the interior keeps its slope instead of flattening out at the start's depth.
        _constrain(new, live, walls, blocked, xs, ys, t_next, speed, obstacles, margin,
                   wall_phi)
        for j in range(ny):
            for i in range(nx):
                q = new[j, i]
                if q > 0.0:
                    live[j, i] = np.inf      # ahead of the front, or covered by a keep-out disc
                elif live[j, i] == np.inf:
                    p = phi[j, i]
                    crossing = t + dt * p / (p - q) if p > 0.0 else t_next
                    live[j, i] = crossing
                    if arrival[j, i] == np.inf:
                        arrival[j, i] = crossing
        steps += 1
        if goal_time == np.inf:
            phi_goal_new = _bilinear(new, xs, ys, gx, gy)
            if phi_goal_new <= 0.0:
                if phi_goal > 0.0:
                    goal_time = t + dt * phi_goal / (phi_goal - phi_goal_new)
                else:
                    goal_time = t
            phi_goal = phi_goal_new
        phi, new = new, phi
        t = t_next
        if goal_time < np.inf:
            # Keep marching until the goal's cell and the ring around it have their times, so
            # that the backtracking has gradients there (or long enough that they never will).
            done = True
            for j in range(max(gj - 1, 0), min(gj + 2, ny - 1) + 1):
                for i in range(max(gi - 1, 0), min(gi + 2, nx - 1) + 1):
                    if arrival[j, i] == np.inf and not walls[j, i]:
                        done = False
            if done or t > goal_time + 8.0 * max(hx, hy) / speed:
                break
    return goal_time, steps, dt


@numba.njit(cache=True)
def _arrival_at(arrival: np.ndarray, xs: np.ndarray, ys: np.ndarray, x: float,
                y: float) -> float:
    """T at a point: bilinear over the cell's reached nodes, inf unless they carry at least
    half of the weight (a point mostly outside the reached region, or in a keep-out disc)."""
    hx = xs[1] - xs[0]
    hy = ys[1] - ys[0]
    fx = (x - xs[0]) / hx
    fy = (y - ys[0]) / hy
    if fx < 0.0 or fy < 0.0 or fx > xs.size - 1.0 or fy > ys.size - 1.0:
        return np.inf
    i = min(int(fx), xs.size - 2)
    j = min(int(fy), ys.size - 2)
    fx -= i
    fy -= j
    total = 0.0
    weight = 0.0
    for b in range(2):
        wy = fy if b else 1.0 - fy
        for a in range(2):
            w = wy * (fx if a else 1.0 - fx)
            t = arrival[j + b, i + a]
            if t < np.inf and w > 0.0:
                total += w * t
                weight += w
    return total / weight if weight >= 0.5 else np.inf


@numba.njit(cache=True, inline="always")
def _step_cost(arrival: np.ndarray, xs: np.ndarray, ys: np.ndarray, x: float, y: float,
               angle: float, radius: float, speed: float, field: tuple) -> float:
    """T(y) + time(y -> x) for y = x - radius (cos angle, sin angle): the cost's timing."""
    ex = math.cos(angle)
    ey = math.sin(angle)
    px = x - radius * ex
    py = y - radius * ey
    ty = _arrival_at(arrival, xs, ys, px, py)
    if ty == np.inf:
        return np.inf
    cu, cv, _cw = sample_current(field, x - 0.5 * radius * ex, y - 0.5 * radius * ey, 0.0, ty)
    gs = ground_speed(ex, ey, 0.0, cu, cv, 0.0, speed)
    if not gs > 0.0:
        return np.inf
    return ty + radius / gs


@numba.njit(cache=True)
def _backtrack(xs: np.ndarray, ys: np.ndarray, arrival: np.ndarray, sx: float, sy: float,
               gx: float, gy: float, t_goal: float, stop_radius: float, speed: float,
               field: tuple, radius: float, directions: int, max_steps: int) -> np.ndarray:
    """Walk back from the goal: each step goes to the point y, a radius back, that minimises
    T(y) + time(y -> x) (the dynamic-programming principle on the arrival-time field)."""
    out = np.empty((max_steps + 2, 2))
    out[0, 0] = gx
    out[0, 1] = gy
    x = gx
    y = gy
    t = t_goal
    n = 1
    golden = 0.5 * (math.sqrt(5.0) - 1.0)
    width = 2.0 * math.pi / directions
    for _ in range(max_steps):
        if (x - sx) ** 2 + (y - sy) ** 2 <= (stop_radius + radius) ** 2:
            break
        best = np.inf
        best_angle = 0.0
        for k in range(directions):
            angle = k * width
            cost = _step_cost(arrival, xs, ys, x, y, angle, radius, speed, field)
            if cost < best:
                best = cost
                best_angle = angle
        if best == np.inf:
            break
        # Golden-section refinement of the heading between the neighbouring directions.
        lo = best_angle - width
        hi = best_angle + width
        a = hi - golden * (hi - lo)
        b = lo + golden * (hi - lo)
        fa = _step_cost(arrival, xs, ys, x, y, a, radius, speed, field)
        fb = _step_cost(arrival, xs, ys, x, y, b, radius, speed, field)
        for _k in range(24):
            if fa < fb:
                hi = b
                b = a
                fb = fa
                a = hi - golden * (hi - lo)
                fa = _step_cost(arrival, xs, ys, x, y, a, radius, speed, field)
            else:
                lo = a
                a = b
                fa = fb
                b = lo + golden * (hi - lo)
                fb = _step_cost(arrival, xs, ys, x, y, b, radius, speed, field)
        angle = a if fa < fb else b
        if min(fa, fb) > best:
            angle = best_angle
        px = x - radius * math.cos(angle)
        py = y - radius * math.sin(angle)
        tp = _arrival_at(arrival, xs, ys, px, py)
        if not tp < t:
            break           # no progress: the field gives no earlier point
        x = px
        y = py
        t = tp
        out[n, 0] = x
        out[n, 1] = y
        n += 1
    out[n, 0] = sx
    out[n, 1] = sy
    n += 1
    return out[:n][::-1].copy()


# --------------------------------------------------------------------------- Python side

def arrival_field(world: World, start: np.ndarray, goal: np.ndarray, speed: float, t0: float,
                  spacing: float, cfl: float = 0.5, margin: float = 0.0,
                  horizon: float | None = None, order: int = 2) -> ArrivalField:
    """Solve for the arrival-time field from ``start`` on nodes about ``spacing`` apart.

    Parameters
    ----------
    world : World
        A 2D world.
    start, goal : numpy.ndarray
        (2,) the ends, m.
    speed : float
        The water speed V, m/s.
    t0 : float
        Departure time, s.
    spacing : float
        Node spacing, m.
    cfl : float
        The CFL number, in (0, 1].
    margin : float
        Metres added to every keep-out radius.
    order : int
        1: first-order upwind differences and forward Euler; 2: second-order ENO differences
        and Heun's method.
    horizon : float, optional
        Give up this long after t0 (default: ten still-water crossings of the area's
        half-perimeter).

    Returns
    -------
    ArrivalField
        The field; ``goal_time`` is inf when the goal was not reached within the horizon.
    """
    if world.dims != 2:
        raise ValueError(f"the level-set solver plans in 2D worlds only; this world is "
                         f"{world.dims}D")
    if not 0.0 < cfl <= 1.0:
        raise ValueError(f"cfl must be in (0, 1], got {cfl}")
    if order not in (1, 2):
        raise ValueError(f"order must be 1 or 2, got {order}")
    xs, ys = node_axes(world, spacing)
    assert world.lower is not None and world.upper is not None   # set by World
    if horizon is None:
        horizon = 10.0 * float(np.sum(world.upper - world.lower)) / speed
    arrival = np.empty((ys.size, xs.size))
    terrain = world.terrain.kernel_args() if world.terrain is not None else NO_TERRAIN
    goal_time, steps, dt = _march(
        xs, ys, float(start[0]), float(start[1]), float(goal[0]), float(goal[1]), float(t0),
        float(speed), float(world.currents.max_speed()), world.currents.kernel_args(),
        world.obstacles.kernel_args(), terrain, world.terrain is not None,
        float(world.terrain_clearance), float(margin), float(cfl), float(t0 + horizon),
        order == 2, arrival)
    return ArrivalField(xs, ys, arrival, float(goal_time), float(t0),
                        START_CELLS * float(max(xs[1] - xs[0], ys[1] - ys[0])), int(steps),
                        float(dt))


def backtrack(solution: ArrivalField, world: World, start: np.ndarray, goal: np.ndarray,
              speed: float, directions: int = 96) -> np.ndarray:
    """The optimal route, walked back from the goal over the arrival-time field.

    Each step of one cell goes back to the point y that minimises T(y) + time(y -> x), the
    segment timed as the common cost times it (ground speed in the current at its midpoint
    when the vehicle sets out): the discrete form of following the characteristic
    dx/dt = V grad T / |grad T| + c(x, t) backward, and robust next to keep-out discs, where
    the gradient of T is one-sided.

    Parameters
    ----------
    solution : ArrivalField
        A solve that reached the goal.
    world : World
        The world it was solved in.
    start, goal : numpy.ndarray
        (2,) the ends, m.
    speed : float
        The water speed V, m/s.
    directions : int
        Headings tried per step before the golden-section refinement.

    Returns
    -------
    numpy.ndarray
        (n, 2) points from the start to the goal; the walk ends within a cell of the starting
        disc and is joined to the start by a straight piece.
    """
    if not solution.reached:
        raise ValueError("the front never reached the goal")
    hx, hy = solution.spacing
    radius = min(hx, hy)
    max_steps = int(min(20 * (solution.x.size + solution.y.size), 2_000_000))
    return _backtrack(solution.x, solution.y, solution.arrival, float(start[0]), float(start[1]),
                      float(goal[0]), float(goal[1]), solution.goal_time, solution.start_radius,
                      float(speed), world.currents.kernel_args(), radius, int(directions),
                      max_steps)
