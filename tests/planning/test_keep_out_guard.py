"""Keeping out of known keep-out regions between plans (issue 15, item 2): the re-check of
what a vehicle will drive, the safe action, the planner's margin."""

from __future__ import annotations

import math

import numpy as np
import pytest

from coordinator.planning.replanning import (SafeAction, SafetySettings, check_ahead,
                                             entry_time, escape_heading, growth_margins,
                                             planning_obstacles, section_safe, widened)
from sim_ocean.model.picture import first_conflict
from sim_ocean.model.obstacles import Obstacles, metres_inside

SAFETY = SafetySettings()           # plan 5 m, check 2 m, latency 4 s, sweeps every 4 s


def straight(length=300.0, speed=3.0, n=101):
    x = np.linspace(0.0, length, n)
    return np.column_stack([x, np.zeros(n)]), x / speed


def obstacle(x, y, sigma, growth=0.0, velocity=(0.0, 0.0), t0=0.0):
    return Obstacles(np.array([[x, y]]), np.array([velocity]), np.array([sigma]),
                     np.array([growth]), t0=t0)


def test_a_clear_section_continues():
    pts, t = straight()
    c = check_ahead(pts, t, Obstacles.none(), SAFETY)
    assert c.action == SafeAction.CONTINUE and c.entry == math.inf
    c = check_ahead(pts, t, obstacle(150.0, 40.0, 10.0), SAFETY)    # 40 m off, radius 20 m
    assert c.action == SafeAction.CONTINUE


def test_a_new_obstacle_far_ahead_on_the_section_re_plans_at_once():
    # radius 20 m (+ 2 m) about x = 200: entered at x = 178, t = 59.3 s, long after 4 s
    pts, t = straight()
    c = check_ahead(pts, t, obstacle(200.0, 0.0, 10.0), SAFETY)
    assert c.action == SafeAction.REPLAN
    assert c.entry == pytest.approx(178.0 / 3.0, abs=1.0)
    assert c.start_time == pytest.approx(4.0)
    np.testing.assert_allclose(c.start, [12.0, 0.0])      # where the vehicle is when it arrives


def test_an_obstacle_too_close_to_re_plan_first_holds_where_the_vehicle_is():
    pts, t = straight()
    c = check_ahead(pts, t, obstacle(20.0, 0.0, 4.0), SAFETY)       # entered after ~3.3 s
    assert c.action == SafeAction.HOLD
    assert c.entry < SAFETY.latency
    np.testing.assert_allclose(c.start, [0.0, 0.0])
    assert c.start_time == pytest.approx(4.0)


def test_growth_of_uncertainty_alone_makes_a_section_unsafe():
    # radius 2 (5 + 0.5 t) = 10 + t: clear of the track (30 m off) now, over it by t = 50 s
    pts, t = straight()
    grows = obstacle(150.0, 30.0, 5.0, growth=0.5)
    assert not grows.contains(pts, 0.0).any()
    assert metres_inside(pts, t, grows, 2.0) > 0
    c = check_ahead(pts, t, grows, SAFETY)
    assert c.action == SafeAction.REPLAN
    assert 20.0 < c.entry < 50.0
    # the same obstacle without growth is no reason to act
    assert check_ahead(pts, t, obstacle(150.0, 30.0, 5.0), SAFETY).action == SafeAction.CONTINUE
    # nor is an obstacle that drifts away from the track
    away = obstacle(150.0, 24.0, 5.0, velocity=(0.0, 1.0))
    assert check_ahead(pts, t, away, SAFETY).action == SafeAction.CONTINUE


def test_section_safe_keeps_the_check_margin_and_lets_a_vehicle_out():
    pts, t = straight()
    # 21 m off a 20 m region: inside the 2 m margin along the way
    assert not section_safe(pts, t, obstacle(150.0, 21.0, 10.0), SAFETY)
    assert section_safe(pts, t, obstacle(150.0, 23.0, 10.0), SAFETY)
    # a vehicle standing within the margin may drive off as long as it does not enter
    near = obstacle(0.0, 21.0, 10.0)
    assert section_safe(pts, t, near, SAFETY)
    towards = np.column_stack([np.zeros(11), np.linspace(0.0, 30.0, 11)])
    assert not section_safe(towards, np.linspace(0.0, 10.0, 11), near, SAFETY)
    # a vehicle inside a region (one just detected on top of it) may follow its way out
    assert section_safe(pts, t, obstacle(5.0, 0.0, 10.0), SAFETY)


def test_entry_time_and_margins_widen_the_radius_exactly():
    pts, t = straight()
    obs = obstacle(200.0, 0.0, 10.0, growth=0.1, t0=5.0)
    wide = widened(obs, 5.0)
    for when in (0.0, 5.0, 60.0):
        np.testing.assert_allclose(wide.keep_out_radius(when), obs.keep_out_radius(when) + 5.0)
    np.testing.assert_allclose(planning_obstacles(obs, SAFETY).keep_out_radius(30.0),
                               obs.keep_out_radius(30.0) + SAFETY.plan_margin)
    assert widened(obs, 0.0) is obs
    e0 = entry_time(pts, t, obs, 0.0)
    e5 = entry_time(pts, t, obs, 5.0)
    assert e5 < e0 < math.inf
    assert entry_time(pts, t, Obstacles.none(), 5.0) == math.inf


def test_safety_settings_are_checked():
    with pytest.raises(ValueError, match="check_margin"):
        SafetySettings(plan_margin=1.0, check_margin=2.0)
    with pytest.raises(ValueError, match="latency"):
        SafetySettings(latency=0.0)
    with pytest.raises(ValueError, match="sense_period"):
        SafetySettings(sense_period=-1.0)


def test_a_holding_vehicle_turns_away_from_a_region_that_comes_to_it():
    here = np.array([0.0, 0.0])
    # nothing near: keep holding
    assert not escape_heading(here, 0.0, Obstacles.none(), SAFETY).any()
    assert not escape_heading(here, 0.0, obstacle(100.0, 0.0, 10.0), SAFETY).any()
    # a region's edge 20 m east, drifting west at 4 m/s: 4 m off the vehicle 4 s on -> go west
    comes = obstacle(30.0, 0.0, 5.0, velocity=(-4.0, 0.0))
    assert not escape_heading(here, 0.0, obstacle(30.0, 0.0, 5.0, velocity=(-2.0, 0.0)),
                              SAFETY).any()             # 12 m off by then: keep holding
    np.testing.assert_allclose(escape_heading(here, 0.0, comes, SAFETY), [-1.0, 0.0])
    # one growing over it from the north-east: away to the south-west
    grows = obstacle(20.0, 20.0, 10.0, growth=1.0)
    np.testing.assert_allclose(escape_heading(here, 0.0, grows, SAFETY),
                               [-math.sqrt(0.5), -math.sqrt(0.5)])
    # two from either side along x and one from the north: away to the south
    three = Obstacles(np.array([[14.0, 0.0], [-14.0, 0.0], [0.0, 13.0]]), np.zeros((3, 2)),
                      np.full(3, 5.0), np.zeros(3))
    np.testing.assert_allclose(escape_heading(here, 0.0, three, SAFETY), [0.0, -1.0],
                               atol=1e-12)


def test_the_guard_takes_the_obstacles_own_keep_out_factor():
    # sigma 10 m, 30 m off the track: clear at 2 sigma (20 + 2 m), over it at 3 sigma (30 m)
    pts, t = straight()
    two = obstacle(150.0, 30.0, 10.0)
    three = Obstacles(two.position, two.velocity, two.sigma, two.sigma_growth, keep_out_sigmas=3.0)
    assert check_ahead(pts, t, two, SAFETY).action == SafeAction.CONTINUE
    assert check_ahead(pts, t, three, SAFETY).action == SafeAction.REPLAN
    assert section_safe(pts, t, two, SAFETY) and not section_safe(pts, t, three, SAFETY)
    np.testing.assert_allclose(widened(three, 6.0).keep_out_radius(0.0), [36.0])
    assert widened(three, 6.0).keep_out_sigmas == 3.0
    assert entry_time(pts, t, three, 1.0) < math.inf == entry_time(pts, t, two, 1.0)
    # a region 32 m off grows to the vehicle only at 3 sigma: 2 m off, within plan_margin
    here = np.array([0.0, 0.0])
    assert not escape_heading(here, 0.0, obstacle(32.0, 0.0, 10.0), SAFETY).any()
    wide = Obstacles(np.array([[32.0, 0.0]]), np.zeros((1, 2)), np.array([10.0]), np.zeros(1),
                     keep_out_sigmas=3.0)
    np.testing.assert_allclose(escape_heading(here, 0.0, wide, SAFETY), [-1.0, 0.0])


def test_a_plan_keeps_clear_of_the_growth_it_would_meet_if_it_lagged():
    # Two regions: sigma 100 m growing 0.15 m/s (k = 2: radius 200 m, +0.3 m/s) and a static one.
    obs = Obstacles(np.array([[0.0, 0.0], [5000.0, 0.0]]), np.zeros((2, 2)),
                    np.array([100.0, 100.0]), np.array([0.15, 0.0]))
    far = np.array([[-3000.0, 0.0]])
    # margin 100 m + 300 s of growth (90 m) on the growing one, 100 m on the static one
    np.testing.assert_allclose(growth_margins(obs, far, 0.0, 100.0, 300.0), [190.0, 100.0])
    # A start 150 m off the growing region's edge: its margin stops 1 m short of the start.
    near = np.array([[350.0, 0.0]])
    np.testing.assert_allclose(growth_margins(obs, near, 0.0, 100.0, 300.0), [149.0, 100.0])
    # A start inside it: no margin there (the vehicle plans, or escapes, its way out).
    inside = np.array([[150.0, 0.0]])
    np.testing.assert_allclose(growth_margins(obs, inside, 0.0, 100.0, 300.0), [0.0, 100.0])
    np.testing.assert_allclose(widened(obs, np.array([190.0, 100.0])).keep_out_radius(0.0),
                               [390.0, 300.0])
    # The point: a path that grazes the growing region on schedule (clear by 10 m at t = 1000 s)
    # is inside it once the vehicle lags 100 s (the radius grew 30 m more); the path that keeps
    # the margins is clear with that lag too.
    y = 200.0 + 0.3 * 1000.0 + 10.0
    x = np.linspace(-2000.0, 2000.0, 81)
    grazing = np.column_stack([x, np.full_like(x, y)])
    times = 1000.0 + x / 2.0
    assert first_conflict(grazing, times, obs) is None
    assert first_conflict(grazing, times + 100.0, obs) is not None
    wide = widened(obs, growth_margins(obs, far, 0.0, 100.0, 300.0))
    assert first_conflict(grazing, times, wide) is not None    # the planner refuses the graze
    kept = np.column_stack([x, np.full_like(x, y + 190.0)])
    assert first_conflict(kept, times, wide) is None
    assert first_conflict(kept, times + 300.0, obs) is None    # holds for a lag of 300 s
