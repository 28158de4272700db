"""The thesis scenario library (scenarios/thesis/): every file parses, builds and is feasible.

The setups reproduce thesis 2.5.1 (Table 2.4), 3.4.1 (Table 3.2, quasi-static and moving
obstacles, 2D and 3D) and 3.5.2 (the ten scenario classes of Table 3.3); see the table in
scenarios/README.md.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from benchmarks.planning import TABLE_3_2_2D
from fleet.scenario.reader import load_scenario, parse_scenario
from fleet.scenario.world import build_world
from studies.montecarlo import instance

REPO = Path(__file__).resolve().parents[2]
THESIS = REPO / "scenarios" / "thesis"
FILES = sorted(THESIS.glob("*.toml"))
IDS = [f.stem for f in FILES]

CLASS_NUMBERS = range(1, 11)
EXPECTED = ({"table-2.4-free", "table-2.4-obstacles", "table-3.2-2d", "quasi-static-2d",
             "moving-2d", "table-3.2-3d", "quasi-static-3d", "moving-3d"}
            | {f"class-{k:02d}-{d}d" for k in CLASS_NUMBERS for d in (2, 3)}
            | {f"case-4-{k}" for k in range(1, 6)})   # chapter 4 re-planning (studies.replanning)

#: Table 3.3: scenario -> what varies from run to run (start/destination, current field,
#: obstacles), and whether the class has the fixed obstacles of the Table 3.2 setup.
TABLE_3_3 = {
    1: (("start-goal",), False),
    2: (("currents",), False),
    3: (("start-goal", "currents"), False),
    4: (("start-goal",), True),
    5: (("currents",), True),
    6: (("start-goal", "currents"), True),
    7: (("obstacles",), False),
    8: (("start-goal", "obstacles"), False),
    9: (("currents", "obstacles"), False),
    10: (("start-goal", "currents", "obstacles"), False),
}


def _straight_time(scenario) -> float:
    v = scenario.vehicles[0]
    return float(np.linalg.norm(np.subtract(scenario.rendezvous.point, v.start))) / v.speed


def _box_distance(points: np.ndarray, lo, hi) -> np.ndarray:
    """Euclidean distance from each point (K, d) to the axis-aligned box [lo, hi]."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    gap = np.maximum(np.maximum(lo - points, points - hi), 0.0)
    return np.linalg.norm(gap, axis=1)


def _box_gap(a_lo, a_hi, b_lo, b_hi) -> float:
    """Euclidean distance between two axis-aligned boxes (0 when they touch or overlap)."""
    a_lo, a_hi, b_lo, b_hi = (np.asarray(v, float) for v in (a_lo, a_hi, b_lo, b_hi))
    gap = np.maximum(np.maximum(b_lo - a_hi, a_lo - b_hi), 0.0)
    return float(np.linalg.norm(gap))


def test_the_library_is_complete():
    assert set(IDS) == EXPECTED


@pytest.mark.parametrize("path", FILES, ids=IDS)
def test_parses_builds_and_is_feasible(path: Path):
    text = path.read_text(encoding="utf-8")
    assert text.startswith("# Thesis section"), "every file starts by naming its thesis section"
    scenario = load_scenario(path)
    assert scenario.name == path.stem
    assert scenario.dims == (3 if path.stem.endswith("-3d") else 2)
    world = build_world(scenario)
    assert world.dims == scenario.dims
    start = np.asarray(scenario.vehicles[0].start, float)
    goal = np.asarray(scenario.rendezvous.point, float)
    assert world.point_problem(start) is None
    assert world.point_problem(goal) is None
    # Growing or moving obstacles must leave the goal free well past the arrival time.
    late = 2.0 * _straight_time(scenario)
    assert world.point_problem(goal, late) is None
    for i, k in enumerate(world.obstacles.keep_out_radius(0.0)):
        assert np.linalg.norm(world.obstacles.centres(0.0)[i, :scenario.dims] - start) > k


def test_table_3_2_2d_is_the_bench_workload():
    mine = load_scenario(THESIS / "table-3.2-2d.toml")
    bench = parse_scenario(TABLE_3_2_2D, "bench")
    for attr in ("name", "seed", "dims", "ocean", "vehicles", "rendezvous", "planner"):
        assert getattr(mine, attr) == getattr(bench, attr), attr
    for attr in ("position", "velocity", "sigma", "sigma_growth"):
        np.testing.assert_array_equal(getattr(mine.obstacles, attr),
                                      getattr(bench.obstacles, attr))
    assert mine.montecarlo.vary == ()


@pytest.mark.parametrize("dims", (2, 3))
def test_propagated_uncertainty_variants(dims: int):
    base = load_scenario(THESIS / f"table-3.2-{dims}d.toml")
    assert len(base.obstacles) == (7 if dims == 2 else 8)
    assert not np.any(base.obstacles.sigma_growth) and not np.any(base.obstacles.velocity)
    for variant, moving in (("quasi-static", False), ("moving", True)):
        s = load_scenario(THESIS / f"{variant}-{dims}d.toml")
        assert (s.ocean, s.vehicles, s.rendezvous, s.planner) == (
            base.ocean, base.vehicles, base.rendezvous, base.planner)
        np.testing.assert_array_equal(s.obstacles.position, base.obstacles.position)
        np.testing.assert_array_equal(s.obstacles.sigma, base.obstacles.sigma)
        growth = s.obstacles.sigma_growth
        assert np.all((growth >= 0.005) & (growth <= 0.035))  # 4.4.3
        v = s.obstacles.velocity
        if moving:
            assert np.all(np.any(v != 0.0, axis=1))
            assert np.all(np.abs(v) <= 0.05)
        else:
            assert not np.any(v)


def test_table_2_4_setups():
    free = load_scenario(THESIS / "table-2.4-free.toml")
    obst = load_scenario(THESIS / "table-2.4-obstacles.toml")
    for s in (free, obst):
        assert s.ocean.size == (25000.0, 25000.0) and s.ocean.grid == (26, 26)
        assert s.vehicles[0].start == (6000.0, 5000.0) and s.vehicles[0].speed == 2.0
        assert s.rendezvous.point == (18000.0, 18000.0)
        b = s.planner.budget
        assert (b.population, b.iterations, b.rrt_iterations) == (100, 100, 200)
        assert s.planner.path.control_points == 8
    assert len(free.obstacles) == 0
    assert 4 <= len(obst.obstacles) <= 6
    assert np.all((obst.obstacles.sigma >= 500.0) & (obst.obstacles.sigma <= 1000.0))
    assert free.ocean == obst.ocean and free.seed == obst.seed


@pytest.mark.parametrize("dims", (2, 3))
@pytest.mark.parametrize("k", CLASS_NUMBERS)
def test_class_files_follow_table_3_3(k: int, dims: int):
    s = load_scenario(THESIS / f"class-{k:02d}-{dims}d.toml")
    base = load_scenario(THESIS / f"table-3.2-{dims}d.toml")
    vary, fixed_obstacles = TABLE_3_3[k]
    mc = s.montecarlo
    assert mc.vary == vary
    assert mc.stop_tolerance == 1e-6
    assert (s.seed, s.ocean, s.vehicles, s.rendezvous, s.planner) == (
        base.seed, base.ocean, base.vehicles, base.rendezvous, base.planner)
    assert (s.planner.budget.population, s.planner.budget.iterations) == (1000, 100)
    if fixed_obstacles:
        np.testing.assert_array_equal(s.obstacles.position, base.obstacles.position)
        np.testing.assert_array_equal(s.obstacles.sigma, base.obstacles.sigma)
    else:
        assert len(s.obstacles) == 0
    start = np.asarray(s.vehicles[0].start)[None]
    goal = np.asarray(s.rendezvous.point)[None]
    if "start-goal" in vary:
        assert mc.start_region is not None and mc.goal_region is not None
        # Start near one corner, goal across: far apart on every draw.
        gap = _box_gap(*mc.start_region, *mc.goal_region)
        extent = max(s.ocean.size[:2])
        assert gap > 0.3 * extent
        if fixed_obstacles:
            reach = 2.0 * s.obstacles.sigma
            pos = s.obstacles.position[:, :dims]
            assert np.all(_box_distance(pos, *mc.start_region) > reach)
            assert np.all(_box_distance(pos, *mc.goal_region) > reach)
    else:
        assert mc.start_region is None and mc.goal_region is None
    if "obstacles" in vary:
        assert mc.obstacles == (3, 8)
        assert mc.obstacle_region is not None
        reach = 2.0 * mc.obstacle_sigma[1]
        boxes = ([mc.start_region, mc.goal_region] if "start-goal" in vary
                 else [(start[0], start[0]), (goal[0], goal[0])])
        for lo, hi in boxes:
            # A drawn obstacle (centre in its box, keep-out 2 sigma) never covers a start/goal.
            assert _box_gap(lo, hi, *mc.obstacle_region) >= reach
    else:
        assert mc.obstacle_region is None


@pytest.mark.parametrize("name", ["class-10-2d", "class-10-3d", "class-04-3d", "class-07-2d"])
def test_monte_carlo_instances_are_feasible_at_the_ends(name: str):
    s = load_scenario(THESIS / f"{name}.toml")
    for run in range(3):
        case = instance(s, run)
        world = build_world(case)
        assert world.point_problem(np.asarray(case.vehicles[0].start, float)) is None
        assert world.point_problem(np.asarray(case.rendezvous.point, float)) is None
