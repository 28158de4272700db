"""The ``fleet`` command (DESIGN.md section 4): plan, field, bench; exit codes and outputs."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scenario_texts import crossing

from coordinator.planning.cost import evaluate_points
from fleet.cli import main
from fleet.scenario.reader import load_scenario
from fleet.scenario.world import build_currents, build_world

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
FLEET_EXE = Path(sys.executable).parent / "fleet"

# A tiny single-AUV crossing of a weak four-vortex field between two obstacles.
GOOD = crossing("good", ((2500.0, 2400.0, 250.0), (1200.0, 3500.0, 150.0)), population=30,
                iterations=10, samples=200)

GOOD_START = (500.0, 500.0)
GOOD_GOAL = (4500.0, 4400.0)
GOOD_OBSTACLES = [((2500.0, 2400.0), 250.0), ((1200.0, 3500.0), 150.0)]


def uniform_scenario(speed: float = 2.0, current=(0.5, 0.0), start=(200.0, 1500.0),
                     goal=(2800.0, 1500.0), planner: str = "", obstacles: str = "",
                     grid=(31, 31)) -> str:
    return f"""
name = "uniform"
seed = 1

[ocean]
size = [3000.0, 3000.0]
grid = [{grid[0]}, {grid[1]}]
uniform = [{current[0]}, {current[1]}]
{obstacles}
[[vehicles]]
id = "auv1"
start = [{start[0]}, {start[1]}]
speed = {speed}

[rendezvous]
scheme = "fixed"
point = [{goal[0]}, {goal[1]}]

[planner]
population = 200
iterations = 40
samples = 200
{planner}
"""


def write(tmp_path: Path, text: str, name: str = "scenario.toml") -> Path:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def run_cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, MPLCONFIGDIR=str(cwd / ".mpl"), MPLBACKEND="Agg")
    return subprocess.run([sys.executable, "-m", "fleet.cli", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=300)


def plan_json(tmp_path: Path, text: str, *extra: str, expect_rc: int = 0) -> dict:
    path = write(tmp_path, text)
    r = run_cli("plan", str(path), "--json", *extra, cwd=tmp_path)
    assert r.returncode == expect_rc, r.stderr
    lines = r.stdout.strip().splitlines()
    assert len(lines) == 1, r.stdout  # one JSON object on one line
    return json.loads(lines[0])


# --------------------------------------------------------------------------- help

@pytest.mark.parametrize("args", [[], ["plan"], ["field"], ["bench"]],
                         ids=lambda a: " ".join(a) or "top")
def test_help_exits_zero(tmp_path, args):
    r = run_cli(*args, "--help", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("usage: fleet")
    if args:
        assert f"fleet {args[0]}" in r.stdout


def test_console_command_is_installed(tmp_path):
    assert FLEET_EXE.exists()
    r = subprocess.run([str(FLEET_EXE), "--version"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0
    assert r.stdout.strip().startswith("fleet ")


def test_help_in_process_exits_zero(capsys):
    for args in (["--help"], ["plan", "--help"], ["field", "--help"], ["bench", "--help"]):
        with pytest.raises(SystemExit) as info:
            main(args)
        assert info.value.code == 0
        assert "usage: fleet" in capsys.readouterr().out


# --------------------------------------------------------------------------- bad input (subprocess)

def test_plan_unknown_key_exits_2_with_one_line(tmp_path):
    path = write(tmp_path, GOOD.replace("samples = 200", "samples = 200\nbogus = 1"), "BAD.toml")
    r = run_cli("plan", str(path), "--json", cwd=tmp_path)
    assert r.returncode == 2
    assert r.stdout == ""
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert "planner.bogus" in lines[0]
    assert "BAD.toml" in lines[0]


def test_plan_missing_file_exits_2_with_one_line(tmp_path):
    r = run_cli("plan", str(tmp_path / "missing.toml"), cwd=tmp_path)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert "missing.toml" in lines[0]


def test_field_unreadable_ocean_file_exits_2_with_one_line(tmp_path):
    """DESIGN.md 4: bad input exits 2 with a *one-line* reason on stderr.

    BUG: fleet/scenario.py _load_netcdf embeds xarray's exception text, which spans several
    lines, into the FleetInputError, and fleet/cli.py main prints it as is.
    """
    (tmp_path / "garbage.nc").write_text("this is not NetCDF\n")
    text = GOOD.replace('vortices = 4\npeak_speed = [0.1, 0.3]', 'file = "garbage.nc"')
    text = text.replace("size = [5000.0, 5000.0]\ngrid = [30, 30]\n", "")
    path = write(tmp_path, text)
    r = run_cli("field", str(path), "--out", str(tmp_path / "f.npz"), cwd=tmp_path)
    assert r.returncode == 2
    assert "garbage.nc" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr


# --------------------------------------------------------------------------- bad input (in process)

BAD_EDITS = [
    ("unknown-top", lambda t: "colour = 1\n" + t, "colour"),
    ("unknown-ocean", lambda t: t.replace("vortices = 4", "vortices = 4\nbogus = 1"),
     "ocean.bogus"),
    ("unknown-vehicle", lambda t: t.replace('kind = "auv"', 'kind = "auv"\ncolour = "red"'),
     "vehicles[0].colour"),
    ("population-type", lambda t: t.replace("population = 30", 'population = "many"'),
     "planner.population"),
    ("population-one", lambda t: t.replace("population = 30", "population = 1"),
     "planner.population"),
    ("speed-zero", lambda t: t.replace("speed = 1.5", "speed = 0"), "vehicles[0].speed"),
    ("speed-nan", lambda t: t.replace("speed = 1.5", "speed = nan"), "vehicles[0].speed"),
    ("grid-one", lambda t: t.replace("grid = [30, 30]", "grid = [30, 1]"), "ocean.grid[1]"),
    ("sigma-zero", lambda t: t.replace("sigma = 150.0", "sigma = 0.0"), "obstacles[1].sigma"),
    ("start-3d", lambda t: t.replace("start = [500.0, 500.0]", "start = [500.0, 500.0, 0.0]"),
     "vehicles[0].start"),
    ("scheme-centroid-with-point", lambda t: t.replace('scheme = "fixed"', 'scheme = "centroid"'),
     "rendezvous.point"),
    ("scheme-unknown", lambda t: t.replace('scheme = "fixed"', 'scheme = "nearest"'),
     "rendezvous.scheme"),
    ("dims-four", lambda t: t.replace("seed = 5", "seed = 5\ndims = 4"), "dims"),
    ("no-rendezvous", lambda t: t.replace('[rendezvous]\nscheme = "fixed"\n'
                                          'point = [4500.0, 4400.0]', ""), "rendezvous"),
    ("shell-divisor",
     lambda t: t.replace("population = 30", "population = 30\npoints_per_shell = 4"),
     "planner.points_per_shell"),
    ("duplicate-id", lambda t: t + '\n[[vehicles]]\nid = "auv1"\nstart = [1.0, 1.0]\nspeed = 1.0\n',
     "vehicles[1].id"),
]


@pytest.mark.parametrize("command", ["plan", "field"])
@pytest.mark.parametrize("edit,key", [pytest.param(e, k, id=i) for i, e, k in BAD_EDITS])
def test_bad_scenario_in_process_exits_2_naming_the_key(tmp_path, capsys, command, edit, key):
    text = edit(GOOD)
    assert text != GOOD
    path = write(tmp_path, text)
    args = [command, str(path)] + (["--out", str(tmp_path / "f.npz")] if command == "field" else [])
    assert main(args) == 2
    out, err = capsys.readouterr()
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    if key.rsplit(".", 1)[-1] in ("colour", "bogus"):
        assert lines[0].startswith(f"fleet {command}: {path}: unknown key {key!r} = ")
        assert "(valid here: " in lines[0]
    else:
        assert lines[0].startswith(f"fleet {command}: {path}: {key} = ")
        assert ": expected " in lines[0]
    assert not (tmp_path / "f.npz").exists()


def test_invalid_toml_in_process_exits_2(tmp_path, capsys):
    path = write(tmp_path, GOOD.replace("[ocean]", "[ocean"), "syntax.toml")
    assert main(["plan", str(path)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1
    assert "syntax.toml" in err and "not valid TOML" in err


def test_missing_ocean_file_in_process_exits_2(tmp_path, capsys):
    text = GOOD.replace('vortices = 4\npeak_speed = [0.1, 0.3]', 'file = "nope.nc"')
    path = write(tmp_path, text)
    assert main(["field", str(path), "--out", str(tmp_path / "f.npz")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1
    assert "ocean.file" in err and "nope.nc" in err
    assert main(["plan", str(path)]) == 2
    assert "ocean.file" in capsys.readouterr().err


@pytest.mark.parametrize("args", [[], ["plan"], ["field", "x.toml"], ["bench", "nonsense"],
                                  ["frobnicate"], ["plan", "x.toml", "--bogus-flag"]],
                         ids=lambda a: " ".join(a) or "nothing")
def test_bad_command_line_exits_2(capsys, args):
    with pytest.raises(SystemExit) as info:
        main(args)
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "error:" in err


# --------------------------------------------------------------------------- plan --json

@pytest.fixture(scope="module")
def good_report(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("good")
    return plan_json(tmp, GOOD), tmp / "scenario.toml"


def test_plan_json_has_the_documented_keys(good_report):
    report, _ = good_report
    for key in ("feasible", "fitness", "M", "S", "E", "rendezvous_point", "planner_seconds",
                "vehicles"):
        assert key in report
    assert set(report["vehicles"]) == {"auv1"}
    v = report["vehicles"]["auv1"]
    for key in ("travel_time_s", "speed_mps", "energy", "path_length_m", "path"):
        assert key in v
    assert report["feasible"] is True
    assert report["planner_seconds"] > 0.0
    assert report["rendezvous_point"] == list(GOOD_GOAL)


def test_plan_seed_replaces_the_scenarios_seed(tmp_path, good_report):
    """--seed N plans as if the scenario said seed = N: the same plan as the scenario with that
    seed written in, another plan than the scenario's own seed."""
    report, _ = good_report
    text = GOOD.replace("seed = 5\n", "seed = 7\n") if "seed = 5\n" in GOOD else None
    assert text is not None, "the GOOD scenario's seed line moved"
    with_flag = plan_json(tmp_path, GOOD, "--seed", "7")
    written = plan_json(tmp_path, text)
    assert with_flag["seed"] == written["seed"] == 7 and report["seed"] == 5
    assert with_flag["vehicles"]["auv1"]["path"] == written["vehicles"]["auv1"]["path"]
    assert with_flag["vehicles"]["auv1"]["path"] != report["vehicles"]["auv1"]["path"]


def test_plan_seed_must_be_a_whole_number_at_least_zero(tmp_path):
    path = write(tmp_path, GOOD)
    for bad in ("-1", "x"):
        r = run_cli("plan", str(path), "--seed", bad, cwd=tmp_path)
        assert r.returncode == 2 and "--seed" in r.stderr, r.stderr


def test_plan_json_path_runs_from_start_to_goal(good_report):
    report, _ = good_report
    v = report["vehicles"]["auv1"]
    path = np.array(v["path"])
    assert path.ndim == 2 and path.shape[1] == 2
    assert len(path) >= 100  # the discretised B-spline, not just its end points
    np.testing.assert_allclose(path[0], GOOD_START, atol=1e-6)
    np.testing.assert_allclose(path[-1], GOOD_GOAL, atol=1e-6)
    straight = math.dist(GOOD_START, GOOD_GOAL)
    length = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
    assert v["path_length_m"] >= straight * (1 - 1e-9)
    assert v["path_length_m"] == pytest.approx(length, rel=1e-5)


def test_plan_json_feasible_path_avoids_obstacles_and_stays_in_the_area(good_report):
    report, _ = good_report
    path = np.array(report["vehicles"]["auv1"]["path"])
    for centre, sigma in GOOD_OBSTACLES:  # static obstacles: keep-out radius 2 sigma
        d = np.linalg.norm(path - np.array(centre), axis=1)
        assert d.min() >= 2 * sigma - 1e-3
    assert path.min() >= 0.0 and path.max() <= 5000.0


def test_plan_json_single_vehicle_figures(good_report):
    report, _ = good_report
    v = report["vehicles"]["auv1"]
    t = v["travel_time_s"]
    assert v["speed_mps"] == 1.5
    assert t > 0
    assert report["M"] == pytest.approx(t, rel=1e-12)
    assert report["S"] == 0.0
    assert v["energy"] == pytest.approx(1.5 ** 3 * t, rel=1e-12)  # drag constant 1
    assert report["E"] == pytest.approx(v["energy"], rel=1e-12)
    assert report["fitness"] == pytest.approx(report["M"], rel=1e-12)
    # the time can be no better than riding the strongest current all the way
    peak = build_currents(load_scenario(good_report[1])).max_speed()
    assert t >= math.dist(GOOD_START, GOOD_GOAL) / (1.5 + peak)


def test_plan_json_travel_time_is_the_time_to_follow_the_path(good_report):
    report, scenario_path = good_report
    world = build_world(load_scenario(scenario_path))
    path = np.array(report["vehicles"]["auv1"]["path"])  # rounded to the millimetre
    costs = evaluate_points(path, 1.5, world)
    assert costs.violation[0] == 0.0
    assert costs.time[0] == pytest.approx(report["vehicles"]["auv1"]["travel_time_s"], rel=1e-5)


def test_plan_is_deterministic(tmp_path, good_report):
    again = plan_json(tmp_path, GOOD)
    assert again["vehicles"]["auv1"]["path"] == good_report[0]["vehicles"]["auv1"]["path"]
    assert again["M"] == good_report[0]["M"]


def test_plan_text_output(tmp_path):
    path = write(tmp_path, GOOD)
    r = run_cli("plan", str(path), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "auv1" in r.stdout and "M = " in r.stdout
    assert r.stdout.lstrip().startswith("scenario good (seed 5)")


# --------------------------------------------------------------------------- physics end to end

def test_uniform_current_along_the_track(tmp_path):
    L, V, c = 2600.0, 2.0, 0.5
    report = plan_json(tmp_path, uniform_scenario(speed=V, current=(c, 0.0)))
    assert report["feasible"] is True
    best = L / (V + c)
    t = report["vehicles"]["auv1"]["travel_time_s"]
    assert t >= best * (1 - 1e-9)
    assert t <= 1.005 * best
    assert report["vehicles"]["auv1"]["energy"] == pytest.approx(V ** 3 * t, rel=1e-12)


def test_uniform_current_against_the_track(tmp_path):
    L, V, c = 2600.0, 2.0, 0.5
    report = plan_json(tmp_path, uniform_scenario(speed=V, current=(-c, 0.0)))
    assert report["feasible"] is True
    best = L / (V - c)
    t = report["vehicles"]["auv1"]["travel_time_s"]
    assert best * (1 - 1e-9) <= t <= 1.005 * best


def test_two_vehicle_fleet_figures(tmp_path):
    text = uniform_scenario(current=(0.0, 0.0), start=(200.0, 1500.0), goal=(1500.0, 1500.0))
    text = text.replace("[rendezvous]", '[[vehicles]]\nid = "auv2"\nstart = [2800.0, 2800.0]\n'
                        'speed = 1.0\n\n[rendezvous]\nwaiting_weight = 2.0')
    report = plan_json(tmp_path, text)
    assert report["feasible"] is True
    t1 = report["vehicles"]["auv1"]["travel_time_s"]
    t2 = report["vehicles"]["auv2"]["travel_time_s"]
    v1 = report["vehicles"]["auv1"]["speed_mps"]
    v2 = report["vehicles"]["auv2"]["speed_mps"]
    # A fleet is planned jointly (DSSD): each speed within its default window 0.9-1.0 of full.
    assert 0.9 * 2.0 - 1e-12 <= v1 <= 2.0 and 0.9 * 1.0 - 1e-12 <= v2 <= 1.0
    # still water: at least the straight-line times at the chosen speeds, to each one's slot
    slot1, slot2 = report["vehicles"]["auv1"]["slot"], report["vehicles"]["auv2"]["slot"]
    assert math.dist(slot1, slot2) >= 50.0            # the default separation apart
    assert (t1 >= math.dist((200, 1500), slot1) / v1 * (1 - 1e-9)
            and t2 >= math.dist((2800, 2800), slot2) / v2 * (1 - 1e-9))
    assert report["M"] == pytest.approx(t1 + t2, rel=1e-12)
    assert report["S"] == pytest.approx(abs(t1 - t2), rel=1e-9)
    assert report["E"] == pytest.approx(v1 ** 3 * t1 + v2 ** 3 * t2, rel=1e-12)
    assert report["fitness"] == pytest.approx(t1 + t2 + 2.0 * abs(t1 - t2), rel=1e-6)
    # the slow vehicle goes flat out and the fast one slows to shorten the wait
    assert v2 > 0.98 and v1 < 0.95 * 2.0
    np.testing.assert_allclose(report["vehicles"]["auv2"]["path"][0], [2800.0, 2800.0], atol=1e-6)
    np.testing.assert_allclose(report["vehicles"]["auv2"]["path"][-1], slot2, atol=1e-3)
    assert math.dist(slot2, (1500.0, 1500.0)) == pytest.approx(37.5)   # on the ring of two


# --------------------------------------------------------------------------- infeasible

def test_start_inside_obstacle_exits_1(tmp_path):
    obstacle = "\n[[obstacles]]\nposition = [250.0, 1500.0]\nsigma = 100.0\n"
    report = plan_json(tmp_path, uniform_scenario(obstacles=obstacle), expect_rc=1)
    assert report["feasible"] is False
    assert "start" in report["reason"]
    assert report["vehicles"]["auv1"]["feasible"] is False
    assert report["vehicles"]["auv1"]["travel_time_s"] is None


def test_goal_inside_obstacle_exits_1(tmp_path):
    obstacle = "\n[[obstacles]]\nposition = [2800.0, 1450.0]\nsigma = 100.0\n"
    report = plan_json(tmp_path, uniform_scenario(obstacles=obstacle), expect_rc=1)
    assert report["feasible"] is False
    assert "goal" in report["reason"]


def test_current_too_strong_to_stem_exits_1(tmp_path):
    # a 3 m/s head current against a 1 m/s vehicle: no path makes headway
    report = plan_json(tmp_path, uniform_scenario(speed=1.0, current=(-3.0, 0.0)), expect_rc=1)
    assert report["feasible"] is False
    assert report["reason"]


# --------------------------------------------------------------------------- --plot, field

def test_plot_writes_a_png(tmp_path):
    path = write(tmp_path, GOOD)
    out = tmp_path / "pics" / "out.png"
    out.parent.mkdir()        # a --plot's directory must exist (tests/fleet/test_bad_inputs.py)
    r = run_cli("plan", str(path), "--plot", str(out), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    data = out.read_bytes()
    assert data[:8] == PNG_SIGNATURE
    assert len(data) > 1000


def test_field_writes_the_grid(tmp_path):
    text = GOOD.replace("grid = [30, 30]", "grid = [30, 20]").replace(
        "size = [5000.0, 5000.0]", "size = [5000.0, 4000.0]")
    text = text.replace("point = [4500.0, 4400.0]", "point = [4500.0, 3500.0]")
    path = write(tmp_path, text)
    out = tmp_path / "f.npz"
    r = run_cli("field", str(path), "--out", str(out), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    with np.load(out) as f:
        x, y, u, v = f["x"], f["y"], f["u"], f["v"]
    assert x.shape == (30,) and y.shape == (20,)
    assert u.shape == (20, 30) and v.shape == (20, 30)
    np.testing.assert_allclose(x, np.linspace(0.0, 5000.0, 30))
    np.testing.assert_allclose(y, np.linspace(0.0, 4000.0, 20))
    grid = build_currents(load_scenario(path))  # the same field the planner uses
    np.testing.assert_array_equal(u, grid.u[0, 0])
    np.testing.assert_array_equal(v, grid.v[0, 0])
    assert np.hypot(u, v).max() > 0.01


def test_field_uniform(tmp_path):
    path = write(tmp_path, uniform_scenario(current=(0.5, -0.25), grid=(31, 11)))
    out = tmp_path / "sub" / "u.npz"
    out.parent.mkdir()
    r = run_cli("field", str(path), "--out", str(out), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    with np.load(out) as f:
        assert f["u"].shape == (11, 31)
        np.testing.assert_array_equal(f["u"], 0.5)
        np.testing.assert_array_equal(f["v"], -0.25)


def test_field_3d_in_process(tmp_path, capsys):
    text = """
name = "f3"
seed = 2
dims = 3
[ocean]
size = [3000.0, 2000.0, 300.0]
grid = [12, 10, 4]
vortices = 3
[[vehicles]]
id = "a"
start = [100.0, 100.0, -10.0]
speed = 1.0
[rendezvous]
point = [2000.0, 1500.0, -50.0]
"""
    path = write(tmp_path, text)
    out = tmp_path / "f3.npz"
    assert main(["field", str(path), "--out", str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    grid = build_currents(load_scenario(path))
    with np.load(out) as f:
        assert f["x"].shape == (12,) and f["y"].shape == (10,)
        assert f["u"].shape == (10, 12) and f["v"].shape == (10, 12)
        assert f["z"].shape == (4,) and f["u3"].shape == (4, 10, 12)
        np.testing.assert_array_equal(f["u"], grid.u[0, -1])  # the surface layer (z = 0)
        assert f["z"][-1] == 0.0


# --------------------------------------------------------------------------- graph planners

def test_reference_planner(tmp_path):
    report = plan_json(tmp_path, uniform_scenario(planner='algorithm = "reference"'))
    assert report["feasible"] is True
    assert report["algorithm"] == "reference"
    v = report["vehicles"]["auv1"]
    best = 2600.0 / 2.5
    assert best * (1 - 1e-9) <= v["travel_time_s"] <= 1.005 * best
    np.testing.assert_allclose(v["path"][0], [200.0, 1500.0], atol=1e-6)
    np.testing.assert_allclose(v["path"][-1], [2800.0, 1500.0], atol=1e-6)
    assert report["fitness"] == pytest.approx(report["M"], rel=1e-12)


def test_reference_planner_around_obstacles(tmp_path):
    text = GOOD.replace("population = 30", 'algorithm = "reference"\npopulation = 30')
    report = plan_json(tmp_path, text)
    assert report["feasible"] is True
    path = np.array(report["vehicles"]["auv1"]["path"])
    np.testing.assert_allclose(path[0], GOOD_START, atol=1e-6)
    np.testing.assert_allclose(path[-1], GOOD_GOAL, atol=1e-6)
    for centre, sigma in GOOD_OBSTACLES:
        assert np.linalg.norm(path - np.array(centre), axis=1).min() >= 2 * sigma - 1e-3


def test_grid8_planner(tmp_path):
    report = plan_json(tmp_path, uniform_scenario(planner='algorithm = "grid8"'))
    assert report["feasible"] is True
    best = 2600.0 / 2.5
    # an axis-aligned track is exact on the 8-connected grid too (up to ~8 % in general)
    assert best * (1 - 1e-9) <= report["vehicles"]["auv1"]["travel_time_s"] <= 1.09 * best


def test_a_bad_planner_delay_hook_is_bad_input_before_launch(tmp_path, capsys, monkeypatch):
    from fleet.cli import main
    monkeypatch.setenv("FLEET_PLANNER_DELAY", "abc")
    mini = Path(__file__).parents[1] / "data" / "mini-fleet.toml"
    out = tmp_path / "run"
    assert main(["run", str(mini), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["fleet run: FLEET_PLANNER_DELAY='abc': expected seconds in [0, 3600]"]
    assert not out.exists()
