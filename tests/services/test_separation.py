"""Keeping apart at run time (issue 15, part 3): the guidance's rule in a pure simulation of
the mode machine, station keeping on the own slot, and local re-plans that respect the others."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.agent import AgentSettings
from agents.guidance import GuidanceSettings, Track
from agents.local_planner import LocalPlanner, LocalPlanning
from agents.mission import AgentState, SendCommand, Tick, VehicleMode, decide
from agents.plan_book import PlanBook
from agents.separation import (Contacts, Neighbour, SeparationSettings, crowds, keep_apart,
                               stands_on, track_clearance)
from coordinator.planning.slots import assign_slots
from protocols.messages import Plan, VehicleState
from protocols.units import NS
from sim_ocean.model.grid import uniform_grid
from sim_ocean.model.world import World

SEP = 50.0


def _track(start, slot, speed: float, t0: float = 0.0) -> Track:
    start, slot = np.asarray(start, float), np.asarray(slot, float)
    n = 40
    pts = start + np.linspace(0.0, 1.0, n)[:, None] * (slot - start)
    length = float(np.linalg.norm(slot - start))
    times = t0 + np.linspace(0.0, length / speed, n)
    return Track(pts, times, speed, slot, float(times[-1]))


def _fly(starts, slots, speeds, separation: float, current=(0.0, 0.0, 0.0), dt: float = 5.0,
         period: float = 30.0, duration: float = 6000.0, kinds=None):
    """Every vehicle runs :func:`agents.mission.decide` on its straight track to its slot; the
    others' state reports reach it every ``period`` s (:class:`agents.separation.Contacts`).
    Returns the smallest distance between two vehicles, the final positions and modes."""
    n = len(starts)
    ids = [f"v{i}" for i in range(n)]
    kinds = kinds or ["auv"] * n
    c = np.asarray(current, float)
    guidance = GuidanceSettings(apart=SeparationSettings(separation))
    settings = [AgentSettings(ids[i], kinds[i], speeds[i], guidance, state_period=period)
                for i in range(n)]
    states = [AgentState(VehicleMode.FOLLOWING, PlanBook(ids[i]),
                         track=_track(starts[i], slots[i], 0.95 * speeds[i]))
              for i in range(n)]
    books = [Contacts(ids[i]) for i in range(n)]
    for i in range(n):                     # every vehicle hears the others' plans
        plan = Plan(ids[i], "p", 1, 1, 0, states[i].track.points, np.zeros(40, dtype=np.int64),
                    speeds[i], np.zeros(3), 0, tuple(ids))
        for j in range(n):
            books[j].take_plan(plan)
    pos = np.array(starts, float)
    closest = math.inf
    for k in range(int(duration / dt)):
        t = k * dt
        stamp = round(t * NS)
        velocity = np.zeros((n, 3))
        for i in range(n):
            tick = Tick(t, stamp, pos[i].copy(), c, neighbours=books[i].before(stamp))
            states[i], actions = decide(settings[i], states[i], tick)
            command = next(a for a in actions if isinstance(a, SendCommand))
            velocity[i] = command.water_velocity + c
            assert np.linalg.norm(command.water_velocity) <= speeds[i] + 1e-9
        if k % round(period / dt) == 0:
            for i in range(n):
                report = VehicleState(ids[i], kinds[i], pos[i].copy(), velocity[i], 0.0, 0.0, 0.0,
                                      states[i].mode.value, 0, 0, states[i].arrived_ns)
                for j in range(n):
                    books[j].take(report, stamp)
        pos = pos + velocity * dt
        d = np.linalg.norm(pos[:, None] - pos[None], axis=2)[np.triu_indices(n, 1)]
        closest = min(closest, float(d.min()))
    return closest, pos, [s.mode for s in states]


CROSSINGS = {
    # name: starts, slots, speeds
    "crossing": ([[-3000.0, 0, 0], [0, -3000.0, 0]], [[3000.0, 0, 0], [0, 3000.0, 0]], [2.0, 2.0]),
    "head-on": ([[-3000.0, 0, 0], [3000.0, 10.0, 0]], [[3000.0, 0, 0], [-3000.0, 10.0, 0]],
                [2.0, 1.5]),
    "overtaking": ([[-3000.0, 0, 0], [-2700.0, 0, 0]], [[3000.0, 0, 0], [3000.0, 100.0, 0]],
                   [2.0, 1.0]),
    "oblique": ([[-3000.0, 0, 0], [-1500.0, -2598.0, 0]], [[3000.0, 0, 0], [1500.0, 2598.0, 0]],
                [2.0, 2.0]),
}


@pytest.mark.parametrize("case", sorted(CROSSINGS))
def test_two_vehicles_on_crossing_tracks_keep_the_separation(case):
    starts, slots, speeds = CROSSINGS[case]
    without, _, _ = _fly(starts, slots, speeds, 0.0)
    assert without < 0.5 * SEP                     # on their plans they would nearly collide
    closest, pos, modes = _fly(starts, slots, speeds, SEP, current=(0.3, -0.2, 0.0))
    assert closest >= SEP
    assert modes == [VehicleMode.ARRIVED, VehicleMode.ARRIVED]     # and both still get there
    np.testing.assert_allclose(pos, np.array(slots, float), atol=10.0)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_converging_fleet_keeps_apart_and_holds_its_own_slots(seed):
    # Five vehicles from random bearings 4 km out, with random speeds, to the slots about one
    # point (an ASV on it): apart on the way and at the meeting point, each on its own slot.
    rng = np.random.default_rng(seed)
    n = 5
    angles = np.sort(rng.uniform(0.0, 2 * np.pi, n))
    while np.min(np.diff(np.append(angles, angles[0] + 2 * np.pi))) < 0.3:
        angles = np.sort(rng.uniform(0.0, 2 * np.pi, n))
    starts = np.stack([4000 * np.cos(angles), 4000 * np.sin(angles), np.zeros(n)], axis=1)
    speeds = rng.uniform(1.2, 2.5, n).tolist()
    kinds = ["asv"] + ["auv"] * (n - 1)
    offsets = assign_slots(np.zeros(2), starts[:, :2], np.array(speeds), kinds, SEP)
    slots = np.column_stack([offsets, np.zeros(n)])
    closest, pos, modes = _fly(starts, slots, speeds, SEP, current=(0.2, 0.1, 0.0),
                               duration=8000.0, kinds=kinds)
    assert closest >= SEP
    assert all(m == VehicleMode.ARRIVED for m in modes)
    assert np.max(np.linalg.norm(pos - slots, axis=1)) < 0.25 * SEP   # on its own slot


def test_the_rule_keeps_a_safe_command_and_adjusts_an_unsafe_one():
    rule = SeparationSettings(SEP)
    other = Neighbour("b", 0.0, np.array([500.0, 0.0, 0.0]), np.array([-2.0, 0.0, 0.0]))
    planned = np.array([2.0, 0.0, 0.0])
    head_on = keep_apart("a", False, np.zeros(3), np.zeros(3), planned, 2.0, (other,), 0.0, rule)
    assert head_on.adjusted
    assert head_on.closest >= SEP * (1 + rule.buffer) - 1e-6
    assert np.linalg.norm(head_on.water_velocity) <= 2.0 + 1e-9
    assert head_on.water_velocity[1] < 0.0                         # to starboard
    assert np.linalg.norm(head_on.water_velocity - planned) < 1.5  # a small change
    aside = Neighbour("b", 0.0, np.array([500.0, 400.0, 0.0]), np.array([-2.0, 0.0, 0.0]))
    clear = keep_apart("a", False, np.zeros(3), np.zeros(3), planned, 2.0, (aside,), 0.0, rule)
    assert not clear.adjusted
    np.testing.assert_array_equal(clear.water_velocity, planned)
    stale = Neighbour("b", -500.0, np.array([500.0, 0.0, 0.0]), np.zeros(3))
    old = keep_apart("a", False, np.zeros(3), np.zeros(3), planned, 2.0, (stale,), 0.0, rule)
    assert not old.adjusted and old.closest == math.inf            # too old a report


def test_priority_and_reports_from_before_the_tick():
    travelling = Neighbour("b", 0.0, np.zeros(3), np.zeros(3), holding=False)
    holding = Neighbour("b", 0.0, np.zeros(3), np.zeros(3), holding=True)
    assert stands_on("a", False, travelling)       # the smaller id
    assert not stands_on("c", False, travelling)
    assert stands_on("c", False, holding)          # one on its way passes one on its slot
    assert not stands_on("a", True, travelling)
    book = Contacts("a")
    for t in (0.0, 30.0, 60.0):
        book.take(VehicleState("b", "auv", np.array([t, 0.0, 0.0]), np.zeros(3), 0.0, 0.0, 0.0,
                               "following", 0, 0), round(t * NS))
    book.take(VehicleState("a", "auv", np.zeros(3), np.zeros(3), 0.0, 0.0, 0.0, "following", 0,
                           0), 0)
    assert [n.vehicle for n in book.before(round(60 * NS))] == ["b"]
    assert book.before(round(60 * NS))[0].t == 30.0                # not the same tick's report
    assert book.before(round(61 * NS))[0].t == 60.0
    assert book.before(0) == ()


def test_a_local_replan_that_crowds_another_vehicle_is_refused():
    rule = SeparationSettings(SEP)
    # The other vehicle crosses 1 km ahead at 2 m/s, passing (1000, 0) at t = 500 s.
    other = Neighbour("b", 0.0, np.array([1000.0, -1000.0, 0.0]), np.array([0.0, 2.0, 0.0]))
    old = _track([0.0, 300.0, 0.0], [6000.0, 300.0, 0.0], 2.0)    # 300 m to the side
    new = _track([0.0, 0.0, 0.0], [6000.0, 0.0, 0.0], 2.0)        # through the crossing
    assert track_clearance(new.points, new.times, 0.0, (other,), rule) < 10.0
    assert track_clearance(old.points, old.times, 0.0, (other,), rule) > 200.0
    assert crowds(new.points, new.times, old.points, old.times, 0.0, (other,), rule)
    assert not crowds(old.points, old.times, new.points, new.times, 0.0, (other,), rule)
    assert not crowds(new.points, new.times, old.points, old.times, 0.0, (other,),
                      SeparationSettings(0.0))                       # the rule off
    chart = World(uniform_grid((10000.0, 10000.0), (0.0, 0.0)))
    local = LocalPlanner(chart, 2.0, LocalPlanning(), lambda k: np.random.default_rng(k))
    local.applied = 1                      # adopt() took the new track
    assert not local.respects_others(new, old, (other,), 0.0, rule)
    assert local.stats()["refused_crowding"] == 1
    assert local.stats()["applied"] == 0 and local.stats()["kept_old"] == 1
    assert local.respects_others(old, new, (other,), 0.0, rule)


def test_local_replans_plan_to_the_slot():
    chart = World(uniform_grid((10000.0, 10000.0), (0.0, 0.0)))
    local = LocalPlanner(chart, 2.0, LocalPlanning(), lambda k: np.random.default_rng(k))
    local.forecast = None
    track = _track([1000.0, 1000.0, 0.0], [5075.0, 5000.0, 0.0], 2.0)
    track = Track(track.points, track.times, 2.0, np.array([5000.0, 5000.0, 0.0]),
                  track.rendezvous_time)
    from sim_ocean.model.measurement import Forecast
    local.forecast = Forecast(chart.currents)
    problem = local.problem(track, np.array([1000.0, 1000.0, 0.0]), 0.0)
    np.testing.assert_allclose(problem.goal, [5075.0, 5000.0])     # the slot, not the point
