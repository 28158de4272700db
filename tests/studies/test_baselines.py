"""The thesis's baselines (PSO, GA, A*) and the Monte Carlo comparison machinery."""

from __future__ import annotations

import json
import math
import tomllib

import numpy as np
import pytest

from coordinator.planning.external import baseline_available
from coordinator.planning.ga import GASettings, heuristic_crossover, roulette, uniform_mutation
from coordinator.planning.graph import astar_plan, grid8_plan
from coordinator.planning.path import PathProblem, PathSettings
from coordinator.planning.planners import Algorithm, Budget, plan
from coordinator.planning.pso import PSOSettings
from fleet.cli import main
from fleet.scenario.reader import parse_scenario
from sim_ocean.model.grid import uniform_grid
from sim_ocean.model.world import World
from studies.montecarlo import Cell, RunRecord, cells_for, run_montecarlo, summarise, wins_losses


def sphere(x, bound=None):
    return np.sum((x - 0.3) ** 2, axis=1)


@pytest.mark.parametrize("settings, tolerance", [(PSOSettings(60, 200), 1e-8),
                                                  (GASettings(80, 200), 1e-3)])
def test_optimisers_converge_on_a_convex_toy_cost(settings, tolerance):
    lower, upper = np.full(5, -2.0), np.full(5, 2.0)
    rng = np.random.default_rng(0)
    initial = lower + rng.random((settings.population, 5)) * 4
    res = settings.minimise(sphere, lower, upper, initial, rng)
    assert res.best_fitness < tolerance
    np.testing.assert_allclose(res.best, 0.3, atol=math.sqrt(tolerance) * 3)
    assert np.all(np.diff(res.history) <= 0)
    assert res.evaluations == settings.population * (settings.iterations + 1)
    assert np.all((res.positions >= lower) & (res.positions <= upper))


def test_ga_operators():
    rng = np.random.default_rng(1)
    fitness = np.array([1.0, 2.0, 4.0, np.inf])
    picks = roulette(fitness, 70000, rng)
    share = np.bincount(picks, minlength=4) / picks.size
    np.testing.assert_allclose(share, [4 / 7, 2 / 7, 1 / 7, 0.0], atol=0.01)   # 1/F, inf gets none
    child = heuristic_crossover(np.array([[1.0, 1.0]]), np.array([[0.0, 2.0]]), 1.2,
                                np.zeros(2), np.full(2, 3.0))
    np.testing.assert_allclose(child, [[1.2, 0.8]])
    parents = np.zeros((500, 10))
    mutated = uniform_mutation(parents, np.full(10, 5.0), np.full(10, 6.0), 0.1, rng)
    changed = mutated != 0.0
    assert changed.sum(axis=1).min() >= 1
    assert np.all((mutated[changed] >= 5.0) & (mutated[changed] <= 6.0))
    assert 0.1 < changed.mean() < 0.25


def test_astar_in_a_uniform_current_reproduces_its_grid_path_time():
    world = World(uniform_grid((10000.0, 10000.0), (0.4, 0.3), shape=(11, 11)))
    problem = PathProblem(world, np.array([1000.0, 1000.0]), np.array([8000.0, 5000.0]), 1.5)
    a = astar_plan(problem)
    # The path is 4 diagonal steps and 3 east steps of 1 km (in some order).
    diag = 1000.0 * math.sqrt(2.0)
    c = np.array([0.4, 0.3])
    def time(step):
        e = step / np.linalg.norm(step)
        along = c @ e
        cross = c @ np.array([-e[1], e[0]])
        return np.linalg.norm(step) / (along + math.sqrt(1.5 ** 2 - cross ** 2))
    expected = 4 * time(np.array([1.0, 1.0]) * 1000.0) + 3 * time(np.array([1000.0, 0.0]))
    assert a.travel_time == pytest.approx(expected, rel=1e-12)
    assert a.length == pytest.approx(4 * diag + 3000.0, rel=1e-12)
    g = grid8_plan(problem)
    assert g.travel_time == pytest.approx(a.travel_time, rel=1e-12)
    assert a.evaluations < g.evaluations


def test_every_named_planner_plans_a_calm_crossing():
    world = World(uniform_grid((10000.0, 10000.0), (0.0, 0.0), shape=(11, 11)))
    problem = PathProblem(world, np.array([1000.0, 2000.0]), np.array([8500.0, 7000.0]), 2.0)
    best = problem.length / 2.0
    budget = Budget(population=40, iterations=20, rrt_iterations=300)
    planned = []
    for name in Algorithm:
        if name in ("pyswarms", "cmaes") and not baseline_available(name):
            continue   # only the outside optimisers need the baselines extra
        planned.append(name)
        p = plan(name, problem, PathSettings(4, 200), budget, np.random.default_rng(0))
        assert p.feasible, name
        # Plain RRT is the roughest (thesis Table 2.4: ~47 % above QPSO).
        slack = 1.6 if name == "rrt" else 1.25
        assert best * (1 - 1e-9) <= p.travel_time <= best * slack, name
        np.testing.assert_allclose(p.path[0], problem.start)
        np.testing.assert_allclose(p.path[-1], problem.goal)
    assert set(planned) >= set(Algorithm) - {"pyswarms", "cmaes"}   # the graph planners too


def record(label_cell, run, fitness, feasible=True):
    return RunRecord(label_cell, run, feasible, fitness, fitness, 10, 0.1, ())


def test_win_loss_counting_on_a_hand_made_result_set():
    fs, cc, ssd = Cell("qpso", "fs"), Cell("qpso", "cc"), Cell("qpso", "ssd")
    records = [
        record(fs, 0, 10.0), record(cc, 0, 9.0), record(ssd, 0, 8.0),       # ssd wins, fs loses
        record(fs, 1, 7.0), record(cc, 1, 9.0), record(ssd, 1, 9.0),        # fs wins, tie loses
        record(fs, 2, 5.0), record(cc, 2, 5.0), record(ssd, 2, 5.0),        # all equal: nobody
        record(fs, 3, 4.0, False), record(cc, 3, 6.0), record(ssd, 3, 5.0),  # infeasible loses
        record(fs, 4, 1.0, False), record(cc, 4, 1.0, False), record(ssd, 4, 1.0, False),
    ]
    wins, losses = wins_losses(records, [fs, cc, ssd])
    assert wins == {"qpso-fs": 1, "qpso-cc": 0, "qpso-ssd": 2}
    assert losses == {"qpso-fs": 2, "qpso-cc": 1, "qpso-ssd": 1}
    summary = summarise(parse_scenario(tomllib.loads(SMALL)), records, [fs, cc, ssd], 5, 0.0)
    fs_row = summary["results"][0]
    assert (fs_row["feasible"], fs_row["infeasible"]) == (3, 2)
    assert fs_row["mean"] == pytest.approx((10.0 + 7.0 + 5.0) / 3)


SMALL = """
name = "mc"
seed = 4
[ocean]
size = [12000.0, 12000.0]
grid = [13, 13]
vortices = 5
[[vehicles]]
id = "auv1"
start = [1000.0, 1000.0]
speed = 1.5
[rendezvous]
point = [10000.0, 9000.0]
[planner]
population = 20
iterations = 5
control_points = 4
samples = 100
[montecarlo]
vary = ["obstacles", "start-goal"]
obstacles = [1, 3]
obstacle_sigma = [200.0, 500.0]
"""


def test_montecarlo_redraws_instances_and_runs_in_parallel():

    scenario = parse_scenario(tomllib.loads(SMALL))
    cells = cells_for(["qpso", "astar"], ["ssd", "fs"])
    assert [c.label for c in cells] == ["qpso-ssd", "qpso-fs", "astar"]
    serial = run_montecarlo(scenario, 3, cells, jobs=1)
    parallel = run_montecarlo(scenario, 3, cells, jobs=2)
    assert ([(r.cell, r.run, r.fitness) for r in serial]
            == [(r.cell, r.run, r.fitness) for r in parallel])
    # Different runs meet different instances; the same run is the same instance for every cell.
    astar = {r.run: r.fitness for r in serial if r.cell.algorithm == "astar"}
    assert len(set(astar.values())) == 3


def test_montecarlo_cli_json_and_bad_names(tmp_path, capsys):
    path = tmp_path / "mc.toml"
    path.write_text(SMALL)
    assert main(["montecarlo", str(path), "--runs", "2", "--algorithms", "qpso,grid8",
                 "--decompositions", "asd", "--jobs", "1", "--json",
                 "--out", str(tmp_path / "o")]) == 0
    out = json.loads(capsys.readouterr().out)
    labels = [r["label"] for r in out["results"]]
    assert labels == ["qpso-ssd", "grid8"]
    for r in out["results"]:
        assert {"algorithm", "decomposition", "mean", "std", "mean_iterations",
                "mean_seconds"} <= set(r)
    assert set(out["wins"]) == set(labels) and set(out["losses"]) == set(labels)
    for name in ("results.json", "results.md", "fitness.png", "convergence.png"):
        assert (tmp_path / "o" / name).stat().st_size > 0
    assert main(["montecarlo", str(path), "--runs", "2", "--algorithms", "qpso,dijkstra"]) == 2
    err = capsys.readouterr().err
    assert "dijkstra" in err and "qpso, pso, ga" in err and len(err.strip().splitlines()) == 1
    assert main(["montecarlo", str(path), "--runs", "2", "--decompositions", "grid"]) == 2
    assert "valid: fs, cc, ssd" in capsys.readouterr().err
