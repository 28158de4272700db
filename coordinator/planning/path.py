"""Single-vehicle path planning: B-spline paths searched by QPSO in a space decomposition.

:func:`plan_path` is the planner of chapters 2-3: particles are control points inside a
decomposition (FS, CC/CS or ASD/SSD), decoded to B-spline paths through the start and the goal,
scored by the travel-time cost with its feasibility penalty, and optimised by QPSO.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from coordinator.planning.bspline import path_points, subdivision_band
from coordinator.planning.cost import (Bound, PathCosts, energy, evaluate_points,
                                       evaluate_polygons, fitness, polyline_length)
from coordinator.planning.decomposition import (DEFAULT_OPENING_ANGLE, Decomposition,
                                                DecompositionKind, decompose)
from coordinator.planning.population import OptimiserSettings
from sim_ocean.model.world import World


@dataclass(frozen=True)
class PathSettings:
    """How a path is represented: an order-epsilon B-spline (2-28) of m control points.

    Attributes
    ----------
    control_points : int
        m, between the start and the goal.
    samples : int
        N, path samples.
    order : int
        The B-spline order epsilon (4 = cubic).
    decomposition : str
        "fs", "cc" or "ssd" (:func:`~coordinator.planning.decomposition.decompose`).
    per_shell : int
        q, control points per shell (3-17).
    opening_angle : float
        The shells' half-angle about the goal heading (rad).
    split_small_swarms : bool
        Cut swarms of 64-128 paths in two for both cores.
    """

    control_points: int = 6
    samples: int = 1152
    order: int = 4
    decomposition: DecompositionKind = DecompositionKind.SSD
    per_shell: int = 1
    opening_angle: float = DEFAULT_OPENING_ANGLE
    split_small_swarms: bool = False   # cut swarms of 64-128 paths in two for both cores


@dataclass(frozen=True, eq=False)
class PathProblem:
    """Go from start to goal through ``world`` at water speed ``speed``, leaving at t0.

    Attributes
    ----------
    world : World
        Currents, obstacles, terrain and operating area.
    start, goal : numpy.ndarray
        (d,) the path's ends.
    speed : float
        Water-referenced speed V (m/s), > 0.
    t0 : float
        Departure time (s).
    drag_constant : float
        K of the energy (5-9).
    """

    world: World
    start: np.ndarray
    goal: np.ndarray
    speed: float
    t0: float = 0.0
    drag_constant: float = 1.0

    def __post_init__(self) -> None:
        for name in ("start", "goal"):
            p = np.asarray(getattr(self, name), dtype=float)
            if p.shape != (self.world.dims,):
                raise ValueError(f"{name} must have {self.world.dims} coordinates, "
                                 f"got {p.tolist()}")
            object.__setattr__(self, name, p)
        if not self.speed > 0:
            raise ValueError(f"speed must be positive, got {self.speed}")

    @property
    def length(self) -> float:
        """l, the straight-line distance from start to goal (m)."""
        return float(np.linalg.norm(self.goal - self.start))

    def endpoint_problem(self) -> str | None:
        """Why no path can exist, or None.

        Returns
        -------
        str or None
            The reason (start and goal coincide, or either is infeasible at t0), or None.
        """
        if self.length == 0.0:
            return "start and goal coincide"
        why = self.world.point_problem(self.start, self.t0)
        if why:
            return f"start: {why}"
        why = self.world.point_problem(self.goal, self.t0)
        if why:
            return f"goal: {why}"
        return None


@dataclass(frozen=True, eq=False)
class PathPlan:
    """A planned path and its figures.

    Attributes
    ----------
    feasible : bool
        No violation.
    reason : str or None
        Why the plan is infeasible.
    path : numpy.ndarray
        (N, d) samples, start to goal.
    control_points : numpy.ndarray
        (m, d) the control points between the ends (empty for grid and tree planners).
    travel_time : float
        T (s), (2-16).
    fitness : float
        T plus the infeasibility penalty (:func:`~coordinator.planning.cost.fitness`).
    violation : float
        Metres of the path that break a constraint.
    speed : float
        Water speed (m/s).
    energy : float
        (5-9).
    history : numpy.ndarray
        The best fitness before the first and after each iteration.
    iterations, evaluations : int
        Iterations run and paths (or edges) evaluated.
    decomposition : Decomposition or None
        The search space, for population planners.
    error_estimate : float or None
        The planner's own estimate of how far its travel time may be off (s): the
        ``reference`` planner's change between solves at two grid spacings; None otherwise.
    """

    feasible: bool
    reason: str | None
    path: np.ndarray
    control_points: np.ndarray
    travel_time: float
    fitness: float
    violation: float
    speed: float
    energy: float
    history: np.ndarray
    iterations: int
    evaluations: int
    decomposition: Decomposition | None = None
    error_estimate: float | None = None

    @property
    def length(self) -> float:
        """Length of the path (m)."""
        return polyline_length(self.path)


def infeasible_plan(problem: PathProblem, reason: str) -> PathPlan:
    """The plan reported when no path can exist.

    Parameters
    ----------
    problem : PathProblem
        The problem.
    reason : str
        Why no path can exist.

    Returns
    -------
    PathPlan
        The straight line from start to goal, infeasible, with infinite fitness.
    """
    path = np.stack([problem.start, problem.goal])
    return PathPlan(False, reason, path, np.zeros((0, problem.world.dims)), float("nan"),
                    float("inf"), float("nan"), problem.speed, float("nan"), np.zeros(0), 0, 0)


def path_objective(problem: PathProblem, decomposition: Decomposition,
                   settings: PathSettings) -> Callable[[np.ndarray, np.ndarray | None], np.ndarray]:
    """The population optimiser's objective for one path problem.

    Parameters
    ----------
    problem : PathProblem
        The problem.
    decomposition : Decomposition
        The search space of the particles.
    settings : PathSettings
        The path representation.

    Returns
    -------
    callable
        (particles (P, D), bound (P,) or None) -> fitness (P,): decode, subdivide, evaluate
        (2-16) and penalise; paths that cannot beat their bound are abandoned (inf).
    """
    band = subdivision_band(settings.control_points + 2, settings.order, settings.samples)

    def objective(particles: np.ndarray, bound: np.ndarray | None = None) -> np.ndarray:
        costs = evaluate_polygons(decomposition.polygons(particles), band, problem.speed,
                                  problem.world, problem.t0,
                                  None if bound is None else Bound(bound, problem.length),
                                  split=settings.split_small_swarms)
        return fitness(costs, problem.length, problem.speed)
    return objective


def finish_plan(problem: PathProblem, path: np.ndarray, control_points: np.ndarray,
                history: np.ndarray, iterations: int, evaluations: int,
                decomposition: Decomposition | None = None) -> PathPlan:
    """Evaluate the chosen path once more and package it as a :class:`PathPlan`.

    Parameters
    ----------
    problem : PathProblem
        The problem.
    path : numpy.ndarray
        (N, d) the path's samples.
    control_points : numpy.ndarray
        (m, d) its control points.
    history : numpy.ndarray
        The optimiser's best fitness per iteration.
    iterations, evaluations : int
        Iterations run and paths evaluated.
    decomposition : Decomposition, optional
        The search space.

    Returns
    -------
    PathPlan
        Time (2-16), fitness, violation and energy (5-9) of ``path``.
    """
    costs: PathCosts = evaluate_points(path, problem.speed, problem.world, problem.t0)
    t = float(costs.time[0])
    v = float(costs.violation[0])
    f = float(fitness(costs, problem.length, problem.speed)[0])
    reason = None if v <= 0 else (
        f"no feasible path found: {v:.0f} m of the best path cross obstacles, land, the "
        "operating-area edge or currents the vehicle cannot stem")
    return PathPlan(v <= 0, reason, path, control_points, t, f, v, problem.speed,
                    energy(problem.speed, t, problem.drag_constant), history, iterations,
                    evaluations, decomposition)


def plan_path(problem: PathProblem, settings: PathSettings, swarm: OptimiserSettings,
              rng: np.random.Generator,
              on_iteration: Callable[[int, float], None] | None = None) -> PathPlan:
    """Plan one path: B-spline control points in a decomposition (chapters 2-3).

    Parameters
    ----------
    problem : PathProblem
        The problem.
    settings : PathSettings
        The path representation and decomposition.
    swarm : OptimiserSettings
        The population optimiser (QPSO, PSO, GA, ...) and its budget.
    rng : numpy.random.Generator
        The source of every draw.
    on_iteration : callable, optional
        Called with (iteration, best fitness) after each iteration.

    Returns
    -------
    PathPlan
        The best path found, or an infeasible plan when the start or goal is infeasible.
    """
    why = problem.endpoint_problem()
    if why:
        return infeasible_plan(problem, why)
    dec = decompose(settings.decomposition, problem.start, problem.goal, settings.control_points,
                    settings.per_shell, settings.opening_angle)
    result = swarm.minimise(path_objective(problem, dec, settings), dec.flat_lower,
                            dec.flat_upper, dec.initial(swarm.population, rng), rng, on_iteration)
    polygon = dec.polygons(result.best[None])[0]
    path = path_points(polygon, settings.order, settings.samples)
    return finish_plan(problem, path, polygon[1:-1], result.history, result.iterations,
                       result.evaluations, dec)
