"""The outside optimisers (pyswarms' GlobalBestPSO, cmaes' CMA-ES) behind the population
contract: convergence, budget, determinism, global state, stopping rule, end to end.

pyswarms is detected with ``find_spec`` rather than ``pytest.importorskip``: importing it runs
``logging.config.dictConfig`` (root handlers replaced, ``report.log`` written to the working
directory); the adapter imports it with that contained.
"""

from __future__ import annotations

import importlib.util
import logging
import subprocess
import sys

import numpy as np
import pytest

from coordinator.planning import external
from coordinator.planning.external import CMAESSettings, PySwarmsSettings
from coordinator.planning.path import PathProblem, PathSettings, plan_path
from sim_ocean.model.grid import uniform_grid
from sim_ocean.model.world import World

HAS_PYSWARMS = external.baseline_available("pyswarms")
LOWER = np.full(5, -2.0)
UPPER = np.full(5, 2.0)


def needs(name: str) -> None:
    if name == "pyswarms":
        if not HAS_PYSWARMS:
            pytest.skip("pyswarms is not installed")
    else:
        pytest.importorskip(name)


def bowl(particles: np.ndarray, bound: np.ndarray | None) -> np.ndarray:
    assert bound is None                          # these optimisers want exact fitness
    return ((particles - 0.3) ** 2).sum(axis=1)


class Counting:
    """An objective wrapper that counts particles scored and checks they are in bounds."""

    def __init__(self, f, lower=LOWER, upper=UPPER):
        self.f, self.lower, self.upper, self.count = f, lower, upper, 0

    def __call__(self, particles, bound):
        assert np.all(particles >= self.lower) and np.all(particles <= self.upper)
        self.count += len(particles)
        return self.f(particles, bound)


def start(population: int, seed: int = 3, lower=LOWER, upper=UPPER):
    rng = np.random.default_rng(seed)
    return lower + rng.random((population, lower.size)) * (upper - lower), rng


# Bowl budgets that converge with margin (worst of 30 seeds: pyswarms 5e-6, CMA-ES 7e-15).
CASES = [("pyswarms", PySwarmsSettings(50, 200)), ("cmaes", CMAESSettings(20, 100))]
IDS = [name for name, _ in CASES]


@pytest.mark.parametrize("name, settings", CASES, ids=IDS)
def test_converges_on_a_bowl_within_the_budget(name, settings):
    needs(name)
    initial, rng = start(settings.population)
    f = Counting(bowl)
    calls = []
    r = settings.minimise(f, LOWER, UPPER, initial, rng, lambda i, b: calls.append((i, b)))
    assert r.best_fitness < 1e-4
    assert np.all(np.abs(r.best - 0.3) < 1e-2)
    assert r.best_fitness == pytest.approx(float(bowl(r.best[None], None)[0]))
    assert len(r.history) == settings.iterations + 1 and r.iterations == settings.iterations
    assert np.all(np.diff(r.history) <= 0)
    assert r.history[-1] == r.best_fitness
    assert r.evaluations == f.count == settings.population * (settings.iterations + 1)
    assert calls == [(i, r.history[i]) for i in range(1, settings.iterations + 1)]
    for a in (r.positions, r.pbest):
        assert a.shape == initial.shape
    assert r.pbest_fitness.shape == (settings.population,)
    assert np.allclose(r.pbest_fitness, bowl(r.pbest, None))


@pytest.mark.parametrize("name, settings", CASES, ids=IDS)
def test_deterministic_from_the_generator(name, settings):
    needs(name)
    runs = []
    for _ in range(2):
        initial, rng = start(settings.population, seed=3)
        runs.append(settings.minimise(bowl, LOWER, UPPER, initial, rng))
    assert np.array_equal(runs[0].history, runs[1].history)
    assert np.array_equal(runs[0].best, runs[1].best)
    initial, rng = start(settings.population, seed=4)
    assert not np.array_equal(settings.minimise(bowl, LOWER, UPPER, initial, rng).history,
                              runs[0].history)


@pytest.mark.parametrize("name, settings", CASES, ids=IDS)
def test_global_numpy_random_state_is_left_alone(name, settings):
    needs(name)
    np.random.seed(12345)
    before = np.random.get_state()
    initial, rng = start(settings.population)
    settings.minimise(bowl, LOWER, UPPER, initial, rng)
    after = np.random.get_state()
    assert np.array_equal(before[1], after[1]) and before[2] == after[2]


def test_pyswarms_restores_global_state_on_error():
    needs("pyswarms")
    np.random.seed(7)
    before = np.random.get_state()[1].copy()

    def broken(particles, bound):
        np.random.random(3)
        raise RuntimeError("boom")

    initial, rng = start(10)
    with pytest.raises(RuntimeError, match="boom"):
        PySwarmsSettings(10, 5).minimise(broken, LOWER, UPPER, initial, rng)
    assert np.array_equal(np.random.get_state()[1], before)


def test_pyswarms_leaves_logging_alone_and_writes_no_file(tmp_path, monkeypatch):
    needs("pyswarms")
    monkeypatch.chdir(tmp_path)
    root = logging.getLogger()
    handlers, level = list(root.handlers), root.level
    initial, rng = start(10)
    PySwarmsSettings(10, 3).minimise(bowl, LOWER, UPPER, initial, rng)
    assert root.handlers == handlers and root.level == level
    assert list(tmp_path.iterdir()) == []


def test_pyswarms_steps_are_the_library_loop():
    """Driving GlobalBestPSO step by step is optimize(f, iterations + 1), minus the unscored
    final move: same history, same best."""
    needs("pyswarms")
    settings = PySwarmsSettings(30, 40)
    initial, _ = start(30)
    r = settings.minimise(bowl, LOWER, UPPER, initial, np.random.default_rng(7))
    GlobalBestPSO, _ = external._pyswarms()
    with (external.global_numpy_seed(int(np.random.default_rng(7).integers(2**32))),
          external._pyswarms_logging_contained()):
        opt = GlobalBestPSO(30, 5, {"c1": 2.0, "c2": 2.0, "w": 0.7},
                            bounds=(LOWER.copy(), UPPER.copy()), init_pos=initial.copy())
        cost, pos = opt.optimize(lambda x: bowl(x, None), settings.iterations + 1,
                                 verbose=False)
    assert np.array_equal(np.asarray(opt.cost_history), r.history)
    assert cost == r.best_fitness and np.array_equal(pos, r.best)


@pytest.mark.parametrize("name, settings", [
    ("pyswarms", PySwarmsSettings(20, 50, stop_tolerance=1e-6, stop_window=5)),
    ("cmaes", CMAESSettings(20, 50, stop_tolerance=1e-6, stop_window=5)),
], ids=IDS)
def test_stopping_rule_fires_on_a_flat_objective(name, settings):
    needs(name)
    initial, rng = start(settings.population)
    f = Counting(lambda p, b: np.full(len(p), 4.2))
    r = settings.minimise(f, LOWER, UPPER, initial, rng)
    assert r.iterations == settings.stop_window < settings.iterations
    assert len(r.history) == r.iterations + 1 and np.all(r.history == 4.2)
    assert r.evaluations == f.count == settings.population * (r.iterations + 1)


@pytest.mark.parametrize("name, settings", CASES, ids=IDS)
def test_infinite_fitness_is_survived(name, settings):
    """inf (abandoned / hopeless particles) and nan must not break either library."""
    needs(name)

    def walled(particles, bound):
        f = bowl(particles, bound)
        f[particles[:, 0] < 0.0] = np.inf
        f[particles[:, 1] < -1.5] = np.nan
        return f

    initial, rng = start(settings.population)
    r = settings.minimise(walled, LOWER, UPPER, initial, rng)
    assert np.isfinite(r.best_fitness) and r.best_fitness < 1e-3
    assert np.all(np.diff(r.history) <= 0)
    assert not np.any(np.isnan(r.pbest_fitness))
    assert not np.any(r.pbest_fitness == external.NON_FINITE_STAND_IN)   # no leak


@pytest.mark.parametrize("name, settings", CASES, ids=IDS)
def test_all_infinite_is_survived(name, settings):
    needs(name)
    initial, rng = start(settings.population)
    short = type(settings)(settings.population, 5)
    r = short.minimise(lambda p, b: np.full(len(p), np.inf), LOWER, UPPER, initial, rng)
    assert r.best_fitness == np.inf and r.best.shape == (5,) and len(r.history) == 6


@pytest.mark.parametrize("name, settings", CASES, ids=IDS)
def test_fixed_coordinates_stay_fixed(name, settings):
    """lower == upper (e.g. the radii of the cc decomposition): only the rest is searched."""
    needs(name)
    lower = np.array([-2.0, 1.5, -2.0, -2.0, 0.7])
    upper = np.array([2.0, 1.5, 2.0, 2.0, 0.7])
    initial, rng = start(settings.population, lower=lower, upper=upper)
    f = Counting(bowl, lower, upper)
    r = settings.minimise(f, lower, upper, initial, rng)
    assert r.best[1] == 1.5 and r.best[4] == 0.7
    assert np.all(r.positions[:, 1] == 1.5) and np.all(r.pbest[:, 4] == 0.7)
    assert np.all(np.abs(r.best[[0, 2, 3]] - 0.3) < 1e-2)


def test_missing_packages_fail_only_when_used():
    code = """
import sys
for name in ("pyswarms", "pyswarms.single", "pyswarms.backend", "pyswarms.backend.operators",
             "cmaes"):
    sys.modules[name] = None
import numpy as np
from coordinator.planning.external import CMAESSettings, PySwarmsSettings
for s in (PySwarmsSettings(4, 2), CMAESSettings(4, 2)):
    try:
        s.minimise(lambda p, b: p.sum(1), np.zeros(2), np.ones(2), np.full((4, 2), 0.5),
                   np.random.default_rng(0))
    except ImportError as e:
        assert "pip install 'fleet-rendezvous[baselines]'" in str(e), e
        print("ok")
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["ok", "ok"]


def test_availability_without_import():
    assert external.baseline_available("cmaes") == (importlib.util.find_spec("cmaes") is not None)
    assert not external.baseline_available("no_such_package_here")


def test_settings_are_checked():
    with pytest.raises(ValueError):
        CMAESSettings(1, 10)
    with pytest.raises(ValueError):
        PySwarmsSettings(10, 0)
    with pytest.raises(ValueError):
        CMAESSettings(10, 10, sigma=0.0)


# End to end: a straight crossing with the current dead astern, ideal time L / (V + c).
# CMA-ES at (60, 20) is within 2 % on every one of 100 seeds (worst 1.2 %). pyswarms with its
# c1 = c2 = 2, w = 0.7 misses 2 % on 42 of 100 seeds at (60, 20) (worst 4.3 %); at (60, 60) it
# meets it on all 100 (worst 0.9 %), so it gets that budget here.
@pytest.mark.parametrize("name, settings", [
    ("cmaes", CMAESSettings(60, 20)),
    ("pyswarms", PySwarmsSettings(60, 60)),
], ids=["cmaes", "pyswarms"])
def test_plans_a_path_end_to_end(name, settings):
    needs(name)
    world = World(uniform_grid((20000.0, 20000.0), (0.5, 0.0)))
    problem = PathProblem(world, np.array([1000.0, 5000.0]), np.array([15000.0, 5000.0]), 2.0)
    plan = plan_path(problem, PathSettings(6, 300), settings, np.random.default_rng(0))
    assert plan.feasible
    assert plan.travel_time == pytest.approx(problem.length / (2.0 + 0.5), rel=0.02)
    assert plan.evaluations == settings.population * (settings.iterations + 1)
    assert len(plan.history) == settings.iterations + 1
