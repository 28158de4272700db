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
            raise ValueError("GA rates need 0 <= elite < 1, 0 <= crossover and elite + crossover <= 1")
        if not 0.0 < self.gene_rate <= 1.0:
            raise ValueError(f"gene_rate must be in (0, 1], got {self.gene_rate}")

    def minimise(self, objective: Objective, lower: np.ndarray, upper: np.ndarray,
                 initial: np.ndarray, rng: np.random.Generator,
                 on_iteration: OnIteration | None = None) -> PopulationResult:
        return minimise(objective, lower, upper, initial, self, rng, on_iteration)


def roulette(fitness: np.ndarray, count: int, rng: np.random.Generator) -> np.ndarray:
    """Indices of ``count`` parents drawn with probability proportional to 1/F (2-37)."""
    weight = np.where(np.isfinite(fitness) & (fitness > 0), 1.0 / np.where(fitness > 0, fitness, 1.0), 0.0)
    total = weight.sum()
    if not total > 0:
        return rng.integers(0, len(fitness), size=count)
    return rng.choice(len(fitness), size=count, p=weight / total)


def heuristic_crossover(better: np.ndarray, worse: np.ndarray, alpha: float, lower: np.ndarray,
                        upper: np.ndarray) -> np.ndarray:
    """(2-38): alpha p_i + (1 - alpha) p_j for F(p_i) < F(p_j), held inside the bounds."""
    return np.clip(alpha * better + (1.0 - alpha) * worse, lower, upper)


def uniform_mutation(parents: np.ndarray, lower: np.ndarray, upper: np.ndarray, gene_rate: float,
                     rng: np.random.Generator) -> np.ndarray:
    """(2-40): genes redrawn as L + Rand (U - L) with probability gene_rate (>= 1 per child)."""
    n, d = parents.shape
    mask = rng.random((n, d)) < gene_rate
    mask[np.arange(n), rng.integers(0, d, size=n)] = True
    fresh = lower + rng.random((n, d)) * (upper - lower)
    return np.where(mask, fresh, parents)


def next_generation(population: np.ndarray, fitness: np.ndarray, settings: GASettings,
                    lower: np.ndarray, upper: np.ndarray,
                    rng: np.random.Generator) -> np.ndarray:
    """Elite children, crossover children and mutation children (Figure 2.5)."""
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
    """Run the GA from ``initial`` individuals (P, D) inside [lower, upper]."""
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
