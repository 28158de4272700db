"""``fleet montecarlo`` on fleets (chapter 5): cells per rendezvous scheme and speed mode, each
run planned with the DSSD planner, F, M, S, E and e recorded; the thesis-like files of
Tables 5.4-5.7 under scenarios/thesis/chapter5/."""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from fleet.cli import main
from studies.montecarlo import (Cell, FleetVariation, fleet_cells, instance, resize_fleet,
                              run_montecarlo, run_one, summarise)
from fleet.scenario.reader import load_scenario, parse_scenario
from fleet.scenario.world import build_world

CHAPTER5 = Path(__file__).resolve().parents[2] / "scenarios" / "thesis" / "chapter5"
FOUR = ["centroid", "mass-centre", "optimized-full-scale", "optimized-mass-centre"]

TINY = """
name = "tiny-fleet"
seed = 5
[ocean]
size = [20000.0, 20000.0]
grid = [21, 21]
vortices = 8
[[vehicles]]
id = "a"
start = [2000.0, 2000.0]
speed = 2.0
[[vehicles]]
id = "b"
start = [18000.0, 4000.0]
speed = 1.0
[[vehicles]]
id = "c"
start = [9000.0, 17000.0]
speed = 1.5
[rendezvous]
scheme = "optimized-mass-centre"
optimise_speed = false
[planner]
population = 24
iterations = 12
control_points = 3
samples = 60
"""


@pytest.fixture(scope="module")
def tiny():
    return parse_scenario(tomllib.loads(TINY), "tiny.toml")


def test_cells_per_scheme_and_speed(tiny):
    cells = fleet_cells(tiny, ["qpso"], ["ssd"], FOUR, ["deterministic", "optimised"])
    assert len(cells) == 8
    assert cells[0].label == "qpso-ssd/centroid/deterministic"
    assert {c.scheme for c in cells} == set(FOUR)
    # Without --schemes / --speed a fleet gets its own scheme and speed mode.
    own = fleet_cells(tiny, ["qpso"], ["ssd"], None, None)
    assert own == [Cell("qpso", "ssd", "optimized-mass-centre", "deterministic")]


def test_fleet_runs_record_finite_figures(tiny):
    cells = fleet_cells(tiny, ["qpso"], ["ssd"], FOUR, ["deterministic", "optimised"])
    records = run_montecarlo(tiny, 2, cells, jobs=1)
    assert len(records) == 16
    for r in records:
        assert r.feasible, r.reason
        for v in (r.fitness, r.M, r.S, r.E, r.e, r.cpu_seconds):
            assert math.isfinite(v) and v >= 0.0
        assert r.fitness == pytest.approx(r.M + r.S, rel=1e-9)      # F = M + p S, p = 1
        assert 1 <= r.iterations <= 12
        if r.cell.speed == "deterministic":
            assert r.speed_fraction == pytest.approx(1.0)
        else:
            assert 0.9 - 1e-9 <= r.speed_fraction <= 1.0
    summary = summarise(tiny, records, cells, 2, 0.0)
    assert len(summary["results"]) == 8
    for row in summary["results"]:
        assert {"algorithm", "decomposition", "mean", "std", "mean_iterations", "mean_seconds",
                "scheme", "speed", "M", "S", "E", "e", "S_over_M", "wins", "losses"} <= set(row)
        assert row["mean"] == pytest.approx(row["M"] + row["S"], rel=1e-9)
    # The same run index is the same search seed: the deterministic-point schemes' F is n
    # times the last arrival, so it is the optimised points that can beat them.
    best = min(summary["results"], key=lambda row: row["mean"])
    assert best["scheme"].startswith("optimized")


def test_optimised_speed_spends_less_energy_on_a_fixed_point_on_average():
    # The fixed point and the search seed are the same for both modes; with p = 1 an early
    # vehicle that slows down loses nothing, so the optimiser may trade speed for waiting, and
    # slower is cheaper (V^3 t with t ~ 1/V). The search minimises F = M + S (5-2), not E, so
    # one run may find another path and spend more (with the rendezvous slots, run 2: E
    # 85,655 against 71,767, F +0.3 %): the claim of 5.4.2 is about the mean, and F stays that
    # of full speed within the search's noise.
    scenario = parse_scenario(tomllib.loads(TINY.replace('scheme = "optimized-mass-centre"',
                                                         'scheme = "mass-centre"')), "tiny.toml")
    energy = {"deterministic": [], "optimised": []}
    for run in range(3):
        det = run_one(scenario, Cell("qpso", "ssd", "mass-centre", "deterministic"), run)
        opt = run_one(scenario, Cell("qpso", "ssd", "mass-centre", "optimised"), run)
        assert det.feasible and opt.feasible
        assert opt.M + opt.S <= (det.M + det.S) * 1.01
        assert opt.speed_fraction < 1.0
        energy["deterministic"].append(det.E)
        energy["optimised"].append(opt.E)
    assert np.mean(energy["optimised"]) < 0.99 * np.mean(energy["deterministic"])


def test_variation_redraws_speeds_and_starts(tiny):
    var = FleetVariation(speeds=(1.0, 3.0), start_sigma=1000.0)
    a, b = instance(tiny, 0, var), instance(tiny, 1, var)
    assert a == instance(tiny, 0, var)                         # seeded
    assert [v.speed for v in a.vehicles] != [v.speed for v in b.vehicles]
    for case in (a, b):
        speeds = np.array([v.speed for v in case.vehicles])
        assert np.all((speeds >= 1.0) & (speeds <= 3.0))
        shift = np.linalg.norm(np.subtract([v.start for v in case.vehicles],
                                           [v.start for v in tiny.vehicles]), axis=1)
        assert np.all(shift <= math.sqrt(2 * 3) * 1000.0) and np.all(shift > 0)
    # Starts only: the speeds stay the file's.
    c = instance(tiny, 0, FleetVariation(start_sigma=1000.0))
    assert [v.speed for v in c.vehicles] == [v.speed for v in tiny.vehicles]
    assert [v.start for v in c.vehicles] == [v.start for v in a.vehicles]


def test_resize_fleet_keeps_the_thesis_triangle():
    base = load_scenario(CHAPTER5 / "table-5.7-robustness.toml")
    same = resize_fleet(base, 3)
    want = sorted(tuple(round(c) for c in v.start) for v in base.vehicles)
    got = sorted(tuple(round(c) for c in v.start) for v in same.vehicles)
    assert max(abs(a - b) for p, q in zip(want, got, strict=False)
               for a, b in zip(p, q, strict=False)) <= 10
    seven = resize_fleet(base, 7)
    assert [v.id for v in seven.vehicles][3:] == ["v4", "v5", "v6", "v7"]
    centre = np.array([50000.0, 40000.0])
    radius = np.linalg.norm(np.array([v.start for v in seven.vehicles]) - centre, axis=1)
    np.testing.assert_allclose(radius, 40000.0, rtol=2e-4)


@pytest.mark.parametrize("path", sorted(CHAPTER5.glob("table-5.*.toml")), ids=lambda p: p.stem)
def test_chapter5_files_build_with_clear_starts_and_points(path: Path):
    from coordinator.planning.rendezvous import centroid, mass_centre
    assert path.read_text().startswith("# Thesis section 5.")
    s = load_scenario(path)
    assert s.name == path.stem and len(s.vehicles) == 3
    world = build_world(s)
    starts = np.array([v.start for v in s.vehicles])
    speeds = np.array([v.speed for v in s.vehicles])
    for p in starts:
        assert world.point_problem(p) is None
    for g in (centroid(starts), mass_centre(starts, speeds)):
        assert world.point_problem(g, 20000.0 if s.dims == 2 else 3000.0) is None


def test_cli_json_and_bad_flags(tmp_path, capsys):
    path = tmp_path / "tiny.toml"
    path.write_text(TINY)
    assert main(["montecarlo", str(path), "--runs", "2", "--jobs", "1", "--json",
                 "--schemes", "centroid,optimized-mass-centre",
                 "--speed", "deterministic,optimized",
                 "--vary-speeds", "1,2", "--vary-starts", "500", "--out", str(tmp_path / "o")]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [(r["scheme"], r["speed"]) for r in out["results"]] == [
        ("centroid", "deterministic"), ("centroid", "optimised"),
        ("optimized-mass-centre", "deterministic"), ("optimized-mass-centre", "optimised")]
    for r in out["results"]:
        assert {"algorithm", "decomposition", "mean", "std", "mean_iterations",
                "mean_seconds", "M", "S", "E", "e"} <= set(r)
        assert all(math.isfinite(r[k]) for k in ("mean", "M", "S", "E", "e"))
    assert set(out["wins"]) == {r["label"] for r in out["results"]}
    assert "S/M" in (tmp_path / "o" / "results.md").read_text()
    for bad, word in ((["--schemes", "centroid,nearest"], "nearest"),
                      (["--schemes", ""], "schemes"),
                      (["--speed", "fast"], "fast"),
                      (["--vary-speeds", "3,1"], "--vary-speeds"),
                      (["--vary-speeds", "x"], "--vary-speeds"),
                      (["--vary-starts", "-5"], "--vary-starts"),
                      (["--vehicles", "1"], "--vehicles"),
                      (["--schemes", "fixed"], "rendezvous.point"),
                      (["--algorithms", "astar", "--schemes", "optimized-full-scale"], "astar")):
        assert main(["montecarlo", str(path), "--runs", "1", "--jobs", "1"] + bad) == 2
        err = capsys.readouterr().err.strip()
        assert word in err and len(err.splitlines()) == 1, err
    single = tmp_path / "one.toml"
    single.write_text(TINY.split('[[vehicles]]\nid = "b"')[0]
                      + "[rendezvous]\npoint = [15000.0, 15000.0]\n")
    assert main(["montecarlo", str(single), "--runs", "1", "--schemes", "centroid"]) == 2
    assert "fleet scenario" in capsys.readouterr().err


def test_vehicles_flag_resizes_the_fleet(tmp_path, capsys):
    path = tmp_path / "tiny.toml"
    path.write_text(TINY)
    assert main(["montecarlo", str(path), "--runs", "1", "--jobs", "1", "--json",
                 "--vehicles", "4", "--population", "10"]) == 0
    row = json.loads(capsys.readouterr().out)["results"][0]
    assert row["feasible"] == 1 and math.isfinite(row["M"])
    assert len(resize_fleet(parse_scenario(tomllib.loads(TINY)), 4).vehicles) == 4
