"""Quantum-behaved particle swarm optimisation, (2-43)..(2-48), with the position check (3-36).

Pure operators (each a function of arrays and an explicit generator) and :func:`minimise`, the
loop that strings them together, in the manner of pyswarms. The swarm minimises an objective
that maps particles (P, D) to fitness (P,); bounds come from a space decomposition.

The objective (see :mod:`coordinator.planning.population`) is called with each particle's
personal-best fitness as its bound: a particle only matters when it beats it (2-44), so the
path cost may abandon hopeless paths part-way and the swarm's trajectory is the same as with
exact fitness everywhere.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from coordinator.planning.convergence import STOP_WINDOW
from coordinator.planning.population import (Objective, OnIteration, PopulationResult,
                                             check_budget, personal_best_loop)


@dataclass(frozen=True)
class QPSOSettings:
    """QPSO's budget, beta schedule and stopping rule (Table 2.3).

    Attributes
    ----------
    population, iterations : int
        Particles and iterations.
    beta_start, beta_end : float
        The contraction-expansion coefficient of (2-47), decreasing linearly 1.0 -> 0.5.
    stop_tolerance : float or None
        The stopping rule (3-41); None = off.
    stop_window : int
        The rule's window.
    regenerate_tries : int
        Redraws of an out-of-bound coordinate before a uniform draw (3-36).
    """

    population: int = 1000
    iterations: int = 100
    beta_start: float = 1.0
    beta_end: float = 0.5
    stop_tolerance: float | None = None
    stop_window: int = STOP_WINDOW
    regenerate_tries: int = 3

    def __post_init__(self) -> None:
        check_budget(self.population, self.iterations)

    def minimise(self, objective: Objective, lower: np.ndarray, upper: np.ndarray,
                 initial: np.ndarray, rng: np.random.Generator,
                 on_iteration: OnIteration | None = None) -> PopulationResult:
        """Run QPSO with these settings: :func:`minimise`."""
        return minimise(objective, lower, upper, initial, self, rng, on_iteration)


def contraction_expansion(iteration: int, iterations: int, start: float, end: float) -> float:
    """The contraction-expansion coefficient beta of (2-47), decreasing linearly.

    Parameters
    ----------
    iteration : int
        The iteration, 0-based.
    iterations : int
        The iteration budget.
    start, end : float
        beta at the first and the last iteration.

    Returns
    -------
    float
        beta at ``iteration``.
    """
    if iterations <= 1:
        return end
    return start + (end - start) * iteration / (iterations - 1)


def mean_best(pbest: np.ndarray) -> np.ndarray:
    """The mean best position mbest (2-43).

    Parameters
    ----------
    pbest : numpy.ndarray
        (P, D) the personal bests.

    Returns
    -------
    numpy.ndarray
        (D,) their mean.
    """
    return pbest.mean(axis=0)


@numba.njit(cache=True, inline="always")
def _quantum_sample(x: float, p: float, g: float, m: float, beta: float,
                    rng: np.random.Generator) -> float:
    """One coordinate's new position, (2-46)..(2-48): three uniform draws (phi, u, side)."""
    phi = rng.random()
    u = 1.0 - rng.random()                                             # in (0, 1]
    side = rng.random()
    attractor = phi * p + (1.0 - phi) * g                              # (2-46)
    step = 0.5 * (2.0 * beta * abs(m - x)) * math.log(1.0 / u)         # (2-47), (2-48)
    return attractor + step if side >= 0.5 else attractor - step


@numba.njit(cache=True)
def _quantum_move(positions: np.ndarray, pbest: np.ndarray, gbest: np.ndarray,
                  mbest: np.ndarray, beta: float, rng: np.random.Generator) -> np.ndarray:
    out = np.empty_like(positions)
    for i in range(positions.shape[0]):
        for j in range(positions.shape[1]):
            out[i, j] = _quantum_sample(positions[i, j], pbest[i, j], gbest[j], mbest[j], beta,
                                        rng)
    return out


@numba.njit(cache=True)
def _position_check(candidate: np.ndarray, positions: np.ndarray, pbest: np.ndarray,
                    gbest: np.ndarray, mbest: np.ndarray, beta: float, lower: np.ndarray,
                    upper: np.ndarray, rng: np.random.Generator, tries: int) -> np.ndarray:
    out = candidate.copy()
    for i in range(out.shape[0]):
        for j in range(out.shape[1]):
            v = out[i, j]
            lo = lower[j]
            hi = upper[j]
            k = 0
            while (v < lo or v > hi) and k < tries:
                v = _quantum_sample(positions[i, j], pbest[i, j], gbest[j], mbest[j], beta, rng)
                k += 1
            if v < lo or v > hi:
                v = lo + rng.random() * (hi - lo)
            out[i, j] = v
    return out


def quantum_move(positions: np.ndarray, pbest: np.ndarray, gbest: np.ndarray, mbest: np.ndarray,
                 beta: float, rng: np.random.Generator) -> np.ndarray:
    """New positions from the local attractor (2-46) and the delta potential well (2-47, 2-48).

    Parameters
    ----------
    positions, pbest : numpy.ndarray
        (P, D) positions and personal bests.
    gbest, mbest : numpy.ndarray
        (D,) the global best and the mean best (2-43).
    beta : float
        The contraction-expansion coefficient.
    rng : numpy.random.Generator
        The source of the draws (compiled: drawn from ``rng`` itself).

    Returns
    -------
    numpy.ndarray
        (P, D) the new positions, not yet checked against the bounds.
    """
    return _quantum_move(np.ascontiguousarray(positions, dtype=float),
                         np.ascontiguousarray(pbest, dtype=float),
                         np.ascontiguousarray(gbest, dtype=float),
                         np.ascontiguousarray(mbest, dtype=float), float(beta), rng)


def position_check(candidate: np.ndarray, positions: np.ndarray, pbest: np.ndarray,
                   gbest: np.ndarray, mbest: np.ndarray, beta: float, lower: np.ndarray,
                   upper: np.ndarray, rng: np.random.Generator, tries: int = 3) -> np.ndarray:
    """The position check (3-36): out-of-bound coordinates are regenerated.

    Each offending coordinate is redrawn from (2-46)..(2-48) up to ``tries`` times; what is
    still outside is drawn uniformly within its bounds (a fixed coordinate, lower = upper,
    simply takes its value).

    Parameters
    ----------
    candidate : numpy.ndarray
        (P, D) the moved positions.
    positions, pbest : numpy.ndarray
        (P, D) the positions before the move and the personal bests.
    gbest, mbest : numpy.ndarray
        (D,) the global and the mean best.
    beta : float
        The contraction-expansion coefficient.
    lower, upper : numpy.ndarray
        (D,) the bounds.
    rng : numpy.random.Generator
        The source of the redraws.
    tries : int
        Redraws before the uniform draw.

    Returns
    -------
    numpy.ndarray
        (P, D) positions inside the bounds.
    """
    return _position_check(np.ascontiguousarray(candidate, dtype=float),
                           np.ascontiguousarray(positions, dtype=float),
                           np.ascontiguousarray(pbest, dtype=float),
                           np.ascontiguousarray(gbest, dtype=float),
                           np.ascontiguousarray(mbest, dtype=float), float(beta),
                           np.ascontiguousarray(np.broadcast_to(lower, candidate.shape[-1:]),
                                                dtype=float),
                           np.ascontiguousarray(np.broadcast_to(upper, candidate.shape[-1:]),
                                                dtype=float),
                           rng, int(tries))


def minimise(objective: Objective, lower: np.ndarray, upper: np.ndarray, initial: np.ndarray,
             settings: QPSOSettings, rng: np.random.Generator,
             on_iteration: OnIteration | None = None) -> PopulationResult:
    """Run QPSO (Algorithm 2.3) inside [lower, upper].

    The best fitness never increases from one iteration to the next. Stops after
    ``settings.iterations`` or when the rule (3-41) fires, if a tolerance is set.

    Parameters
    ----------
    objective : Objective
        (particles, bound) -> fitness; the bound is each particle's personal-best fitness.
    lower, upper : numpy.ndarray
        (D,) the bounds.
    initial : numpy.ndarray
        (P, D) the initial particles.
    settings : QPSOSettings
        Budget, beta schedule and stopping rule.
    rng : numpy.random.Generator
        The source of every draw.
    on_iteration : callable, optional
        Called with (iteration, best fitness) after each iteration.

    Returns
    -------
    PopulationResult
        The global best, the history, the final swarm and its personal bests.
    """
    def move(it: int, positions: np.ndarray, pbest: np.ndarray, g: int) -> np.ndarray:
        beta = contraction_expansion(it, settings.iterations, settings.beta_start,
                                     settings.beta_end)
        mbest = mean_best(pbest)
        moved = quantum_move(positions, pbest, pbest[g], mbest, beta, rng)
        return position_check(moved, positions, pbest, pbest[g], mbest, beta, lower, upper, rng,
                              settings.regenerate_tries)

    return personal_best_loop(objective, initial, settings.iterations, settings.stop_tolerance,
                              settings.stop_window, move, on_iteration)
