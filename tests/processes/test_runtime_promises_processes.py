"""What the planner promises, the runtime honours (issue 15, part 4), as real processes:
departure windows kept (6.3.3) and a moving ship met (2-12..2-15), each a whole `fleet run`
(seeded, lockstep) read back with `fleet analyze`."""

from __future__ import annotations

import json
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
FLEET = [sys.executable, "-m", "fleet"]
DEPARTURES = REPO / "scenarios" / "departure-window.toml"
SHIP = REPO / "scenarios" / "recovery-moving-ship.toml"


def _run(scenario: Path, out: Path) -> tuple[dict, dict]:
    proc = subprocess.run(FLEET + ["run", str(scenario), "--out", str(out), "--json"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    done = subprocess.run(FLEET + ["analyze", str(out / "run.mcap"), "--json"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads(proc.stdout), json.loads(done.stdout)


@pytest.mark.slow
def test_every_vehicle_holds_at_its_start_until_its_planned_departure(tmp_path):
    summary, analysis = _run(DEPARTURES, tmp_path / "run")
    spec = tomllib.loads(DEPARTURES.read_text())
    dt = spec["run"]["dt"]
    windows = {v["id"]: v.get("departure_window", [0.0, 0.0]) for v in spec["vehicles"]}
    assert summary["all_met"] and analysis["all_met"]
    for vid, v in analysis["vehicles"].items():
        planned, executed = v["planned_departure_s"], v["departure_s"]
        lo, hi = windows[vid]
        assert lo - 1e-6 <= planned <= hi + 1e-6, vid            # inside its window
        assert planned - 1e-6 <= executed < planned + dt, vid     # not before; the next tick
        assert v["start_offset_m"] <= 1.0, vid                    # held at its start
        assert summary["vehicles"][vid]["planned_departure_s"] == pytest.approx(planned)
        assert summary["vehicles"][vid]["departure_s"] == pytest.approx(executed)
    # auv1 may not leave before 600 s: it really waited, and its travel time starts then.
    auv1 = analysis["vehicles"]["auv1"]
    assert auv1["departure_s"] >= 600.0
    assert auv1["travel_time_s"] == pytest.approx(auv1["arrival_s"] - auv1["departure_s"])
    assert summary["S"] <= 0.02 * summary["M"]


@pytest.mark.slow
def test_the_auvs_meet_the_moving_ship_where_it_is_at_their_arrival(tmp_path):
    summary, analysis = _run(SHIP, tmp_path / "run")
    spec = tomllib.loads(SHIP.read_text())
    radius = spec["run"]["acceptance_radius"]
    assert summary["all_met"] and analysis["all_met"]
    target = analysis["target"]
    assert target["reports"] > 100                       # the ship reported every tick
    start = np.array(target["start"][:2])
    separation = 50.0                                    # [rendezvous] separation's default
    assert target["min_separation_m"] >= separation      # never closer to the ship than that
    assert analysis["min_separation_m"] >= separation    # nor to each other
    for vid, v in analysis["vehicles"].items():
        assert v["slot_miss_m"] <= radius + 1.0, vid     # on its slot by the ship when it arrived
        assert v["target_miss_m"] <= 1.5 * separation + radius + 1.0, vid   # the ring's radius
        # ... which was under way: the meeting is kilometres from where the ship set out.
        assert np.linalg.norm(np.array(summary["vehicles"][vid]["final_position"][:2])
                              - start) > 2000.0
        assert abs(v["arrival_s"] - v["replanned_arrival_s"]) <= 60.0, vid
    # The coordinator followed the ship's reports: re-plans because its prediction moved.
    moved = [e for e in analysis["events"] if e["event"] == "replanned"
             and "target" in e["detail"]]
    assert len(moved) >= 1
    assert summary["S"] <= 0.02 * summary["M"]
