"""Every planner by name, behind one call: the population optimisers over B-spline control
points (QPSO, PSO, GA and the outside PSO / CMA-ES), the sampling planners (RRT, RRT*), the
graph planners (A*, 8-connected and 32-heading Dijkstra), the time-optimal reference (a
level-set solve, its optimal path and a polish: :mod:`coordinator.planning.reference`) and
QPSO finished by the reference's tools (the right way round every disc, then a polish:
:mod:`coordinator.planning.qpso_polish`).

All of them score paths with the same cost (:mod:`coordinator.planning.cost`) and return a
:class:`~coordinator.planning.path.PathPlan`.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from coordinator.planning.ga import GASettings
from coordinator.planning.path import PathPlan, PathProblem, PathSettings, plan_path
from coordinator.planning.population import OnIteration, OptimiserSettings
from coordinator.planning.pso import PSOSettings
from coordinator.planning.qpso import QPSOSettings


class Algorithm(StrEnum):
    """Every planner by name (the module docstring)."""

    QPSO = "qpso"
    PSO = "pso"
    GA = "ga"
    PYSWARMS = "pyswarms"
    CMAES = "cmaes"
    RRT = "rrt"
    RRTSTAR = "rrtstar"
    ASTAR = "astar"
    GRID8 = "grid8"
    REFERENCE = "reference"
    GRID32 = "grid32"
    QPSO_POLISH = "qpso-polish"


#: Optimisers of B-spline control points.
POPULATION = (Algorithm.QPSO, Algorithm.PSO, Algorithm.GA, Algorithm.PYSWARMS, Algorithm.CMAES)
SAMPLING = (Algorithm.RRT, Algorithm.RRTSTAR)
GRAPH = (Algorithm.ASTAR, Algorithm.GRID8, Algorithm.GRID32)
LEVEL_SET = (Algorithm.REFERENCE,)
#: QPSO swarms finished by the level-set front, far-side detours and the polish.
POLISHED = (Algorithm.QPSO_POLISH,)
#: Planners of single 2D paths only (grids, trees, level sets, the 2D polish): no 3D, no
#: chosen meeting point, departure or moving target.
PLANAR = SAMPLING + GRAPH + LEVEL_SET + POLISHED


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


def optimiser(name: Algorithm, budget: Budget) -> OptimiserSettings:
    """The settings of a population optimiser at a budget.

    Parameters
    ----------
    name : Algorithm
        One of :data:`POPULATION`.
    budget : Budget
        Population, iterations, stopping rule and beta schedule.

    Returns
    -------
    OptimiserSettings
        Settings whose ``minimise`` runs that optimiser.
    """
    population, iterations = budget.population, budget.iterations
    tolerance = budget.stop_tolerance
    if name == Algorithm.QPSO:
        return QPSOSettings(population=population, iterations=iterations,
                            stop_tolerance=tolerance, beta_start=budget.beta[0],
                            beta_end=budget.beta[1])
    if name == Algorithm.PSO:
        return PSOSettings(population=population, iterations=iterations,
                           stop_tolerance=tolerance)
    if name == Algorithm.GA:
        return GASettings(population=population, iterations=iterations, stop_tolerance=tolerance)
    if name == Algorithm.PYSWARMS:
        from coordinator.planning.external import PySwarmsSettings
        return PySwarmsSettings(population=population, iterations=iterations,
                                stop_tolerance=tolerance)
    if name == Algorithm.CMAES:
        from coordinator.planning.external import CMAESSettings
        return CMAESSettings(population=population, iterations=iterations,
                             stop_tolerance=tolerance)
    shown = str(name) if isinstance(name, str) else name
    raise ValueError(f"{shown!r} is not a population optimiser; valid: {', '.join(POPULATION)}")


def plan(name: Algorithm, problem: PathProblem, path: PathSettings, budget: Budget,
         rng: np.random.Generator, on_iteration: OnIteration | None = None) -> PathPlan:
    """Plan one path with a planner chosen by name.

    Parameters
    ----------
    name : Algorithm
        Any :class:`Algorithm`.
    problem : PathProblem
        The problem.
    path : PathSettings
        The path representation (population optimisers and qpso-polish only).
    budget : Budget
        The planners' budget.
    rng : numpy.random.Generator
        The source of every draw (population and sampling planners).
    on_iteration : callable, optional
        Called with (iteration, best fitness) by the population optimisers and qpso-polish.

    Returns
    -------
    PathPlan
        The path, its costs and whether it is feasible.
    """
    if name in POPULATION:
        return plan_path(problem, path, optimiser(name, budget), rng, on_iteration)
    if name in SAMPLING:
        from coordinator.planning.sampling import RRTSettings, rrt_plan
        return rrt_plan(problem, RRTSettings(iterations=budget.rrt_iterations,
                                             star=name == Algorithm.RRTSTAR), rng)
    if name == Algorithm.REFERENCE:
        from coordinator.planning.reference import reference_plan
        return reference_plan(problem)
    if name == Algorithm.QPSO_POLISH:
        from coordinator.planning.qpso_polish import qpso_polish_plan
        swarm = optimiser(Algorithm.QPSO, budget)
        assert isinstance(swarm, QPSOSettings)
        return qpso_polish_plan(problem, path, swarm, rng, on_iteration)
    from coordinator.planning import graph
    if name == Algorithm.ASTAR:
        return graph.astar_plan(problem)
    if name == Algorithm.GRID8:
        return graph.grid8_plan(problem)
    if name == Algorithm.GRID32:
        return graph.grid32_plan(problem)
    raise ValueError(f"unknown algorithm {name!r}; valid: {', '.join(Algorithm)}")
