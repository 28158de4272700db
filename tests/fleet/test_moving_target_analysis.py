"""fleet analyze with a moving rendezvous target and slots: each vehicle's distance at arrival
to its own slot on the ring that rides with the ship, and the closest any vehicle came to the
ship, from the log alone."""

from __future__ import annotations

import numpy as np
import pytest

from fleet.analysis import RunLog, analyze, target_at, text_report
from protocols.messages import Plan, TargetState, VehicleState
from protocols.units import NS


def _state(vid: str, t: float, position, arrived: bool) -> VehicleState:
    return VehicleState(vid, "auv", np.asarray(position, float), np.zeros(3), 0.0, 1.0, 10.0 * t,
                        "arrived" if arrived else "following", 1, 1,
                        round(t * NS) if arrived else -1)


def test_analyze_measures_the_arrival_to_the_moving_slot_and_the_closest_to_the_ship():
    # The ship sails west at 1 m/s from (3000, 0), reporting every 10 s. The plans aimed at
    # where it would be at 1000 s, (2000, 0); auv1's slot is 75 m north of it, auv2's 75 m
    # south. auv1 comes down from the north and is 20 m north of its moving slot at 1000 s;
    # auv2 is late: at 1200 s it is 30 m east of its slot, which has moved 200 m west with the
    # ship. On its way auv2 crossed the ship's track 40 m ahead of its bow at 600 s, both at
    # 1 m/s at right angles: their closest, 20 sqrt(2) m, came 20 s later.
    run = RunLog("synthetic.mcap", {"vehicles": '["auv1", "auv2"]'})
    point = np.array([2000.0, 0.0, 0.0])
    offsets = {"auv1": np.array([0.0, 75.0, 0.0]), "auv2": np.array([0.0, -75.0, 0.0])}
    for vid, offset in offsets.items():
        plan = Plan(vid, "coordinator-1-1", 1, 1, 0, np.array([[0.0, 0.0, 0.0], point + offset]),
                    np.array([0, 1000 * NS], np.int64), 1.5, point, 1000 * NS,
                    ("auv1", "auv2"))
        run.first_plans[vid] = run.last_plans[vid] = plan
    for k in range(121):
        t = 10.0 * k
        run.target.append((t, TargetState("ship", np.array([3000.0 - t, 0.0, 0.0]), 1.0,
                                          np.pi, 0.0)))
    arrival = {"auv1": 1000.0, "auv2": 1200.0}
    ends = {"auv1": np.array([2000.0, 95.0, 0.0]), "auv2": np.array([1830.0, -75.0, 0.0])}
    for k in range(121):
        t = 10.0 * k
        run.nav["auv1"].append((t, ends["auv1"] + np.array([0.0, 1000.0 - min(t, 1000.0), 0.0])))
        # auv2 comes south at 1 m/s across the ship's track, 40 m ahead of it at t = 600 s,
        # 100 m further south by 700 s, then on to its end point
        if t <= 700.0:
            at = np.array([2360.0, 600.0 - t, 0.0])
        else:
            at = np.array([2360.0, -100.0, 0.0]) + (t - 700.0) / 500.0 * (
                ends["auv2"] - np.array([2360.0, -100.0, 0.0]))
        run.nav["auv2"].append((t, at))
    for vid in arrival:
        for t, p in run.nav[vid]:
            if (t % 30 == 0 and t < arrival[vid]) or t == arrival[vid]:
                run.states[vid].append((round(t * NS), _state(vid, t, p, t == arrival[vid])))
    run.end_t = 1200.0
    r = analyze(run)
    v1, v2 = r["vehicles"]["auv1"], r["vehicles"]["auv2"]
    assert (v1["arrival_s"], v2["arrival_s"]) == (1000.0, 1200.0)
    assert v1["slot_miss_m"] == pytest.approx(20.0)      # its slot: ship (2000, 0) + 75 m north
    assert v1["target_miss_m"] == pytest.approx(95.0)
    assert v2["slot_miss_m"] == pytest.approx(30.0)      # the ship at (1800, 0) by then
    assert v2["target_miss_m"] == pytest.approx(np.hypot(30.0, 75.0))
    target = r["target"]
    assert target["max_slot_miss_m"] == pytest.approx(30.0)
    cpa = 20.0 * np.sqrt(2.0)
    assert target["min_separation"] == {"m": pytest.approx(cpa), "vehicle": "auv2", "t": 620.0}
    assert target["min_separation_m"] == pytest.approx(cpa)
    text = text_report(r)
    assert "own slot on its ring at arrival auv1 20.00 m, auv2 30.00 m" in text
    assert "closest to the target: 28.3 m (auv2 at t = 620 s)" in text


def test_the_target_between_reports_is_predicted_as_the_fleet_predicts_it():
    run = RunLog("synthetic.mcap", {})
    run.target = [(100.0, TargetState("ship", np.array([0.0, 0.0, 0.0]), 2.0, 0.0, 0.01))]
    # 50 s on a 200 m radius turn (2 m/s at 0.01 rad/s): 0.5 rad of it, not a straight line.
    np.testing.assert_allclose(target_at(run, 150.0),
                               [200.0 * np.sin(0.5), 200.0 * (1.0 - np.cos(0.5)), 0.0])
    assert target_at(run, 99.0) is None
