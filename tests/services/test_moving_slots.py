"""Slots about a moving rendezvous target (issue 15 part 3 with 2-12..2-15): each vehicle's slot
is the ship's predicted position plus its offset, so the ring moves with the ship; arrival is
within the acceptance radius of the vehicle's own moving slot; the vehicles keep apart from
each other and from the ship, which never gives way."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.agent import AgentSettings
from agents.guidance import GuidanceSettings, Track
from agents.mission import AgentState, SendCommand, Tick, VehicleMode, decide
from agents.plan_book import PlanBook
from agents.separation import Contacts, Neighbour, SeparationSettings, keep_apart, stands_on
from coordinator.planning.slots import SLOT_SPACING
from protocols.messages import Plan, VehicleState
from protocols.units import NS
from sim_ocean.model.target import MovingTarget

SEP = 50.0
RADIUS = 60.0          # acceptance radius, as scenarios/recovery-moving-ship.toml
# The ship: from (3000, 0) westward at 1 m/s; at T = 2000 s it is at the origin.
SHIP = MovingTarget((3000.0, 0.0), 1.0, math.pi, t0=-1000.0)
T = 2000.0


def _ship(t: float) -> tuple[np.ndarray, np.ndarray]:
    return np.array([*SHIP.predict(t), 0.0]), np.array([*SHIP.velocity(t), 0.0])


def _track(start, slot, point, arrive: float) -> Track:
    start, slot = np.asarray(start, float), np.asarray(slot, float)
    n = 40
    pts = start + np.linspace(0.0, 1.0, n)[:, None] * (slot - start)
    length = float(np.linalg.norm(slot - start))
    times = np.linspace(0.0, arrive, n)
    return Track(pts, times, length / arrive, np.asarray(point, float), arrive)


def _fly(starts, offsets, speeds, separation: float, dt: float = 5.0, period: float = 30.0,
         duration: float = 4000.0):
    """Every vehicle runs :func:`agents.mission.decide` on a straight track to its slot about
    the ship's position at T; the ticks carry where the ship is and its velocity, and the
    others' state reports reach each vehicle every ``period`` s. Returns the closest two
    vehicles came, the closest a vehicle came to the ship, the positions, the modes and the
    arrival times."""
    n = len(starts)
    ids = [f"v{i}" for i in range(n)]
    point, _ = _ship(T)
    guidance = GuidanceSettings(acceptance_radius=RADIUS, apart=SeparationSettings(separation))
    settings = [AgentSettings(ids[i], "auv", speeds[i], guidance, state_period=period,
                              target=True) for i in range(n)]
    states = [AgentState(VehicleMode.FOLLOWING, PlanBook(ids[i]),
                         track=_track(starts[i], point + offsets[i], point, T))
              for i in range(n)]
    books = [Contacts(ids[i]) for i in range(n)]
    for i in range(n):                     # every vehicle hears the others' plans
        track = states[i].track
        plan = Plan(ids[i], "p", 1, 1, 0, track.points, np.zeros(40, dtype=np.int64),
                    speeds[i], point, round(T * NS), tuple(ids))
        for j in range(n):
            books[j].take_plan(plan)
    pos = np.array(starts, float)
    closest, to_ship = math.inf, math.inf
    arrived: dict[str, float] = {}
    for k in range(int(duration / dt)):
        t = k * dt
        stamp = round(t * NS)
        ship, ship_velocity = _ship(t)
        velocity = np.zeros((n, 3))
        for i in range(n):
            tick = Tick(t, stamp, pos[i].copy(), np.zeros(3), ship,
                        neighbours=books[i].before(stamp, ship), target_velocity=ship_velocity)
            states[i], actions = decide(settings[i], states[i], tick)
            command = next(a for a in actions if isinstance(a, SendCommand))
            velocity[i] = command.water_velocity
            assert np.linalg.norm(command.water_velocity) <= speeds[i] + 1e-9
            if states[i].mode == VehicleMode.ARRIVED and ids[i] not in arrived:
                arrived[ids[i]] = t
                slot = ship + offsets[i]
                assert np.linalg.norm(pos[i, :2] - slot[:2]) <= RADIUS      # at its own slot
        if k % round(period / dt) == 0:
            for i in range(n):
                report = VehicleState(ids[i], "auv", pos[i].copy(), velocity[i], 0.0, 0.0, 0.0,
                                      states[i].mode.value, 0, 0, states[i].arrived_ns)
                for j in range(n):
                    books[j].take(report, stamp)
        pos = pos + velocity * dt
        d = np.linalg.norm(pos[:, None] - pos[None], axis=2)[np.triu_indices(n, 1)]
        closest = min(closest, float(d.min()))
        ship_next, _ = _ship(t + dt)
        to_ship = min(to_ship, float(np.linalg.norm(pos - ship_next, axis=1).min()))
    return closest, to_ship, pos, [s.mode for s in states], arrived


# Three AUVs about the ship: one from ahead of it (west) bound for the slot astern (east), so
# its straight track runs head-on into the ship; one from the north, one from the south-west.
STARTS = np.array([[-3000.0, 0.0, 0.0], [0.0, 3000.0, 0.0], [-2200.0, -2200.0, 0.0]])
L = SLOT_SPACING * SEP
OFFSETS = np.array([[L, 0.0, 0.0],
                    [L * math.cos(2 * math.pi / 3), L * math.sin(2 * math.pi / 3), 0.0],
                    [L * math.cos(4 * math.pi / 3), L * math.sin(4 * math.pi / 3), 0.0]])
SPEEDS = [2.0, 2.0, 2.0]


def test_the_vehicles_meet_the_ship_on_their_moving_slots_and_keep_apart_from_it():
    without = _fly(STARTS, OFFSETS, SPEEDS, 0.0)
    assert without[1] < 0.5 * SEP            # on their plans one would run into the ship
    closest, to_ship, pos, modes, arrived = _fly(STARTS, OFFSETS, SPEEDS, SEP)
    assert to_ship >= SEP                    # apart from the ship, which never gave way
    assert closest >= SEP                    # and from each other
    assert modes == [VehicleMode.ARRIVED] * 3 and set(arrived) == {"v0", "v1", "v2"}
    # 2000 s after the meeting the ship is 2 km further west; each vehicle kept station on
    # its own slot of the ring that moved with it (within a quarter separation).
    ship, _ = _ship(4000.0 - 5.0)
    assert ship[0] == pytest.approx(-1995.0)
    np.testing.assert_array_less(np.linalg.norm(pos - (ship + OFFSETS), axis=1), 0.25 * SEP)


def test_a_vehicle_has_arrived_at_its_own_moving_slot_not_at_the_ship():
    point, velocity = _ship(T)
    slot = point + OFFSETS[0]
    guidance = GuidanceSettings(acceptance_radius=RADIUS)
    settings = AgentSettings("v0", "auv", 2.0, guidance, target=True)
    state = AgentState(VehicleMode.FOLLOWING, PlanBook("v0"),
                       track=_track(STARTS[0], slot, point, T))
    # 40 m from the ship, 115 m from its slot (75 m astern): not there yet.
    near_ship = point + np.array([-40.0, 0.0, 0.0])
    after, _ = decide(settings, state, Tick(T, round(T * NS), near_ship, np.zeros(3), point,
                                            target_velocity=velocity))
    assert after.mode == VehicleMode.FOLLOWING
    # Where the slot has moved to 600 s later (600 m west of where it was planned): arrived,
    # though 600 m from the planned slot.
    later, v_later = _ship(T + 600.0)
    there = later + OFFSETS[0] + np.array([0.0, 20.0, 0.0])
    done, actions = decide(settings, state, Tick(T + 600.0, round((T + 600.0) * NS), there,
                                                 np.zeros(3), later, target_velocity=v_later))
    assert done.mode == VehicleMode.ARRIVED
    assert np.linalg.norm(there - slot) > 500.0
    # Keeping station on the moving slot: the ship's velocity plus closing the 20 m offset.
    command = next(a for a in actions if isinstance(a, SendCommand)).water_velocity
    np.testing.assert_allclose(command, v_later + guidance.station_gain * np.array(
        [0.0, -20.0, 0.0]), atol=1e-12)


def test_the_ship_never_gives_way_and_its_frame_carries_the_slots():
    ship = Neighbour("target", 0.0, np.zeros(3), np.array([-1.0, 0.0, 0.0]), priority=True)
    assert not stands_on("a", False, ship) and not stands_on("a", True, ship)
    # The others' slots ride with the ship: the plan's slot less its point, about the ship now.
    book = Contacts("a")
    book.take_plan(Plan("b", "p", 1, 1, 0, np.array([[0.0, 0.0, 0.0], [75.0, 5.0, 0.0]]),
                        np.zeros(2, dtype=np.int64), 1.0, np.array([0.0, 5.0, 0.0]), 0, ("a", "b")))
    book.take(VehicleState("b", "auv", np.array([75.0, 0.0, 0.0]), np.zeros(3), 0.0, 0.0, 0.0,
                           "arrived", 0, 0), 0)
    np.testing.assert_allclose(book.before(NS)[0].slot, [75.0, 5.0, 0.0])
    np.testing.assert_allclose(book.before(NS, np.array([-300.0, 40.0, 0.0]))[0].slot,
                               [-225.0, 40.0, 0.0])
    # Two vehicles keeping station on the ship's ring, 150 m apart across it, moving with it:
    # in the ship's frame nobody closes on anybody, and the command is kept as it is.
    rule = SeparationSettings(SEP)
    v = np.array([-1.0, 0.0, 0.0])
    other = Neighbour("b", -30.0, np.array([105.0, 0.0, 0.0]), v, holding=True,
                      slot=np.array([75.0, 0.0, 0.0]))
    moving = Neighbour("target", 0.0, np.zeros(3), v, priority=True)
    kept = keep_apart("a", True, np.array([-75.0, 0.0, 0.0]), np.zeros(3), v, 2.0,
                      (other, moving), 0.0, rule, np.array([-75.0, 0.0, 0.0]), v)
    assert not kept.adjusted and kept.closest == pytest.approx(75.0)
    # Predicted in a frame at rest instead, the own slot would stay where it is now while the
    # ship sails on into it: a false alarm, the command changed for nothing.
    at_rest = keep_apart("a", True, np.array([-75.0, 0.0, 0.0]), np.zeros(3), v, 2.0,
                         (other, moving), 0.0, rule, np.array([-75.0, 0.0, 0.0]))
    assert at_rest.adjusted
    # One on its way that would cross the ship's bow gives way to it.
    crossing = keep_apart("a", False, np.array([-150.0, -300.0, 0.0]), np.zeros(3),
                          np.array([0.0, 2.0, 0.0]), 2.0, (moving,), 0.0, rule)
    assert crossing.adjusted and crossing.closest >= SEP * (1 + rule.buffer) - 1e-6



# ---- the fleet on the in-memory bus, with the ship's reports late ----------------------------
async def _run_ship(late: bool):
    import asyncio
    from pathlib import Path

    from fleet.scenario.reader import load_scenario
    from memory_fleet import run_memory_fleet

    scenario = load_scenario(Path(__file__).resolve().parents[2]
                             / "scenarios" / "recovery-moving-ship.toml")

    async def during(fleet):
        if late:   # every report of the ship reaches the fleet 20 ms after the tick's samples
            loop, send = asyncio.get_running_loop(), fleet.sim.out.send

            def later(key, message, stamp):
                if key == "ocean/target":
                    loop.call_later(0.02, send, key, message, stamp)
                else:
                    send(key, message, stamp)
            fleet.sim.out.send = later
    return await run_memory_fleet(scenario, during=during)


async def test_target_reports_that_come_after_their_tick_change_no_result():
    """The navigation sample says the ship's report of its tick went first (companion flag
    ``NavSample.target``), and the coordinator's round waits for the report of its tick: late
    reports give the run of in-order delivery, figure for figure."""
    in_order, late = await _run_ship(False), await _run_ship(True)
    assert set(in_order.arrived()) == {v.id for v in in_order.scenario.vehicles}
    assert late.arrived() == in_order.arrived()
    assert [(h["t"], h["reason"]) for h in late.coordinator.history] == \
        [(h["t"], h["reason"]) for h in in_order.coordinator.history]
    for vid, agent in late.agents.items():
        assert np.array_equal(agent.last_nav.position, in_order.agents[vid].last_nav.position)
