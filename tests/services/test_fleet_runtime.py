"""The fleet's services against the in-memory transport: they meet, and bad input is counted."""

from __future__ import annotations

import asyncio
from dataclasses import replace

import numpy as np
import pytest

from fleet.scenario.reader import load_scenario
from protocols import keys
from protocols.messages import Clock, Command, NavSample, Plan, VehicleState, encode
from memory_fleet import MINI, run_memory_fleet



def _figures(arrivals: dict[str, float]) -> tuple[float, float]:
    last = max(arrivals.values())
    return sum(arrivals.values()), sum(last - t for t in arrivals.values())


async def test_the_fleet_meets_on_the_plan():
    fleet = await run_memory_fleet()
    arrivals = fleet.arrived()
    assert set(arrivals) == {"asv1", "auv1", "auv2"}
    M, S = _figures(arrivals)
    first = fleet.coordinator.history[0]
    assert first["reason"] == "mission start" and first["feasible"]
    # Executed M within 2 % of the planned M; waiting under 1 % of M.
    assert pytest.approx(first["M"], rel=0.02) == M
    assert S <= 0.01 * M
    for vid, agent in fleet.agents.items():
        assert agent.plans_applied >= 1 and agent.inbox.rejected_total == 0
        # each on its own slot about the point (issue 15), the slots apart
        d = np.linalg.norm(fleet.sim.sea.vessels[vid].position - agent.track.slot)
        assert d <= fleet.scenario.run.acceptance_radius + 5.0
        np.testing.assert_allclose(fleet.coordinator.history[-1]["slots"][vid], agent.track.slot,
                                   atol=1e-6)
        ring = np.linalg.norm(agent.track.slot - fleet.coordinator.point)
        assert ring == pytest.approx(0.0 if vid == "asv1" else
                                     1.5 * fleet.scenario.rendezvous.separation, abs=1e-6)
    final = [fleet.sim.sea.vessels[v].position for v in fleet.agents]
    gaps = [np.linalg.norm(a - b) for i, a in enumerate(final) for b in final[i + 1:]]
    assert min(gaps) >= fleet.scenario.rendezvous.separation
    assert fleet.sim.late_ticks == 0 and fleet.sim.inbox.rejected_total == 0


async def test_lockstep_runs_are_reproducible():
    a = (await run_memory_fleet()).arrived()
    b = (await run_memory_fleet()).arrived()
    assert a == b


async def test_a_lost_vehicle_makes_the_coordinator_replan_for_the_survivors():
    async def lose_auv2(fleet):
        while fleet.sim.sea.t < 600.0:
            await asyncio.sleep(0.005)
        fleet.agents["auv2"].bus.close()       # as a crash would: its token vanishes
    fleet = await run_memory_fleet(during=lose_auv2)
    lost = [h for h in fleet.coordinator.history if "auv2 lost" in h["reason"]]
    assert lost and lost[0]["members"] == ["asv1", "auv1"]
    assert set(fleet.arrived()) == {"asv1", "auv1"}


async def test_malformed_and_unauthorised_messages_are_counted_and_the_mission_goes_on():
    async def attack(fleet):
        rogue = fleet.network.bus("intruder")
        while fleet.sim.sea.t < 300.0:
            await asyncio.sleep(0.005)
        forged = Plan("auv1", "evil", 99, 99, 0, np.zeros((3, 3)), np.array([0, 1, 2], np.int64),
                      1.0, np.zeros(3), 2, ("auv1",))
        rogue.publish(keys.plan("auv1"), encode(forged, "intruder", 1, 0))       # not a coordinator
        rogue.publish(keys.command("auv1"), b"\x93garbage")                       # not a message
        rogue.publish(keys.command("auv1"), encode(Command("auv1", 0, np.array([9.0, 9, 0])),
                                                   "intruder", 1, 0))            # wrong sender
        rogue.publish(keys.state("ghost"), encode(VehicleState(
            "ghost", "auv", np.zeros(3), np.zeros(3), 0.0, 0.0, 0.0, "following", 0, 0),
            "ghost", 1, 0))                                                        # unknown vehicle
        rogue.publish(keys.nav("auv1"), encode(NavSample(                          # replay
            "auv1", 0, np.zeros(3), np.zeros(3), 0.0, np.zeros(3), 0.0, 0.0), "sim", 1, 0))
        rogue.publish(keys.CLOCK, encode(Clock(0, 1, True, 0.0), "sim", 1, 0))   # stale clock
    fleet = await run_memory_fleet(during=attack)
    assert set(fleet.arrived()) == {"asv1", "auv1", "auv2"}
    auv1 = fleet.agents["auv1"]
    assert auv1.inbox.rejected["unauthorised"] == 1
    assert auv1.book.current.plan_id != "evil"
    assert auv1.inbox.rejected["replayed"] == 1
    assert fleet.sim.inbox.rejected["invalid"] == 1
    assert fleet.sim.inbox.rejected["wrong-sender"] == 1
    assert fleet.coordinator.unknown_vehicles == 1
    assert fleet.coordinator.inbox.rejected["replayed"] == 1


async def test_a_slow_planner_changes_no_result_in_lockstep():
    """No sim time passes while the coordinator or an agent's local planner is deciding: plans
    that take longer than the simulator's re-publish interval (0.5 s) give the same mission."""
    scenario = _with_run(agent_replan_period=300.0, forecast="initial")
    fast = await run_memory_fleet(scenario)
    slow = await run_memory_fleet(scenario, planner_delay=0.6)
    assert slow.arrived() == fast.arrived() and len(fast.arrived()) == 3
    assert [h["M"] for h in slow.coordinator.history] == [h["M"] for h in fast.coordinator.history]
    cycles = [a.local.cycles for a in slow.agents.values()]
    assert cycles == [a.local.cycles for a in fast.agents.values()] and sum(cycles) >= 3
    assert sum(a.repeated_ticks for a in slow.agents.values()) > 0   # the sim did re-publish
    assert slow.sim_stats["late_ticks"] == 0


async def test_a_mission_never_starts_without_one_of_its_vehicles():
    scenario = load_scenario(MINI)
    fleet = await run_memory_fleet(scenario, vehicles=["asv1", "auv1"], start_timeout=1.0)
    assert fleet.sim_stats["missing_at_start"] == ["auv2"]
    assert fleet.sim_stats["ticks"] == 0 and fleet.sim_stats["sim_seconds"] == 0.0
    assert fleet.coordinator.plans_made == 0 and fleet.arrived() == {}


def _with_run(**changes):
    from dataclasses import replace
    scenario = load_scenario(MINI)
    return replace(scenario, run=replace(scenario.run, **changes))


async def _lose_coordinator(fleet):
    while fleet.sim.sea.t < 600.0:
        await asyncio.sleep(0.005)
    fleet.coordinator.bus.close()


async def test_lost_link_continue_keeps_following_the_last_plan():
    """The coordinator goes at t = 600 s, before its first re-plan (900 s). Each vehicle sees
    the link lost, and 60 s later, when ``hold`` would stop it (the next test), it keeps on its
    mission-start plan and arrives ~1,800 s after the loss, never in lost-link mode."""
    from protocols.messages import decode
    modes: dict[str, list[str]] = {}

    async def spy_and_lose(fleet):
        spy = fleet.network.bus("spy")
        for vid in fleet.agents:
            spy.subscribe(keys.state(vid), lambda k, p: modes.setdefault(
                k.split("/")[1], []).append(decode(p).message.mode))

        def on_clock(key, payload):   # lose it on the first clock at 600 s: in sim time
            if decode(payload).stamp_ns >= 600 * 10**9 and not fleet.coordinator.bus.closed:
                fleet.coordinator.bus.close()
        spy.subscribe(keys.CLOCK, on_clock)
    fleet = await run_memory_fleet(_with_run(lost_link="continue", lost_link_after=60.0),
                                   during=spy_and_lose)
    assert [h["reason"] for h in fleet.coordinator.history] == ["mission start"]
    first = fleet.coordinator.history[0]
    # seeded and in lockstep: nothing after the loss depends on when the coordinator went
    # (each to its own slot, arrived within the acceptance radius of it)
    # (the plans keep a margin off the growing keep-out regions since grow15: 40 s sooner)
    assert fleet.arrived() == {"asv1": 2420.0, "auv1": 2410.0, "auv2": 2430.0}
    for vid, agent in fleet.agents.items():
        assert agent.state.link_lost_at == 600.0, vid                   # the loss was seen
        assert agent.arrived_ns / 1e9 - agent.state.link_lost_at > 1800.0, vid   # >> 60 s
        assert agent.plans_applied == 1 and agent.book.current.plan_id == "coordinator-1-1"
        assert -40.0 <= agent.arrived_ns / 1e9 - first["rendezvous_time_s"] <= 0.0, vid
        assert agent.lost_link_events == 0 and agent.mode == "arrived"
        assert "lost-link" not in modes[vid] and modes[vid][-1] == "arrived", vid
        assert modes[vid].count("following") > 50, vid     # reported on, every 30 s


async def test_lost_link_hold_keeps_station_where_the_link_was_lost():
    scenario = _with_run(lost_link="hold", lost_link_after=60.0, time_limit=3000.0)
    held = {}

    async def lose_and_mark(fleet):
        await _lose_coordinator(fleet)
        while fleet.sim.sea.t < 700.0:
            await asyncio.sleep(0.005)
        held.update({vid: v.position.copy() for vid, v in fleet.sim.sea.vessels.items()})
    fleet = await run_memory_fleet(scenario, during=lose_and_mark)
    assert fleet.arrived() == {}
    for vid, agent in fleet.agents.items():
        assert agent.mode == "lost-link" and agent.lost_link_events == 1
        drift = np.linalg.norm(fleet.sim.sea.vessels[vid].position - held[vid])
        assert drift < 60.0, (vid, drift)      # station kept for 2300 s against the current


async def test_an_auv_that_surfaces_and_asks_for_recovery_gets_a_rendezvous():
    from dataclasses import replace
    scenario = load_scenario(MINI)
    vehicles = tuple(replace(v, recovery_at=900.0) if v.id == "auv2" else v
                     for v in scenario.vehicles)
    fleet = await run_memory_fleet(replace(scenario, vehicles=vehicles))
    history = fleet.coordinator.history
    assert history[0]["members"] == ["asv1", "auv1"]           # auv2 still on its survey
    asked = [h for h in history if h["reason"] == "auv2 asks for recovery"]
    assert asked and asked[0]["t"] == pytest.approx(900.0, abs=30.0)
    assert asked[0]["members"] == ["asv1", "auv1", "auv2"]
    assert set(fleet.arrived()) == {"asv1", "auv1", "auv2"}
    arrivals = fleet.arrived()
    assert max(arrivals.values()) - min(arrivals.values()) <= 60.0


async def test_agents_replan_locally_on_their_measured_forecast_and_still_meet():
    fleet = await run_memory_fleet(_with_run(agent_replan_period=300.0, forecast="initial"))
    assert set(fleet.arrived()) == {"asv1", "auv1", "auv2"}
    M, S = _figures(fleet.arrived())
    assert S <= 0.01 * M
    for agent in fleet.agents.values():
        local = agent.local.stats()
        assert local["cycles"] >= 3
        assert local["applied"] + local["kept_old"] + local["infeasible"] == local["cycles"]
        assert local["measurements_rejected"] == 0


def test_an_implausible_current_measurement_is_rejected_and_the_forecast_kept():
    from agents.local_planner import LocalPlanner, LocalPlanning
    from fleet.scenario.world import build_world
    from protocols.messages import CurrentProfile
    from sim_ocean.wire import forecast_message
    scenario = load_scenario(MINI)
    world = build_world(scenario)
    local = LocalPlanner(world, 1.5, LocalPlanning(), lambda k: np.random.default_rng(k))
    local.take_forecast(forecast_message(world.currents, 0.0))
    before = local.forecast.currents
    local.take_profile(CurrentProfile("auv1", np.full((4, 3), 1000.0), np.full((4, 3), 20.0)), 60.0)
    assert local.rejected == 1 and local.forecast.currents is before
    local.take_profile(CurrentProfile("auv1", np.array([[1000.0, 1500.0, 0.0]]),
                                      np.array([[0.3, 0.0, 0.0]])), 60.0)
    assert local.rejected == 1 and local.forecast.currents is not before
    u = local.forecast.currents.sample(np.array([[1000.0, 1500.0]]), 60.0)[0, 0]
    assert u == pytest.approx(0.3, abs=0.03)           # the analysis honours the measurement


async def test_a_resent_plan_is_receipted_again_and_not_counted_as_refused():
    """The coordinator sends a plan again while its receipt is late; one held as current while
    a newer one is pending is the same plan, not a stale one."""
    from fleet.components import agent_service
    from protocols.bus import MemoryNetwork
    from protocols.messages import PlanReceipt, decode
    net = MemoryNetwork()
    agent = agent_service(load_scenario(MINI), net.bus("auv1"), "auv1")
    receipts = []
    net.bus("coordinator").subscribe(keys.receipt("auv1"),
                                     lambda k, p: receipts.append(decode(p, PlanReceipt).message))
    pts = np.array([[0.0, 0.0, 0.0], [1000.0, 0.0, 0.0]])
    sent = iter(range(10, 20))

    def plan(seq: int, valid_from: int) -> bytes:
        msg = Plan("auv1", f"p{seq}", 1, seq, valid_from, pts, np.array([0, 10**12], np.int64),
                   1.0, pts[-1], 10**12, ("auv1",))
        return encode(msg, "coordinator", next(sent), 0)
    agent._on_plan(keys.plan("auv1"), plan(1, 0))
    agent.state = replace(agent.state, book=replace(agent.book, current=agent.book.pending,
                                                    pending=None))   # p1 in force
    agent._on_plan(keys.plan("auv1"), plan(2, 10**12))             # p2 waits for its time
    agent._on_plan(keys.plan("auv1"), plan(1, 0))                  # p1 again
    await asyncio.sleep(0.01)
    assert agent.plans_refused == 0 and agent.inbox.rejected_total == 0
    assert agent.book.current.plan_id == "p1" and agent.book.pending.plan_id == "p2"
    assert [(r.plan_id, r.accepted) for r in receipts] == [("p1", True), ("p2", True),
                                                           ("p1", True)]


async def test_without_transport_authentication_a_forged_coordinator_plan_would_be_applied():
    """The negative control of the --secure test: sender ids are only claims; on an open bus
    a peer that claims to be the coordinator with a higher epoch takes a vehicle over."""
    async def forge(fleet):
        rogue = fleet.network.bus("intruder")
        while fleet.sim.sea.t < 300.0:
            await asyncio.sleep(0.005)
        pts = np.array([[0.0, 0.0, 0.0], [7900.0, 7900.0, 0.0]])
        forged = Plan("auv1", "forged", 99, 99, 0, pts, np.array([0, 10**13], np.int64), 1.5,
                      pts[-1], 10**13, ("auv1",))
        rogue.publish(keys.plan("auv1"), encode(forged, "coordinator", 10**16, 0))
    fleet = await run_memory_fleet(_with_run(time_limit=1500.0), during=forge)
    assert fleet.agents["auv1"].book.current.plan_id == "forged"


async def test_a_partitioned_vehicle_resyncs_on_heal_and_never_applies_a_stale_plan():
    """auv1 is cut off from the fleet for 600-1200 s of sim time (its own simulator link stays
    up); at 1500 s the coordinator sends it its mission-start plan again, as a late duplicate
    would arrive. The faults are timed on the sim clock, so every figure is exact."""
    from protocols.messages import decode
    seen_plans = []
    done = set()

    def partition(fleet):
        spy = fleet.network.bus("spy")
        spy.subscribe(keys.plan("auv1"), lambda k, p: seen_plans.append(decode(p).message))

        def on_clock(key, payload):
            stamp = decode(payload).stamp_ns
            for at, what in ((600, "cut"), (1200, "heal"), (1500, "stale")):
                if stamp >= at * 10**9 and what not in done:
                    done.add(what)
                    if what == "cut":
                        fleet.network.partition("auv1")
                    elif what == "heal":
                        fleet.network.heal("auv1")
                    else:   # from the coordinator itself, with its next sequence number
                        fleet.coordinator.out.send(keys.plan("auv1"), seen_plans[0], stamp)
        spy.subscribe(keys.CLOCK, on_clock)

    async def during(fleet):
        partition(fleet)
    fleet = await run_memory_fleet(during=during)
    history = [(h["t"], h["reason"], h["members"]) for h in fleet.coordinator.history]
    assert history == [(0.0, "mission start", ["asv1", "auv1", "auv2"]),
                       (600.0, "auv1 lost", ["asv1", "auv2"]),   # its token vanished
                       (1200.0, "auv1 joined", ["asv1", "auv1", "auv2"]),
                       (2100.0, "periodic re-plan", ["asv1", "auv1", "auv2"])]   # 900 s on
    assert done == {"cut", "heal", "stale"}
    # what the partition cut: auv1's 20 state reports (every 30 s) of those 600 s, each to the
    # coordinator, the simulator (which tallies arrivals to end the mission) and the two other
    # agents (which keep apart from it); their 20 reports each to auv1; and the two plans of the
    # 600 s re-plan for asv1 and auv2, which auv1 hears for their slots; and two obstacle
    # reports of auv1's to the coordinator (measured, on the plans with grow15's margin)
    reports = 600 / fleet.scenario.run.state_period
    assert fleet.network.dropped == 4 * reports + 2 * reports + 2 + 2 == 124
    auv1 = fleet.agents["auv1"]
    stale = seen_plans[0]
    assert stale.plan_id == "coordinator-1-1"
    assert auv1.plans_refused == 1 and dict(auv1.inbox.rejected) == {"plan-refused": 1}
    # the plans auv1 took: mission start, its re-join, the periodic re-plan (the latest)
    assert auv1.plans_applied == 3 and auv1.book.current.plan_id == "coordinator-1-4"
    assert (auv1.book.current.epoch, auv1.book.current.sequence) > (stale.epoch, stale.sequence)
    assert fleet.coordinator.receipts_missing == 0
    assert set(fleet.arrived()) == {"asv1", "auv1", "auv2"}


async def test_a_lossy_link_to_one_vehicle_crashes_nothing_and_the_fleet_still_meets():
    async def lossy(fleet):
        fleet.network.loss["auv2"] = 0.3
    # Each agent waits peer_wait for the first report it loses, then peer_wait_lossy (0.5 s)
    # for that neighbour's: 1 s instead of the 10 s default keeps the test short.
    fleet = await run_memory_fleet(during=lossy, peer_wait=1.0)
    assert fleet.network.dropped > 10
    given_up = sum(a.peers_given_up for a in fleet.agents.values())
    assert given_up > 0                       # lost reports were waited for, then let go
    assert set(fleet.arrived()) == {"asv1", "auv1", "auv2"}
    assert all(a.inbox.rejected_total == 0 for a in fleet.agents.values())


async def test_a_delayed_link_to_one_vehicle_still_meets_and_applies_plans_in_order():
    async def slow(fleet):
        fleet.network.delay["auv1"] = 0.05          # 50 ms each way on its fleet traffic
    fleet = await run_memory_fleet(during=slow)
    assert set(fleet.arrived()) == {"asv1", "auv1", "auv2"}
    auv1 = fleet.agents["auv1"]
    assert auv1.plans_applied >= 2 and auv1.plans_refused == 0
    M, S = _figures(fleet.arrived())
    assert S <= 0.01 * M
