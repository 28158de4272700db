"""Graph planners on a regular grid: the 32-heading search and the 8-connected baseline.

Both are time-dependent Dijkstra searches over a regular grid of nodes spanning the operating
area. An edge is a straight segment to one of the stencil's neighbours, timed exactly as the
common cost function (:mod:`coordinator.planning.cost`) times a path: split into equal pieces,
each at the ground speed of :func:`~sim_ocean.model.kinematics.ground_speed` in the current at
the piece's midpoint when the vehicle sets out on it, and unusable where a piece makes no
headway or ends outside the area, on land / below the seabed, or inside an obstacle's keep-out
disc at the time the vehicle gets there. Travel time along an edge is FIFO (leaving later
never arrives earlier), so Dijkstra on arrival time is exact for the graph.

:func:`grid32_plan` (algorithm ``grid32``; the ``reference`` planner until the level-set
solver of :mod:`coordinator.planning.reference` replaced it) has nodes at a
quarter of the current-field spacing and a 32-heading stencil (all offsets up to 3 cells with
coprime components). A straight track between the stencil headings is approximated by the two
neighbouring headings, which lengthens it by 1 / cos(gap / 2): at most ~0.5 % for directions
between 18.4 and 71.6 degrees off the grid axes, and at most ~1.3 % in the widest gap, between
an axis and the (3, 1) heading. :func:`grid8_plan` is the 8-connected search on the field's own
grid: the A*-like grid baseline of thesis (2-25) (up to ~8.2 % digitisation error).

The search is 2D only. The exact start is linked by straight edges to every node within
``stencil_radius`` cells (Chebyshev) of its nearest node, and every node within that box of the
goal's nearest node is linked to the exact goal; the returned path therefore begins exactly at
the start and ends exactly at the goal, and its ends are not held to the stencil headings.
"""

from __future__ import annotations

import math
from itertools import pairwise

import numba
import numpy as np

from coordinator.planning.path import PathPlan, PathProblem, finish_plan, infeasible_plan
from sim_ocean.model.grid import sample_current
from sim_ocean.model.kinematics import ground_speed
from sim_ocean.model.world import NO_TERRAIN, point_blocked

__all__ = ["astar_plan", "grid8_plan", "grid32_plan", "grid_search", "stencil"]


def stencil(radius: int) -> np.ndarray:
    """The search stencil: neighbour offsets with coprime components.

    Parameters
    ----------
    radius : int
        The largest offset, >= 1 (1, 2, 3: 8, 16, 32 headings).

    Returns
    -------
    numpy.ndarray
        (K, 2) int64 offsets (dx, dy) with max(|dx|, |dy|) <= radius and
        gcd(|dx|, |dy|) == 1, sorted by heading.
    """
    if radius < 1:
        raise ValueError(f"stencil_radius must be >= 1, got {radius}")
    offsets = [(dx, dy) for dx in range(-radius, radius + 1) for dy in range(-radius, radius + 1)
               if (dx or dy) and math.gcd(abs(dx), abs(dy)) == 1]
    offsets.sort(key=lambda o: math.atan2(o[1], o[0]))
    return np.array(offsets, dtype=np.int64)


# --------------------------------------------------------------------------- compiled search

@numba.njit(cache=True, inline="always")
def _edge_time(ax: float, ay: float, bx: float, by: float, t: float, pieces: int, speed: float,
               field: tuple, obstacles: tuple, terrain: tuple, use_terrain: bool,
               lower: np.ndarray, upper: np.ndarray, clearance: float) -> float:
    """Time to go a -> b leaving at t in ``pieces`` equal sub-segments; -1.0 when unusable.

    The sub-segment points are a + (k / pieces) (b - a), as :func:`_densify` makes them, so the
    common cost function re-evaluates the returned path to the same time.
    """
    if ax == bx and ay == by:
        blocked = point_blocked(bx, by, 0.0, t, False, obstacles, terrain, use_terrain, lower,
                                upper, clearance)
        return -1.0 if blocked else 0.0
    ex = bx - ax
    ey = by - ay
    x0 = ax
    y0 = ay
    t1 = t
    for k in range(1, pieces + 1):
        if k == pieces:
            x1 = bx
            y1 = by
        else:
            f = k / pieces
            x1 = ax + f * ex
            y1 = ay + f * ey
        dx = x1 - x0
        dy = y1 - y0
        length = math.sqrt(dx * dx + dy * dy)
        inv = 1.0 / max(length, 1e-300)
        cu, cv, cw = sample_current(field, 0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.0, t1)
        gs = ground_speed(dx * inv, dy * inv, 0.0, cu, cv, cw, speed)
        if not gs > 0.0:
            return -1.0
        t1 += length / gs
        if point_blocked(x1, y1, 0.0, t1, False, obstacles, terrain, use_terrain, lower, upper,
                         clearance):
            return -1.0
        x0 = x1
        y0 = y1
    return t1 - t


@numba.njit(cache=True, inline="always")
def _sift_up(heap: np.ndarray, pos: np.ndarray, key: np.ndarray, i: int) -> None:
    node = heap[i]
    k = key[node]
    while i > 0:
        parent = (i - 1) >> 1
        other = heap[parent]
        if key[other] <= k:
            break
        heap[i] = other
        pos[other] = i
        i = parent
    heap[i] = node
    pos[node] = i


@numba.njit(cache=True, inline="always")
def _sift_down(heap: np.ndarray, pos: np.ndarray, key: np.ndarray, size: int, i: int) -> None:
    node = heap[i]
    k = key[node]
    while True:
        child = 2 * i + 1
        if child >= size:
            break
        if child + 1 < size and key[heap[child + 1]] < key[heap[child]]:
            child += 1
        other = heap[child]
        if key[other] >= k:
            break
        heap[i] = other
        pos[other] = i
        i = child
    heap[i] = node
    pos[node] = i


@numba.njit(cache=True)
def trace_route(parent: np.ndarray, last: int) -> np.ndarray:
    """The route from the root to a node of a tree.

    Parameters
    ----------
    parent : numpy.ndarray
        (n,) int64 each node's parent; negative for the root.
    last : int
        The node the route ends at.

    Returns
    -------
    numpy.ndarray
        (k,) int64 node ids from the root to ``last``.
    """
    count = 0
    v = last
    while v >= 0:
        count += 1
        v = parent[v]
    route = np.empty(count, dtype=np.int64)
    v = last
    for m in range(count - 1, -1, -1):
        route[m] = v
        v = parent[v]
    return route


@numba.njit(cache=True)
def _dijkstra(xs: np.ndarray,  # noqa: C901 (a numba kernel: the search loop)
              ys: np.ndarray, offsets: np.ndarray, start: np.ndarray,
              goal: np.ndarray, box: int, t0: float, pieces: int, speed: float, field: tuple,
              obstacles: tuple, terrain: tuple, use_terrain: bool, lower: np.ndarray,
              upper: np.ndarray, clearance: float,
              inv_top_speed: float = 0.0) -> tuple[np.ndarray, float, int]:
    """Earliest arrival at the goal over the node grid xs x ys (node id = j * nx + i).

    With ``inv_top_speed`` = 1 / (V + c_max) > 0 this is A*: nodes are ordered by g + h with
    the admissible, consistent heuristic h = |goal - node| / (V + c_max) of (2-26); with 0 it
    is Dijkstra. Both return the same earliest arrival.

    The start (virtual, id -1) links to the nodes within ``box`` cells of its nearest node;
    those around the goal's nearest node link to the goal (virtual, id nx * ny). Returns the
    node ids start to goal (empty when the goal cannot be reached), the arrival time minus t0
    and the number of edges relaxed.
    """
    nx = xs.size
    ny = ys.size
    n = nx * ny
    goal_id = n
    g = np.full(n + 1, np.inf)
    f = np.full(n + 1, np.inf)  # heap key: g + h
    parent = np.full(n + 1, -2, dtype=np.int64)  # -2: unreached, -1: the start
    closed = np.zeros(n + 1, dtype=np.bool_)
    heap = np.empty(n + 1, dtype=np.int64)
    pos = np.full(n + 1, -1, dtype=np.int64)
    size = 0
    evaluations = 0
    sx, sy = start[0], start[1]
    gx, gy = goal[0], goal[1]
    dxn = (xs[nx - 1] - xs[0]) / (nx - 1)
    dyn = (ys[ny - 1] - ys[0]) / (ny - 1)
    si = min(max(int(round((sx - xs[0]) / dxn)), 0), nx - 1)
    sj = min(max(int(round((sy - ys[0]) / dyn)), 0), ny - 1)
    gi = min(max(int(round((gx - xs[0]) / dxn)), 0), nx - 1)
    gj = min(max(int(round((gy - ys[0]) / dyn)), 0), ny - 1)
    # Seed: the start's links.
    for j in range(max(sj - box, 0), min(sj + box, ny - 1) + 1):
        for i in range(max(si - box, 0), min(si + box, nx - 1) + 1):
            v = j * nx + i
            evaluations += 1
            dt = _edge_time(sx, sy, xs[i], ys[j], t0, pieces, speed, field, obstacles, terrain,
                            use_terrain, lower, upper, clearance)
            if dt < 0.0:
                continue
            g[v] = t0 + dt
            f[v] = g[v] + math.hypot(xs[i] - gx, ys[j] - gy) * inv_top_speed
            parent[v] = -1
            heap[size] = v
            pos[v] = size
            size += 1
            _sift_up(heap, pos, f, size - 1)
    while size > 0:
        u = heap[0]
        size -= 1
        pos[u] = -1
        if size > 0:
            heap[0] = heap[size]
            pos[heap[0]] = 0
            _sift_down(heap, pos, f, size, 0)
        closed[u] = True
        if u == goal_id:
            break
        ui = u % nx
        uj = u // nx
        tu = g[u]
        ax = xs[ui]
        ay = ys[uj]
        for k in range(offsets.shape[0] + 1):
            if k == offsets.shape[0]:
                # The goal link, from the nodes around the goal's nearest node.
                if abs(ui - gi) > box or abs(uj - gj) > box or closed[goal_id]:
                    continue
                v = goal_id
                bx = gx
                by = gy
            else:
                vi = ui + offsets[k, 0]
                vj = uj + offsets[k, 1]
                if vi < 0 or vi >= nx or vj < 0 or vj >= ny:
                    continue
                v = vj * nx + vi
                if closed[v]:
                    continue
                bx = xs[vi]
                by = ys[vj]
            evaluations += 1
            dt = _edge_time(ax, ay, bx, by, tu, pieces, speed, field, obstacles, terrain,
                            use_terrain, lower, upper, clearance)
            if dt < 0.0:
                continue
            tv = tu + dt
            if tv < g[v]:
                g[v] = tv
                f[v] = tv + math.hypot(bx - gx, by - gy) * inv_top_speed
                parent[v] = u
                if pos[v] < 0:
                    heap[size] = v
                    pos[v] = size
                    size += 1
                _sift_up(heap, pos, f, pos[v])
    if not closed[goal_id]:
        return np.empty(0, dtype=np.int64), np.inf, evaluations
    return trace_route(parent, goal_id), g[goal_id] - t0, evaluations


# --------------------------------------------------------------------------- Python side

def _node_axes(problem: PathProblem, refinement: int) -> tuple[np.ndarray, np.ndarray]:
    """Node coordinates: the area [lower, upper] at (field spacing) / refinement per axis.

    When the area is not a whole number of such steps the spacing shrinks slightly so that the
    nodes still span it exactly.
    """
    world = problem.world
    assert world.lower is not None and world.upper is not None   # set by World
    axes = []
    for a, step in enumerate(world.currents.spacing):
        lo, hi = float(world.lower[a]), float(world.upper[a])
        h = step / refinement
        count = max(int(math.ceil((hi - lo) / h - 1e-9)) + 1, 2)
        axes.append(np.linspace(lo, hi, count))
    return axes[0], axes[1]


def _densify(points: np.ndarray, pieces: int) -> np.ndarray:
    """Split every segment into ``pieces`` equal pieces (as :func:`_edge_time` does)."""
    out = [points[0]]
    for a, b in pairwise(points):
        if np.array_equal(a, b):
            continue
        e = b - a
        for k in range(1, pieces):
            out.append(a + (k / pieces) * e)
        out.append(b)
    return np.array(out)


def _search(problem: PathProblem, refinement: int, stencil_radius: int,
            edge_samples: int, heuristic: bool = False) -> tuple[np.ndarray | None, float, int]:
    """The densified path (None when there is none), its Dijkstra time and edges relaxed."""
    world = problem.world
    xs, ys = _node_axes(problem, refinement)
    terrain = world.terrain.kernel_args() if world.terrain is not None else NO_TERRAIN
    route, time, evaluations = _dijkstra(
        xs, ys, stencil(stencil_radius), np.ascontiguousarray(problem.start),
        np.ascontiguousarray(problem.goal), int(stencil_radius), float(problem.t0),
        int(edge_samples), float(problem.speed), world.currents.kernel_args(),
        world.obstacles.kernel_args(), terrain, world.terrain is not None,
        np.ascontiguousarray(world.lower), np.ascontiguousarray(world.upper),
        float(world.terrain_clearance),
        1.0 / (problem.speed + world.currents.max_speed()) if heuristic else 0.0)
    if route.size == 0:
        return None, float("inf"), int(evaluations)
    nodes = route[:-1]
    points = np.vstack([problem.start[None],
                        np.column_stack([xs[nodes % xs.size], ys[nodes // xs.size]]),
                        problem.goal[None]])
    return _densify(points, edge_samples), float(time), int(evaluations)


def grid_search(problem: PathProblem, refinement: int = 4, stencil_radius: int = 3,
                edge_samples: int = 4, heuristic: bool = False) -> PathPlan:
    """Time-dependent Dijkstra (A* with ``heuristic``) on a regular grid (module docstring).

    Parameters
    ----------
    problem : PathProblem
        The problem, in a 2D world.
    refinement : int
        Nodes are spaced at the current-field spacing / ``refinement``.
    stencil_radius : int
        Neighbours are the offsets of :func:`stencil` (radius 1, 2, 3: 8, 16, 32 headings).
    edge_samples : int
        Pieces each edge is timed in.
    heuristic : bool
        A* with the heuristic (2-26) instead of Dijkstra (same path, fewer edges relaxed).

    Returns
    -------
    PathPlan
        The path holds the pieces its edges were timed in, so that the common cost function
        re-evaluates it to the time the search found; ``evaluations`` is the number of edges
        relaxed. Infeasible when no route exists on the grid.
    """
    if problem.world.dims != 2:
        raise ValueError("grid_search plans in 2D worlds only; this world is "
                         f"{problem.world.dims}D")
    for name, value in (("refinement", refinement), ("stencil_radius", stencil_radius),
                        ("edge_samples", edge_samples)):
        if int(value) != value or value < 1:
            raise ValueError(f"{name} must be a positive integer, got {value}")
    why = problem.endpoint_problem()
    if why:
        return infeasible_plan(problem, why)
    path, _, evaluations = _search(problem, int(refinement), int(stencil_radius),
                                   int(edge_samples), heuristic)
    if path is None:
        return infeasible_plan(problem, "no path on the search grid: every route from the start "
                               "to the goal crosses obstacles, land, the operating-area edge or "
                               "currents the vehicle cannot stem")
    return finish_plan(problem, path, control_points=np.zeros((0, 2)), history=np.zeros(0),
                       iterations=0, evaluations=evaluations)


def grid32_plan(problem: PathProblem) -> PathPlan:
    """The 32-heading search: 4x refined grid, 32 headings, 4 pieces per edge.

    Parameters
    ----------
    problem : PathProblem
        The problem, in a 2D world.

    Returns
    -------
    PathPlan
        As :func:`grid_search`.
    """
    return grid_search(problem, refinement=4, stencil_radius=3, edge_samples=4)


def grid8_plan(problem: PathProblem) -> PathPlan:
    """The 8-connected baseline of thesis (2-25) on the current field's own grid (Dijkstra).

    Parameters
    ----------
    problem : PathProblem
        The problem, in a 2D world.

    Returns
    -------
    PathPlan
        As :func:`grid_search`.
    """
    return grid_search(problem, refinement=1, stencil_radius=1, edge_samples=4)


def astar_plan(problem: PathProblem) -> PathPlan:
    """A* of Algorithm 2.1: 8-connected on the field grid, time cost (2-25), heuristic (2-26).

    The heuristic is admissible and consistent, so the path is the 8-connected optimum (the
    same as :func:`grid8_plan`) found with fewer edge evaluations.

    Parameters
    ----------
    problem : PathProblem
        The problem, in a 2D world.

    Returns
    -------
    PathPlan
        As :func:`grid_search`.
    """
    return grid_search(problem, refinement=1, stencil_radius=1, edge_samples=4, heuristic=True)
