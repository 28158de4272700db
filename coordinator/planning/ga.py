"""Genetic algorithm, (2-37)..(2-40), on the same encoding and cost as QPSO.

Each generation keeps the best ``elite`` fraction (elite children), and fills the rest with
``crossover`` children from heuristic crossover and the remainder with mutation children
(rates 0.1 / 0.8 / 0.1 of Table 2.3, as fractions of the population). Parents come from
roulette-wheel selection (2-37); since fitness here is minimised, each individual's share of the
wheel is its *reciprocal* fitness 1/F (an infeasible individual with F = inf gets none).
Heuristic crossover (2-38, 2-39): with F(p_i) < F(p_j), the child is alpha p_i + (1 - alpha) p_j
with alpha = 1.2 (a step beyond the better parent, as in MATLAB's heuristic crossover), held in
the bounds. Uniform mutation (2-40): each gene of a mutation child is redrawn uniformly within
its bounds with probability ``gene_rate`` (at least one gene). The GA ranks the whole
population, so it asks the objective for exact fitness (no bound).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coordinator.planning.convergence import STOP_WINDOW, converged
from coordinator.planning.population import (Objective, OnIteration, PopulationResult,
                                             check_budget)


@dataclass(frozen=True)
class GASettings:
    """The GA's budget and rates (Table 2.3; module docstring).

    Attributes
    ----------
    population, iterations : int
        Individuals and generations.
    elite, crossover : float
        Fractions of each generation that are elite and crossover children; the rest are
        mutation children.
    alpha : float
        The heuristic crossover's step (2-38).
    gene_rate : float
        Probability that a gene of a mutation child is redrawn (2-40).
    stop_tolerance : float or None
        The stopping rule (3-41); None = off.
    stop_window : int
        The rule's window.
    """

    population: int = 1000
    iterations: int = 100
    elite: float = 0.1
    crossover: float = 0.8
    alpha: float = 1.2
    gene_rate: float = 0.1
    stop_tolerance: float | None = None
    stop_window: int = STOP_WINDOW

    def __post_init__(self) -> None:
        check_budget(self.population, self.iterations)
        if not (0.0 <= self.elite < 1.0 and 0.0 <= self.crossover <= 1.0
                and self.elite + self.crossover <= 1.0):
            raise ValueError("GA rates need 0 <= elite < 1, 0 <= crossover and "
                             "elite + crossover <= 1")
        if not 0.0 < self.gene_rate <= 1.0:
            raise ValueError(f"gene_rate must be in (0, 1], got {self.gene_rate}")

    def minimise(self, objective: Objective, lower: np.ndarray, upper: np.ndarray,
                 initial: np.ndarray, rng: np.random.Generator,
                 on_iteration: OnIteration | None = None) -> PopulationResult:
        """Run the GA with these settings: :func:`minimise`."""
        return minimise(objective, lower, upper, initial, self, rng, on_iteration)


def roulette(fitness: np.ndarray, count: int, rng: np.random.Generator) -> np.ndarray:
    """Roulette-wheel selection (2-37) on reciprocal fitness.

    Parameters
    ----------
    fitness : numpy.ndarray
        (P,) fitness to minimise; non-finite or non-positive values get no share.
    count : int
        Parents to draw.
    rng : numpy.random.Generator
        The source of the draws.

    Returns
    -------
    numpy.ndarray
        (count,) indices drawn with probability proportional to 1/F (uniformly when no
        individual has a share).
    """
    weight = np.where(np.isfinite(fitness) & (fitness > 0),
                      1.0 / np.where(fitness > 0, fitness, 1.0), 0.0)
    total = weight.sum()
    if not total > 0:
        return rng.integers(0, len(fitness), size=count)
    return rng.choice(len(fitness), size=count, p=weight / total)


def heuristic_crossover(better: np.ndarray, worse: np.ndarray, alpha: float, lower: np.ndarray,
                        upper: np.ndarray) -> np.ndarray:
    """Heuristic crossover (2-38), (2-39): alpha p_i + (1 - alpha) p_j for F(p_i) < F(p_j).

    Parameters
    ----------
    better, worse : numpy.ndarray
        (C, D) the better and the worse parent of each child.
    alpha : float
        The step; > 1 goes beyond the better parent.
    lower, upper : numpy.ndarray
        (D,) the bounds.

    Returns
    -------
    numpy.ndarray
        (C, D) children, held inside the bounds.
    """
    return np.clip(alpha * better + (1.0 - alpha) * worse, lower, upper)


def uniform_mutation(parents: np.ndarray, lower: np.ndarray, upper: np.ndarray, gene_rate: float,
                     rng: np.random.Generator) -> np.ndarray:
    """Uniform mutation (2-40): genes redrawn as L + Rand (U - L).

    Parameters
    ----------
    parents : numpy.ndarray
        (C, D) the parents.
    lower, upper : numpy.ndarray
        (D,) the bounds L and U.
    gene_rate : float
        Probability that a gene is redrawn; at least one gene per child is.
    rng : numpy.random.Generator
        The source of the draws.

    Returns
    -------
    numpy.ndarray
        (C, D) the mutation children.
    """
    n, d = parents.shape
    mask = rng.random((n, d)) < gene_rate
    mask[np.arange(n), rng.integers(0, d, size=n)] = True
    fresh = lower + rng.random((n, d)) * (upper - lower)
    return np.where(mask, fresh, parents)


def next_generation(population: np.ndarray, fitness: np.ndarray, settings: GASettings,
                    lower: np.ndarray, upper: np.ndarray,
                    rng: np.random.Generator) -> np.ndarray:
    """The next generation: elite, crossover and mutation children (Figure 2.5).

    Parameters
    ----------
    population, fitness : numpy.ndarray
        (P, D) and (P,) the current generation.
    settings : GASettings
        The rates.
    lower, upper : numpy.ndarray
        (D,) the bounds.
    rng : numpy.random.Generator
        The source of the draws.

    Returns
    -------
    numpy.ndarray
        (P, D) the next generation, elite first.
    """
    n = len(population)
    n_elite = max(1, int(round(settings.elite * n)))
    n_cross = int(round(settings.crossover * n))
    n_cross = min(n_cross, n - n_elite)
    n_mut = n - n_elite - n_cross
    order = np.argsort(fitness, kind="stable")
    elite = population[order[:n_elite]]
    a = roulette(fitness, n_cross, rng)
    b = roulette(fitness, n_cross, rng)
    a_better = fitness[a] <= fitness[b]
    better = np.where(a_better[:, None], population[a], population[b])
    worse = np.where(a_better[:, None], population[b], population[a])
    crossed = heuristic_crossover(better, worse, settings.alpha, lower, upper)
    mutated = uniform_mutation(population[roulette(fitness, n_mut, rng)], lower, upper,
                               settings.gene_rate, rng)
    return np.concatenate([elite, crossed, mutated])


def minimise(objective: Objective, lower: np.ndarray, upper: np.ndarray, initial: np.ndarray,
             settings: GASettings, rng: np.random.Generator,
             on_iteration: OnIteration | None = None) -> PopulationResult:
    """Run the GA, (2-37)..(2-40), inside [lower, upper].

    Parameters
    ----------
    objective : Objective
        Called with bound None: the GA ranks the whole population.
    lower, upper : numpy.ndarray
        (D,) the bounds.
    initial : numpy.ndarray
        (P, D) the initial individuals.
    settings : GASettings
        Budget and rates.
    rng : numpy.random.Generator
        The source of every draw.
    on_iteration : callable, optional
        Called with (generation, best fitness) after each generation.

    Returns
    -------
    PopulationResult
        The best individual ever, the history and the last generation (as its own pbest).
    """
    population = np.array(initial, dtype=float)
    fitness = np.asarray(objective(population, None), dtype=float)
    k = int(np.argmin(fitness))
    best, best_fitness = population[k].copy(), float(fitness[k])
    history = [best_fitness]
    done = 0
    for it in range(settings.iterations):
        population = next_generation(population, fitness, settings, lower, upper, rng)
        fitness = np.asarray(objective(population, None), dtype=float)
        k = int(np.argmin(fitness))
        if fitness[k] < best_fitness:
            best, best_fitness = population[k].copy(), float(fitness[k])
        history.append(best_fitness)
        done = it + 1
        if on_iteration is not None:
            on_iteration(done, best_fitness)
        if settings.stop_tolerance is not None and converged(history, settings.stop_tolerance,
                                                             settings.stop_window):
            break
    return PopulationResult(best, best_fitness, np.array(history), done,
                            len(population) * (done + 1), population, population, fitness)
