"""Lockstep means lockstep, between real processes: a seeded `fleet run` gives the same
summary.json figures on an idle machine and with every core busy and a slowed planner.

The scenario is the mini fleet with the agents' own re-planning switched on (every 300 s, on a
stale forecast), so both the coordinator's plans (mission start, 900 s, 1800 s) and six local
re-plans per vehicle fall inside the run. The loaded run keeps ``os.cpu_count()`` busy-loop
processes running for its whole duration and sets the ``FLEET_PLANNER_DELAY`` test hook, which
adds 0.7 s of wall time to every one of those plans: longer than the simulator's 0.5 s
re-publish interval, so the simulator re-publishes ticks that the sleeping planners hold.

The run-time separation rule is on (the default ``[rendezvous] separation``, 50 m): an agent
keeping apart reads the other vehicles' state reports and plans, which reach it from each
vehicle on a link of its own; each navigation sample names the reports its tick waits for
(companion flag ``NavSample.peers``, docs/runtime.md "Companion flags"), and no tick may be
answered without them (``peers_given_up`` 0 in both runs).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest


MINI = Path(__file__).parents[1] / "data" / "mini-fleet.toml"
FLEET = [sys.executable, "-m", "fleet"]
DELAY = 0.7
VEHICLES = ("asv1", "auv1", "auv2")


def _scenario(tmp: Path) -> Path:
    text = MINI.read_text()
    assert text.rstrip().rsplit("\n[", 1)[1].startswith("run]")   # [run] is the last table
    path = tmp / "mini-replanning.toml"
    assert "separation" not in text                               # the default, 50 m
    path.write_text(text.rstrip() + '\nagent_replan_period = 300.0\nforecast = "initial"\n')
    return path


def _run(scenario: Path, out: Path, delay: float | None) -> tuple[dict, dict, float]:
    env = {k: v for k, v in os.environ.items() if k != "FLEET_PLANNER_DELAY"}
    if delay is not None:
        env["FLEET_PLANNER_DELAY"] = str(delay)
    started = time.monotonic()
    proc = subprocess.run(FLEET + ["run", str(scenario), "--out", str(out), "--json"],
                          capture_output=True, text=True, timeout=300, env=env)
    wall = time.monotonic() - started
    assert proc.returncode == 0, proc.stderr[-2000:]
    summary = json.loads((out / "summary.json").read_text())
    stats = {name: json.loads((out / "components" / f"{name}.json").read_text())
             for name in ("sim", "coordinator") + VEHICLES}
    return summary, stats, wall


def _figures(summary: dict) -> dict:
    return {"all_met": summary["all_met"], "stop_reason": summary["stop_reason"],
            "M": summary["M"], "S": summary["S"],
            "E": summary["E"], "e": summary["e"], "replans": summary["replans"],
            "rendezvous_point": summary["rendezvous_point"],
            "planned": {k: v for k, v in summary["planned"].items() if k != "planner_seconds"},
            "vehicles": {vid: {k: v[k] for k in ("arrival_s", "departure_s", "travel_time_s",
                                                 "waiting_s", "energy", "planned_arrival_s",
                                                 "replanned_arrival_s", "final_mode")}
                         for vid, v in summary["vehicles"].items()}}


def _differences(a, b, where: str = "") -> list[str]:
    """Where two nested figure maps differ: 'path: idle value != loaded value'."""
    if isinstance(a, dict) and isinstance(b, dict):
        return [d for k in sorted(set(a) | set(b), key=str)
                for d in _differences(a.get(k), b.get(k), f"{where}.{k}")]
    return [] if a == b else [f"{where}: {a!r} != {b!r}"]


def _plans(stats: dict) -> list:
    return [(p["t"], p["reason"], p["M"], p["S"], p["E"], p["arrivals_s"])
            for p in stats["coordinator"]["plans"]]


@pytest.mark.slow
def test_a_seeded_run_gives_the_same_figures_idle_and_with_every_core_busy_and_a_slow_planner(
        tmp_path):
    scenario = _scenario(tmp_path)
    idle, idle_stats, idle_wall = _run(scenario, tmp_path / "idle", None)

    busy = [subprocess.Popen([sys.executable, "-c", "while True: pass"])
            for _ in range(os.cpu_count() or 1)]
    try:
        loaded, loaded_stats, loaded_wall = _run(scenario, tmp_path / "loaded", DELAY)
        assert all(p.poll() is None for p in busy)     # the cores were busy the whole run
    finally:
        for p in busy:
            p.kill()
            p.wait()
    print(f"idle run {idle_wall:.1f} s, loaded run (x{len(busy)} busy, planner +{DELAY} s) "
          f"{loaded_wall:.1f} s")
    for name, summary in (("idle", idle), ("loaded", loaded)):
        print(name, {k: summary[k] for k in ("M", "S", "E", "e")},
              {vid: v["arrival_s"] for vid, v in summary["vehicles"].items()})

    # the same mission, figure for figure
    differ = _differences(_figures(idle), _figures(loaded))
    assert not differ, differ
    assert {vid: v["arrival_s"] for vid, v in loaded["vehicles"].items()} == \
        {vid: v["arrival_s"] for vid, v in idle["vehicles"].items()}
    assert idle["all_met"] is True and set(idle["vehicles"]) == set(VEHICLES)
    assert _plans(loaded_stats) == _plans(idle_stats)
    assert [p[:2] for p in _plans(idle_stats)] == [
        (0.0, "mission start"), (900.0, "periodic re-plan"), (1800.0, "periodic re-plan")]
    for vid in VEHICLES:
        local = idle_stats[vid]["local_planning"]
        assert local == loaded_stats[vid]["local_planning"], vid
        # six cycles each; a cycle whose path the agent's obstacle guard finds no better or
        # unsafe is not applied (the same ones idle and loaded, asserted above)
        assert local["cycles"] == 6 and 1 <= local["applied"] <= 6, vid
    assert loaded_stats["sim"]["late_ticks"] == idle_stats["sim"]["late_ticks"] == 0
    for stats in (idle_stats, loaded_stats):   # every tick answered with the reports it named
        assert all(stats[vid]["peers_given_up"] == 0 for vid in VEHICLES)
    print("ticks parked for peer reports, idle:",
          {vid: idle_stats[vid]["peers_waited"] for vid in VEHICLES},
          "loaded:", {vid: loaded_stats[vid]["peers_waited"] for vid in VEHICLES})
    # The mission ends on the tick of the last arrival, idle or loaded: a vehicle sends its
    # tick's state report (the arrival) before the command that answers the tick, so the
    # simulator has it when it checks the mission's end.
    last = max(v["arrival_s"] for v in idle["vehicles"].values())
    for summary, stats in ((idle, idle_stats), (loaded, loaded_stats)):
        assert summary["sim_seconds"] == stats["sim"]["mission_complete_s"] == last

    # ... while the hook really slowed every plan and the simulator re-published held ticks
    assert all(p["planner_seconds"] >= DELAY for p in loaded_stats["coordinator"]["plans"])
    # the 3 coordinator plans and the 6 local re-plans (two 300 s apart after each plan, the
    # three vehicles' side by side) each held the lockstep for the delay, longer than the 0.5 s
    # after which the simulator publishes a tick again
    assert loaded_stats["sim"]["resent_ticks"] >= 3 + 6
    assert loaded_stats["sim"]["wall_seconds"] >= (3 + 6) * DELAY
