"""Rendezvous slots at the front door (issue 15, part 3): ``fleet plan --json`` gives each
vehicle's slot, ``[rendezvous] separation`` defaults to 50 m, and a slot inside a charted
obstacle is bad input (exit 2, naming the key)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fleet.cli import main
from fleet.scenario.reader import load_scenario
from fleet.scenario.slots import scenario_slots

FLEET = """
name = "two-meet"
seed = 3

[ocean]
size = [40000.0, 20000.0]
grid = [21, 11]
uniform = [0.5, 0.0]
{obstacles}
[[vehicles]]
id = "asv1"
kind = "asv"
start = [38000.0, 10000.0]
speed = 2.0

[[vehicles]]
id = "auv1"
start = [2000.0, 10000.0]
speed = 2.0

[rendezvous]
scheme = "fixed"
point = [20000.0, 10000.0]
waiting_weight = 0.5
{separation}

[planner]
population = 60
iterations = 15
control_points = 4
samples = 200
"""


def _scenario(tmp_path: Path, separation: str = "", obstacles: str = "") -> Path:
    p = tmp_path / "fleet.toml"
    p.write_text(FLEET.format(separation=separation, obstacles=obstacles), encoding="utf-8")
    return p


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, MPLCONFIGDIR=str(cwd / ".mpl"), MPLBACKEND="Agg")
    return subprocess.run([sys.executable, "-m", "fleet.cli", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=300)


def test_separation_defaults_to_50_m_and_slots_follow(tmp_path):
    scenario = load_scenario(_scenario(tmp_path))
    assert scenario.rendezvous.separation == 50.0
    slots = scenario_slots(scenario)
    np.testing.assert_allclose(slots["asv1"], [20000.0, 10000.0])           # the ASV: centre
    np.testing.assert_allclose(slots["auv1"], [19925.0, 10000.0], atol=1e-6)  # its own side


def test_plan_json_gives_each_vehicle_its_slot(tmp_path):
    r = _cli("plan", str(_scenario(tmp_path, "separation = 400.0")), "--json", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["rendezvous_point"] == [20000.0, 10000.0]       # the centre, as before
    assert out["separation_m"] == 400.0
    asv, auv = out["vehicles"]["asv1"], out["vehicles"]["auv1"]
    np.testing.assert_allclose(asv["slot"], [20000.0, 10000.0], atol=1e-6)
    np.testing.assert_allclose(auv["slot"], [19400.0, 10000.0], atol=1e-6)  # 1.5 x 400 m west
    for v in (asv, auv):
        np.testing.assert_allclose(v["path"][-1], v["slot"], atol=1e-3)   # paths end on slots
    # M is measured to the slots: the AUV's 17.4 km with the current, the ASV's 18 km against it
    assert out["M"] == pytest.approx(17400.0 / 2.5 + 18000.0 / 1.5, rel=0.01)


def test_a_slot_inside_a_charted_obstacle_exits_2_naming_the_key(tmp_path, capsys):
    # The obstacle covers the AUV's slot 600 m west of the point, not the point itself.
    obstacle = "[[obstacles]]\nposition = [19400.0, 10000.0]\nsigma = 150.0\n"
    path = _scenario(tmp_path, "separation = 400.0", obstacle)
    assert main(["plan", str(path), "--json"]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"fleet plan: {path}: rendezvous.point = [20000.0, 10000.0]: ")
    assert "auv1's slot [19400.0, 10000.0]" in lines[0]
    assert "obstacles[0]" in lines[0]
    # the same obstacle is harmless when the AUV's slot lies elsewhere (a smaller separation)
    assert main(["plan", str(_scenario(tmp_path, "separation = 50.0", obstacle)), "--json"]) == 0
    capsys.readouterr()


def test_an_uncharted_obstacle_over_a_slot_is_not_bad_input(tmp_path, capsys):
    # No planner knows of an uncharted obstacle (known = false): it cannot make the file wrong.
    obstacle = "[[obstacles]]\nposition = [19400.0, 10000.0]\nsigma = 150.0\nknown = false\n"
    scenario = load_scenario(_scenario(tmp_path, "separation = 400.0", obstacle))
    assert scenario.uncharted == (0,)
    np.testing.assert_allclose(scenario_slots(scenario)["auv1"], [19400.0, 10000.0], atol=1e-6)


def test_fleet_run_refuses_the_slot_before_launching(tmp_path):
    obstacle = "[[obstacles]]\nposition = [19400.0, 10000.0]\nsigma = 150.0\n"
    path = _scenario(tmp_path, "separation = 400.0", obstacle)
    r = _cli("run", str(path), "--out", str(tmp_path / "out"), cwd=tmp_path)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "rendezvous.point" in lines[0] and "obstacles[0]" in lines[0]
    assert not (tmp_path / "out" / "run.mcap").exists()
