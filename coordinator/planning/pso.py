"""Particle swarm optimisation, (2-41) and (2-42), on the same encoding and cost as QPSO.

Inertia weight decreasing linearly 0.9 -> 0.4, c1 = c2 = 2 (Table 2.3), velocities clamped to
``velocity_limit`` times the width of each coordinate's bounds (the thesis's [-v_min, v_max];
the fraction is not given there: 0.2 here). A coordinate that leaves its bounds is held at the
bound and its velocity zeroed: PSO keeps its own momentum, so the QPSO regeneration of (3-36)
does not apply. Personal bests as in QPSO, so the objective may abandon hopeless particles.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coordinator.planning.convergence import STOP_WINDOW
from coordinator.planning.population import (Objective, OnIteration, PopulationResult,
                                             check_budget, personal_best_loop)


@dataclass(frozen=True)
class PSOSettings:
    """PSO's budget and coefficients (Table 2.3; module docstring).

    Attributes
    ----------
    population, iterations : int
        Particles and iterations.
    inertia_start, inertia_end : float
        omega of (2-41), decreasing linearly.
    c1, c2 : float
        The cognitive and social coefficients of (2-41).
    velocity_limit : float
        Velocities are clamped to this fraction of each coordinate's bound width.
    stop_tolerance : float or None
        The stopping rule (3-41); None = off.
    stop_window : int
        The rule's window.
    """

    population: int = 1000
    iterations: int = 100
    inertia_start: float = 0.9
    inertia_end: float = 0.4
    c1: float = 2.0
    c2: float = 2.0
    velocity_limit: float = 0.2
    stop_tolerance: float | None = None
    stop_window: int = STOP_WINDOW

    def __post_init__(self) -> None:
        check_budget(self.population, self.iterations)
        if not self.velocity_limit > 0:
            raise ValueError(f"velocity_limit must be > 0, got {self.velocity_limit}")

    def minimise(self, objective: Objective, lower: np.ndarray, upper: np.ndarray,
                 initial: np.ndarray, rng: np.random.Generator,
                 on_iteration: OnIteration | None = None) -> PopulationResult:
        """Run PSO with these settings: :func:`minimise`."""
        return minimise(objective, lower, upper, initial, self, rng, on_iteration)


def inertia(iteration: int, iterations: int, start: float, end: float) -> float:
    """The inertia weight omega of (2-41), decreasing linearly.

    Parameters
    ----------
    iteration : int
        The iteration, 0-based.
    iterations : int
        The iteration budget.
    start, end : float
        omega at the first and the last iteration.

    Returns
    -------
    float
        omega at ``iteration``.
    """
    if iterations <= 1:
        return end
    return start + (end - start) * iteration / (iterations - 1)


def velocity_update(velocity: np.ndarray, positions: np.ndarray, pbest: np.ndarray,
                    gbest: np.ndarray, omega: float, c1: float, c2: float, limit: np.ndarray,
                    rng: np.random.Generator) -> np.ndarray:
    """The velocity update (2-41): v = omega v + c1 r1 (pbest - x) + c2 r2 (gbest - x).

    Parameters
    ----------
    velocity, positions, pbest : numpy.ndarray
        (P, D) the particles' velocities, positions and personal bests.
    gbest : numpy.ndarray
        (D,) the global best.
    omega, c1, c2 : float
        The inertia weight and the cognitive and social coefficients.
    limit : numpy.ndarray
        (D,) the velocity clamp.
    rng : numpy.random.Generator
        The source of r1 and r2.

    Returns
    -------
    numpy.ndarray
        (P, D) the new velocities, clamped to +-limit.
    """
    r1 = rng.random(positions.shape)
    r2 = rng.random(positions.shape)
    v = omega * velocity + c1 * r1 * (pbest - positions) + c2 * r2 * (gbest - positions)
    return np.clip(v, -limit, limit)


def position_update(positions: np.ndarray, velocity: np.ndarray, lower: np.ndarray,
                    upper: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The position update (2-42): x = x + v, held inside the bounds.

    Parameters
    ----------
    positions, velocity : numpy.ndarray
        (P, D) positions and velocities.
    lower, upper : numpy.ndarray
        (D,) the bounds.

    Returns
    -------
    tuple of numpy.ndarray
        The new positions and velocities (zeroed where a bound was hit).
    """
    moved = positions + velocity
    clipped = np.clip(moved, lower, upper)
    return clipped, np.where(clipped != moved, 0.0, velocity)


def minimise(objective: Objective, lower: np.ndarray, upper: np.ndarray, initial: np.ndarray,
             settings: PSOSettings, rng: np.random.Generator,
             on_iteration: OnIteration | None = None) -> PopulationResult:
    """Run PSO, (2-41) and (2-42), inside [lower, upper].

    Parameters
    ----------
    objective : Objective
        (particles, bound) -> fitness.
    lower, upper : numpy.ndarray
        (D,) the bounds.
    initial : numpy.ndarray
        (P, D) the initial particles.
    settings : PSOSettings
        Budget and coefficients.
    rng : numpy.random.Generator
        The source of every draw.
    on_iteration : callable, optional
        Called with (iteration, best fitness) after each iteration.

    Returns
    -------
    PopulationResult
        The global best, the history, the final swarm and its personal bests.
    """
    limit = settings.velocity_limit * (np.asarray(upper) - np.asarray(lower))
    velocity = rng.uniform(-1.0, 1.0, np.shape(initial)) * limit

    def move(it: int, positions: np.ndarray, pbest: np.ndarray, g: int) -> np.ndarray:
        nonlocal velocity
        omega = inertia(it, settings.iterations, settings.inertia_start, settings.inertia_end)
        velocity = velocity_update(velocity, positions, pbest, pbest[g], omega, settings.c1,
                                   settings.c2, limit, rng)
        moved, velocity = position_update(positions, velocity, lower, upper)
        return moved

    return personal_best_loop(objective, initial, settings.iterations, settings.stop_tolerance,
                              settings.stop_window, move, on_iteration)
