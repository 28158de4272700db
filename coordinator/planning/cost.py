"""Travel time along discretised paths, (2-16), with the feasibility constraints of (2-1).

T = sum_i |p_{i+1} - p_i| / |V_a(i)| where V_a is the ground speed of
:func:`sim_ocean.model.kinematics.ground_speed` in the current sampled at the segment's
midpoint at the time the vehicle starts the segment (the field may vary in time).

A path is infeasible where a sample point, at the time the vehicle reaches it, lies outside the
operating area, on land or below the seabed (plus clearance), or inside an obstacle's keep-out
radius k sigma(t) (k = ``keep_out_sigmas``, default 2); and where a segment cannot be followed
(no headway: the cross current exceeds the water speed or the along-track current pushes back
harder than the vehicle can make way).
The *violation* of a path is the length (m) of its offending segments; a no-headway segment is
timed at still-water speed so that times stay defined.

Infeasible paths are penalised so that the optimiser still ranks them (:func:`fitness`):
F = T + PENALTY * (l / V) * (1 + violation / l), with l the straight start-goal distance. The
offset of ten still-water crossings puts every infeasible path behind any sensible feasible
one, and the violation term ranks infeasible paths by how much of them is wrong.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from coordinator.planning.bspline import SubdivisionBand
from sim_ocean.model.grid import (interpolate_static_2d, is_static_2d, locate_cell,
                                  sample_current)
from sim_ocean.model.kinematics import segment_time
from sim_ocean.model.terrain import terrain_height
from sim_ocean.model.world import NO_TERRAIN, World

PENALTY = 10.0
_FAST = {"nsz", "arcp", "contract", "afn", "reassoc"}


@dataclass(frozen=True, eq=False)
class PathCosts:
    """Per-path travel time (2-16) and violation; feasible where the violation is 0.

    Attributes
    ----------
    time : numpy.ndarray
        (P,) travel time T (s).
    violation : numpy.ndarray
        (P,) length (m) of the path's offending segments.
    abandoned : numpy.ndarray or None
        (P,) bool: the path was dropped part-way because it could not beat its bound; its
        time and violation are then only what had accrued.
    clock : numpy.ndarray or None
        (P, N) time since departure at every sample, when recorded.
    """

    time: np.ndarray
    violation: np.ndarray
    abandoned: np.ndarray | None = None
    clock: np.ndarray | None = None   # (P, N) time since t0 at every sample, when recorded

    @property
    def feasible(self) -> np.ndarray:
        """(P,) bool: no violation and not abandoned."""
        ok = self.violation <= 0.0
        return ok if self.abandoned is None else ok & ~self.abandoned


ABANDON_CHECK = 32
#: The kernel's loops run over a multiple of this many lanes (paths), padded with copies, so
#: that the vectorised loop bodies never leave a scalar remainder.
LANES = 8
#: Relative margin of the keep-out test's skipping rule (metres per metre of radius and
#: distance): far above the rounding of the distances, far below any path's step.
SKIP_MARGIN = 1e-6


@numba.njit(cache=True, fastmath=_FAST, error_model="numpy")
def _evaluate_chunk(chunk: np.ndarray,  # noqa: C901 (a numba kernel: one pass per sample)
                    first: np.ndarray, weights: np.ndarray,
                    speeds: np.ndarray, bound: np.ndarray, penalty_base: np.ndarray,
                    penalty_per_m: np.ndarray, goal: np.ndarray, top_speed: np.ndarray,
                    t0: np.ndarray, field: tuple, obstacles: tuple,
                    terrain: tuple, use_terrain: bool, lower: np.ndarray, upper: np.ndarray,
                    clearance: float, out_time: np.ndarray, out_violation: np.ndarray,
                    out_abandoned: np.ndarray, record: bool, out_clock: np.ndarray) -> None:
    """Travel time (2-16) and violation of the C paths of one chunk.

    ``t0[c]`` is path c's departure time. With ``record``, ``out_clock[i, c]`` receives the
    time since its departure at which path c reaches sample i (for constraints between
    vehicles at equal times).

    ``chunk`` is (n, d, C): polygon point k, axis a, path c. Path sample i is
    sum_b weights[i, b] * chunk[first[i] + b] (the banded subdivision matrix; the identity band
    when ``chunk`` already holds the samples). The loops run over the paths innermost, so that
    the arithmetic vectorises; only the field lookups are gathers. They run over a multiple of
    LANES paths (the chunk is padded with copies of its last path, and after abandoning the
    tail holds stale but finite paths): no scalar remainder loops.

    Segment times by :func:`~sim_ocean.model.kinematics.segment_time` (one square root, one
    division); the segment's length itself, another square root, is taken only where it is
    needed: for a segment with a violation.

    Static keep-out discs: after a test of disc k, no path can reach it before the paths have
    moved, all together, by the smallest clearance found (less a margin for rounding); the
    disc is not tested again until the largest step per sample, summed, has used it up. The
    verdicts are those of testing every sample.

    Early abandoning: every ABANDON_CHECK samples, a path whose fitness lower bound has
    reached ``bound[c]`` is dropped from the active set (``out_abandoned[c]``): its fitness can
    only be >= the bound. The lower bound is the time so far, plus the straight distance still
    to go at ``top_speed[c]`` (water speed + the field's peak current: no path is faster), plus
    the penalty of the violation so far.
    """
    n_samples = first.size
    n_poly = chunk.shape[0]
    dims = chunk.shape[1]
    n_paths = chunk.shape[2]
    lanes = (n_paths + LANES - 1) // LANES * LANES   # loop extent: a multiple of LANES
    band = weights.shape[1]
    is3d = dims == 3
    static_2d = is_static_2d(field)
    position, velocity, radius, growth, t_obs = obstacles   # keep-out radius k sigma, k d_U
    n_obs = radius.size
    moving_obstacle = np.empty(n_obs, dtype=np.bool_)
    for k in range(n_obs):
        moving_obstacle[k] = (velocity[k, 0] != 0.0) | (velocity[k, 1] != 0.0) | (
            velocity[k, 2] != 0.0) | (growth[k] != 0.0)
    n_static = n_obs - moving_obstacle.sum()
    # Per-lane copies, padded with the last path.
    pts = np.empty((n_poly, dims, lanes))
    for k in range(n_poly):
        for a in range(dims):
            for c in range(lanes):
                pts[k, a, c] = chunk[k, a, min(c, n_paths - 1)]
    orig = np.arange(lanes)
    speed = np.empty(lanes)
    limit = np.empty(lanes)
    base = np.empty(lanes)
    per_m = np.empty(lanes)
    fast = np.empty(lanes)
    start = np.empty(lanes)
    for c in range(lanes):
        p = min(c, n_paths - 1)
        speed[c] = speeds[p]
        limit[c] = bound[p]
        base[c] = penalty_base[p]
        per_m[c] = penalty_per_m[p]
        fast[c] = 1.0 / top_speed[p]
        start[c] = t0[p]
    gx = goal[0]
    gy = goal[1]
    gz = goal[2] if is3d else 0.0
    x0 = np.zeros(lanes)
    y0 = np.zeros(lanes)
    z0 = np.zeros(lanes)
    x1 = np.empty(lanes)
    y1 = np.empty(lanes)
    z1 = np.zeros(lanes)
    cu = np.empty(lanes)
    cv = np.empty(lanes)
    cw = np.zeros(lanes)
    seg2 = np.empty(lanes)           # squared segment lengths
    dist2 = np.empty(lanes)          # squared distances to a keep-out disc's centre
    # Both are >= 0, where the bits of a float64 order as the int64 they read as: their max
    # and min are integer reductions, which vectorise (float ones do not, without nnan).
    seg2_bits = seg2.view(np.int64)
    dist2_bits = dist2.view(np.int64)
    scratch = np.zeros(2)
    scratch_bits = scratch.view(np.int64)
    slack = np.zeros(n_obs)          # metres the paths may move before disc k is tested
    stuck = np.zeros(lanes, dtype=np.bool_)
    # Cell indices, unsigned (they are >= 0): the lookups need no negative-index wraparound.
    cell_x = np.empty(lanes, dtype=np.uint64)
    cell_y = np.empty(lanes, dtype=np.uint64)
    fx = np.empty(lanes)
    fy = np.empty(lanes)
    bad = np.zeros(lanes, dtype=np.bool_)
    t = start.copy()
    violation = np.zeros(lanes)
    active = n_paths
    for b in range(band):
        wgt = weights[0, b]
        f = first[0] + b
        for c in range(lanes):
            x0[c] += wgt * pts[f, 0, c]
            y0[c] += wgt * pts[f, 1, c]
            if is3d:
                z0[c] += wgt * pts[f, 2, c]
    for i in range(1, n_samples):
        # Pass 1: the next sample of every path.
        # The cubic B-spline's band of 4 (the default order) written out: one pass, no
        # read-modify-write of x1 per band entry.
        f = first[i]
        if band == 4:
            w0 = weights[i, 0]
            w1 = weights[i, 1]
            w2 = weights[i, 2]
            w3 = weights[i, 3]
            for c in range(lanes):
                x1[c] = (w0 * pts[f, 0, c] + w1 * pts[f + 1, 0, c] + w2 * pts[f + 2, 0, c]
                         + w3 * pts[f + 3, 0, c])
                y1[c] = (w0 * pts[f, 1, c] + w1 * pts[f + 1, 1, c] + w2 * pts[f + 2, 1, c]
                         + w3 * pts[f + 3, 1, c])
            if is3d:
                for c in range(lanes):
                    z1[c] = (w0 * pts[f, 2, c] + w1 * pts[f + 1, 2, c] + w2 * pts[f + 2, 2, c]
                             + w3 * pts[f + 3, 2, c])
        else:
            for c in range(lanes):
                x1[c] = 0.0
                y1[c] = 0.0
                z1[c] = 0.0
            for b in range(band):
                wgt = weights[i, b]
                for c in range(lanes):
                    x1[c] += wgt * pts[f + b, 0, c]
                    y1[c] += wgt * pts[f + b, 1, c]
                if is3d:
                    for c in range(lanes):
                        z1[c] += wgt * pts[f + b, 2, c]
        # Pass 2: the current at each segment's midpoint when the vehicle sets out on it.
        if static_2d:
            # Locating the cells vectorises; the lookups that follow are the only gathers.
            for c in range(lanes):
                cell_y[c], cell_x[c], fy[c], fx[c] = locate_cell(
                    field, 0.5 * (x0[c] + x1[c]), 0.5 * (y0[c] + y1[c]))
            for c in range(lanes):
                cu[c], cv[c] = interpolate_static_2d(field, cell_y[c], cell_x[c], fy[c], fx[c])
        else:
            for c in range(lanes):
                cu[c], cv[c], cw[c] = sample_current(field, 0.5 * (x0[c] + x1[c]),
                                                     0.5 * (y0[c] + y1[c]),
                                                     0.5 * (z0[c] + z1[c]), t[c])
        # Pass 3: ground speed and time (2-16); no headway is a violation timed at V.
        stuck_any = 0          # integers: their or-reductions vectorise
        for c in range(lanes):
            dx = x1[c] - x0[c]
            dy = y1[c] - y0[c]
            dz = z1[c] - z0[c]
            tau, moving = segment_time(dx, dy, dz, cu[c], cv[c], cw[c], speed[c])
            t[c] += tau
            seg2[c] = dx * dx + dy * dy + dz * dz
            stuck[c] = not moving
            stuck_any |= not moving
        if stuck_any:
            for c in range(lanes):
                if stuck[c]:
                    length = math.sqrt(seg2[c])
                    t[c] += length / speed[c]
                    violation[c] += length
        if record:
            for c in range(active):
                out_clock[i, orig[c]] = t[c] - start[c]
        # Pass 4: is the segment's end point allowed at the time the vehicle gets there?
        # This is sim_ocean.model.world.point_blocked, written out over many paths so that
        # it vectorises (a per-path call is 3-4x slower).
        bad_any = 0
        for c in range(lanes):
            out = (x1[c] < lower[0]) | (x1[c] > upper[0]) | (y1[c] < lower[1]) | (y1[c] > upper[1])
            if is3d:
                out = out | (z1[c] < lower[2]) | (z1[c] > upper[2])
            bad[c] = out
            bad_any |= out
        if use_terrain:
            for c in range(lanes):
                h = terrain_height(terrain, x1[c], y1[c])
                hit = (h > 0.0) | (z1[c] < h + clearance)
                bad[c] = bad[c] | hit
                bad_any |= hit
        if n_static:
            # Static keep-out regions: no time dependence, so the loop is lean; a disc every
            # path is still further from than its slack is not tested (docstring).
            top = 0
            for c in range(lanes):
                top = max(top, seg2_bits[c])
            scratch_bits[0] = top
            step = math.sqrt(scratch[0])    # the largest step of any path to this sample
            for k in range(n_obs):
                if moving_obstacle[k]:
                    continue
                slack[k] -= step
                if slack[k] > 0.0:
                    continue
                px = position[k, 0]
                py = position[k, 1]
                pz = position[k, 2]
                r = radius[k]
                r2 = r * r
                for c in range(lanes):
                    ox = px - x1[c]
                    oy = py - y1[c]
                    oz = pz - z1[c] if is3d else 0.0
                    d2 = ox * ox + oy * oy + oz * oz
                    hit = d2 < r2
                    bad[c] = bad[c] | hit
                    bad_any |= hit
                    dist2[c] = d2
                low = dist2_bits[0]
                for c in range(lanes):
                    low = min(low, dist2_bits[c])
                scratch_bits[1] = low
                near = math.sqrt(scratch[1])
                slack[k] = near - r - SKIP_MARGIN * (near + r + 1.0)
        for k in range(n_obs):
            if not moving_obstacle[k]:
                continue
            px = position[k, 0]
            py = position[k, 1]
            pz = position[k, 2]
            vx = velocity[k, 0]
            vy = velocity[k, 1]
            vz = velocity[k, 2]
            s0 = radius[k]
            ds = growth[k]
            for c in range(lanes):
                elapsed = t[c] - t_obs
                ox = px + elapsed * vx - x1[c]
                oy = py + elapsed * vy - y1[c]
                oz = pz + elapsed * vz - z1[c] if is3d else 0.0
                r = s0 + max(elapsed, 0.0) * ds
                hit = ox * ox + oy * oy + oz * oz < r * r
                bad[c] = bad[c] | hit
                bad_any |= hit
        if bad_any:
            for c in range(lanes):
                if bad[c]:
                    violation[c] += math.sqrt(seg2[c])
        for c in range(lanes):
            x0[c] = x1[c]
            y0[c] = y1[c]
            z0[c] = z1[c]
        # Early abandoning: drop paths that can no longer beat their bound.
        if i % ABANDON_CHECK == 0 and i < n_samples - 1:
            kept = 0
            for c in range(active):
                ex = gx - x0[c]
                ey = gy - y0[c]
                ez = gz - z0[c]
                lb = t[c] - start[c] + math.sqrt(ex * ex + ey * ey + ez * ez) * fast[c]
                if violation[c] > 0.0:
                    lb += base[c] + per_m[c] * violation[c]
                if lb >= limit[c]:
                    o = orig[c]
                    out_time[o] = t[c] - start[c]
                    out_violation[o] = violation[c]
                    out_abandoned[o] = True
                    continue
                if kept != c:
                    orig[kept] = orig[c]
                    x0[kept] = x0[c]
                    y0[kept] = y0[c]
                    z0[kept] = z0[c]
                    t[kept] = t[c]
                    start[kept] = start[c]
                    violation[kept] = violation[c]
                    speed[kept] = speed[c]
                    limit[kept] = limit[c]
                    base[kept] = base[c]
                    per_m[kept] = per_m[c]
                    fast[kept] = fast[c]
                    for k in range(n_poly):
                        for a in range(dims):
                            pts[k, a, kept] = pts[k, a, c]
                kept += 1
            active = kept
            lanes = (kept + LANES - 1) // LANES * LANES
            if active == 0:
                return
    for c in range(active):
        o = orig[c]
        out_time[o] = t[c] - start[c]
        out_violation[o] = violation[c]
        out_abandoned[o] = False


@numba.njit(parallel=True, cache=True)
def _evaluate(chunks: np.ndarray, first: np.ndarray, weights: np.ndarray, speeds: np.ndarray,
              bound: np.ndarray, penalty_base: np.ndarray, penalty_per_m: np.ndarray,
              goal: np.ndarray, top_speed: np.ndarray, t0: np.ndarray, field: tuple,
              obstacles: tuple, terrain: tuple, use_terrain: bool,
              lower: np.ndarray, upper: np.ndarray, clearance: float, out_time: np.ndarray,
              out_violation: np.ndarray, out_abandoned: np.ndarray, record: bool,
              out_clock: np.ndarray) -> None:
    for k in numba.prange(chunks.shape[0]):
        _evaluate_chunk(chunks[k], first, weights, speeds[k], bound[k], penalty_base[k],
                        penalty_per_m[k], goal, top_speed[k], t0[k], field, obstacles, terrain,
                        use_terrain, lower, upper, clearance, out_time[k], out_violation[k],
                        out_abandoned[k], record, out_clock[k])


CHUNK = 128
_IDENTITY_BANDS: dict[int, SubdivisionBand] = {}


def _identity_band(n: int) -> SubdivisionBand:
    band = _IDENTITY_BANDS.get(n)
    if band is None:
        weights = np.ones((n, 1))
        weights.setflags(write=False)    # read-only as every band's: one compiled signature
        band = SubdivisionBand(n, np.arange(n, dtype=np.int64), weights)
        _IDENTITY_BANDS.clear()
        _IDENTITY_BANDS[n] = band
    return band


def _per_path(values: np.ndarray | float, n: int) -> np.ndarray:
    return np.broadcast_to(np.asarray(values, dtype=float), (n,)).astype(float, copy=True)


def _run(polygons: np.ndarray, band: SubdivisionBand, speeds: np.ndarray | float, world: World,
         t0: float | np.ndarray, bound: Bound | None = None,
         record: bool = False, split: bool = False) -> PathCosts:
    n_paths, n_points, dims = polygons.shape
    if dims != world.dims:
        raise ValueError(f"{dims}D paths in a {world.dims}D world")
    if n_points != band.points:
        raise ValueError(f"paths have {n_points} points, the band expects {band.points}")
    v = _per_path(speeds, n_paths)
    if np.any(~(v > 0)):
        raise ValueError("water speeds must be positive")
    if bound is None:
        limit = np.full(n_paths, np.inf)
        base = np.zeros(n_paths)
        per_m = np.zeros(n_paths)
    else:
        limit = _per_path(bound.fitness, n_paths)
        scale = PENALTY * bound.length / v
        base = scale
        per_m = scale / max(bound.length, 1.0)
    top = v + world.currents.max_speed()
    goal = polygons[0, -1].copy()
    if bound is not None and not np.all(polygons[:, -1] == goal):
        raise ValueError("a bound needs paths that share their last point")
    # At most CHUNK paths a chunk, spread evenly so that little padding is computed. With
    # ``split`` a swarm of 64 or more is cut in two so both cores work on it: faster on an
    # idle machine (re-planning cycle 7-8 ms against 11-12 ms), much slower when the cores are
    # busy with other processes (85-124 ms against 17-25 ms at load 6).
    n_chunks = max(-(-n_paths // CHUNK), 2 if split and n_paths >= 64 else 1)
    size = -(-n_paths // n_chunks)
    pad = n_chunks * size - n_paths
    columns = [v, limit, base, per_m, top, _per_path(t0, n_paths)]
    if pad:
        polygons = np.concatenate([polygons, np.repeat(polygons[-1:], pad, axis=0)])
        columns = [np.concatenate([a, np.repeat(a[-1:], pad)]) for a in columns]
    v, limit, base, per_m, top, departs = (np.ascontiguousarray(a.reshape(n_chunks, size))
                                           for a in columns)
    # (paths, n, d) -> (chunks, n, d, paths-in-chunk): the kernel's layout.
    chunks = np.ascontiguousarray(
        polygons.reshape(n_chunks, size, n_points, dims).transpose(0, 2, 3, 1))
    time = np.empty((n_chunks, size))
    violation = np.empty((n_chunks, size))
    abandoned = np.zeros((n_chunks, size), dtype=np.bool_)
    clock = np.zeros((n_chunks, band.first.size, size) if record else (n_chunks, 1, 1))
    terrain = world.terrain.kernel_args() if world.terrain is not None else NO_TERRAIN
    assert world.lower is not None and world.upper is not None   # set by World
    shared = (world.currents.kernel_args(), world.obstacles.kernel_args(), terrain,
              world.terrain is not None, world.lower, world.upper, float(world.terrain_clearance))
    if n_chunks == 1:
        # One chunk (small swarms, single paths): run it on the calling thread. Dispatching to
        # the thread pool buys nothing then and costs milliseconds when the cores are busy.
        _evaluate_chunk(chunks[0], band.first, band.weights, v[0], limit[0], base[0], per_m[0],
                        goal, top[0], departs[0], *shared, time[0], violation[0], abandoned[0],
                        record, clock[0])
    else:
        _evaluate(chunks, band.first, band.weights, v, limit, base, per_m, goal, top, departs,
                  *shared, time, violation, abandoned, record, clock)
    samples = None
    if record:
        samples = clock.transpose(0, 2, 1).reshape(n_chunks * size, -1)[:n_paths]
    return PathCosts(time.reshape(-1)[:n_paths], violation.reshape(-1)[:n_paths],
                     abandoned.reshape(-1)[:n_paths], samples)


@dataclass(frozen=True, eq=False)
class Bound:
    """What each path must beat to matter: paths that provably cannot are abandoned early.

    Attributes
    ----------
    fitness : numpy.ndarray
        (P,) the fitness to beat (e.g. each particle's personal best).
    length : float
        The straight start-goal distance l of the penalty.
    """

    fitness: np.ndarray
    length: float


def evaluate_polygons(polygons: np.ndarray, band: SubdivisionBand, speeds: np.ndarray | float,
                      world: World, t0: float | np.ndarray = 0.0, bound: Bound | None = None,
                      record: bool = False, split: bool = False) -> PathCosts:
    """Travel time (2-16) and violation of the B-spline paths of control polygons.

    The planner's fast path: the same as :func:`evaluate_paths` on :func:`path_points`,
    without materialising the samples.

    Parameters
    ----------
    polygons : numpy.ndarray
        Control polygons (P, n, d), all ending at the same goal when ``bound`` is given.
    band : SubdivisionBand
        The subdivision matrix for n points.
    speeds : numpy.ndarray or float
        Water-referenced speed (m/s), one per path or one for all.
    world : World
        Currents, obstacles, terrain and operating area.
    t0 : float or numpy.ndarray
        Departure time (s), one for all or one per path.
    bound : Bound, optional
        Paths whose fitness provably reaches it are abandoned part-way (flagged in
        :attr:`PathCosts.abandoned`; their fitness is inf).
    record : bool
        Record the clock at every sample (:attr:`PathCosts.clock`).
    split : bool
        Cut a swarm of 64 paths or more in two, for both cores.

    Returns
    -------
    PathCosts
        Per path: time, violation, abandoned and (with ``record``) the clock.
    """
    return _run(np.asarray(polygons, dtype=float), band, speeds, world, t0, bound, record, split)


def evaluate_paths(paths: np.ndarray, speeds: np.ndarray | float, world: World,
                   t0: float = 0.0, record: bool = False) -> PathCosts:
    """Travel time (2-16) and violation of paths given as sample points.

    Parameters
    ----------
    paths : numpy.ndarray
        Sample points (P, N, d), N >= 2.
    speeds : numpy.ndarray or float
        Water-referenced speed (m/s), one per path or one for all.
    world : World
        Currents, obstacles, terrain and operating area.
    t0 : float
        Time (s) at which the vehicle leaves the first point.
    record : bool
        Record the clock at every sample (:attr:`PathCosts.clock`).

    Returns
    -------
    PathCosts
        Per path: time, violation and (with ``record``) the clock.
    """
    p = np.asarray(paths, dtype=float)
    if p.ndim != 3 or p.shape[1] < 2:
        raise ValueError(f"paths must be (P, N >= 2, d) points, got shape {p.shape}")
    return _run(p, _identity_band(p.shape[1]), speeds, world, t0, record=record)


def evaluate_points(points: np.ndarray, speed: float, world: World, t0: float = 0.0) -> PathCosts:
    """:func:`evaluate_paths` for one path.

    Parameters
    ----------
    points : numpy.ndarray
        The path's sample points (N, d).
    speed : float
        Water-referenced speed (m/s).
    world : World
        Currents, obstacles, terrain and operating area.
    t0 : float
        Departure time (s).

    Returns
    -------
    PathCosts
        Time and violation of the one path, as arrays of length 1.
    """
    return evaluate_paths(np.asarray(points, dtype=float)[None], speed, world, t0)


def fitness(costs: PathCosts, length: float | np.ndarray, speed: float | np.ndarray) -> np.ndarray:
    """The fitness to minimise: T (2-16) plus the infeasibility penalty.

    F = T + PENALTY (l / V) (1 + violation / l) for a path with violation, T otherwise; inf
    for an abandoned path (module docstring).

    Parameters
    ----------
    costs : PathCosts
        Times and violations of P paths.
    length : float or numpy.ndarray
        The straight start-goal distance l (m), one for all or one per path.
    speed : float or numpy.ndarray
        The water speed V (m/s), one for all or one per path.

    Returns
    -------
    numpy.ndarray
        (P,) fitness.
    """
    scale = PENALTY * np.asarray(length) / np.asarray(speed)
    penalty = np.where(costs.violation > 0.0,
                       scale * (1.0 + costs.violation / np.maximum(length, 1.0)), 0.0)
    f = costs.time + penalty
    return f if costs.abandoned is None else np.where(costs.abandoned, np.inf, f)


def polyline_length(points: np.ndarray) -> float:
    """The length of a polyline.

    Parameters
    ----------
    points : numpy.ndarray
        The path's points (N, d).

    Returns
    -------
    float
        The sum of its segment lengths (m).
    """
    return float(np.linalg.norm(np.diff(np.asarray(points, dtype=float), axis=0), axis=1).sum())


def energy(speed: float, travel_time: float, drag_constant: float = 1.0) -> float:
    """Propulsion energy at constant water speed, (5-9): E = V^3 K T.

    Parameters
    ----------
    speed : float
        The water speed V (m/s).
    travel_time : float
        The travel time T (s).
    drag_constant : float
        The vehicle's drag constant K (1 in the thesis).

    Returns
    -------
    float
        The energy V^3 K T.
    """
    return float(speed ** 3 * drag_constant * travel_time)
