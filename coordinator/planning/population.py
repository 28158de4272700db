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
    @property
    def population(self) -> int: ...

    @property
    def iterations(self) -> int: ...

    @property
    def stop_tolerance(self) -> float | None: ...

    def minimise(self, objective: Objective, lower: np.ndarray, upper: np.ndarray,
                 initial: np.ndarray, rng: np.random.Generator,
                 on_iteration: OnIteration | None = None) -> PopulationResult: ...


Move = Callable[[int, np.ndarray, np.ndarray, int], np.ndarray]


def update_bests(pbest: np.ndarray, pbest_fitness: np.ndarray, positions: np.ndarray,
                 fitness: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """Personal bests (2-44) and the index of the global best (2-45)."""
    better = fitness < pbest_fitness
    new_pbest = np.where(better[:, None], positions, pbest)
    new_fitness = np.where(better, fitness, pbest_fitness)
    return new_pbest, new_fitness, int(np.argmin(new_fitness))


def personal_best_loop(objective: Objective, initial: np.ndarray, iterations: int,
                       stop_tolerance: float | None, stop_window: int, move: Move,
                       on_iteration: OnIteration | None = None) -> PopulationResult:
    """The loop of the swarm optimisers (QPSO, PSO): score, keep personal bests (2-44) and the
    global best (2-45), move, repeat; stop after ``iterations`` or by the rule (3-41).

    ``move(iteration, positions, pbest, g)`` returns the next positions (g indexes the global
    best in ``pbest``); it may keep state of its own (PSO's velocities). The objective gets
    each particle's personal-best fitness as its bound. The best fitness never increases.
    """
    from coordinator.planning.convergence import converged
    positions = np.array(initial, dtype=float)
    fitness = np.asarray(objective(positions, None), dtype=float)
    pbest = positions.copy()
    pbest_fitness = fitness.copy()
    g = int(np.argmin(pbest_fitness))
    history = [float(pbest_fitness[g])]
    done = 0
    for it in range(iterations):
        positions = move(it, positions, pbest, g)
        fitness = np.asarray(objective(positions, pbest_fitness), dtype=float)
        pbest, pbest_fitness, g = update_bests(pbest, pbest_fitness, positions, fitness)
        history.append(float(pbest_fitness[g]))
        done = it + 1
        if on_iteration is not None:
            on_iteration(done, history[-1])
        if stop_tolerance is not None and converged(history, stop_tolerance, stop_window):
            break
    return PopulationResult(pbest[g].copy(), float(pbest_fitness[g]), np.array(history), done,
                            len(positions) * (done + 1), positions, pbest, pbest_fitness)


def check_budget(population: int, iterations: int) -> None:
    if population < 2:
        raise ValueError(f"population must be >= 2, got {population}")
    if iterations < 1:
        raise ValueError(f"iterations must be >= 1, got {iterations}")
