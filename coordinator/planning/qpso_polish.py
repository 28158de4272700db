"""QPSO, then the right way round every obstacle, then a polish: ``algorithm = "qpso-polish"``.

The thesis's QPSO (:func:`~coordinator.planning.path.plan_path`) finds the basin of a good
route through the eddies, but with 6 control points in its shells it cannot hug a keep-out
disc, and it settles on whichever way round each disc its swarm met first. This planner keeps
QPSO as the global search and adds what it lacks (docs/planner.md, "Within 0.1 % of the
reference: qpso-polish", has the measurements behind every choice):

1. **Candidates.** ``swarms`` independent QPSO swarms share the budget's population and run
   ``swarm_share`` of its iterations; each gives its best route. A coarse level-set front
   (:func:`~coordinator.planning.levelset.arrival_field` at 1/``front_cells`` of the
   operating area, a few hundredths of a second) gives one more, the globally fastest route
   at that resolution: another basin when the swarms agree on a wrong one.
2. **Screening.** Each candidate is fitted with a B-spline of ``control_points`` control
   points and polished (:func:`~coordinator.planning.reference.fit_and_polish`: the exact
   adjoint gradient and L-BFGS of :mod:`coordinator.planning.polish`) at an eighth of the
   samples, with the keep-out penalty at full weight from the start, so that each stays in its
   own way round the discs. The fastest feasible one is kept.
3. **The way round.** For every disc the path passes within two keep-out radii of, the pass
   is moved to the far side and polished (:func:`~coordinator.planning.reference.other_sides`);
   rounds over the discs repeat while one improves, so that two discs whose sides must change
   together are found one after the other (the Table 3.2 optimum passes east of both the
   (40, 58) km and the (52, 74) km disc; QPSO goes west of both).
4. **The finish.** The winner is polished at half the path's samples, then at all of them
   (coarse to fine: a moving disc's hug needs a few hundred iterations, which cost half as
   much at half the samples); the plan is the fastest feasible of that and the swarms' own
   best paths.

2D only (the level-set front and the polish are); the scenario reader refuses it in 3D.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from coordinator.planning.bspline import path_points
from coordinator.planning.levelset import arrival_field, backtrack
from coordinator.planning.path import (PathPlan, PathProblem, PathSettings, finish_plan,
                                       infeasible_plan, plan_path)
from coordinator.planning.polish import PolishResult, PolishSettings, polish_polygon
from coordinator.planning.population import OnIteration
from coordinator.planning.qpso import QPSOSettings
from coordinator.planning.reference import fit_and_polish, other_sides

__all__ = ["QPSOPolishSettings", "qpso_polish_plan"]


@dataclass(frozen=True)
class QPSOPolishSettings:
    """How the budget is shared between the swarms and the polish (module docstring).

    Attributes
    ----------
    swarms : int
        Independent QPSO swarms; each gets population / swarms particles.
    swarm_share : float
        The fraction of the budget's iterations each swarm runs, in (0, 1].
    front_cells : int
        The coarse front's spacing is the operating area's longer side / this, or the current
        field's spacing if that is coarser; 0: no front.
    control_points : int
        Control points of the polished B-spline.
    screen_divisor : int
        The screening polishes use samples / this (at least 64).
    screen_iterations : int
        L-BFGS iterations of each screening polish.
    middle_iterations : int
        L-BFGS iterations of the winner's polish at half the samples (0: none).
    final_iterations : int
        L-BFGS iterations of the final polish, at the path's samples.
    passes : int
        At most this many rounds of far-side detours.
    """

    swarms: int = 2
    swarm_share: float = 0.35
    front_cells: int = 64
    control_points: int = 32
    screen_divisor: int = 8
    screen_iterations: int = 40
    middle_iterations: int = 100
    final_iterations: int = 50
    passes: int = 3

    def __post_init__(self) -> None:
        if self.swarms < 1:
            raise ValueError(f"swarms must be >= 1, got {self.swarms}")
        if not 0.0 < self.swarm_share <= 1.0:
            raise ValueError(f"swarm_share must be in (0, 1], got {self.swarm_share}")
        if self.front_cells < 0 or self.front_cells == 1:
            raise ValueError(f"front_cells must be 0 (off) or >= 2, got {self.front_cells}")
        if self.control_points < 1 or self.screen_divisor < 1 or self.passes < 0:
            raise ValueError("control_points and screen_divisor must be >= 1, passes >= 0")
        if self.screen_iterations < 1 or self.middle_iterations < 0 or self.final_iterations < 1:
            raise ValueError("screen_iterations and final_iterations must be >= 1, "
                             "middle_iterations >= 0")


def _swarm_budget(swarm: QPSOSettings, settings: QPSOPolishSettings) -> tuple[int, QPSOSettings]:
    """How many swarms run, and each one's settings."""
    swarms = max(min(settings.swarms, swarm.population // 2), 1)
    iterations = max(int(round(swarm.iterations * settings.swarm_share)), 1)
    return swarms, replace(swarm, population=swarm.population // swarms, iterations=iterations)


def _front_route(problem: PathProblem, cells: int) -> np.ndarray | None:
    """The optimal route of a coarse level-set front, None when it never reaches the goal."""
    world = problem.world
    assert world.lower is not None and world.upper is not None   # set by World
    spacing = max(float((world.upper - world.lower).max()) / cells,
                  min(world.currents.spacing[:2]))
    front = arrival_field(world, problem.start, problem.goal, problem.speed, problem.t0,
                          spacing)
    if not front.reached:
        return None
    return backtrack(front, world, problem.start, problem.goal, problem.speed)


@dataclass
class _Work:
    """L-BFGS (and swarm) iterations and paths evaluated so far."""

    iterations: int
    evaluations: int

    def add(self, result: PolishResult) -> PolishResult:
        self.iterations += result.iterations
        self.evaluations += result.evaluations
        return result


def _swarms(problem: PathProblem, path: PathSettings, swarm: QPSOSettings,
            settings: QPSOPolishSettings, rng: np.random.Generator,
            on_iteration: OnIteration | None) -> tuple[list[PathPlan], list[float]]:
    """The swarms' plans, one after the other, and their running best fitness."""
    count, each = _swarm_budget(swarm, settings)
    plans: list[PathPlan] = []
    history: list[float] = []
    for k in range(count):
        def report(it: int, best: float, offset: int = k * each.iterations) -> None:
            if on_iteration is not None:
                on_iteration(offset + it, min([best] + [p.fitness for p in plans]))
        plans.append(plan_path(problem, path, each, rng, report))
        h = plans[-1].history
        history.extend(np.minimum.accumulate(np.minimum(h, history[-1]) if history else h))
    return plans, history


def _finish(problem: PathProblem, best: PolishResult, screen: PolishSettings, samples: int,
            settings: QPSOPolishSettings, work: _Work) -> np.ndarray | None:
    """Steps 3 and 4 of the module docstring from the best screened path: its polygon, None
    when the final polish found nothing feasible."""
    if len(problem.world.obstacles) and settings.passes:
        sides = other_sides(problem, best, settings.control_points, screen, settings.passes)
        best = sides.best
        work.iterations += sides.iterations
        work.evaluations += sides.evaluations
    stages = [(max(samples // 2, 64), settings.middle_iterations)] \
        if settings.middle_iterations else []
    for n, iterations in stages + [(samples, settings.final_iterations)]:
        result = work.add(polish_polygon(problem.world, best.polygon, problem.speed,
                                         problem.t0, replace(screen, samples=n,
                                                             iterations=iterations)))
        if result.feasible:
            best = result
        elif n == samples:
            return None
    return best.polygon


def qpso_polish_plan(problem: PathProblem, path: PathSettings, swarm: QPSOSettings,
                     rng: np.random.Generator, on_iteration: OnIteration | None = None,
                     settings: QPSOPolishSettings | None = None) -> PathPlan:
    """Plan one 2D path: QPSO swarms, the right way round the discs, a polish (module
    docstring).

    Parameters
    ----------
    problem : PathProblem
        The problem, in a 2D world.
    path : PathSettings
        The swarms' path representation and decomposition; its ``samples`` and ``order`` are
        the plan's too.
    swarm : QPSOSettings
        The whole budget (population, iterations, beta schedule, stopping rule), shared out
        by ``settings``.
    rng : numpy.random.Generator
        The source of every draw (the swarms in turn).
    on_iteration : callable, optional
        Called with (iteration, best fitness so far) after each swarm iteration, the swarms
        numbered one after the other, and once more with the plan's fitness at the end.
    settings : QPSOPolishSettings, optional
        The sharing of the budget.

    Returns
    -------
    PathPlan
        The fastest feasible path found (the swarms' best when nothing was feasible), its
        control points those of its B-spline; ``iterations`` and ``evaluations`` count the
        swarms' and the polishes' (L-BFGS iterations, paths evaluated).
    """
    settings = settings or QPSOPolishSettings()
    if problem.world.dims != 2:
        raise ValueError("the qpso-polish planner plans in 2D worlds only; this world is "
                         f"{problem.world.dims}D")
    why = problem.endpoint_problem()
    if why:
        return infeasible_plan(problem, why)
    plans, history = _swarms(problem, path, swarm, settings, rng, on_iteration)
    routes = [p.path for p in plans]
    if settings.front_cells:
        route = _front_route(problem, settings.front_cells)
        if route is not None:
            routes.append(route)
    screen = PolishSettings(order=path.order,
                            samples=max(path.samples // settings.screen_divisor, 64),
                            iterations=settings.screen_iterations, weights=(1.0,))
    polished = [fit_and_polish(problem, r, settings.control_points, screen) for r in routes]
    work = _Work(sum(p.iterations for p in plans) + sum(p.iterations for p in polished),
                 sum(p.evaluations for p in plans) + sum(p.evaluations for p in polished))
    candidates = list(plans)
    feasible = [p for p in polished if p.feasible]
    if feasible:
        polygon = _finish(problem, min(feasible, key=lambda p: p.travel_time), screen,
                          path.samples, settings, work)
        if polygon is not None:
            candidates.append(finish_plan(problem, path_points(polygon, path.order,
                                                               path.samples),
                                          polygon[1:-1], np.zeros(0), 0, 0))
    chosen = min(candidates, key=lambda p: (not p.feasible, p.fitness))
    history.append(min(history[-1], chosen.fitness))
    if on_iteration is not None:
        on_iteration(swarm.iterations, history[-1])
    return replace(chosen, history=np.array(history), iterations=work.iterations,
                   evaluations=work.evaluations,
                   decomposition=min(plans, key=lambda p: p.fitness).decomposition)
