"""What ``summary.json`` and the printed summary say about a run: ``all_met`` only when every
vehicle of the scenario met (restarted ones and those the latest plan dropped included), the
reason for each that did not, each fault drill's outcome in words, both planned arrivals
labelled, the log that holds the data; and the launcher's stop decision (its ``Watch``)."""

from __future__ import annotations

import asyncio
import time
from pathlib import Path

import numpy as np

from fleet.launcher import Watch
from fleet.mission_figures import (MissionRecord, VehicleRecord, membership, mission_figures,
                                   plan_counts)
from fleet.run_summary import (BusObservations, RunRecord, drill_outcome, summarise,
                               summary_text)
from protocols.messages import Plan, VehicleState
from protocols.units import NS

SCENARIO = ("asv1", "auv1", "auv2")


def _plan(vid: str, seq: int, valid_s: float, end_s: float, fleet: tuple[str, ...],
          speed: float = 1.5, point=(10.0, 20.0, 0.0)) -> Plan:
    return Plan(vid, f"coordinator-1-{seq}", 1, seq, int(valid_s * NS), np.zeros((2, 3)),
                np.array([int(valid_s * NS), int(end_s * NS)], np.int64), speed,
                np.array(point), int(end_s * NS), fleet)


def _state(vid: str, energy: float, arrived_s: float | None = None) -> VehicleState:
    return VehicleState(vid, "auv", np.array([1.0, 2.0, 0.0]), np.zeros(3), 0.0, 1.0, energy,
                        "arrived" if arrived_s is not None else "following", 1, 1,
                        int(arrived_s * NS) if arrived_s is not None else -1)


def _event(t: float, event: str, subject: str, detail: str = "",
           sender: str = "coordinator") -> dict:
    return {"t": t, "event": event, "subject": subject, "detail": detail, "sender": sender}


# auv1 killed at 60 % of the first plan (t = 5570 s), the survivors re-planned without it at
# 5610 s, the agent restarted 2.04 s (wall) after the kill but never rejoined; asv1 and auv2 met.
EVENTS = (_event(0.0, "replanned", "coordinator", "mission start"),
          _event(1800.0, "replanned", "coordinator", "periodic re-plan"),
          _event(3600.0, "replanned", "coordinator", "infeasible: no path"),
          _event(5590.0, "vehicle-lost", "auv1"),
          _event(5610.0, "replanned", "coordinator", "auv1 lost"),
          _event(9080.0, "arrived", "auv2", sender="auv2"))
KILL = {"fault": "kill:auv1@60%", "target": "auv1", "killed_at_sim_s": 5570.0,
        "detected_after_s": 0.0033, "replanned": True, "restarted_after_s": 2.04,
        "rejoined_after_s": None, "replanned_on_rejoin": False}


def _never_rejoined_bus() -> BusObservations:
    everyone, survivors = SCENARIO, ("asv1", "auv2")
    first = {v: _plan(v, 1, 0.0, 9150.0, everyone) for v in everyone}
    latest = {"asv1": _plan("asv1", 5, 5610.0, 9120.0, survivors, 2.0),
              "auv1": first["auv1"],
              "auv2": _plan("auv2", 6, 5610.0, 9100.0, survivors, point=(11.0, 21.0, 0.0))}
    return BusObservations(
        vehicles=everyone, sim_t=9130.0, expected=frozenset(everyone), first_plans=first,
        plans=latest,
        states={"asv1": _state("asv1", 72845.0, 9120.0), "auv1": _state("auv1", 20000.0),
                "auv2": _state("auv2", 30282.0, 9080.0)},
        arrivals={"asv1": 9120.0, "auv2": 9080.0},
        energy_at_departure={"asv1": 0.0, "auv1": 0.0, "auv2": 2.0},
        energy_at_arrival={"asv1": 72845.0, "auv2": 30282.0}, events=EVENTS)


def _run(bus: BusObservations, faults=(KILL,), **kw) -> RunRecord:
    return RunRecord("default-fleet", 11, "the latest plan's vehicles met; auv1 not among them",
                     Path("out"), bus, faults=faults, **kw)


def test_a_restarted_vehicle_that_never_rejoined_is_not_met_and_says_why():
    s = summarise(_run(_never_rejoined_bus()), 28.4)
    assert s["all_met"] is False
    assert s["not_met"] == {"auv1": "never rejoined after the drill kill:auv1@60% (killed at "
                                    "t = 5570 s, restarted 2.0 s later); no arrival"}
    assert (s["M"], s["S"], s["E"], s["e"], s["S_over_M"]) == (None, None, None, None, None)
    v = s["vehicles"]
    assert (v["asv1"]["arrival_s"], v["auv2"]["arrival_s"], v["auv1"]["arrival_s"]) == (
        9120.0, 9080.0, None)
    assert v["asv1"]["travel_time_s"] == 9120.0 and v["auv2"]["energy"] == 30280.0
    assert v["auv1"]["met"] is False and v["asv1"]["waiting_s"] is None   # no meeting: no wait
    assert (v["auv2"]["planned_arrival_s"], v["auv2"]["replanned_arrival_s"]) == (9150.0, 9100.0)
    # 3 published (mission start, periodic, auv1 lost) of 4 rounds (one infeasible)
    assert (s["replans"], s["plans_published"], s["planning_rounds"]) == (3, 3, 4)
    assert s["rendezvous_point"] == [11.0, 21.0, 0.0]      # the newest plan's (auv2, seq 6)
    assert s["figures_from"] == "bus"
    assert s["faults"][0]["outcome"] == (
        "kill:auv1@60%: auv1 killed at t = 5570 s, detected after 3.3 ms, the others "
        "re-planned, restarted after 2.0 s, never rejoined")


def test_the_text_says_not_all_met_with_the_reason_the_drill_and_both_planned_arrivals():
    text = summary_text(summarise(_run(_never_rejoined_bus()), 28.4))
    lines = text.splitlines()
    assert lines[0] == ("fleet run default-fleet (seed 11): NOT ALL MET (the latest plan's "
                        "vehicles met; auv1 not among them)")
    assert lines[1] == ("  not met: auv1: never rejoined after the drill kill:auv1@60% "
                        "(killed at t = 5570 s, restarted 2.0 s later); no arrival")
    assert "3 plans published (4 planning rounds)" in lines[2]
    header = next(line for line in lines if line.startswith("  vehicle"))
    assert "first plan s" in header and "latest plan s" in header
    auv2 = next(line for line in lines if line.strip().startswith("auv2")).split()
    assert auv2 == ["auv2", "9150", "9100", "9080", "-", "30280"]
    auv1 = next(line for line in lines if line.strip().startswith("auv1")).split()
    assert auv1 == ["auv1", "9150", "9150", "-", "-", "-"]
    assert ("  drill kill:auv1@60%: auv1 killed at t = 5570 s, detected after 3.3 ms, the "
            "others re-planned, restarted after 2.0 s, never rejoined") in lines
    assert not any(line.startswith("  executed") for line in lines)   # no M, S, E: not met
    assert lines[-1].startswith("  log run.mcap (executed figures from what the launcher saw")


def test_without_a_drill_the_reason_comes_from_the_fleet_events():
    s = summarise(_run(_never_rejoined_bus(), faults=()), 20.0)
    assert s["not_met"] == {"auv1": "lost at t = 5590 s, never rejoined; no arrival"}
    bus = _never_rejoined_bus()
    quiet = BusObservations(**{**bus.__dict__, "events": ()})
    assert summarise(_run(quiet, faults=()), 20.0)["not_met"] == {"auv1": "no arrival"}


def test_the_figures_come_from_the_logs_record_when_there_is_one():
    """Once the recorder has stopped the launcher reads the log: its record decides, whatever
    the bus showed (here the bus missed auv1's arrival, the log has it)."""
    bus = _never_rejoined_bus()
    log = MissionRecord({
        "asv1": VehicleRecord(0.0, 9120.0, 0.0, 72845.0, 9150.0, 2.0, 1.0, 9120.0),
        "auv1": VehicleRecord(0.0, 9150.0, 0.0, 29800.0, 9150.0, 1.5, 1.0, 9150.0),
        "auv2": VehicleRecord(0.0, 9080.0, 2.0, 30282.0, 9150.0, 1.5, 1.0, 9100.0)},
        frozenset(SCENARIO), (5.0, 6.0, 0.0), 7, 8)
    s = summarise(_run(bus, faults=(), mission=log, log_note="the bus showed arrivals of "
                       "asv1, auv2, the log of asv1, auv1, auv2"), 20.0)
    assert s["all_met"] is True and s["not_met"] == {}
    assert s["M"] == 27350.0 and s["S"] == 30.0 + 0.0 + 70.0      # 9120 + 9150 + 9080
    assert s["E"] == 72845.0 + 29800.0 + 30280.0
    assert s["e"] == 2.0 ** 3 * 30.0 + 0.0 + 1.5 ** 3 * 70.0
    assert (s["plans_published"], s["planning_rounds"], s["replans"]) == (7, 8, 7)
    assert s["rendezvous_point"] == [5.0, 6.0, 0.0] and s["figures_from"] == "run.mcap"
    assert s["figures_note"].startswith("the bus showed arrivals of asv1, auv2")
    assert s["vehicles"]["auv1"]["final_mode"] == "following"     # the launcher's last view


def test_each_drill_outcome_in_words():
    assert drill_outcome({"fault": "kill:auv2@25%", "target": "auv2", "killed_at_sim_s": 2290.0,
                          "detected_after_s": 0.0021, "replanned": True,
                          "restarted_after_s": 0.31, "rejoined_after_s": 2.74,
                          "replanned_on_rejoin": True}) == (
        "kill:auv2@25%: auv2 killed at t = 2290 s, detected after 2.1 ms, the others "
        "re-planned, restarted after 0.3 s, rejoined after 2.7 s, re-planned in")
    assert drill_outcome({"fault": "hang:auv1@25%", "target": "auv1", "killed_at_sim_s": 720.0,
                          "detected_after_s": 0.83, "replanned": True}) == (
        "hang:auv1@25%: auv1 hung at t = 720 s, detected after 0.83 s, the others "
        "re-planned, left hung to the end")
    assert drill_outcome({"fault": "kill:auv1@10%", "target": "auv1", "killed_at_sim_s": 900.0,
                          "detected_after_s": None, "replanned": False}) == (
        "kill:auv1@10%: auv1 killed at t = 900 s, NOT detected, NOT re-planned, not restarted")
    assert drill_outcome({"fault": "kill:coordinator@30%", "target": "coordinator",
                          "killed_at_sim_s": 780.0, "detected_after_s": 0.008,
                          "replanned": True, "takeover_after_s": 0.008,
                          "first_plan_after_s": 0.30}) == (
        "kill:coordinator@30%: coordinator killed at t = 780 s, taken over after 8.0 ms, "
        "first plan after 0.30 s")
    assert drill_outcome({"fault": "kill:coordinator@30%", "target": "coordinator",
                          "killed_at_sim_s": 2750.0, "detected_after_s": None,
                          "replanned": False, "takeover_after_s": None,
                          "first_plan_after_s": None}) == (
        "kill:coordinator@30%: coordinator killed at t = 2750 s, no coordinator took over")
    assert drill_outcome({"fault": "kill:recorder@30%", "target": "recorder",
                          "killed_at_sim_s": 880.0, "detected_after_s": None,
                          "replanned": False}, "run-recovered.mcap",
                         {"messages": 1944, "damage": "truncated"}) == (
        "kill:recorder@30%: recorder killed at t = 880 s, the fleet carried on, the log was "
        "recovered as run-recovered.mcap (1,944 messages, up to the kill)")
    assert drill_outcome({"fault": "kill:auv1@3600", "target": "auv1", "killed_at_sim_s": None,
                          "detected_after_s": None, "replanned": False,
                          "notes": ["target not running at the time of the drill"]}) == (
        "kill:auv1@3600: not carried out (target not running at the time of the drill)")


def test_after_a_recorder_drill_the_text_names_the_recovered_log():
    bus = BusObservations(**{**_never_rejoined_bus().__dict__,
                             "arrivals": {"asv1": 9120.0, "auv1": 9150.0, "auv2": 9080.0},
                             "energy_at_arrival": {"asv1": 72845.0, "auv1": 29800.0,
                                                   "auv2": 30282.0}, "events": ()})
    drill = {"fault": "kill:recorder@30%", "target": "recorder", "killed_at_sim_s": 2750.0,
             "detected_after_s": None, "replanned": False}
    s = summarise(_run(bus, faults=(drill,), log="run-recovered.mcap",
                       log_note="the recorder was killed by the drill kill:recorder@30% at "
                       "t = 2750 s, so run-recovered.mcap ends there",
                       log_recovered={"messages": 6010, "damage": "truncated chunk"}), 30.0)
    assert s["all_met"] is True and s["log"] == "run-recovered.mcap"
    assert s["log_recovered"] == {"messages": 6010, "damage": "truncated chunk"}
    lines = summary_text(s).splitlines()
    assert ("  drill kill:recorder@30%: recorder killed at t = 2750 s, the fleet carried on, "
            "the log was recovered as run-recovered.mcap (6,010 messages, up to the kill)"
            ) in lines
    assert lines[-1] == ("  log run-recovered.mcap (executed figures from what the launcher "
                         "saw on the bus: the recorder was killed by the drill "
                         "kill:recorder@30% at t = 2750 s, so run-recovered.mcap ends there)")


def test_membership_and_plan_counts_from_the_coordinators_events():
    events = EVENTS + (_event(7000.0, "vehicle-joined", "auv1"),
                       _event(7100.0, "vehicle-lost", "auv2"),
                       _event(7200.0, "vehicle-lost", "auv1", sender="auv1"),   # not its say
                       _event(7300.0, "replanned", "x", "auv2 lost", sender="auv1"))
    assert membership(events) == {"auv1": (5590.0, 7000.0), "auv2": (7100.0, None)}
    assert plan_counts(events) == (3, 4)
    record = MissionRecord({"a": VehicleRecord(0.0, 100.0),
                            "b": VehicleRecord(0.0, None, lost_s=50.0, rejoined_s=70.0),
                            "c": VehicleRecord()}, frozenset("abcd"))
    assert mission_figures(record).not_met == {
        "b": "lost at t = 50 s, rejoined at t = 70 s; no arrival",
        "c": "never planned; no arrival", "d": "never observed"}


def test_the_watch_stops_at_the_latest_plans_meeting_but_all_met_needs_the_scenario():
    w = Watch(SCENARIO)
    assert not w.all_met() and not w.latest_plan_met()          # no plan yet
    for v in SCENARIO:
        w.plans[v] = _plan(v, 1, 0.0, 9150.0, SCENARIO)
    w.arrivals.update(asv1=9120.0, auv2=9080.0)
    assert not w.latest_plan_met()                               # auv1 still in the plan
    w.plans["asv1"] = _plan("asv1", 5, 5610.0, 9120.0, ("asv1", "auv2"))   # dropped auv1
    assert w.latest_plan_met() and not w.all_met()
    assert w.observations().expected == frozenset(SCENARIO)
    w.arrivals["auv1"] = 9150.0
    assert w.all_met()


def _write_log(path: Path, arrived: dict[str, float]) -> None:
    """A small log of the mini fleet: a first plan each, then a state each (arrived or not)."""
    import json

    from protocols import keys
    from protocols.mcap_log import LogWriter
    from protocols.messages import encode
    w = LogWriter(path)
    w.metadata("run", {"scenario": "mini-fleet", "seed": "5",
                       "vehicles": json.dumps(list(SCENARIO))})
    seq = 0
    for vid in SCENARIO:
        seq += 1
        w.write(keys.plan(vid), encode(_plan(vid, seq, 0.0, 2500.0, SCENARIO), "coordinator",
                                       seq, 0), seq)
    for vid in SCENARIO:
        seq += 1
        t = arrived.get(vid, 2400.0)
        w.write(keys.state(vid), encode(_state(vid, 100.0, arrived.get(vid)), vid, seq,
                                        int(t * NS)), seq)
    w.finish()


def test_the_launcher_takes_the_logs_figures_unless_the_log_lacks_an_arrival_it_saw(tmp_path):
    from fleet.launcher import Launcher
    from fleet.scenario.reader import load_scenario
    mini = Path(__file__).resolve().parents[1] / "data" / "mini-fleet.toml"
    launcher = Launcher(load_scenario(mini), mini, tmp_path)
    _write_log(tmp_path / "run.mcap", {"asv1": 2450.0, "auv1": 2460.0})
    launcher.watch.arrivals.update(asv1=2450.0)           # the watch missed auv1's arrival
    launcher._read_log()
    assert launcher.mission is not None and launcher.log_missing == ()
    assert {v for v, r in launcher.mission.vehicles.items() if r.arrival_s} == {"asv1", "auv1"}
    assert launcher.log_note == "the launcher's watch missed the arrivals of auv1; the log has them"
    launcher.watch.arrivals.update(auv1=2460.0, auv2=2470.0)   # the bus saw all three arrive
    launcher._read_log()
    assert launcher.mission is None and launcher.log_missing == ("auv2",)
    assert launcher.log_note == ("run.mcap lacks 1 of the 3 arrivals that the launcher saw on "
                                 "the bus (auv2): the recorder missed those states")
    s = summarise(launcher.record(), 1.0)
    assert s["figures_from"] == "bus" and s["log_missing_arrivals"] == ["auv2"]


def _holding(vid: str, energy: float) -> VehicleState:
    return VehicleState(vid, "auv", np.array([1.0, 2.0, 0.0]), np.zeros(3), 0.0, 1.0, energy,
                        "holding", 1, 1, -1)


def test_the_watch_and_the_analysis_derive_a_vehicles_record_by_the_same_rules():
    """What the launcher saw on the bus and the same messages in a log give the same record:
    a hold at the start before a planned departure, the energy at departure of the last state
    by then, the departure the plan in force promised, the drag constant."""
    from fleet.analysis import RunLog, mission_record
    from fleet.mission_figures import plan_departure
    from fleet.run_summary import mission_record as bus_record
    plans = [_plan(v, k, 0.0, 9150.0, SCENARIO) for k, v in enumerate(SCENARIO, 1)]
    held = Plan("auv1", "coordinator-1-9", 1, 9, 100 * NS, np.zeros((2, 3)),
                np.array([600 * NS, 9150 * NS], np.int64), 1.5, np.array([10.0, 20.0, 0.0]),
                9150 * NS, SCENARIO)
    reports = [(50 * NS, _state("auv1", 1.0)), (100 * NS, _holding("auv1", 2.0)),
               (300 * NS, _holding("auv1", 3.0)), (620 * NS, _state("auv1", 4.0)),
               (9100 * NS, _state("auv1", 90.0, 9100.0)), (9120 * NS, _state("auv1", 95.0))]
    drag = {"asv1": 1.0, "auv1": 2.0, "auv2": 1.0}
    watch = Watch(SCENARIO, drag)
    run = RunLog("hand.mcap", {"vehicles": '["asv1", "auv1", "auv2"]',
                               "drag_constants": '{"asv1": 1.0, "auv1": 2.0, "auv2": 1.0}'})
    for plan in plans + [held]:
        watch.on_plan(plan)
        run.first_plans.setdefault(plan.vehicle, plan)
        run.last_plans[plan.vehicle] = plan
        run.plan_departures[plan.vehicle].append(plan_departure(plan))
    for stamp, state in reports:
        watch.on_state(stamp, state)
        run.states["auv1"].append((stamp, state))
    from_log = mission_record(run).vehicles["auv1"]
    from_bus = bus_record(watch.observations()).vehicles["auv1"]
    assert from_bus == from_log
    assert (from_bus.departure_s, from_bus.energy_at_departure) == (620.0, 4.0)
    assert (from_bus.planned_departure_s, from_bus.drag_constant) == (600.0, 2.0)
    assert (from_bus.arrival_s, from_bus.energy_at_arrival) == (9100.0, 90.0)
    assert watch.arrivals == {"auv1": 9100.0} and len(watch.reports["auv1"]) == 5


def test_the_stop_reason_is_the_simulators_word_not_how_soon_the_arrivals_came(tmp_path):
    """The simulator's mission-complete names who met; an arrival not yet seen on the bus (a
    busy machine) changes no stop reason, and its agent gone, nobody waits for it."""
    from fleet.launcher import Launcher
    from fleet.scenario.reader import load_scenario
    mini = Path(__file__).resolve().parents[1] / "data" / "mini-fleet.toml"
    launcher = Launcher(load_scenario(mini), mini, tmp_path)
    launcher.watch.completed = SCENARIO
    launcher.watch.arrivals.update(asv1=2450.0)          # auv1 and auv2: not seen (yet)
    started = time.monotonic()
    asyncio.run(launcher._await_arrivals())              # no agent alive: nothing to wait for
    assert time.monotonic() - started < 1.0
    assert launcher.unseen_arrivals == ("auv1", "auv2")
    assert launcher._met_reason() == "all vehicles met"
    launcher.watch.completed = ("asv1", "auv2")          # the latest plan dropped auv1
    assert launcher._met_reason() == "the latest plan's vehicles met; auv1 not among them"
