"""Companion flag ``NavSample.peers``: an agent keeping apart answers a tick only with the other
vehicles' state reports (and the plans they name) that the simulator held when it published
the tick, so a neighbour's report that arrives late changes no result (docs/runtime.md,
"Companion flags")."""

from __future__ import annotations

import asyncio
from dataclasses import replace

import msgpack
import numpy as np
import pytest

from agents.separation import Contacts
from memory_fleet import run_memory_fleet
from protocols.messages import MessageRejected, NavSample, Plan, VehicleState, decode, encode
from protocols.units import NS

LATE = 0.02   # s: a peer's report reaches an agent this long after the samples sent after it


def _plan(vid: str, seq: int, slot) -> Plan:
    return Plan(vid, f"p{seq}", 1, seq, 0, np.array([[0.0, 0.0, 0.0], slot], float),
                np.zeros(2, dtype=np.int64), 1.0, np.zeros(3), 0, ("a", vid))


def _state(vid: str, seq: int, x: float) -> VehicleState:
    return VehicleState(vid, "auv", np.array([x, 0.0, 0.0]), np.zeros(3), 0.0, 0.0, 0.0,
                        "following", 1 if seq else 0, seq)


def test_the_reports_a_tick_names_are_missing_until_the_state_and_the_plan_it_names_are_in():
    book = Contacts("a")
    named = {"b": 10 * NS, "c": 10 * NS, "a": 10 * NS}     # its own name is never waited for
    assert book.missing(named) == ["b", "c"]
    book.take(_state("b", 2, 100.0), 10 * NS)               # names plan (1, 2), not in yet
    book.take(_state("c", 0, 300.0), 20 * NS)               # no plan; a later report does too
    assert book.missing(named) == ["b"]
    book.take_plan(_plan("b", 1, [50.0, 0.0, 0.0]))
    assert book.missing(named) == ["b"]
    book.take_plan(_plan("b", 3, [70.0, 0.0, 0.0]))         # newer than the report's plan
    assert book.missing(named) == ["b"]
    book.take_plan(_plan("b", 2, [60.0, 0.0, 0.0]))
    assert book.missing(named) == []
    # The slot is the one of the plan the report names, not the newest plan heard.
    b = book.before(30 * NS, named=named)[0]
    assert b.vehicle == "b" and b.plan == (1, 2)
    np.testing.assert_allclose(b.slot, [60.0, 0.0, 0.0])
    # A named stamp holds the report to that one, though a later one came in before the tick.
    book.take(_state("b", 3, 120.0), 20 * NS)
    assert book.before(30 * NS, named=named)[0].position[0] == 100.0
    assert book.before(30 * NS)[0].position[0] == 120.0
    np.testing.assert_allclose(book.before(30 * NS)[0].slot, [70.0, 0.0, 0.0])


def test_a_lost_plan_given_up_on_is_not_waited_for_again_and_the_newest_plan_stands_in():
    book = Contacts("a")
    named = {"b": 10 * NS}
    book.take(_state("b", 2, 100.0), 10 * NS)               # names plan (1, 2): lost on its way
    book.take_plan(_plan("b", 1, [50.0, 0.0, 0.0]))
    assert book.reports_missing(named) == []
    assert book.plans_missing(named) == {("b", (1, 2))}
    assert book.missing(named) == ["b"]
    lost = frozenset(book.plans_missing(named))             # the agent gives up on it once
    assert book.missing(named, lost) == []
    # A later report naming another lost plan is waited for again; one naming (1, 2) is not.
    later = {"b": 20 * NS}
    book.take(_state("b", 3, 110.0), 20 * NS)
    assert book.missing(later, lost) == ["b"]
    book.take(_state("b", 2, 120.0), 30 * NS)
    assert book.missing({"b": 30 * NS}, lost) == []
    np.testing.assert_allclose(book.before(40 * NS, named={"b": 30 * NS})[0].slot,
                               [50.0, 0.0, 0.0])


def test_a_navigation_sample_without_peers_still_decodes_and_mismatched_peers_are_refused():
    nav = NavSample("a", 3, np.zeros(3), np.zeros(3), 0.0, np.zeros(3), 0.0, 0.0,
                    peers=("b", "c"), peer_stamps=np.array([5 * NS, 10 * NS], dtype=np.int64))
    back = decode(encode(nav, "sim", 1, 15 * NS), NavSample).message
    assert back.peers == ("b", "c") and back.peer_stamps.tolist() == [5 * NS, 10 * NS]
    raw = msgpack.unpackb(encode(nav, "sim", 1, 15 * NS), raw=False)
    del raw["body"]["peers"], raw["body"]["peer_stamps"]      # as a message of before the flag
    old = decode(msgpack.packb(raw, use_bin_type=True), NavSample).message
    assert old.peers == () and old.peer_stamps.shape == (0,)
    raw["body"]["peers"] = ["b"]
    with pytest.raises(MessageRejected, match="1 peers with 0 stamps"):
        decode(msgpack.packb(raw, use_bin_type=True), NavSample)


async def _fly(late: bool, flag: bool = True, drop: str | None = None, peer_wait: float = 10.0,
               drop_until: float = 200.0):
    """The mini fleet (separation 50 m, the default) on the in-memory bus. ``late``: every other
    vehicle's state report and plan reaches each agent 20 ms after the samples sent after it
    (the simulator and the coordinator get them in time), as Zenoh may. ``flag`` False: the
    agents ignore ``NavSample.peers`` (the code before the flag). ``drop``: that vehicle's
    state reports do not reach the other agents until ``drop_until`` s of sim time."""
    async def during(fleet):
        loop = asyncio.get_running_loop()
        for agent in fleet.agents.values():
            agent.settings = replace(agent.settings, peer_wait=peer_wait)
            if not flag:
                agent._peers_missing = lambda env: False
            subs = agent.bus.subscriptions
            for i, (expr, handler) in enumerate(subs):
                if expr not in ("fleet/*/state", "fleet/*/plan"):
                    continue

                def heard(key, payload, handler=handler):
                    if drop is not None and key == f"fleet/{drop}/state" and \
                            fleet.sim.sea.t < drop_until:
                        return
                    if late:
                        loop.call_later(LATE, handler, key, payload)
                    else:
                        handler(key, payload)
                subs[i] = (expr, heard)
    return await run_memory_fleet(during=during)


def _figures(fleet) -> tuple:
    return (fleet.arrived(), [(h["t"], h["reason"], h.get("M"), h.get("S"))
                              for h in fleet.coordinator.history],
            {vid: a.last_nav.position.tolist() for vid, a in fleet.agents.items()},
            {vid: a.last_nav.energy for vid, a in fleet.agents.items()})


async def test_peer_reports_that_come_after_their_tick_change_no_result_and_without_the_flag_do():
    in_order = await _fly(False)
    late = await _fly(True)
    assert set(in_order.arrived()) == {"asv1", "auv1", "auv2"}
    assert _figures(late) == _figures(in_order)
    assert all(a.peers_waited > 0 and a.peers_given_up == 0 for a in late.agents.values())
    # The same late delivery, the agents answering without waiting: other figures.
    unflagged = await _fly(True, flag=False)
    for name, fleet in (("in order", in_order), ("late", late), ("late, no flag", unflagged)):
        print(name, fleet.arrived(), "auv1 ends at",
              np.round(fleet.agents["auv1"].last_nav.position[:2], 2).tolist())
    assert _figures(unflagged) != _figures(in_order)
    assert unflagged.agents["auv1"].last_nav.position.tolist() != \
        in_order.agents["auv1"].last_nav.position.tolist()


async def test_a_peer_report_that_never_comes_is_waited_for_peer_wait_once_then_not_till_heard():
    """asv1's reports of the first 200 s are lost on the way to the other agents (not to the
    simulator), as across a partition: the first tick that names one waits ``peer_wait`` and
    is answered without it; later ticks do not wait for asv1 until a report of it comes in."""
    fleet = await _fly(False, drop="asv1", peer_wait=0.2)
    assert set(fleet.arrived()) == {"asv1", "auv1", "auv2"}       # nobody stalled
    for vid in ("auv1", "auv2"):
        agent = fleet.agents[vid]
        assert agent.peers_given_up == 1 and "asv1" not in agent._unheard
        assert min(s for s, _ in agent.contacts.reports["asv1"]) >= 200 * NS   # later ones in
    assert fleet.agents["asv1"].peers_given_up == 0
