"""Every planner by name, behind one call: the population optimisers over B-spline control
points (QPSO, PSO, GA and the outside PSO / CMA-ES), the sampling planners (RRT, RRT*) and the
graph planners (A*, 8-connected Dijkstra, the near-optimal reference).

All of them score paths with the same cost (:mod:`coordinator.planning.cost`) and return a
:class:`~coordinator.planning.path.PathPlan`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TypedDict

import numpy as np

from coordinator.planning.ga import GASettings
from coordinator.planning.path import PathPlan, PathProblem, PathSettings, plan_path
from coordinator.planning.population import OnIteration, OptimiserSettings
from coordinator.planning.pso import PSOSettings
from coordinator.planning.qpso import QPSOSettings

POPULATION = ("qpso", "pso", "ga", "pyswarms", "cmaes")
SAMPLING = ("rrt", "rrtstar")
GRAPH = ("astar", "grid8", "reference")
ALGORITHMS = POPULATION + SAMPLING + GRAPH
#: Planners that search 2D grids or trees only.
PLANAR = SAMPLING + GRAPH


@dataclass(frozen=True)
class Budget:
    """What every planner gets, so that they compare on equal terms.

    Attributes
    ----------
    population, iterations : int
        Particles and iterations of the population optimisers.
    stop_tolerance : float or None
        The stopping rule (3-41); None = off.
    beta : tuple of float
        QPSO's contraction-expansion schedule, start and end (Table 2.3).
    rrt_iterations : int
        RRT / RRT* tree-growth iterations (thesis 2.5.2: 200).
    """

    population: int = 1000
    iterations: int = 100
    stop_tolerance: float | None = None
    beta: tuple[float, float] = (1.0, 0.5)
    rrt_iterations: int = 200


class _CommonBudget(TypedDict):
    """The settings every population optimiser takes, by keyword."""

    population: int
    iterations: int
    stop_tolerance: float | None


def optimiser(name: str, budget: Budget) -> OptimiserSettings:
    """The settings of a population optimiser at a budget.

    Parameters
    ----------
    name : str
        One of :data:`POPULATION`.
    budget : Budget
        Population, iterations, stopping rule and beta schedule.

    Returns
    -------
    OptimiserSettings
        Its settings, ready to ``minimise``.
    """
    common: _CommonBudget = {"population": budget.population, "iterations": budget.iterations,
                             "stop_tolerance": budget.stop_tolerance}
    if name == "qpso":
        return QPSOSettings(beta_start=budget.beta[0], beta_end=budget.beta[1], **common)
    if name == "pso":
        return PSOSettings(**common)
    if name == "ga":
        return GASettings(**common)
    if name == "pyswarms":
        from coordinator.planning.external import PySwarmsSettings
        return PySwarmsSettings(**common)
    if name == "cmaes":
        from coordinator.planning.external import CMAESSettings
        return CMAESSettings(**common)
    raise ValueError(f"{name!r} is not a population optimiser; valid: {', '.join(POPULATION)}")


def plan(name: str, problem: PathProblem, path: PathSettings, budget: Budget,
         rng: np.random.Generator, on_iteration: OnIteration | None = None) -> PathPlan:
    """Plan one path with a planner chosen by name.

    Parameters
    ----------
    name : str
        One of :data:`ALGORITHMS`.
    problem : PathProblem
        The problem.
    path : PathSettings
        The path representation (population optimisers only).
    budget : Budget
        The planners' budget.
    rng : numpy.random.Generator
        The source of every draw (population and sampling planners).
    on_iteration : callable, optional
        Called with (iteration, best fitness) by the population optimisers.

    Returns
    -------
    PathPlan
        The planner's path.
    """
    if name in POPULATION:
        return plan_path(problem, path, optimiser(name, budget), rng, on_iteration)
    if name in SAMPLING:
        from coordinator.planning.sampling import RRTSettings, rrt_plan
        return rrt_plan(problem, RRTSettings(iterations=budget.rrt_iterations,
                                             star=name == "rrtstar"), rng)
    from coordinator.planning import graph
    if name == "astar":
        return graph.astar_plan(problem)
    if name == "grid8":
        return graph.grid8_plan(problem)
    if name == "reference":
        return graph.reference_plan(problem)
    raise ValueError(f"unknown algorithm {name!r}; valid: {', '.join(ALGORITHMS)}")
