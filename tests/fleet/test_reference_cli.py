"""`fleet plan --json` with the level-set reference: its error estimate key, and grid32."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np

SCENARIO = """
name = "shear"
seed = 1

[ocean]
size = [3000.0, 3000.0]
grid = [31, 31]
uniform = [0.5, 0.2]

[[obstacles]]
position = [1500.0, 1600.0]
sigma = 150.0

[[vehicles]]
id = "auv1"
start = [200.0, 1500.0]
speed = 2.0

[rendezvous]
scheme = "fixed"
point = [2800.0, 1500.0]

[planner]
algorithm = "{algorithm}"
"""


def plan(tmp_path, algorithm: str) -> dict:
    path = tmp_path / f"{algorithm}.toml"
    path.write_text(SCENARIO.replace("{algorithm}", algorithm), encoding="utf-8")
    env = dict(os.environ, MPLCONFIGDIR=str(tmp_path / ".mpl"), MPLBACKEND="Agg")
    r = subprocess.run([sys.executable, "-m", "fleet.cli", "plan", str(path), "--json"],
                       cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def test_reference_reports_its_error_estimate_and_beats_grid32(tmp_path):
    ref = plan(tmp_path, "reference")
    old = plan(tmp_path, "grid32")
    assert ref["algorithm"] == "reference" and old["algorithm"] == "grid32"
    assert ref["feasible"] and old["feasible"]
    r, g = ref["vehicles"]["auv1"], old["vehicles"]["auv1"]
    assert 0.0 <= r["reference_error_estimate_s"] < 1e-3 * r["travel_time_s"]
    assert "reference_error_estimate_s" not in g
    assert r["travel_time_s"] < g["travel_time_s"]
    path = np.array(r["path"])
    assert np.linalg.norm(path - [1500.0, 1600.0], axis=1).min() >= 300.0 - 1e-3
