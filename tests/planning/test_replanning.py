"""On-line re-planning (thesis chapter 4): dynamic shells, population reuse, the
planning cycle, measurements blended into the forecast, the fleet re-planner, bad input."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from coordinator.planning.fleet_replanning import replan_rendezvous
from coordinator.planning.path import PathSettings
from coordinator.planning.qpso import QPSOSettings
from coordinator.planning.rendezvous import FleetVehicle, RendezvousProblem, RendezvousTerms
from coordinator.planning.replanning import (ReplanProblem, Replanner, ReplanSettings,
                                             committed_section, position_at, replan)
from coordinator.planning.shells import adaptive_angle, advance_shells, initial_shells
from sim_ocean.model.grid import uniform_grid
from sim_ocean.model.measurement import (BlendSettings, CurrentProfile, Forecast, assimilate,
                                         blend_profile, hadcp_profile, refresh_forecast, snapshot)
from sim_ocean.model.obstacles import Obstacles
from sim_ocean.model.ocean import VortexOcean, vortex_ocean
from sim_ocean.model.target import MovingTarget
from sim_ocean.model.world import World

START = np.array([1.0, 1.0])
GOAL = np.array([500.0, 500.0])
DEFAULT_SETTINGS = ReplanSettings()


@pytest.fixture(scope="module")
def eddies() -> World:
    """The thesis 4.4 setting, static: 50 vortices on a 520 m square, 100 x 100 grid."""
    grid = vortex_ocean(VortexOcean((520.0, 520.0), (100, 100), 50, peak_speed=(0.3, 0.9)),
                        np.random.default_rng(7))
    return World(grid)


def offline(world, settings=DEFAULT_SETTINGS, seed=0, goal=GOAL):
    return replan(ReplanProblem(world, START, 0.0, goal, 3.0), None, settings,
                  np.random.default_rng(seed))


# -- dynamic shells (4-2..4-4, 4.3.2.2) ---------------------------------------------------------

def test_shell_trimming_keeps_every_control_point_ahead_of_the_vehicle():
    shells = initial_shells(START, GOAL, 12)
    w = shells.width
    assert w == pytest.approx(np.linalg.norm(GOAL - START) / 12)
    rng = np.random.default_rng(3)
    for rho in (0.0, 30.0, 200.0, 3 * w + 0.05 * w, 400.0, 650.0):
        position = START + rho * (GOAL - START) / np.linalg.norm(GOAL - START)
        s = advance_shells(shells, position, GOAL)
        dec = s.decomposition(position)
        points = dec.decode(dec.initial(500, rng))
        radius = np.linalg.norm(points - START, axis=2)
        assert radius.min() >= rho - 1e-9
        assert s.ids[0] == int(rho // w) + (1 if (rho % w) > 0.9 * w else 0)
    # 200 m: shells 0-2 (0-176.8 m) removed, shell 3 trimmed to [200, 235.7] m: 9 remain.
    s = advance_shells(shells, START + 200.0 * (GOAL - START) / np.linalg.norm(GOAL - START), GOAL)
    assert (s.first, s.count) == (3, 9)
    assert s.radii[:2] == pytest.approx([200.0, 4 * w])
    # A sliver thinner than 10 % of a shell goes with the shells behind.
    sliver = START + (4 * w - 0.05 * w) * (GOAL - START) / np.linalg.norm(GOAL - START)
    s = advance_shells(shells, sliver, GOAL)
    assert (s.first, s.count) == (4, 8)


def test_replanned_population_lies_ahead_of_the_predicted_position(eddies):
    plan = offline(eddies)
    section, times = committed_section(plan, 64.0)
    nxt = replan(ReplanProblem(eddies, section[-1], times[-1], GOAL, 3.0), plan.state,
                 ReplanSettings(), np.random.default_rng(1))
    rho = np.linalg.norm(section[-1] - START)
    assert np.linalg.norm(nxt.state.population - START, axis=2).min() >= rho - 1e-9
    assert nxt.control_points < plan.control_points == 12
    assert nxt.times[0] == times[-1] and np.allclose(nxt.path[0], section[-1])


def test_moving_target_removes_and_adds_shells_as_in_figure_4_5():
    shells = initial_shells(START, GOAL, 12)
    w = shells.width
    e = (GOAL - START) / np.linalg.norm(GOAL - START)
    # Within one shell closer: nothing to do.
    assert advance_shells(shells, START, GOAL - 0.5 * w * e).count == 12
    # Into the adjacent shell (Figure 4.5a): the outermost shell is removed.
    closer = advance_shells(shells, START, GOAL - 1.5 * w * e)
    assert closer.count == 11 and closer.outer == pytest.approx(11 * w)
    # Beyond the outermost shell (Figure 4.5b): a shell (and its control point) is added.
    further = advance_shells(shells, START, GOAL + 0.5 * w * e)
    assert further.count == 13 and further.control_points == 13
    assert advance_shells(shells, START, GOAL + 2.5 * w * e).count == 15


def test_moving_target_changes_the_control_point_count_of_the_plan(eddies):
    plan = offline(eddies)
    section, times = committed_section(plan, 64.0)
    settings = ReplanSettings()
    here = replan(ReplanProblem(eddies, section[-1], times[-1], GOAL, 3.0), plan.state,
                  settings, np.random.default_rng(1))
    w = plan.state.shells.width
    e = (GOAL - START) / np.linalg.norm(GOAL - START)
    away = replan(ReplanProblem(eddies, section[-1], times[-1], GOAL - 1.5 * w * e, 3.0),
                  plan.state, settings, np.random.default_rng(1))
    assert away.control_points == here.control_points - 1
    target = MovingTarget((500.0, 500.0), 0.5, 1.25 * math.pi)   # towards the vehicle
    moving = replan(ReplanProblem(eddies, START, 0.0, target, 3.0), None, settings,
                    np.random.default_rng(0))
    # The plan goes to where the target will be at the expected arrival.
    assert np.allclose(moving.goal, target.predict(np.linalg.norm(GOAL - START) / 3.0))


# -- population reuse (Algorithm 4.1) -----------------------------------------------------------

def test_reused_optimal_population_stays_optimal_in_an_unchanged_field(eddies):
    strong = ReplanSettings(initial_iterations=300)
    plan = offline(eddies, strong)
    section, times = committed_section(plan, 64.0)
    problem = ReplanProblem(eddies, section[-1], times[-1], GOAL, 3.0)
    reused = [replan(problem, plan.state, strong, np.random.default_rng(k)).arrival_time
              for k in range(3)]
    fresh = [replan(problem, plan.state, replace(strong, scheme="reactive"),
                    np.random.default_rng(k)).arrival_time for k in range(3)]
    # The remaining path keeps the arrival: within 0.3 % of the off-line plan's (off-line
    # 235.6 s); a fresh swarm at the same 10 iterations does worse.
    assert max(reused) <= plan.arrival_time * 1.003
    assert np.mean(fresh) > np.mean(reused)


def test_replan_beats_reactive_at_equal_iterations_over_a_mission(eddies):
    settings = ReplanSettings()
    totals = {}
    for scheme in ("replan", "reactive"):
        s = replace(settings, scheme=scheme)
        arrivals = []
        for seed in range(3):
            plan = offline(eddies, s, seed)
            rng = np.random.default_rng(100 + seed)
            while plan.travel_time > 64.0:
                section, times = committed_section(plan, 64.0)
                plan = replan(ReplanProblem(eddies, section[-1], times[-1], GOAL, 3.0),
                              plan.state, s, rng)
            arrivals.append(plan.arrival_time)
        totals[scheme] = np.mean(arrivals)
    assert totals["replan"] < totals["reactive"]


# -- simulated against executed (Figures 4.6-4.10) ----------------------------------------------

def test_executed_time_equals_simulated_time_when_the_field_does_not_change():
    from studies.replanning import load_case, run_mission
    scenario, spec = load_case("4-1")
    vo = scenario.ocean.vortices
    static = replace(scenario, ocean=replace(scenario.ocean, vortices=replace(
        vo, drift=replace(vo.drift, centre=0.0, circulation=0.0, core_radius=0.0))))
    quiet = replace(spec, measurement_noise=False)
    m = run_mission(static, quiet, "replan")
    assert m.arrived and m.cycles >= 2
    assert m.executed == pytest.approx(m.simulated, rel=1e-12)
    # In the changing field of the case the two differ.
    moving = run_mission(scenario, quiet, "replan")
    assert abs(moving.executed - moving.simulated) > 0.1


def test_committed_section_ends_on_a_plan_sample_about_dt_ahead(eddies):
    plan = offline(eddies)
    section, times = committed_section(plan, 64.0)
    assert times[-1] <= 64.0 < times[-1] + np.diff(plan.times).max() + 1e-9
    assert np.allclose(position_at(plan, times[-1]), section[-1])


# -- a required arrival time (speed within a window) --------------------------------------------

def test_required_arrival_time_is_met_by_slowing_down_within_the_window(eddies):
    free = offline(eddies)
    want = free.arrival_time * 1.08
    plan = replan(ReplanProblem(eddies, START, 0.0, GOAL, 3.0, arrival_time=want,
                                speed_window=(0.8, 1.0)), None, ReplanSettings(),
                  np.random.default_rng(0))
    assert 0.8 * 3.0 <= plan.speed < 3.0
    assert plan.arrival_time == pytest.approx(want, rel=0.01)
    late = replan(ReplanProblem(eddies, START, 0.0, GOAL, 3.0, arrival_time=10.0,
                                speed_window=(0.8, 1.0)), None, ReplanSettings(),
                  np.random.default_rng(0))
    assert late.speed == 3.0 and late.arrival_time > 10.0


# -- the fleet: re-planning the rendezvous -------------------------------------------------------

def test_fleet_replan_reuses_the_population_and_follows_a_moving_point(eddies):
    vehicles = (FleetVehicle("auv1", np.array([10.0, 10.0]), 3.0),
                FleetVehicle("auv2", np.array([60.0, 480.0]), 2.0))
    problem = RendezvousProblem(world=eddies, vehicles=vehicles, terms=RendezvousTerms(
        scheme="fixed", point=(400.0, 300.0)))
    path = PathSettings(8, 1152)
    first = replan_rendezvous(problem, None, path, QPSOSettings(100, 50), np.random.default_rng(0))
    assert first.plan.feasible and first.kept == 0
    # 30 s on: every vehicle at its planned position; the point moved 20 m.
    moved = []
    for v in vehicles:
        p = first.plan.plans[v.id]
        moved.append(replace(v, start=np.array([np.interp(30.0, np.r_[0, np.cumsum(
            np.linalg.norm(np.diff(p.path, axis=0), axis=1)) / p.speed], p.path[:, k])
            for k in range(2)])))
    nxt_problem = replace(problem, vehicles=tuple(moved),
                          terms=replace(problem.terms, point=(420.0, 300.0)), t0=30.0)
    reuse = replan_rendezvous(nxt_problem, first.state, path, QPSOSettings(100, 10),
                              np.random.default_rng(1))
    react = replan_rendezvous(nxt_problem, first.state, path, QPSOSettings(100, 10),
                              np.random.default_rng(1), scheme="reactive")
    assert reuse.kept > 0.5 * reuse.total
    assert np.allclose(reuse.plan.point, [420.0, 300.0])
    assert reuse.plan.feasible
    assert reuse.plan.fitness < react.plan.fitness


def test_fleet_vehicle_inside_a_keep_out_region_plans_its_way_out(eddies):
    blocked = replace(eddies, obstacles=Obstacles(np.array([[12.0, 12.0]]), np.zeros((1, 2)),
                                                  np.array([8.0]), np.zeros(1)))
    vehicles = (FleetVehicle("auv1", np.array([10.0, 10.0]), 3.0),
                FleetVehicle("auv2", np.array([60.0, 480.0]), 2.0))
    problem = RendezvousProblem(world=blocked, vehicles=vehicles, terms=RendezvousTerms(
        scheme="fixed", point=(400.0, 300.0)))
    out = replan_rendezvous(problem, None, PathSettings(8, 1152), QPSOSettings(100, 20),
                            np.random.default_rng(0))
    stuck = out.plan.plans["auv1"]
    assert not stuck.feasible and 0 < stuck.violation < 40 and len(stuck.path) == 1152
    assert out.plan.plans["auv2"].feasible


# -- measurements blended into the forecast ------------------------------------------------------

def test_hadcp_profile_corrects_the_forecast_near_the_bins():
    truth = uniform_grid((1000.0, 1000.0), (0.5, 0.0), (51, 51))
    forecast = uniform_grid((1000.0, 1000.0), (0.0, 0.0), (51, 51))
    profile = hadcp_profile(truth, np.array([200.0, 500.0]), np.array([1.0, 0.0]), 0.0, 300.0, 10)
    assert profile.points[-1] == pytest.approx([500.0, 500.0])
    blended = blend_profile(forecast, profile, BlendSettings(noise_ratio=0.05))
    at_bins = blended.sample(profile.points)[:, 0]
    assert at_bins.min() > 0.45 and at_bins.max() <= 0.5 + 1e-12
    far = blended.sample(np.array([[900.0, 100.0]]))[0, 0]
    assert far == pytest.approx(0.0, abs=1e-6)


def test_bad_measurements_are_rejected_counted_and_the_last_forecast_kept():
    grid = uniform_grid((1000.0, 1000.0), (0.2, 0.1), (11, 11))
    fc = Forecast(grid)
    pts = np.array([[100.0, 100.0], [200.0, 100.0]])
    nan = CurrentProfile(0.0, pts, np.array([[0.1, np.nan], [0.1, 0.0]]))
    fast = CurrentProfile(0.0, pts, np.array([[25.0, 0.0], [0.1, 0.0]]))
    outside = CurrentProfile(0.0, pts + 5000.0, np.zeros((2, 2)))
    for k, bad in enumerate((nan, fast, outside), start=1):
        fc = assimilate(fc, bad)
        assert fc.currents is grid and fc.rejected == k
    assert "NaN" in fc.warnings[0] and "exceeds" in fc.warnings[1] and "outside" in fc.warnings[2]
    good = assimilate(fc, CurrentProfile(0.0, pts, np.array([[0.3, 0.1], [0.3, 0.1]])))
    assert good.rejected == 3 and good.currents is not grid
    u = np.full((1, 1, 11, 11), np.nan)
    again = refresh_forecast(good, grid.x, grid.y, grid.z, grid.t, u, u, u)
    assert again.rejected == 4 and again.currents is good.currents


def test_snapshot_interpolates_the_forecast_in_time():
    a = uniform_grid((100.0, 100.0), (0.0, 0.0))
    field = replace(a, t=np.array([0.0, 10.0]), u=np.concatenate([a.u, a.u + 1.0]),
                    v=np.concatenate([a.v, a.v]), w=np.concatenate([a.w, a.w]))
    assert snapshot(field, 2.5).u.max() == pytest.approx(0.25)


# -- bad states of the world: clear results, never an exception ----------------------------------

def test_vehicle_at_or_past_the_target_gives_a_clear_result(eddies):
    plan = offline(eddies)
    settings = ReplanSettings()
    done = replan(ReplanProblem(eddies, GOAL + 0.5, 200.0, GOAL, 3.0), plan.state, settings,
                  np.random.default_rng(0))
    assert done.status == "arrived" and done.travel_time == 0.0 and done.feasible
    # Past the target (the target is now behind the vehicle): shells rebuilt about the vehicle.
    past = replan(ReplanProblem(eddies, np.array([510.0, 510.0]), 200.0, np.array([480.0, 470.0]),
                                3.0), plan.state, settings, np.random.default_rng(0))
    assert past.status == "ok" and past.reshelled
    assert np.allclose(past.path[-1], [480.0, 470.0])


def test_target_inside_an_obstacle_is_infeasible_with_a_reason(eddies):
    blocked = replace(eddies, obstacles=Obstacles(np.array([[500.0, 500.0]]), np.zeros((1, 2)),
                                                  np.array([20.0]), np.zeros(1)))
    plan = replan(ReplanProblem(blocked, START, 0.0, GOAL, 3.0), None, ReplanSettings(),
                  np.random.default_rng(0))
    assert plan.status == "infeasible" and not plan.feasible
    assert plan.reason.startswith("target:") and "obstacle" in plan.reason
    # A vehicle inside a keep-out region (an obstacle just detected) plans its way out.
    inside = replace(eddies, obstacles=Obstacles(np.array([[5.0, 5.0]]), np.zeros((1, 2)),
                                                 np.array([10.0]), np.zeros(1)))
    out = replan(ReplanProblem(inside, START, 0.0, GOAL, 3.0), None, ReplanSettings(),
                 np.random.default_rng(0))
    assert out.status == "violating" and 0 < out.violation < 30.0 and len(out.path) == 1152
    off = replan(ReplanProblem(eddies, np.array([-50.0, 1.0]), 0.0, GOAL, 3.0), None,
                 ReplanSettings(), np.random.default_rng(0))
    assert off.status == "infeasible" and "outside the operating area" in off.reason
    nan = replan(ReplanProblem(eddies, np.array([np.nan, 1.0]), 0.0, GOAL, 3.0), None,
                 ReplanSettings(), np.random.default_rng(0))
    assert nan.status == "infeasible"
    with pytest.raises(ValueError, match="goal must have 2 coordinates"):
        ReplanProblem(eddies, START, 0.0, [1.0, 2.0, 3.0], 3.0)   # a caller's bug, not the sea's


# -- options and purity --------------------------------------------------------------------------

def test_adaptive_angle_narrows_towards_the_target(eddies):
    wide, narrow = math.pi / 3, math.pi / 6
    assert adaptive_angle(700.0, 700.0, wide, narrow) == pytest.approx(wide)
    assert adaptive_angle(350.0, 700.0, wide, narrow) == pytest.approx(math.pi / 4)
    assert adaptive_angle(0.0, 700.0, wide, narrow) == pytest.approx(narrow)
    settings = ReplanSettings(adaptive_angle=True)
    plan = offline(eddies, settings)
    section, times = committed_section(plan, 64.0)
    nxt = replan(ReplanProblem(eddies, section[-1], times[-1], GOAL, 3.0), plan.state, settings,
                 np.random.default_rng(1))
    assert nxt.state.shells.opening_angle < math.pi / 3


def test_the_replanner_object_is_deterministic_for_a_seed(eddies):
    planner = Replanner(ReplanSettings(initial_iterations=10))
    problem = ReplanProblem(eddies, START, 0.0, GOAL, 3.0)
    a = planner.plan(problem, None, np.random.default_rng(5))
    b = planner.plan(problem, None, np.random.default_rng(5))
    assert np.array_equal(a.path, b.path) and np.array_equal(a.times, b.times)
    assert a.status == "ok" and a.times[0] == 0.0 and np.all(np.diff(a.times) > 0)


def test_replanning_in_3d_keeps_the_arrival_in_a_uniform_current():
    world = World(uniform_grid((2000.0, 2000.0, 200.0), (0.2, 0.1, 0.0), (11, 11)))
    settings = ReplanSettings(control_points=6, initial_iterations=20)
    goal = np.array([1800.0, 1500.0, -150.0])
    plan = replan(ReplanProblem(world, [100.0, 100.0, -20.0], 0.0, goal, 2.0), None, settings,
                  np.random.default_rng(0))
    assert plan.status == "ok" and plan.path.shape == (1152, 3)
    section, times = committed_section(plan, 300.0)
    nxt = replan(ReplanProblem(world, section[-1], times[-1], goal, 2.0), plan.state, settings,
                 np.random.default_rng(1))
    # Straight-line time with the current's along-track help is about 994 s.
    assert nxt.arrival_time <= plan.arrival_time + 0.5 and nxt.arrival_time < 1000.0
    assert nxt.control_points == 5 and np.allclose(nxt.path[-1], goal)
