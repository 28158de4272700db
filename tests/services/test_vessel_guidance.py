"""Vehicle motion in the simulator and the agents' path following, with numbers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.guidance import GuidanceSettings, Track, project, steer
from agents.plan_book import PlanBook, due, offer
from coordinator.planning.replanning import follow
from protocols.messages import Plan
from sim_ocean.model.grid import uniform_grid
from sim_ocean.model.vessel import (DynamicParams, VesselState, step_dynamic, step_kinematic,
                                    step_vessel)
from sim_ocean.model.world import World

CROSS = uniform_grid((20000.0, 20000.0), (0.0, 0.4))   # 0.4 m/s northward everywhere


def test_kinematic_step_adds_water_velocity_and_current():
    s = VesselState(np.zeros(3))
    for _ in range(10):
        s = step_kinematic(s, np.array([1.0, 0.0, 0.0]), 1.5, CROSS, 0.0, 10.0, drag_constant=2.0)
    assert np.allclose(s.position, [100.0, 40.0, 0.0])
    assert s.energy == pytest.approx(1.0 ** 3 * 2.0 * 100.0)


def test_commands_are_capped_at_full_speed():
    s = step_kinematic(VesselState(np.zeros(3)), np.array([3.0, 4.0, 0.0]), 1.0, CROSS, 0.0, 10.0)
    assert math.hypot(*s.water_velocity()[:2]) == pytest.approx(1.0)


def test_dynamic_model_respects_turn_rate_and_acceleration_limits():
    p = DynamicParams()
    s = VesselState(np.zeros(3), heading=0.0, surge=0.0)
    s = step_dynamic(s, np.array([-1.5, 0.0, 0.0]), 1.5, CROSS, 0.0, 2.0, params=p)  # turn back
    assert abs(s.heading) <= p.max_turn_rate * 2.0 + 1e-9
    assert s.surge <= p.max_acceleration * 2.0 + 1e-9
    for _ in range(60):   # long enough: settles on the command
        s = step_dynamic(s, np.array([-1.5, 0.0, 0.0]), 1.5, CROSS, 0.0, 2.0, params=p)
    assert abs(abs(s.heading) - math.pi) < 1e-3 and s.surge == pytest.approx(1.5, abs=1e-3)


def test_unknown_motion_model_is_an_error():
    with pytest.raises(ValueError, match="kinematic"):
        step_vessel("teleport", VesselState(np.zeros(3)), np.zeros(3), 1.0, CROSS, 0.0, 1.0)


def _track(world: World, speed: float) -> Track:
    path = np.stack([np.linspace(1000, 11000, 200), np.full(200, 5000.0)], axis=1)
    times = follow(path, speed, world, 0.0)[0]
    pts = np.column_stack([path, np.zeros(len(path))])
    return Track(pts, times, speed, pts[-1], float(times[-1]))


def test_following_a_plan_in_an_unchanged_field_arrives_on_the_planned_time():
    """Executed time equals the planner's time when the field is what it planned on."""
    world = World(CROSS)
    track = _track(world, 1.2)
    settings = GuidanceSettings(acceptance_radius=20.0)
    s = VesselState(track.points[0].copy())
    t, hint, dt, worst_cross = 0.0, 0, 5.0, 0.0
    while t < 3 * track.rendezvous_time:
        cur = np.array([0.0, 0.4, 0.0])
        r = steer(track, s.position, t, cur, 1.5, hint, settings)
        hint = r.segment
        if r.arrived:
            break
        worst_cross = max(worst_cross, r.cross_track)
        s = step_kinematic(s, r.water_velocity, 1.5, CROSS, t, dt)
        t += dt
    # Straight east at 1.2 m/s water speed across a 0.4 m/s current: ground speed
    # sqrt(1.2^2 - 0.4^2) = 1.131 m/s, 10 km - 20 m in 8824 s.
    assert track.rendezvous_time == pytest.approx(10000 / math.sqrt(1.2 ** 2 - 0.4 ** 2), rel=1e-6)
    assert abs(t - (track.rendezvous_time - 20 / 1.1314)) <= dt
    assert worst_cross < 1.0


def test_a_late_vehicle_speeds_up_and_an_early_one_slows_down():
    world = World(CROSS)
    track = _track(world, 1.0)
    settings = GuidanceSettings()
    on_time = steer(track, track.points[0], 0.0, np.zeros(3), 1.5, 0, settings)
    late = steer(track, track.points[0], 300.0, np.zeros(3), 1.5, 0, settings)
    early = steer(track, track.points[100], 0.0, np.zeros(3), 1.5, 0, settings)
    speed = lambda r: float(np.linalg.norm(r.water_velocity))
    assert speed(on_time) == pytest.approx(1.0, abs=0.01)
    assert speed(late) == pytest.approx(1.5)       # 1.0 x (1 + 300/600), capped at full speed
    assert speed(early) < 0.5


def test_projection_never_jumps_to_a_later_pass_of_a_looping_path():
    loop = np.array([[0, 0, 0], [1000, 0, 0], [1000, 50, 0], [0, 50, 0], [0, 100, 0]], float)
    track = Track(loop, np.arange(5.0), 1.0, loop[-1], 4.0)
    seg, _along, dist = project(track, np.array([100.0, 30.0, 0.0]), hint=0, window=1)
    assert seg == 0 and dist == pytest.approx(30.0)


def _plan(vehicle="auv1", epoch=1, seq=1, valid_ns=0):
    return Plan(vehicle, "p", epoch, seq, valid_ns, np.zeros((3, 3)),
                np.array([0, 1, 2], dtype=np.int64), 1.0, np.zeros(3), 2, ("auv1",))


def test_plan_book_takes_only_newer_plans_for_this_vehicle_from_their_valid_time():
    book = PlanBook("auv1")
    book, why = offer(book, _plan(seq=2, valid_ns=50))
    assert why is None and book.pending is not None
    book, applied = due(book, 49)
    assert not applied and book.current is None
    book, applied = due(book, 50)
    assert applied and book.current.sequence == 2
    assert offer(book, _plan(seq=2))[1].startswith("stale")
    assert offer(book, _plan(seq=1))[1].startswith("stale")
    assert offer(book, _plan(vehicle="auv2", seq=9))[1] == "plan for auv2, not auv1"
    book, why = offer(book, _plan(epoch=2, seq=1))      # a new leader's term wins
    assert why is None and book.pending.epoch == 2
