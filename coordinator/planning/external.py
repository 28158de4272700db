"""Outside optimisers behind the population-optimiser contract: pyswarms' global-best PSO and
the CMA-ES of the ``cmaes`` package, as baselines for QPSO on the same objective and budget.

Both are optional extras: this module imports without them; :meth:`PySwarmsSettings.minimise`
and :meth:`CMAESSettings.minimise` raise :class:`ImportError` when their package is missing
(``pip install 'fleet-rendezvous[baselines]'``).

Common to both (see :mod:`coordinator.planning.population`):

* **Budget.** Like QPSO: the initial population is scored once, then ``population`` particles
  per iteration, so a full run costs exactly ``population * (iterations + 1)`` objective
  evaluations; a run the stopping rule (3-41) ends after ``done`` iterations costs
  ``population * (done + 1)``. :attr:`PopulationResult.evaluations` is the count of particles
  actually passed to the objective.
* **Exact fitness.** Both rank the whole population, so the objective is called as
  ``objective(particles, None)``. Non-finite fitness (``inf`` for paths that are abandoned or
  hopeless, and ``nan``, read as ``inf``) is handed to the libraries as the finite stand-in
  :data:`NON_FINITE_STAND_IN` (1e300, worse than any real fitness; CMA-ES needs finite values
  and pyswarms needs one finite best to steer by). The stand-in never leaks out: ``best``,
  ``history`` and ``pbest_fitness`` hold the true fitness.
* **History.** The best fitness ever evaluated before the first iteration (the initial
  population) and after each iteration: non-increasing, ``iterations + 1`` values or fewer when
  the stopping rule fires. ``best`` / ``best_fitness`` are the best particle ever evaluated.
* **Bounds.** Every particle handed to the objective lies inside ``[lower, upper]``.
  Coordinates with ``lower == upper`` (e.g. the radii of the "cc" decomposition) are fixed: the
  libraries search only the free coordinates and the fixed ones are filled in.
* **Randomness.** Everything is drawn from seeds taken from ``rng``, so a run is a function of
  the generator's state. pyswarms draws from numpy's *global* random state; see
  :meth:`PySwarmsSettings.minimise` for how that is contained.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import numpy as np

from coordinator.planning.convergence import STOP_WINDOW, converged
from coordinator.planning.population import (Objective, OnIteration, PopulationResult,
                                             check_budget)

#: What the libraries are told instead of a non-finite fitness (a rank, not a value, matters).
NON_FINITE_STAND_IN = 1e300

INSTALL_HINT = "pip install 'fleet-rendezvous[baselines]'"


def baseline_available(package: str) -> bool:
    """Whether an optional baseline package is installed, without importing it.

    Importing pyswarms reconfigures logging and writes ``report.log``; see
    :func:`_pyswarms_logging_contained`.

    Parameters
    ----------
    package : str
        "pyswarms" or "cmaes".

    Returns
    -------
    bool
        True when it can be imported.
    """
    from importlib.util import find_spec
    return find_spec(package) is not None


# --- shared machinery -------------------------------------------------------------------------

class _Box:
    """The free coordinates of [lower, upper] and the map back to full particles."""

    def __init__(self, lower: np.ndarray, upper: np.ndarray) -> None:
        self.lower = np.asarray(lower, dtype=float).reshape(-1)
        self.upper = np.asarray(upper, dtype=float).reshape(-1)
        if self.lower.shape != self.upper.shape:
            raise ValueError(f"lower {self.lower.shape} and upper {self.upper.shape} differ")
        if np.any(self.upper < self.lower):
            raise ValueError("upper must be >= lower in every coordinate")
        self.free = self.upper > self.lower
        self.free_lower = self.lower[self.free]
        self.free_upper = self.upper[self.free]

    @property
    def dims(self) -> int:
        return int(self.free.sum())

    def full(self, free_particles: np.ndarray) -> np.ndarray:
        """Particles (P, D) from their free coordinates (P, d), clipped to the bounds."""
        out = np.broadcast_to(self.lower, (len(free_particles), self.lower.size)).copy()
        out[:, self.free] = np.clip(free_particles, self.free_lower, self.free_upper)
        return out


class _Scorer:
    """Calls the objective with exact fitness, counts evaluations, keeps the best ever."""

    def __init__(self, objective: Objective) -> None:
        self.objective = objective
        self.evaluations = 0
        self.best: np.ndarray | None = None
        self.best_fitness = float("inf")

    def __call__(self, particles: np.ndarray) -> np.ndarray:
        """True fitness (P,) of full particles (P, D); nan is read as inf."""
        f = np.asarray(self.objective(particles, None), dtype=float).reshape(-1)
        if f.shape != (len(particles),):
            raise ValueError(f"objective returned {f.shape} for {len(particles)} particles")
        f = np.where(np.isnan(f), np.inf, f)
        self.evaluations += len(particles)
        i = int(np.argmin(f))
        if self.best is None or f[i] < self.best_fitness:
            self.best = particles[i].copy()
            self.best_fitness = float(f[i])
        return f


def finite_fitness(fitness: np.ndarray) -> np.ndarray:
    """Fitness as the libraries are told it.

    Parameters
    ----------
    fitness : numpy.ndarray
        True fitness, possibly inf or nan.

    Returns
    -------
    numpy.ndarray
        ``fitness`` with every non-finite value replaced by :data:`NON_FINITE_STAND_IN`
        (values beyond it are capped there too, so the stand-in ranks last).
    """
    f = np.asarray(fitness, dtype=float)
    return np.where(np.isfinite(f), np.minimum(f, NON_FINITE_STAND_IN), NON_FINITE_STAND_IN)


def _seed(rng: np.random.Generator) -> int:
    """A 32-bit seed drawn from ``rng`` (what RandomState and numpy.random.seed accept)."""
    return int(rng.integers(2**32))


def _check_common(population: int, iterations: int, stop_window: int) -> None:
    check_budget(population, iterations)
    if stop_window < 1:
        raise ValueError(f"stop_window must be >= 1, got {stop_window}")


def _result(scorer: _Scorer, history: list[float], done: int, positions: np.ndarray,
            pbest: np.ndarray, pbest_fitness: np.ndarray) -> PopulationResult:
    assert scorer.best is not None
    return PopulationResult(scorer.best, scorer.best_fitness, np.array(history), done,
                            scorer.evaluations, positions, pbest, pbest_fitness)


def _stop(history: list[float], tolerance: float | None, window: int) -> bool:
    return tolerance is not None and converged(history, tolerance, window)


def _initial_only(scorer: _Scorer, box: _Box, initial: np.ndarray) -> PopulationResult:
    """No free coordinate: every particle is the same point; score it once, as iteration 0."""
    positions = box.full(initial[:, box.free])
    fitness = scorer(positions)
    return _result(scorer, [scorer.best_fitness], 0, positions, positions.copy(), fitness)


def _initial_array(initial: np.ndarray, population: int, dims: int) -> np.ndarray:
    x = np.array(initial, dtype=float)
    if x.shape != (population, dims):
        raise ValueError(f"initial must be ({population}, {dims}), got {x.shape}")
    return x


# --- pyswarms ---------------------------------------------------------------------------------

@contextmanager
def _pyswarms_logging_contained() -> Iterator[None]:
    """Stop pyswarms reconfiguring logging while it is imported or its objects are built.

    Every ``pyswarms`` ``Reporter`` (made on import of its modules and in each optimiser,
    topology and handler constructor) calls ``logging.config.dictConfig`` with its own default:
    that closes every existing handler, puts a stderr handler and a file handler on the root
    logger and creates ``report.log`` in the working directory. For the duration of the block
    ``dictConfig`` is a no-op, so the process's logging is left as it was and no file is made.
    """
    import logging.config
    original = logging.config.dictConfig
    logging.config.dictConfig = lambda config: None
    try:
        yield
    finally:
        logging.config.dictConfig = original


def _pyswarms() -> Any:
    """The pyswarms pieces the adapter drives: (GlobalBestPSO, compute_pbest)."""
    with _pyswarms_logging_contained():
        try:
            from pyswarms.backend.operators import compute_pbest
            from pyswarms.single import GlobalBestPSO
        except ImportError as exc:
            raise ImportError("PySwarmsSettings needs the pyswarms package: "
                              f"{INSTALL_HINT}") from exc
    return GlobalBestPSO, compute_pbest


@contextmanager
def global_numpy_seed(seed: int) -> Iterator[None]:
    """numpy's global random state seeded for the block, restored afterwards.

    Parameters
    ----------
    seed : int
        The seed, 0 <= seed < 2**32.
    """
    saved = np.random.get_state()
    np.random.seed(seed)
    try:
        yield
    finally:
        np.random.set_state(saved)


@dataclass(frozen=True)
class PySwarmsSettings:
    """pyswarms' ``GlobalBestPSO`` behind the population-optimiser contract.

    Constant inertia ``w``, cognitive ``c1``, social ``c2`` (pyswarms' own update, velocities
    unclamped), out-of-bound positions handled by pyswarms' ``boundary`` strategy (its
    default, "periodic", wraps them back inside).
    """

    population: int = 1000
    iterations: int = 100
    c1: float = 2.0
    c2: float = 2.0
    w: float = 0.7
    stop_tolerance: float | None = None
    stop_window: int = STOP_WINDOW
    boundary: str = "periodic"

    def __post_init__(self) -> None:
        _check_common(self.population, self.iterations, self.stop_window)

    def minimise(self, objective: Objective, lower: np.ndarray, upper: np.ndarray,
                 initial: np.ndarray, rng: np.random.Generator,
                 on_iteration: OnIteration | None = None) -> PopulationResult:
        """Run GlobalBestPSO from ``initial`` (P, D), one step at a time.

        The loop is the body of ``GlobalBestPSO.optimize(f, iterations + 1)`` (score, update
        personal and global bests, then move) driven here so that ``on_iteration`` and the
        stopping rule (3-41) run after every step, and the final move, which ``optimize``
        makes but never scores, is skipped. Step 0 scores ``initial`` (passed as pyswarms'
        ``init_pos``); steps 1..iterations score the moved swarm: population *
        (iterations + 1) evaluations, the QPSO budget.

        pyswarms draws its initial velocities and every update from numpy's *global* random
        state. This is the one place the planner touches global random state (the planning
        layer otherwise uses only the explicit ``rng``): the global state is seeded from
        ``rng`` for the call and the caller's global state restored afterwards (also on
        error), so the run is a function of ``rng`` and nothing else sees the difference.
        ``positions`` are the last scored positions, ``pbest`` pyswarms' personal bests.

        Parameters
        ----------
        objective : Objective
            Called with bound None (exact fitness).
        lower, upper : numpy.ndarray
            (D,) the bounds; coordinates with lower == upper are fixed.
        initial : numpy.ndarray
            (P, D) the initial population.
        rng : numpy.random.Generator
            The source of the libraries' seeds.
        on_iteration : callable, optional
            Called with (iteration, best fitness) after each iteration.

        Returns
        -------
        PopulationResult
            True fitness throughout (module docstring).
        """
        GlobalBestPSO, compute_pbest = _pyswarms()
        box = _Box(lower, upper)
        x0 = _initial_array(initial, self.population, box.lower.size)
        scorer = _Scorer(objective)
        if box.dims == 0:
            return _initial_only(scorer, box, x0)
        steps = self.iterations + 1
        with global_numpy_seed(_seed(rng)):
            with _pyswarms_logging_contained():
                opt = GlobalBestPSO(n_particles=self.population, dimensions=box.dims,
                                    options={"c1": self.c1, "c2": self.c2, "w": self.w},
                                    bounds=(box.free_lower.copy(), box.free_upper.copy()),
                                    bh_strategy=self.boundary, init_pos=x0[:, box.free].copy())
            swarm = opt.swarm
            opt.bh.memory = swarm.position
            opt.vh.memory = swarm.position
            swarm.pbest_cost = np.full(self.population, np.inf)
            pbest_true = np.full(self.population, np.inf)
            history: list[float] = []
            done = 0
            for step in range(steps):
                positions = box.full(swarm.position)
                fitness = scorer(positions)
                swarm.current_cost = finite_fitness(fitness)
                improved = swarm.current_cost < swarm.pbest_cost      # compute_pbest's rule
                pbest_true = np.where(improved, fitness, pbest_true)
                swarm.pbest_pos, swarm.pbest_cost = compute_pbest(swarm)
                swarm.best_pos, swarm.best_cost = opt.top.compute_gbest(swarm)
                history.append(scorer.best_fitness)
                if step > 0:
                    done = step
                    if on_iteration is not None:
                        on_iteration(done, history[-1])
                    if _stop(history, self.stop_tolerance, self.stop_window):
                        break
                if step == steps - 1:
                    break
                swarm.options = opt.oh(opt.options, iternow=step, itermax=steps)
                swarm.velocity = opt.top.compute_velocity(swarm, opt.velocity_clamp, opt.vh,
                                                          opt.bounds)
                swarm.position = opt.top.compute_position(swarm, opt.bounds, opt.bh)
            pbest = box.full(np.asarray(swarm.pbest_pos, dtype=float))
        return _result(scorer, history, done, positions, pbest, pbest_true)


# --- CMA-ES -----------------------------------------------------------------------------------

def _cma_class() -> Any:
    try:
        from cmaes import CMA
    except ImportError as exc:
        raise ImportError(f"CMAESSettings needs the cmaes package: {INSTALL_HINT}") from exc
    return CMA


@dataclass(frozen=True)
class CMAESSettings:
    """``cmaes.CMA`` (ask/tell) with ``population`` offspring per generation.

    ``sigma`` is the initial step size for a coordinate as wide as the mean width of the
    (free) bounds; None means 0.3 times that mean width. Each coordinate's initial standard
    deviation is ``sigma`` scaled by its own width over the mean width (the bounds mix metres
    and radians, three orders of magnitude apart): so by default every coordinate starts with
    0.3 of its own width. CMA-ES runs in coordinates scaled to the unit box, with bounds
    [0, 1], which is exactly CMA-ES with initial covariance diag(width^2) / mean(width)^2.
    ``max_resampling`` is cmaes' ``n_max_resampling``: draws of an out-of-bounds sample
    before it is clipped to the bounds.
    """

    population: int = 1000
    iterations: int = 100
    sigma: float | None = None
    stop_tolerance: float | None = None
    stop_window: int = STOP_WINDOW
    max_resampling: int = 100

    def __post_init__(self) -> None:
        _check_common(self.population, self.iterations, self.stop_window)
        if self.sigma is not None and not self.sigma > 0:
            raise ValueError(f"sigma must be > 0, got {self.sigma}")
        if self.max_resampling < 1:
            raise ValueError(f"max_resampling must be >= 1, got {self.max_resampling}")

    def minimise(self, objective: Objective, lower: np.ndarray, upper: np.ndarray,
                 initial: np.ndarray, rng: np.random.Generator,
                 on_iteration: OnIteration | None = None) -> PopulationResult:
        """Run CMA-ES from ``initial`` (P, D), one generation at a time.

        Score ``initial``, start the search distribution at its best particle, then run
        ``iterations`` generations of P samples: population * (iterations + 1)
        evaluations, the QPSO budget. cmaes draws from its own RandomState, seeded from
        ``rng``. ``positions`` = ``pbest`` are the last generation scored (CMA-ES keeps no
        personal bests), ``pbest_fitness`` its true fitness.

        Parameters
        ----------
        objective : Objective
            Called with bound None (exact fitness).
        lower, upper : numpy.ndarray
            (D,) the bounds; coordinates with lower == upper are fixed.
        initial : numpy.ndarray
            (P, D) the initial population.
        rng : numpy.random.Generator
            The source of the libraries' seeds.
        on_iteration : callable, optional
            Called with (iteration, best fitness) after each iteration.

        Returns
        -------
        PopulationResult
            True fitness throughout (module docstring).
        """
        CMA = _cma_class()
        box = _Box(lower, upper)
        x0 = _initial_array(initial, self.population, box.lower.size)
        scorer = _Scorer(objective)
        if box.dims == 0:
            return _initial_only(scorer, box, x0)
        width = box.free_upper - box.free_lower
        mean_width = float(width.mean())
        sigma = (0.3 * mean_width if self.sigma is None else self.sigma) / mean_width

        positions = box.full(x0[:, box.free])
        fitness = scorer(positions)
        start = (positions[int(np.argmin(fitness))][box.free] - box.free_lower) / width
        bounds = np.column_stack([np.zeros(box.dims), np.ones(box.dims)])
        es = CMA(mean=np.clip(start, 0.0, 1.0), sigma=sigma, bounds=bounds,
                 n_max_resampling=self.max_resampling, seed=_seed(rng),
                 population_size=self.population)
        history = [scorer.best_fitness]
        done = 0
        for generation in range(1, self.iterations + 1):
            unit = np.array([es.ask() for _ in range(self.population)])
            positions = box.full(box.free_lower + unit * width)
            fitness = scorer(positions)
            es.tell(list(zip(unit, finite_fitness(fitness).tolist(), strict=True)))
            history.append(scorer.best_fitness)
            done = generation
            if on_iteration is not None:
                on_iteration(done, history[-1])
            if _stop(history, self.stop_tolerance, self.stop_window):
                break
        return _result(scorer, history, done, positions, positions.copy(), fitness)
