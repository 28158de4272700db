"""The time-optimal reference planner: a level-set solve, its optimal path, then a polish.

1. :func:`~coordinator.planning.levelset.arrival_field` solves the minimum-time-to-reach
   level-set equation from the start on a grid spanning the operating area (time-varying
   currents, keep-out discs as they are when the front arrives, land as walls).
2. :func:`~coordinator.planning.levelset.backtrack` follows the optimal heading (the front's
   normal) backward from the goal: the globally optimal route up to the grid's resolution,
   i.e. the right way round every obstacle and eddy.
3. A cubic B-spline is fitted to that route (least squares on its control points) and
   :func:`~coordinator.planning.polish.polish_polygon` minimises its travel time, the common
   cost every planner is scored by, keeping it out of the keep-out discs and off land.
4. For every keep-out disc the path passes within two radii of, the pass is moved to the
   disc's far side and polished again; the faster side is kept. The front's error next to a
   disc (first order there: about 0.3-0.7 % at the default spacing) can exceed the difference
   between the two ways round (0.14 % round the (40, 58) km disc of the Table 3.2 setting);
   the polish times both exactly.

The whole pipeline runs twice, independently: at grid spacing h with m control points and
N / 2 path samples, and at h / 2 with 2m control points and N samples. The faster of the two
feasible paths is the plan, and the difference between their times is the plan's error
estimate (:attr:`ReferenceResult.error_estimate`): a grid, a representation or a sampling too
coarse for the problem shows up as a change between the two solves.

2D only: a 3D (layered) world is refused; the level-set equation is the same in 3D, but the
front would have to be marched over nx ny nz nodes, which this planner does not do.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from coordinator.planning.bspline import path_points, subdivision_matrix
from coordinator.planning.cost import evaluate_paths
from coordinator.planning.levelset import ArrivalField, arrival_field, backtrack
from coordinator.planning.path import PathPlan, PathProblem, finish_plan, infeasible_plan
from coordinator.planning.polish import PolishResult, PolishSettings, polish_polygon
from sim_ocean.model.world import World

__all__ = ["ReferenceLevel", "ReferenceResult", "ReferenceSettings", "Sides", "far_side_route",
           "fit_and_polish", "fit_polygon", "other_sides", "reference_plan", "reference_solve"]


@dataclass(frozen=True)
class ReferenceSettings:
    """The reference's resolution.

    Attributes
    ----------
    spacing : float or None
        Grid spacing h of the first solve (m); None: the smallest of the current field's
        spacing, 1/128 of the operating area's longer side and half the smallest keep-out
        radius, coarsened if needed to at most ``max_nodes`` nodes.
    max_nodes : int
        Node budget of the first solve (the second has about 4x).
    control_spacing : float or None
        About how far apart the first solve's control points are along the route (m); None:
        the smallest of twice the field spacing, 1/16 of the area's longer side and the
        smallest keep-out radius.
    control_points : tuple of int
        Bounds on the first solve's control points (the second has twice as many).
    levels : int
        1 (one solve, no error estimate) or 2.
    polish : PolishSettings
        The polish's effort and the path's samples N (the first solve has N / 2).
    """

    spacing: float | None = None
    max_nodes: int = 120_000
    control_spacing: float | None = None
    control_points: tuple[int, int] = (8, 48)
    levels: int = 2
    polish: PolishSettings = field(default_factory=PolishSettings)


@dataclass(frozen=True, eq=False)
class ReferenceLevel:
    """One solve of the pipeline.

    Attributes
    ----------
    front : ArrivalField
        The level-set solution.
    route : numpy.ndarray or None
        The backtracked optimal route, None when the front never reached the goal.
    polished : PolishResult or None
        The polished B-spline.
    samples : int
        The path samples it was polished and timed at.
    detours : int
        Polished alternatives round the far side of a keep-out disc.
    spacing : float
        The grid spacing asked for (m; the nodes span the area at or just below it).
    """

    front: ArrivalField
    route: np.ndarray | None
    polished: PolishResult | None
    samples: int = 0
    detours: int = 0
    spacing: float = 0.0

    @property
    def front_time(self) -> float:
        """T(goal) - t0 of the level-set solve (s); inf when never reached."""
        return self.front.goal_time - self.front.t0

    @property
    def travel_time(self) -> float:
        """The polished path's travel time (s); inf when infeasible."""
        p = self.polished
        return p.travel_time if p is not None and p.feasible else math.inf


@dataclass(frozen=True, eq=False)
class ReferenceResult:
    """Both solves and the plan.

    Attributes
    ----------
    plan : PathPlan
        The faster feasible path (``error_estimate`` set).
    levels : tuple of ReferenceLevel
        The solves, coarse first.
    """

    plan: PathPlan
    levels: tuple[ReferenceLevel, ...]

    @property
    def error_estimate(self) -> float | None:
        """|T(h) - T(h/2)| of the two solves' polished paths (s), None unless both exist."""
        return self.plan.error_estimate


def default_spacing(problem: PathProblem, max_nodes: int) -> float:
    """The first solve's grid spacing (:class:`ReferenceSettings`)."""
    world = problem.world
    assert world.lower is not None and world.upper is not None   # set by World
    extent = world.upper[:2] - world.lower[:2]
    h = min(min(world.currents.spacing), float(extent.max()) / 128.0)
    radii = world.obstacles.keep_out_radius(problem.t0)
    if radii.size and radii.min() > 0:
        h = min(h, 0.5 * float(radii.min()))
    floor = math.sqrt(float(extent[0] * extent[1]) / max_nodes)
    return max(h, floor)


def _control_spacing(problem: PathProblem) -> float:
    world = problem.world
    assert world.lower is not None and world.upper is not None   # set by World
    extent = float((world.upper[:2] - world.lower[:2]).max())
    spacing = min(2.0 * min(world.currents.spacing), extent / 16.0)
    radii = world.obstacles.keep_out_radius(problem.t0)
    if radii.size and radii.min() > 0:
        spacing = min(spacing, float(radii.min()))
    return spacing


def fit_polygon(route: np.ndarray, control_points: int, order: int, samples: int) -> np.ndarray:
    """The control polygon whose B-spline is nearest (least squares) to a route.

    Parameters
    ----------
    route : numpy.ndarray
        (n, d) the route, start to goal.
    control_points : int
        m, between the ends.
    order, samples : int
        The B-spline order and samples.

    Returns
    -------
    numpy.ndarray
        (m + 2, d) the polygon, the route's ends first and last.
    """
    steps = np.linalg.norm(np.diff(route, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(steps)])
    u = np.linspace(0.0, s[-1], samples)
    target = np.column_stack([np.interp(u, s, route[:, a]) for a in range(route.shape[1])])
    matrix = subdivision_matrix(control_points + 2, order, samples)
    rhs = target - np.outer(matrix[:, 0], route[0]) - np.outer(matrix[:, -1], route[-1])
    inner, *_ = np.linalg.lstsq(matrix[:, 1:-1], rhs, rcond=None)
    return np.vstack([route[0], inner, route[-1]])


def far_side_route(path: np.ndarray, clock: np.ndarray, t0: float, world: World,
                   k: int) -> np.ndarray | None:
    """The path with its pass of obstacle k's keep-out disc moved to the other side.

    The samples within two keep-out radii of the disc (as it is when the vehicle is there)
    are replaced by an arc round the far side at 1.25 radii; None when the path does not pass
    that close, or starts or ends there.

    Parameters
    ----------
    path : numpy.ndarray
        (N, 2) the path's samples.
    clock : numpy.ndarray
        (N,) the time since ``t0`` at which the vehicle reaches each sample (the cost's
        ``record=True`` clock).
    t0 : float
        The departure time (s).
    world : World
        The world whose obstacle ``k`` is moved round.
    k : int
        The obstacle's index.

    Returns
    -------
    numpy.ndarray or None
        (n, 2) the route round the far side, or None.
    """
    obstacles = world.obstacles
    times = t0 + clock
    elapsed = times - obstacles.t0
    centres = obstacles.position[k, :2] + elapsed[:, None] * obstacles.velocity[k, :2]
    radii = obstacles.keep_out_sigmas * (obstacles.sigma[k]
                               + np.maximum(elapsed, 0.0) * obstacles.sigma_growth[k])
    rel = path - centres
    dist = np.linalg.norm(rel, axis=1)
    near = np.flatnonzero(dist < 2.0 * radii)
    if near.size == 0 or near[0] == 0 or near[-1] == len(path) - 1 or radii.max() <= 0:
        return None
    a, b = int(near[0]), int(near[-1])
    angles = np.unwrap(np.arctan2(rel[a:b + 1, 1], rel[a:b + 1, 0]))
    swept = angles[-1] - angles[0]
    other = swept - math.copysign(2.0 * math.pi, swept) if swept != 0 else 2.0 * math.pi
    n = max(int(abs(other) / (math.pi / 24)), 8)
    u = np.linspace(0.0, 1.0, n)
    mid = (a + b) // 2
    radius = np.maximum((1 - u) * dist[a] + u * dist[b], 1.25 * radii[mid])
    theta = angles[0] + u * other
    arc = centres[mid] + radius[:, None] * np.column_stack([np.cos(theta), np.sin(theta)])
    return np.vstack([path[:a], arc, path[b + 1:]])


def fit_and_polish(problem: PathProblem, route: np.ndarray, m: int,
                   polish: PolishSettings) -> PolishResult:
    """A B-spline of m control points fitted to ``route`` (:func:`fit_polygon`, inside the
    operating area), then polished (:func:`~coordinator.planning.polish.polish_polygon`).

    Parameters
    ----------
    problem : PathProblem
        The problem (2D).
    route : numpy.ndarray
        (n, 2) the route, start to goal.
    m : int
        Control points between the ends.
    polish : PolishSettings
        The polish's effort and samples.

    Returns
    -------
    PolishResult
        The polished polygon (the fitted one when no feasible polygon was seen).
    """
    polygon = fit_polygon(route, m, polish.order, polish.samples)
    assert problem.world.lower is not None and problem.world.upper is not None
    polygon[1:-1] = np.clip(polygon[1:-1], problem.world.lower, problem.world.upper)
    return polish_polygon(problem.world, polygon, problem.speed, problem.t0, polish)


@dataclass(frozen=True, eq=False)
class Sides:
    """What :func:`other_sides` found.

    Attributes
    ----------
    best : PolishResult
        The fastest feasible polished path (the given one when no detour beat it).
    tried : int
        Detours polished.
    iterations, evaluations : int
        Their L-BFGS iterations and paths evaluated.
    """

    best: PolishResult
    tried: int
    iterations: int
    evaluations: int


def other_sides(problem: PathProblem, best: PolishResult, m: int, polish: PolishSettings,
                passes: int = 1) -> Sides:
    """Try the far side of every keep-out disc the path passes close to; keep what is faster.

    The level-set front's first-order error next to a disc (about 0.3-0.7 % at practical
    spacings) can exceed the difference between going round either side; the polish times
    each side exactly.

    Parameters
    ----------
    problem : PathProblem
        The problem (2D).
    best : PolishResult
        The polished path to start from.
    m : int
        Control points of every detour's B-spline.
    polish : PolishSettings
        The detours' polish.
    passes : int
        Rounds over the discs; a round that improves nothing ends them (two discs whose
        sides must change together are found by a later round, once the first has changed).
        A disc is tried again only if the path has changed since its last try.

    Returns
    -------
    Sides
        The best result, how many detours were polished and what they cost.
    """
    world = problem.world
    tried = iterations = evaluations = 0
    version = 0                      # how many times the best has changed
    seen: dict[int, int] = {}        # disc -> the version its detour was last built from
    for _ in range(passes):
        improved = False
        for k in range(len(world.obstacles)):
            if seen.get(k) == version:
                continue             # tried from this very path already
            seen[k] = version
            path = path_points(best.polygon, polish.order, polish.samples)
            costs = evaluate_paths(path[None], problem.speed, world, problem.t0, record=True)
            assert costs.clock is not None
            route = far_side_route(path, costs.clock[0], problem.t0, world, k)
            if route is None:
                continue
            tried += 1
            candidate = fit_and_polish(problem, route, m, polish)
            iterations += candidate.iterations
            evaluations += candidate.evaluations
            if candidate.feasible and candidate.travel_time < best.travel_time:
                best, improved = candidate, True
                version += 1
                seen[k] = version    # its far side is the path it came from
        if not improved:
            break
    return Sides(best, tried, iterations, evaluations)


def _solve(problem: PathProblem, spacing: float, control_points: tuple[int, int],
           control_spacing: float, polish: PolishSettings) -> ReferenceLevel:
    """One solve: the front, its route, a quick polish of it and of the detours round every
    disc it passes close to, then the full polish of the fastest."""
    front = arrival_field(problem.world, problem.start, problem.goal, problem.speed,
                          problem.t0, spacing)
    if not front.reached:
        return ReferenceLevel(front, None, None, polish.samples, 0, spacing)
    route = backtrack(front, problem.world, problem.start, problem.goal, problem.speed)
    length = float(np.linalg.norm(np.diff(route, axis=0), axis=1).sum())
    m = int(np.clip(math.ceil(length / control_spacing), *control_points))
    detours = 0
    if len(problem.world.obstacles):
        quick = replace(polish, iterations=max(polish.iterations // 4, 20))
        first = fit_and_polish(problem, route, m, quick)
        best, detours = first, 0
        if first.feasible:
            sides = other_sides(problem, first, m, quick)
            best, detours = sides.best, sides.tried
        # Continue from the fastest side at the final penalty weight.
        finish = replace(polish, weights=polish.weights[-1:])
        polished = polish_polygon(problem.world, best.polygon, problem.speed, problem.t0,
                                  finish)
        if not polished.feasible or (best.feasible and best.travel_time < polished.travel_time):
            polished = best
    else:
        polished = fit_and_polish(problem, route, m, polish)
    return ReferenceLevel(front, route, polished, polish.samples, detours, spacing)


def reference_solve(problem: PathProblem,
                    settings: ReferenceSettings | None = None) -> ReferenceResult:
    """Plan the time-optimal path (module docstring) and keep every solve.

    Parameters
    ----------
    problem : PathProblem
        The problem, in a 2D world.
    settings : ReferenceSettings, optional
        The resolution.

    Returns
    -------
    ReferenceResult
        The plan and the solves.
    """
    settings = settings or ReferenceSettings()
    if problem.world.dims != 2:
        raise ValueError("the reference planner plans in 2D worlds only; this world is "
                         f"{problem.world.dims}D")
    if settings.levels not in (1, 2):
        raise ValueError(f"levels must be 1 or 2, got {settings.levels}")
    why = problem.endpoint_problem()
    if why:
        return ReferenceResult(infeasible_plan(problem, why), ())
    h = settings.spacing or default_spacing(problem, settings.max_nodes)
    spacing = settings.control_spacing or _control_spacing(problem)
    lo, hi = settings.control_points
    levels = []
    for level in range(settings.levels):
        k = 2 ** level
        coarse = 2 ** (settings.levels - 1 - level)
        polish = replace(settings.polish, samples=max(settings.polish.samples // coarse, 16))
        levels.append(_solve(problem, h / k, (lo * k, hi * k), spacing / k, polish))
    feasible = [lv for lv in levels if math.isfinite(lv.travel_time)]
    if not feasible:
        last = levels[-1]
        if last.route is None:
            reason = ("no path: the reachable front never reached the goal (obstacles, land, "
                      "the operating-area edge or currents the vehicle cannot stem)")
            return ReferenceResult(infeasible_plan(problem, reason), tuple(levels))
        # Report the route as it is: the cost names what it breaks.
        plan = finish_plan(problem, last.route, np.zeros((0, 2)), np.zeros(0), 0, 0)
        return ReferenceResult(plan, tuple(levels))
    best = min(feasible, key=lambda lv: lv.travel_time)
    assert best.polished is not None
    estimate = (abs(levels[0].travel_time - levels[1].travel_time) if len(feasible) == 2
                else None)
    path = path_points(best.polished.polygon, settings.polish.order, best.samples)
    history = np.concatenate([lv.polished.history for lv in levels if lv.polished is not None])
    iterations = sum(lv.polished.iterations for lv in levels if lv.polished is not None)
    evaluations = sum(lv.polished.evaluations for lv in levels if lv.polished is not None)
    plan = finish_plan(problem, path, best.polished.polygon[1:-1], history, iterations,
                       evaluations)
    return ReferenceResult(_with_estimate(plan, estimate), tuple(levels))


def _with_estimate(plan: PathPlan, estimate: float | None) -> PathPlan:
    return replace(plan, error_estimate=estimate)


def reference_plan(problem: PathProblem, settings: ReferenceSettings | None = None) -> PathPlan:
    """The time-optimal reference path (module docstring).

    Parameters
    ----------
    problem : PathProblem
        The problem, in a 2D world.
    settings : ReferenceSettings, optional
        The resolution.

    Returns
    -------
    PathPlan
        The path (B-spline samples), with ``error_estimate`` the change in travel time between
        the solves at h and h / 2 (None with one level or when one failed); infeasible when
        no path exists.
    """
    return reference_solve(problem, settings).plan
