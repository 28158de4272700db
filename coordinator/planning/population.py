"""What every population optimiser shares: the objective's contract and the result.

An optimiser minimises ``objective(particles, bound)`` over particles (P, D) inside per-
coordinate bounds [lower, upper]. ``bound`` is None or (P,): the fitness each particle must beat
to matter (its personal best). An objective may return any value >= bound (such as inf) for a
particle that provably cannot beat it; optimisers that rank the whole population (GA, CMA-ES)
pass None and get exact fitness.

Each optimiser's settings are a frozen dataclass with ``population``, ``iterations``,
``stop_tolerance`` (the rule (3-41), None = off) and a ``minimise`` method with the signature of
:class:`Minimise`, so the planner runs any of them the same way.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

Objective = Callable[[np.ndarray, "np.ndarray | None"], np.ndarray]
OnIteration = Callable[[int, float], None]


@dataclass(frozen=True, eq=False)
class PopulationResult:
    """Best particle and fitness; the best fitness before the first and after each iteration;
    iterations run; objective evaluations (particles scored); the final population and its
    personal bests (for optimisers without personal bests: the population itself)."""

    best: np.ndarray
    best_fitness: float
    history: np.ndarray
    iterations: int
    evaluations: int
    positions: np.ndarray
    pbest: np.ndarray
    pbest_fitness: np.ndarray


class OptimiserSettings(Protocol):
    population: int
    iterations: int
    stop_tolerance: float | None

    def minimise(self, objective: Objective, lower: np.ndarray, upper: np.ndarray,
                 initial: np.ndarray, rng: np.random.Generator,
                 on_iteration: OnIteration | None = None) -> PopulationResult: ...


def check_budget(population: int, iterations: int) -> None:
    if population < 2:
        raise ValueError(f"population must be >= 2, got {population}")
    if iterations < 1:
        raise ValueError(f"iterations must be >= 1, got {iterations}")
