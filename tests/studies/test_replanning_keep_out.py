"""The re-planning study's missions keep out of true keep-out regions (issue 15, item 2): an
obstacle that appears on the committed section is re-checked, re-planned around within one
cycle or held short of; the study's paired verdict counts collisions as failures."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from coordinator.planning.replanning import SafetySettings
from sim_ocean.model.obstacles import Obstacles
from studies.replanning import Mission, load_case, paired_test, run_mission
from studies.significance import BETTER, SAME


@pytest.fixture(scope="module")
def static_case():
    """Case 4-1 in a field that does not change (fast to build, deterministic), no noise."""
    from fleet.scenario.world import build_world
    scenario, spec = load_case("4-1")
    vo = scenario.ocean.vortices
    static = replace(scenario, ocean=replace(scenario.ocean, vortices=replace(
        vo, drift=replace(vo.drift, centre=0.0, circulation=0.0, core_radius=0.0))))
    spec = replace(spec, measurement_noise=False)
    world = build_world(static)
    clear = run_mission(static, spec, "replan", truth=world)
    return static, spec, world, clear


def _on_first_section(clear: Mission, t: float) -> Obstacles:
    """An uncharted obstacle (radius 2 x 8 m) on the off-line plan at planned time t."""
    plan = clear.plans[0]
    at = np.array([np.interp(t, plan.times, plan.path[:, k]) for k in range(2)])
    return Obstacles(at[None], np.zeros((1, 2)), np.array([8.0]), np.zeros(1))


def test_an_obstacle_appearing_on_the_committed_section_is_re_planned_around(static_case):
    scenario, spec, world, clear = static_case
    assert clear.arrived and clear.inside == 0.0
    obstacle = _on_first_section(clear, 40.0)       # 120 m ahead of the start: out of range
    truth = replace(world, obstacles=obstacle)
    seen = replace(spec, sensor_range=60.0)         # detected about 15 s into the section
    # The thesis's cycle follows the committed section into it.
    blind = run_mission(scenario, seen, "replan", truth=truth, safety=None)
    np.testing.assert_allclose(blind.plans[0].path, clear.plans[0].path)  # unknown at t = 0
    assert blind.inside > 10.0
    # Re-checked every sweep: a re-plan at once, the plan 4 s later, 0 m inside.
    m = run_mission(scenario, seen, "replan", truth=truth)
    np.testing.assert_allclose(m.plans[0].path, clear.plans[0].path)
    assert m.urgent >= 1 and m.holds == 0
    assert 0.0 < m.response <= spec.refresh_period
    assert m.inside == 0.0 and m.violation == 0.0
    assert m.arrived and m.succeeded
    assert m.executed > clear.executed               # the way round costs time


def test_an_obstacle_seen_too_late_to_re_plan_first_is_held_short_of(static_case):
    scenario, spec, world, clear = static_case
    truth = replace(world, obstacles=_on_first_section(clear, 40.0))
    # edge seen within 20 m: after one 4 s sweep (12 m) there is less than a re-plan's 4 s left
    late = replace(spec, sensor_range=20.0)
    m = run_mission(scenario, late, "replan", truth=truth)
    assert m.holds >= 1 and m.held >= 4.0
    assert m.inside == 0.0 and m.arrived
    blind = run_mission(scenario, late, "replan", truth=truth, safety=None)
    assert blind.inside > 10.0
    # a larger margin in the planner still arrives, clear
    wide = run_mission(scenario, late, "replan", truth=truth,
                       safety=SafetySettings(plan_margin=10.0, check_margin=4.0))
    assert wide.inside == 0.0 and wide.arrived


def _mission(executed: float, arrived: bool = True, inside: float = 0.0) -> Mission:
    return Mission("replan", False, executed, executed, arrived, inside, 3, 0.0, 0,
                   np.zeros(0), (), np.zeros((1, 2)), inside)


def test_the_study_counts_collisions_and_non_arrivals_as_failures():
    rng = np.random.default_rng(5)
    t = rng.uniform(190.0, 260.0, 30)
    safe = [_mission(x) for x in t]
    # same times, but 8 collisions and 2 missions that never arrived
    risky = [_mission(x, inside=25.0 if i < 8 else 0.0, arrived=not 8 <= i < 10)
             for i, x in enumerate(t)]
    c = paired_test(safe, risky)
    assert (c.failures_a, c.failures_b) == (0, 10)
    assert c.verdict == BETTER and c.safer == 1 and c.faster == 0
    assert paired_test(risky, safe).verdict != BETTER
    # collisions only as many as chance allows: no verdict either way
    two = [_mission(x, inside=5.0 if i < 2 else 0.0) for i, x in enumerate(t)]
    assert paired_test(safe, two).verdict == SAME


@pytest.mark.parametrize("bad, says", [
    (["--out", "/nonexistent/report.md"], "--out /nonexistent/report.md: the directory"),
    (["--json", "{tmp}"], "is a directory"),
    (["--out", "{tmp}/report.md", "--json", "/nonexistent/r.json"], "--json /nonexistent"),
])
def test_the_study_refuses_an_output_it_cannot_write_before_any_mission(tmp_path, capsys, bad,
                                                                        says):
    from studies.replanning import main
    args = [a.replace("{tmp}", str(tmp_path)) for a in bad]
    if "--out" not in args:
        args += ["--out", str(tmp_path / "report.md")]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and says in err[0]
    assert not (tmp_path / "report.md").exists()
