"""Planning only on what the fleet knows, and acting on new knowledge at once (issue 15).

The agents' obstacle memory, guidance clear of known keep-out regions, the safe action (hold
short), and, on the in-memory bus with the uncharted-obstacle scenario: the coordinator's
re-plan in the round of the detection, the agent's own local re-plan, the ground truth reaching
no planner, and what happens without all this (the vehicle drives into the true region).
"""

from __future__ import annotations

import asyncio
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from agents.agent import AgentSettings
from agents.guidance import GuidanceSettings, Track, keep_clear, steer, track_hazard
from agents.mission import (Escaping, HoldingShort, SendCommand, Tick, VehicleMode, decide,
                            initial_state, link_changed, offer_plan)
from fleet.components import agent_service, sim_service
from fleet.scenario.reader import load_scenario
from fleet.scenario.world import build_world
from memory_fleet import run_memory_fleet
from protocols import keys
from protocols.bus import MemoryNetwork, intersects
from protocols.messages import Command, ObstacleReport, Plan, VehicleState, decode, encode
from protocols.units import NS
from sim_ocean.model.obstacles import Obstacles, metres_inside
from sim_ocean.model.picture import obstacles_at

UNCHARTED = Path(__file__).parents[2] / "scenarios" / "uncharted.toml"
CALM = np.zeros(3)
G = GuidanceSettings()


def _region(x: float, y: float, sigma: float, growth: float = 0.0, k: float = 2.0) -> Obstacles:
    return Obstacles(np.array([[x, y]]), np.zeros((1, 2)), np.array([sigma]),
                     np.array([growth]), 0.0, k)


def _east_plan(seq: int = 1, north: float = 0.0) -> Plan:
    """Due east from the origin to (2000, 0) at 2 m/s, a point every 50 m; ``north`` bends the
    middle of the path that far north (a detour)."""
    x = np.arange(0.0, 2001.0, 50.0)
    y = north * np.sin(np.pi * x / 2000.0)
    path = np.column_stack([x, y, np.zeros_like(x)])
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    times = np.round(arc / 2.0 * NS).astype(np.int64)
    return Plan("auv1", f"p{seq}", 1, seq, 0, path, times, 2.0, np.array([2000.0, 0.0, 0.0]),
                int(times[-1]), ("auv1",))


def _following(settings: AgentSettings):
    state = link_changed(initial_state(settings), True, 0.0)
    state, _ = offer_plan(state, _east_plan())
    state, _ = decide(settings, state, Tick(0.0, 0, np.zeros(3), CALM))
    assert state.mode == VehicleMode.FOLLOWING
    return state


def _tick(t: float, x: float, y: float = 0.0, obstacles: Obstacles | None = None) -> Tick:
    return Tick(t, round(t * NS), np.array([x, y, 0.0]), CALM, obstacles=obstacles)


def _command(actions) -> np.ndarray:
    (cmd,) = [a for a in actions if isinstance(a, SendCommand)]
    return cmd.water_velocity


# ---- guidance and the safe action (pure) -----------------------------------------------------
def test_track_hazard_measures_where_and_how_deep_the_track_enters_a_region():
    track = Track(_east_plan().path, _east_plan().times_ns / NS, 2.0, np.array([2e3, 0, 0]),
                  1000.0)
    region = _region(1000.0, 0.0, 150.0)            # keep-out radius 300 m: x in (700, 1300)
    hz = track_hazard(track, np.array([300.0, 0.0, 0.0]), 150.0, 0, region)
    assert hz.distance == pytest.approx(450.0)      # first point inside: x = 750
    assert hz.depth == pytest.approx(300.0) and hz.obstacle == 0
    assert track_hazard(track, np.array([300.0, 0.0, 0.0]), 150.0, 0, None) is None
    # 350 m to the side the track is clear, until the region has grown over it.
    side = _region(1000.0, 350.0, 150.0, growth=0.1)
    assert track_hazard(track, np.array([0.0, 0.0, 0.0]), 0.0, 0, side) is not None
    assert track_hazard(track, np.array([0.0, 0.0, 0.0]), 0.0, 0,
                        _region(1000.0, 350.0, 150.0)) is None


def test_guidance_takes_out_what_points_into_a_nearby_region_and_slows_straight_at_it():
    region = _region(0.0, 0.0, 150.0)                # keep-out radius 300 m
    # 50 m outside the boundary (half the 100 m band), heading south-east, at 45 degrees in:
    e = np.array([1.0, -1.0, 0.0]) / np.sqrt(2.0)
    out = keep_clear(e, np.array([0.0, 350.0, 0.0]), 0.0, region, G)
    np.testing.assert_allclose(out, [np.sqrt(0.5), -0.5 * np.sqrt(0.5), 0.0])
    # Straight at it: the same direction at half the speed; at the boundary, nothing.
    np.testing.assert_allclose(keep_clear(np.array([0.0, -1.0, 0.0]),
                                          np.array([0.0, 350.0, 0.0]), 0.0, region, G),
                               [0.0, -0.5, 0.0])
    assert not keep_clear(np.array([0.0, -1.0, 0.0]), np.array([0.0, 300.0, 0.0]), 0.0,
                          region, G).any()
    # Inside: straight out. Beyond the band, or heading away: unchanged.
    np.testing.assert_allclose(keep_clear(np.array([0.0, -1.0, 0.0]),
                                          np.array([0.0, 200.0, 0.0]), 0.0, region, G),
                               [0.0, 1.0, 0.0])
    np.testing.assert_allclose(keep_clear(e, np.array([0.0, 450.0, 0.0]), 0.0, region, G), e)
    away = np.array([0.0, 1.0, 0.0])
    np.testing.assert_allclose(keep_clear(away, np.array([0.0, 350.0, 0.0]), 0.0, region, G),
                               away)
    # A region that grows 1 m/s reaches 420 m within the 60 s horizon: 400 m is inside then.
    grows = _region(0.0, 0.0, 150.0, growth=1.0)
    np.testing.assert_allclose(keep_clear(np.array([0.0, -1.0, 0.0]),
                                          np.array([0.0, 400.0, 0.0]), 0.0, grows, G),
                               [0.0, 1.0, 0.0])


def test_line_of_sight_on_a_path_hugging_a_region_stays_outside_it():
    # A path along a circle 5 m outside a 1000 m keep-out radius: pure pursuit with a 200 m
    # lookahead would cut 15 m inside; guidance keeps the vehicle out.
    region = _region(0.0, 0.0, 500.0)
    a = np.linspace(-0.6, 0.6, 121)
    path = np.column_stack([1005.0 * np.cos(a), 1005.0 * np.sin(a), np.zeros_like(a)])
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    track = Track(path, arc / 2.0, 2.0, path[-1], arc[-1] / 2.0)
    for obstacles in (None, region):
        p, t, hint, worst = path[0].copy(), 0.0, 0, np.inf
        while t < arc[-1] / 2.0 - 100.0:
            s = steer(track, p, t, CALM, 2.0, hint, G, obstacles)
            hint = s.segment
            p = p + 5.0 * s.water_velocity
            t += 5.0
            worst = min(worst, float(np.linalg.norm(p[:2])) - 1000.0)
        if obstacles is None:
            assert worst < -10.0               # what line of sight alone does
        else:
            assert worst > 0.0


def test_the_vehicle_holds_short_of_a_region_its_track_enters_and_goes_on_when_a_safe_track_comes():
    s = AgentSettings("auv1", "auv", 2.0)
    state = _following(s)
    region = _region(1000.0, 0.0, 150.0)               # the track enters it at x = 700 (750)
    # 450 m before the first point inside: beyond the 300 m guard, it goes on, the hazard noted.
    state, actions = decide(s, state, _tick(150.0, 300.0, obstacles=region))
    assert state.hazard == "track enters keep-out region 0" and not state.guarding
    np.testing.assert_allclose(_command(actions), [2.0, 0.0, 0.0], atol=1e-6)
    # 300 m before it: the safe action begins, station kept where it is.
    state, actions = decide(s, state, _tick(225.0, 450.0, obstacles=region))
    (held,) = [a for a in actions if isinstance(a, HoldingShort)]
    assert held.distance == pytest.approx(300.0) and state.guarding and state.safe_actions == 1
    np.testing.assert_allclose(_command(actions), [0.0, 0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(state.hold_point, [450.0, 0.0, 0.0])
    # Still holding later (no new spell); the vehicle never moved towards the region.
    for t in (235.0, 600.0):
        state, actions = decide(s, state, _tick(t, 450.0, obstacles=region))
        assert state.guarding and not [a for a in actions if isinstance(a, HoldingShort)]
        np.testing.assert_allclose(_command(actions), [0.0, 0.0, 0.0], atol=1e-9)
    # A region that grows towards it: sigma 150 m + 0.5 m/s makes 2 sigma = 1060 m by
    # t + 60 s = 760 s, over the hold point; the standoff point moves 150 m outside that, to
    # x = -210 m, and the vehicle backs away to it at full speed.
    grows = _region(1000.0, 0.0, 150.0, growth=0.5)
    state, actions = decide(s, state, _tick(700.0, 450.0, obstacles=grows))
    np.testing.assert_allclose(_command(actions), [-2.0, 0.0, 0.0], atol=1e-9)
    # A safe plan arrives (a detour 600 m north): it follows it, the spell over.
    state, _ = offer_plan(state, _east_plan(2, north=600.0))
    state, actions = decide(s, state, _tick(710.0, 450.0, obstacles=region))
    assert not state.guarding and state.hazard is None and state.safe_actions == 1
    assert np.linalg.norm(_command(actions)) > 1.0


def test_a_vehicle_holding_short_that_holds_in_another_mode_holds_short_again_after():
    # Holding short, then the link is lost (it holds there under lost-link), then back: the
    # track still enters the region, so a new spell begins where it is (once it crashed).
    s = AgentSettings("auv1", "auv", 2.0, lost_link="hold", lost_link_after=60.0)
    state = _following(s)
    region = _region(1000.0, 0.0, 150.0)
    state, _ = decide(s, state, _tick(225.0, 450.0, obstacles=region))
    assert state.guarding and state.safe_actions == 1
    state = link_changed(state, False, 230.0)
    state, _ = decide(s, state, _tick(300.0, 450.0, obstacles=region))
    assert state.mode == VehicleMode.LOST_LINK and not state.guarding
    state = link_changed(state, True, 310.0)
    state, actions = decide(s, state, _tick(320.0, 460.0, obstacles=region))
    assert state.guarding and state.safe_actions == 2
    assert [a for a in actions if isinstance(a, HoldingShort)]
    np.testing.assert_allclose(state.hold_point, [460.0, 0.0, 0.0])
    # The same after holding for a new plan's departure (6.3.3) that still enters the region.
    later = _east_plan(2)
    later = replace(later, times_ns=later.times_ns + 400 * NS,
                    rendezvous_time_ns=later.rendezvous_time_ns + 400 * NS)
    state, _ = offer_plan(state, later)
    state, _ = decide(s, state, _tick(330.0, 460.0, obstacles=region))
    assert state.mode == VehicleMode.HOLDING and not state.guarding
    state, actions = decide(s, state, _tick(400.0, 450.0, obstacles=region))
    assert state.guarding and state.safe_actions == 3
    np.testing.assert_allclose(state.hold_point, [450.0, 0.0, 0.0])


def _drive(settings, state, region, start, t_end, dt=10.0):
    """Tick the agent core from ``start`` (calm water: the command is the ground velocity)
    until ``t_end``; (states, times, positions, clearances) of every tick."""
    p = np.array([*start, 0.0])
    ts, ps, cs, events = [], [], [], []
    for t in np.arange(0.0, t_end + 1e-9, dt):
        state, actions = decide(settings, state, _tick(float(t), p[0], p[1], obstacles=region))
        events += [a for a in actions if isinstance(a, Escaping)]
        ts.append(t)
        ps.append(p.copy())
        cs.append(float(region.clearance(p[None], float(t))[0, 0]))
        p = p + dt * _command(actions)
    return state, np.array(ts), np.array(ps), np.array(cs), events


def test_a_vehicle_a_growing_region_comes_to_escapes_it_the_shortest_way_instead_of_holding():
    s = AgentSettings("auv1", "auv", 3.0)
    # A region 200 m east of a vehicle waiting for its plan, radius 2 x 100 m growing 2 m/s
    # (sigma_growth 1 m/s): holding where it is, the region reaches it at t = 100 s.
    grows = _region(400.0, 0.0, 100.0, growth=1.0)
    state = link_changed(initial_state(s), True, 0.0)
    held = [float(grows.clearance(np.zeros((1, 2)), t)[0, 0]) for t in (90.0, 110.0)]
    assert held[0] > 0 > held[1]
    # The core escapes at once (by t + 60 s the region is 80 m off, within the 150 m gap),
    # due west at full speed, away from the centre: it outruns the growth by 1 m/s. Once the
    # region is the gap away 60 s ahead it holds again, until the growth brings it back: a
    # spell of escape each time.
    state, _, ps, cs, events = _drive(s, state, grows, (0.0, 0.0), 600.0)
    assert events[0].t == 0.0 and state.escapes == len(events) > 1
    assert np.all(np.abs(ps[1:, 1]) < 1e-6) and np.all(np.diff(ps[:, 0]) <= 0.0)
    np.testing.assert_allclose(ps[1, 0], -30.0)
    assert cs.min() > 0.0                         # never inside: 200 m at t = 0, never less
    assert cs.min() >= 149.0                      # it keeps the escape gap (150 m, one tick)
    # Without a region coming (a static one as close): it holds, no escape.
    still = _region(400.0, 0.0, 100.0)
    state = link_changed(initial_state(s), True, 0.0)
    state, _, ps, _, events = _drive(s, state, still, (0.0, 0.0), 100.0)
    assert not events and np.allclose(ps, 0.0)


def test_a_vehicle_engulfed_by_a_growing_region_drives_straight_out_along_its_radius():
    s = AgentSettings("auv1", "auv", 2.0)
    # Inside: 100 m from the centre of a region of radius 300 m growing 0.5 m/s. Radially out
    # at 2 m/s it gains 1.5 m/s on the boundary: out after 200 / 1.5 = 133 s, that is at the
    # tick of t = 140 s; any other heading takes longer.
    grows = _region(0.0, 0.0, 150.0, growth=0.25)
    state = link_changed(initial_state(s), True, 0.0)
    state, ts, ps, cs, events = _drive(s, state, grows, (100.0, 0.0), 400.0)
    assert events and events[0].t == 0.0
    np.testing.assert_allclose(ps[1], [120.0, 0.0, 0.0], atol=1e-9)     # due east, radially
    assert cs[ts == 130.0][0] < 0.0 <= cs[ts == 140.0][0]
    assert np.all(cs[ts >= 140.0] >= 0.0)         # and it stays out of the growing region


# ---- the coordinator's re-plan trigger (pure) ------------------------------------------------
def test_an_unsafe_committed_plan_is_owed_a_replan_once_before_the_periodic_one():
    from coordinator.service.fleet_view import (FleetView, plan_reason, planned, with_hazards,
                                                with_liveliness, with_state)
    from protocols.messages import VehicleState
    view = FleetView.expecting(("auv1", "auv2"))
    for vid in ("auv1", "auv2"):
        view = with_liveliness(view, vid, True)
        view = with_state(view, VehicleState(vid, "auv", np.zeros(3), np.zeros(3), 0.0, 1.0,
                                             0.0, "following", 1, 1), 30 * NS)
    view = planned(view, ["auv1", "auv2"], 0)
    period = 1800 * NS
    assert plan_reason(view, 30 * NS, period) is None
    why = {"auv2|p1|track1": "auv2's plan enters the keep-out region of track1"}
    view = with_hazards(view, why)
    assert plan_reason(view, 30 * NS, period) == "auv2's plan enters the keep-out region of track1"
    view = planned(view, ["auv1", "auv2"], 30 * NS)
    # Still unsafe after a re-plan that found no way round (same plan, same track): not owed
    # again every round; a new track on it, or a new plan that enters it, is.
    assert plan_reason(with_hazards(view, why), 60 * NS, period) is None
    view = with_hazards(view, {**why, "auv2|p1|track2": "auv2's plan enters ... track2"})
    assert plan_reason(view, 60 * NS, period) == "auv2's plan enters ... track2"


def test_re_plans_that_keep_failing_back_off_doubling_to_a_cap_and_start_afresh_on_news():
    from coordinator.service.fleet_view import (FleetView, backoff_interval, deferred,
                                                plan_reason, planned, unsettled, with_change,
                                                with_failure, with_hazards, with_knowledge,
                                                with_liveliness, with_published, with_settled,
                                                with_state)
    from protocols.messages import VehicleState
    base, cap = 60 * NS, 960 * NS
    assert [backoff_interval(n, base, cap) / NS for n in range(8)] == \
        [0, 60, 120, 240, 480, 960, 960, 960]
    view = with_liveliness(FleetView.expecting(("auv1",)), "auv1", True)
    view = with_state(view, VehicleState("auv1", "auv", np.zeros(3), np.zeros(3), 0.0, 1.0, 0.0,
                                         "following", 1, 1), 0)
    view = planned(view, ["auv1"], 0)
    period = 1800 * NS
    # A hazard; the re-plan at t = 100 s finds no safe plan: owed again, not before 160 s.
    view = with_hazards(view, {"auv1|p1|chart1": "auv1's plan enters chart1"})
    view = planned(with_failure(view, 100 * NS, base, cap, "retry after: no safe plan"),
                   ["auv1"], 100 * NS, 1)
    assert view.failures == 1 and view.changes == ("retry after: no safe plan",)
    assert deferred(view, 159 * NS) and plan_reason(view, 159 * NS, period) is None
    assert plan_reason(view, 160 * NS, period) == "retry after: no safe plan"
    # Failing again at 160 s: 120 s; at 280 s: 240 s (retry at 520 s), ...
    view = planned(with_failure(view, 160 * NS, base, cap, "retry"), ["auv1"], 160 * NS, 1)
    assert plan_reason(view, 279 * NS, period) is None and plan_reason(view, 280 * NS, period)
    view = planned(with_failure(view, 280 * NS, base, cap, "retry"), ["auv1"], 280 * NS, 1)
    assert view.retry_at_ns == 520 * NS
    # ... and news (a fleet change, a new obstacle track) lifts the back-off at once.
    assert plan_reason(with_change(view, "auv2 joined"), 281 * NS, period) == "retry; auv2 joined"
    assert plan_reason(with_knowledge(view), 281 * NS, period) == "retry"
    # A plan goes out at 520 s: a success only once it holds 60 s; a hazard before that is
    # one more failure (the 4th: 480 s), after that the count starts afresh.
    view = with_published(planned(view, ["auv1"], 520 * NS), 520 * NS, base)
    assert unsettled(view, 579 * NS) and not unsettled(view, 580 * NS)
    assert with_failure(view, 570 * NS, base, cap).retry_at_ns == (570 + 480) * NS
    settled = with_settled(view, 580 * NS)
    assert settled.failures == 0 and settled.retry_at_ns == -1
    assert with_settled(view, 579 * NS).failures == 3


def test_the_coordinator_does_not_send_a_plan_that_enters_a_region_grown_by_its_arrival_time():
    from types import SimpleNamespace

    from fleet.components import coordinator_service
    from sim_ocean.model.picture import charted_picture
    scenario = load_scenario(UNCHARTED)
    coordinator = coordinator_service(scenario, MemoryNetwork().bus("coordinator"))
    world = build_world(scenario)
    # Due east from the origin to (4000, 0) at 2 m/s. A region 600 m north of x = 3000 m, of
    # radius 2 x 200 m: clear of the whole path by 200 m at the planning time t = 0 ...
    x = np.linspace(0.0, 4000.0, 81)
    path = np.column_stack([x, np.zeros_like(x)])
    plan = SimpleNamespace(plans={"auv2": SimpleNamespace(path=path, speed=2.0)}, departures={})
    problem = SimpleNamespace(world=world)
    static = Obstacles(np.array([[3000.0, 600.0]]), np.zeros((1, 2)), np.array([200.0]),
                       np.zeros(1))
    assert not static.contains(path, 0.0).any()
    coordinator.picture = charted_picture(static)
    assert coordinator._unsafe(plan, problem, 0) is None
    # ... but growing 0.5 m/s of sigma (1 m/s of radius) it covers x = 3000 m long before the
    # vehicle is there (about 1500 s on): that plan must not go out, and the reason says why.
    grows = replace(static, sigma_growth=np.array([0.5]))
    assert not grows.contains(path, 0.0).any()
    coordinator.picture = charted_picture(grows)
    vid, why = coordinator._unsafe(plan, problem, 0)
    assert vid == "auv2" and why.startswith("auv2's plan enters the keep-out region of chart0")
    entered = float(why.split("t = ")[1].split(" s")[0])
    assert 300.0 < entered < 2000.0
    # A vehicle that starts inside a region and plans straight out of it is not refused.
    around = Obstacles(np.zeros((1, 2)), np.zeros((1, 2)), np.array([100.0]), np.array([0.1]))
    coordinator.picture = charted_picture(around)
    assert coordinator._unsafe(plan, problem, 0) is None


def test_the_fleet_picture_does_not_depend_on_which_report_of_a_tick_came_first():
    from fleet.components import coordinator_service
    scenario = load_scenario(UNCHARTED)
    seen = {"auv1": _report([2500.0, 5200.0], 150.0), "auv2": _report([6000.0, 1000.0], 120.0)}
    pictures = []
    for order in (("auv1", "auv2"), ("auv2", "auv1")):
        c = coordinator_service(scenario, MemoryNetwork().bus("coordinator"))
        for seq, vid in enumerate(order):
            c._on_obstacles(keys.vehicle_obstacles(vid), encode(seen[vid], vid, 1 + seq, 60 * NS))
        assert c.stats()["obstacle_tracks"] == ["chart0", "track1", "track2"]
        pictures.append([(tr.track_id, tr.position.tolist(), tr.seen_by)
                         for tr in c.picture.tracks])
    assert pictures[0] == pictures[1]
    assert pictures[0][1][2] == ("auv1",)          # the mission's first vehicle names track1


# ---- the agent's memory ----------------------------------------------------------------------
def _report(pos, sigma, growth=0.0) -> ObstacleReport:
    pos = np.atleast_2d(np.asarray(pos, float))
    return ObstacleReport(tuple(f"obstacle{k}" for k in range(len(pos))),
                          np.column_stack([pos, np.zeros(len(pos))]), np.zeros((len(pos), 3)),
                          np.full(len(pos), sigma, float), np.full(len(pos), growth, float))


async def test_an_agent_remembers_what_it_detected_reports_it_and_lets_it_grow():
    scenario = load_scenario(UNCHARTED)
    net = MemoryNetwork()
    agent = agent_service(scenario, net.bus("auv2"), "auv2")
    heard = []
    net.bus("coordinator").subscribe(keys.VEHICLE_OBSTACLES,
                                     lambda k, p: heard.append((k, decode(p).stamp_ns)))
    assert agent.memory.ids == ("chart0",)             # the chart; the uncharted ones unknown
    key = keys.detections("auv2")
    agent._on_detections(key, encode(_report([2500.0, 5200.0], 150.0, 0.02), "sim", 1, 60 * NS))
    agent._on_detections(key, encode(_report([2500.0, 5200.0], 150.0, 0.02), "sim", 2, 60 * NS))
    agent._on_detections(key, encode(_report(np.zeros((0, 2)), 1.0), "sim", 3, 120 * NS))
    await asyncio.sleep(0)
    assert agent.memory.ids == ("chart0", "track1")    # kept when out of sight
    assert heard == [("fleet/auv2/obstacles", 60 * NS)]   # reported once, on its own key
    obs = obstacles_at(agent.memory, 600.0)
    assert obs.sigma[1] == pytest.approx(150.0 + 540.0 * 0.02)
    # A report whose arrays disagree is refused and counted; the memory stays.
    bad = ObstacleReport(("a", "b"), np.zeros((2, 3)), np.zeros((2, 3)), np.ones(1), np.zeros(2))
    agent._on_detections(key, encode(bad, "sim", 4, 180 * NS))
    assert agent.inbox.rejected_total == 1 and len(agent.memory) == 2


# ---- the fleet on the in-memory bus: the uncharted-obstacle scenario -------------------------
def _scenario(**run):
    s = load_scenario(UNCHARTED)
    return replace(s, run=replace(s.run, **run))


async def _fly(scenario, coordinator_hazards=True, agent_guidance=True, reports_late=False):
    """The fleet on the in-memory bus; returns (fleet, true tracks, worlds planned on, first
    report of the uncharted obstacle on auv2's key, subscriptions seen). ``reports_late``: every
    detection report (simulator to agent, agent to coordinator) and state report is delivered
    20 ms after the samples sent after it, as Zenoh may (it orders samples per key, not across
    keys)."""
    tracks: dict[str, list] = {}
    worlds: list[Obstacles] = []
    detected: list[int] = []
    subscribed: list[str] = []
    cycles.clear()

    async def during(fleet):
        sim, coordinator = fleet.sim, fleet.coordinator
        publish = sim._publish_tick

        def record():
            for vid, vessel in sim.sea.vessels.items():
                tracks.setdefault(vid, []).append((sim.sea.t, vessel.position.copy()))
            publish()
        sim._publish_tick = record
        problem = coordinator._problem

        def planned_on(members, stamp):
            p = problem(members, stamp)
            if p is not None:
                worlds.append(p.world.obstacles)
            return p
        coordinator._problem = planned_on
        if not coordinator_hazards:
            coordinator._hazards = lambda stamp: {}
        if not agent_guidance:
            for agent in fleet.agents.values():
                agent._obstacles_now = lambda: None
        if reports_late:
            loop = asyncio.get_running_loop()
            for out in (sim.out, *(agent.out for agent in fleet.agents.values())):
                def late(key, message, stamp, send=out.send):
                    if key.endswith(("/detections", "/obstacles", "/state")):
                        loop.call_later(0.02, send, key, message, stamp)
                    else:
                        send(key, message, stamp)
                out.send = late
        for agent in fleet.agents.values():
            if agent.local is not None:
                adopt = agent.local.adopt

                def adopted(result, problem, old, hint, unsafe=False, adopt=adopt, vid=agent.vid):
                    cycles.append((vid, problem.time, unsafe))
                    return adopt(result, problem, old, hint, unsafe)
                agent.local.adopt = adopted

        def heard(key, payload):
            env = decode(payload)
            if np.any(np.linalg.norm(env.message.positions[:, :2] - [2500.0, 5200.0],
                                     axis=1) < 1.0):
                detected.append(env.stamp_ns)
        fleet.network.bus("watcher").subscribe("fleet/auv2/obstacles", heard)
        while sim.sea.t < 100.0:
            await asyncio.sleep(0.01)
        for name in ("coordinator", *fleet.agents):
            bus = fleet.coordinator.bus if name == "coordinator" else fleet.agents[name].bus
            subscribed.extend(expr for expr, _ in bus.subscriptions)
    fleet = await run_memory_fleet(scenario, during=during)
    return fleet, tracks, worlds, detected, subscribed


cycles: list[tuple[str, float, bool]] = []   # the agents' local cycles: (vehicle, t, unsafe)


def _metres_inside_truth(scenario, tracks) -> float:
    truth = build_world(scenario).obstacles           # static truth: exact from t = 0
    total = 0.0
    for samples in tracks.values():
        t = np.array([s[0] for s in samples])
        p = np.array([s[1] for s in samples])
        total += metres_inside(p, t, truth, scenario.planner.keep_out_sigmas)
    return total


async def test_a_detection_across_a_route_is_replanned_round_in_that_round_and_never_entered():
    scenario = _scenario(replan_period=0.0)            # no periodic re-plan to hide behind
    fleet, tracks, worlds, detected, subscribed = await _fly(scenario)
    assert set(fleet.arrived()) == {"asv1", "auv1", "auv2"}
    first_seen = detected[0] / NS
    reasons = [(h["t"], h["reason"]) for h in fleet.coordinator.history]
    assert reasons[0] == (0.0, "mission start")
    hazard = [t for t, why in reasons if why == "auv2's plan enters the keep-out region of track1"]
    # The re-plan is in the very state round of the detection (rounds every 30 s).
    assert hazard and hazard[0] == first_seen and first_seen % 30.0 == 0.0
    assert 300.0 < first_seen < 1500.0                 # detected on the way, not at the start
    assert _metres_inside_truth(scenario, tracks) == 0.0
    # The ground truth reached no planner: the first plan knew only the chart, later ones the
    # chart and track1; the obstacle nobody sensed (7200, 7200) is in no world planned on, in
    # no agent's memory, and nobody but the recorder would subscribe to ocean/obstacles.
    assert len(worlds[0]) == 1 and len(worlds[-1]) == 2
    for obs in worlds:
        assert np.all(np.linalg.norm(obs.position[:, :2] - [7200.0, 7200.0], axis=1) > 1000.0)
    for agent in fleet.agents.values():
        assert all(np.linalg.norm(tr.position[:2] - [7200.0, 7200.0]) > 1000.0
                   for tr in agent.memory.tracks)
    assert subscribed and not any(intersects(e, keys.OBSTACLES) for e in subscribed)
    assert fleet.coordinator.stats()["obstacle_tracks"] == ["chart0", "track1"]


async def test_detection_reports_that_come_after_their_tick_change_no_result():
    """Each answer waits for the report its companion flag announces (the agent's answer to a
    navigation sample for the tick's detections, the coordinator's round for the vehicle's
    obstacle report): late reports give the run of in-order delivery, figure for figure."""
    scenario = _scenario(replan_period=0.0)
    in_order = (await _fly(scenario))[0]
    late = (await _fly(scenario, reports_late=True))[0]
    assert [(h["t"], h["reason"]) for h in late.coordinator.history] == \
        [(h["t"], h["reason"]) for h in in_order.coordinator.history]
    assert len(late.coordinator.history) >= 2           # the hazard re-plan is among them
    assert late.arrived() == in_order.arrived()


async def test_without_the_coordinator_an_agent_replans_locally_at_the_next_tick():
    scenario = _scenario(replan_period=0.0, agent_replan_period=1e6)   # never periodic
    fleet, tracks, _, detected, _ = await _fly(scenario, coordinator_hazards=False)
    local = fleet.agents["auv2"].local
    assert local.applied >= 1
    # Its first cycle came one tick (dt = 10 s) after the detection made its track unsafe,
    # and took the new path because the old one was unsafe.
    assert cycles[0] == ("auv2", detected[0] / NS + scenario.run.dt, True)
    assert fleet.agents["auv2"]._replanned_for[0] == "track enters keep-out region 1"
    assert set(fleet.arrived()) == {"asv1", "auv1", "auv2"}
    assert _metres_inside_truth(scenario, tracks) == 0.0


async def test_with_no_safe_plan_the_vehicle_holds_short_and_without_any_of_it_drives_in():
    scenario = _scenario(replan_period=0.0, time_limit=1800.0)
    # No re-plan comes (the coordinator's check switched off, no local planner): auv2 holds
    # short of the region and stays out of it.
    fleet, tracks, _, _, _ = await _fly(scenario, coordinator_hazards=False)
    auv2 = fleet.agents["auv2"]
    assert auv2.state.safe_actions == 1 and auv2.state.guarding
    assert "auv2" not in fleet.arrived()
    assert _metres_inside_truth(scenario, tracks) == 0.0
    # And without guidance knowing of it either, as before issue 15: it drives straight in.
    fleet, tracks, _, _, _ = await _fly(scenario, coordinator_hazards=False,
                                        agent_guidance=False)
    assert _metres_inside_truth(scenario, tracks) > 300.0


async def test_a_command_that_says_its_state_went_first_answers_the_tick_with_that_state():
    """The simulator tallies arrivals from the state reports: a tick is answered by a command
    once the state it announces is in (else the mission's end could move by a state period),
    or after ``resend_after`` without it (a state lost on a link that kept the command)."""
    scenario = load_scenario(UNCHARTED)
    sim = sim_service(scenario, MemoryNetwork().bus("sim"))
    sim.settings = replace(sim.settings, resend_after=0.05)
    sim.alive = {"auv1"}
    state = VehicleState("auv1", "auv", np.zeros(3), np.zeros(3), 0.0, 0.0, 0.0, "arrived", 1, 1,
                         0)
    sim._on_command(keys.command("auv1"), encode(Command("auv1", 0, np.zeros(3), True),
                                                 "auv1", 1, 0))
    assert sim.answered == set() and sim.awaiting_state == {"auv1": 0}
    sim._on_state(keys.state("auv1"), encode(state, "auv1", 1, 0))
    assert sim.answered == {"auv1"} and sim.tally.arrived == {"auv1"}
    # The next tick's state is lost: the command answers alone once resend_after has passed.
    sim.answered, sim.sea = set(), replace(sim.sea, tick=1, t=10.0)
    sim._progress.clear()                                # as each tick of the loop begins
    sim._on_command(keys.command("auv1"), encode(Command("auv1", 1, np.zeros(3), True),
                                                 "auv1", 2, 10 * NS))
    await asyncio.wait_for(sim._await_answers(), 5.0)
    assert sim.answered == {"auv1"} and sim.resent_ticks == 0 and sim.late_ticks == 0
