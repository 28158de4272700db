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
    """What a population optimiser returns.

    Attributes
    ----------
    best : numpy.ndarray
        (D,) the best particle.
    best_fitness : float
        Its fitness.
    history : numpy.ndarray
        The best fitness before the first and after each iteration.
    iterations : int
        Iterations run.
    evaluations : int
        Particles scored by the objective.
    positions : numpy.ndarray
        (P, D) the final population.
    pbest, pbest_fitness : numpy.ndarray
        (P, D) and (P,) its personal bests (2-44); for optimisers without personal bests the
        population itself.
    """

    best: np.ndarray
    best_fitness: float
    history: np.ndarray
    iterations: int
    evaluations: int
    positions: np.ndarray
    pbest: np.ndarray
    pbest_fitness: np.ndarray


class OptimiserSettings(Protocol):
    """A population optimiser's settings (module docstring): budget, stopping rule, run.

    The attributes are read-only, as in the frozen dataclasses that implement it.
    """

    @property
    def population(self) -> int:
        """Particles P."""
        ...

    @property
    def iterations(self) -> int:
        """The iteration budget."""
        ...

    @property
    def stop_tolerance(self) -> float | None:
        """The stopping rule (3-41); None = off."""
        ...

    def minimise(self, objective: Objective, lower: np.ndarray, upper: np.ndarray,
                 initial: np.ndarray, rng: np.random.Generator,
                 on_iteration: OnIteration | None = None) -> PopulationResult:
        """Minimise ``objective`` inside [lower, upper].

        Parameters
        ----------
        objective : Objective
            (particles (P, D), bound (P,) or None) -> fitness (P,).
        lower, upper : numpy.ndarray
            (D,) the bounds of every coordinate.
        initial : numpy.ndarray
            (P, D) the initial population.
        rng : numpy.random.Generator
            The source of every draw.
        on_iteration : callable, optional
            Called with (iteration, best fitness) after each iteration.

        Returns
        -------
        PopulationResult
            The best particle, the history and the final population.
        """
        ...


Move = Callable[[int, np.ndarray, np.ndarray, int], np.ndarray]


def update_bests(pbest: np.ndarray, pbest_fitness: np.ndarray, positions: np.ndarray,
                 fitness: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """Personal bests (2-44) and the global best (2-45) after one iteration.

    Parameters
    ----------
    pbest, pbest_fitness : numpy.ndarray
        (P, D) and (P,) the personal bests so far.
    positions, fitness : numpy.ndarray
        (P, D) and (P,) the population just scored.

    Returns
    -------
    tuple of (numpy.ndarray, numpy.ndarray, int)
        The new personal bests and their fitness, and the index of the global best.
    """
    better = fitness < pbest_fitness
    new_pbest = np.where(better[:, None], positions, pbest)
    new_fitness = np.where(better, fitness, pbest_fitness)
    return new_pbest, new_fitness, int(np.argmin(new_fitness))


def personal_best_loop(objective: Objective, initial: np.ndarray, iterations: int,
                       stop_tolerance: float | None, stop_window: int, move: Move,
                       on_iteration: OnIteration | None = None) -> PopulationResult:
    """The loop of the swarm optimisers (QPSO, PSO).

    Score, keep the personal bests (2-44) and the global best (2-45), move, repeat. The
    objective gets each particle's personal-best fitness as its bound. The best fitness
    never increases.

    Parameters
    ----------
    objective : Objective
        (particles, bound) -> fitness.
    initial : numpy.ndarray
        (P, D) the initial population.
    iterations : int
        The iteration budget.
    stop_tolerance : float or None
        The stopping rule (3-41); None = off.
    stop_window : int
        The rule's window.
    move : Move
        (iteration, positions, pbest, g) -> the next positions, g indexing the global best
        in ``pbest``; it may keep state of its own (PSO's velocities).
    on_iteration : callable, optional
        Called with (iteration, best fitness) after each iteration.

    Returns
    -------
    PopulationResult
        The global best, the history, the final population and its personal bests.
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
    """Reject a budget no optimiser can run.

    Parameters
    ----------
    population : int
        Particles, >= 2.
    iterations : int
        Iterations, >= 1.

    Raises
    ------
    ValueError
        When either is too small.
    """
    if population < 2:
        raise ValueError(f"population must be >= 2, got {population}")
    if iterations < 1:
        raise ValueError(f"iterations must be >= 1, got {iterations}")
