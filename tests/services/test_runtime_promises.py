"""The coordinator keeps departure windows across re-plans and follows a moving target's
reports (in-memory bus, no mission run)."""

from __future__ import annotations

import asyncio
import copy
import tomllib
from pathlib import Path

import numpy as np

from coordinator.service.fleet_view import planned, with_liveliness, with_state
from fleet.components import coordinator_service
from fleet.scenario.reader import load_scenario, parse_scenario
from protocols import keys
from protocols.bus import MemoryNetwork
from protocols.messages import TargetState, VehicleState, encode
from protocols.units import NS

REPO = Path(__file__).resolve().parents[2]


def _state(vid: str, mode: str, position=(1000.0, 1500.0, 0.0)) -> VehicleState:
    return VehicleState(vid, "auv", np.array(position), np.zeros(3), 0.0, 0.0, 0.0, mode, 1, 1)


def _departing(at: float) -> tuple[str, np.ndarray, np.ndarray]:
    """A committed plan (id, path, times) whose departure is at ``at`` s."""
    return "p1", np.zeros((2, 2)), np.array([at, at + 1000.0])


def _coordinator(path: Path):
    coordinator = coordinator_service(load_scenario(path), MemoryNetwork().bus("coordinator"))
    for vid in coordinator.specs:
        coordinator.view = with_liveliness(coordinator.view, vid, True)
    return coordinator


def test_a_re_plan_gives_a_waiting_vehicle_what_is_left_of_its_window_and_a_departed_none():
    c = _coordinator(REPO / "scenarios" / "departure-window.toml")   # auv1 [600, 1200] s
    c.view = with_state(c.view, _state("auv1", "waiting-plan"), 0)
    assert c._departure_window("auv1", 0) == (600.0, 1200.0)
    # Holding at 900 s for a departure at 1010 s: any departure in the last 300 s of it.
    c.committed["auv1"] = _departing(1010.0)
    c.view = with_state(c.view, _state("auv1", "holding"), 900 * NS)
    assert c._departure_window("auv1", 900 * NS) == (0.0, 300.0)
    assert c._departure_window("auv1", 300 * NS) == (300.0, 900.0)
    # The problem the planner gets carries those windows.
    for vid in ("asv1", "auv2"):
        c.view = with_state(c.view, _state(vid, "waiting-plan", (5000.0, 5000.0, 0.0)), 0)
    c.committed.clear()
    c.currents = c.chart.currents           # as if the forecast had come
    problem = c._problem(["asv1", "auv1", "auv2"], 900 * NS)
    windows = {v.id: v.departure_window for v in problem.vehicles}
    assert windows == {"asv1": (0.0, 0.0), "auv1": (0.0, 300.0), "auv2": (0.0, 0.0)}
    c.committed["auv1"] = _departing(1010.0)
    # Once its departure has passed, or it reports that it is on its way: none left.
    assert c._departure_window("auv1", 1020 * NS) == (0.0, 0.0)
    c.view = with_state(c.view, _state("auv1", "following"), 950 * NS)
    assert c._departure_window("auv1", 950 * NS) == (0.0, 0.0)
    # A vehicle without a window has none, whatever its mode.
    c.view = with_state(c.view, _state("asv1", "waiting-plan"), 0)
    assert c._departure_window("asv1", 0) == (0.0, 0.0)


def test_a_target_report_that_moves_the_predicted_meeting_point_owes_a_re_plan():
    c = _coordinator(REPO / "scenarios" / "recovery-moving-ship.toml")
    ship = c.settings.target
    assert c.target == ship and c.settings.target_tolerance == 30.0
    # As if a plan had the fleet meet at 3000 s where the declared ship will be then.
    c.meet_time, c.target_gap = 3000.0, 2.0
    c.point = np.array([*ship.predict(3000.0), 0.0])
    c.view = planned(c.view, list(c.specs), 0)
    c._watch_target()
    assert c.view.changes == () and c.target_replans == 0
    # The ship reports at 600 s from its predicted track, 0.01 m/s slower: at 3000 s it will be
    # 24 m short of the point (under the tolerance), then 0.02 m/s slower: 48 m (over it).
    for k, (slower, owed) in enumerate(((0.01, False), (0.02, True))):
        where = ship.predict(600.0)
        report = TargetState("target", np.array([*where, 0.0]), ship.speed - slower,
                             ship.heading, 0.0)
        c._on_target(keys.TARGET, encode(report, "sim", 10 + k, 600 * NS))
        assert c.target.t0 == 600.0 and c.target.speed == ship.speed - slower
        c._watch_target()
        assert bool(c.view.changes) is owed
    assert c.target_replans == 1 and "moved 48 m" in c.view.changes[0]
    # Only the simulator speaks for the ship.
    c._on_target(keys.TARGET, encode(report, "auv1", 99, 700 * NS))
    assert c.target.t0 == 600.0 and c.inbox.rejected_total == 1


def test_without_a_target_the_coordinator_ignores_target_reports():
    data = tomllib.loads((REPO / "tests" / "data" / "mini-fleet.toml").read_text())
    c = coordinator_service(parse_scenario(copy.deepcopy(data), "mini"),
                            MemoryNetwork().bus("coordinator"))
    c._on_target(keys.TARGET, encode(TargetState("target", np.zeros(3), 1.0, 0.0), "sim", 1, 0))
    assert c.target is None


def test_an_agent_predicts_a_turning_target_as_the_coordinator_does():
    from fleet.components import agent_service
    from sim_ocean.wire import target_of
    scenario = load_scenario(REPO / "scenarios" / "recovery-moving-ship.toml")
    agent = agent_service(scenario, MemoryNetwork().bus("auv1"), "auv1")
    report = TargetState("target", np.array([100.0, 200.0, 0.0]), 2.0, 0.5, 0.01)   # turning
    agent._on_target(keys.TARGET, encode(report, "sim", 1, 600 * NS))
    ahead = target_of(report, 600.0).predict(660.0)
    np.testing.assert_allclose(agent._target_at(660.0), [*ahead, 0.0])
    assert np.linalg.norm(ahead - (report.position[:2] + 120.0 * np.array([np.cos(0.5),
                                                                          np.sin(0.5)]))) > 1.0


async def test_a_vehicle_lost_before_its_round_is_decided_does_not_release_the_tick_early():
    """In lockstep the coordinator answers a round tick once it has decided the round; a
    liveliness change while a live vehicle's state is still on its way must not answer it
    (the simulator would go on while the coordinator re-plans for the survivors)."""
    from protocols.messages import Ack, Clock, PlanReceipt, decode
    data = tomllib.loads((REPO / "tests" / "data" / "mini-fleet.toml").read_text())
    net = MemoryNetwork()
    c = coordinator_service(parse_scenario(copy.deepcopy(data), "mini"), net.bus("coordinator"))
    acks: list[int] = []
    net.bus("sim").subscribe(keys.ack("coordinator"),
                             lambda k, p: acks.append(decode(p, Ack).message.tick))
    ids = sorted(c.specs)
    for vid in ids:
        c._on_token(keys.alive(vid), True)
    c.currents = c.chart.currents
    stamp = int(round(c.settings.state_period * NS))
    c._on_clock(keys.CLOCK, encode(Clock(7, stamp, True, 0.0), "sim", 1, stamp))
    c._on_state(keys.state(ids[0]), encode(_state(ids[0], "waiting-plan"), ids[0], 1, stamp))
    c._on_token(keys.alive(ids[1]), False)         # lost; ids[2] has not reported yet
    await asyncio.sleep(0.01)
    assert acks == [] and c.round_stamp == stamp and not c.planning
    c._on_state(keys.state(ids[2]), encode(_state(ids[2], "waiting-plan", (5000.0, 5000.0, 0.0)),
                                           ids[2], 1, stamp))
    assert c.planning and acks == []              # the round is decided: planning for two
    while c.planning:
        await asyncio.sleep(0.05)
    await asyncio.sleep(0.01)
    assert c.history[-1]["members"] == [ids[0], ids[2]] and acks == []
    for seq, vid in enumerate((ids[0], ids[2])):   # then the tick, once the plans are in
        plan = c.unreceipted[vid]
        c._on_receipt(keys.receipt(vid), encode(PlanReceipt(vid, plan.plan_id, plan.sequence,
                                                            True), vid, 2 + seq, stamp))
    await asyncio.sleep(0.01)
    assert acks == [7]
    # The next round, and every vehicle is lost before it is complete: nothing to wait for.
    c._on_clock(keys.CLOCK, encode(Clock(8, stamp, True, 0.0), "sim", 2, 2 * stamp))
    c._on_token(keys.alive(ids[0]), False)
    c._on_token(keys.alive(ids[2]), False)
    await asyncio.sleep(0.01)
    assert acks == [7, 8]
