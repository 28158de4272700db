"""Scenario files (DESIGN.md section 3): strict parsing, error messages and building the world."""

from __future__ import annotations

import copy
import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fleet.errors import FleetInputError, ScenarioError, UnknownKeyError
from fleet.scenario.reader import load_scenario, parse_scenario
from fleet.scenario.world import build_currents, build_world

REPO = Path(__file__).resolve().parents[2]


# --------------------------------------------------------------------------- helpers

def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)  # a TOML basic string for the strings used here
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(type(v))


def dump_toml(data: dict) -> str:
    """A small TOML writer: top-level scalars, [tables] and [[arrays of tables]]."""
    lines, tables = [], []
    for k, v in data.items():
        if isinstance(v, dict) or (isinstance(v, list) and v
                                   and all(isinstance(x, dict) for x in v)):
            tables.append((k, v))
        else:
            lines.append(f"{k} = {_value(v)}")
    for k, v in tables:
        for item in ([v] if isinstance(v, dict) else v):
            lines.append("")
            lines.append(f"[{k}]" if isinstance(v, dict) else f"[[{k}]]")
            lines.extend(f"{kk} = {_value(vv)}" for kk, vv in item.items())
    return "\n".join(lines) + "\n"


def base_2d() -> dict:
    return {
        "name": "tiny",
        "seed": 3,
        "ocean": {"size": [3000.0, 3000.0], "grid": [30, 30], "vortices": 3},
        "obstacles": [{"position": [1500.0, 2500.0], "sigma": 100.0}],
        "vehicles": [{"id": "auv1", "kind": "auv", "start": [200.0, 200.0], "speed": 2.0},
                     {"id": "asv1", "kind": "asv", "start": [2800.0, 200.0], "speed": 1.0}],
        "rendezvous": {"scheme": "fixed", "point": [1500.0, 1500.0]},
        "planner": {"population": 30, "iterations": 10, "control_points": 6, "samples": 200},
    }


def base_3d() -> dict:
    return {
        "name": "tiny3d",
        "seed": 4,
        "dims": 3,
        "ocean": {"size": [3000.0, 3000.0, 300.0], "grid": [20, 20, 4], "vortices": 3},
        "obstacles": [{"position": [1500.0, 1500.0, -100.0], "sigma": 100.0}],
        "vehicles": [{"id": "auv1", "start": [200.0, 200.0, -50.0], "speed": 1.5},
                     {"id": "boat", "kind": "asv", "start": [2800.0, 200.0, 0.0], "speed": 1.0}],
        "rendezvous": {"scheme": "fixed", "point": [2500.0, 2500.0, -20.0]},
        "planner": {"population": 30, "iterations": 10, "samples": 200},
    }


def write(tmp_path: Path, data: dict | str, name: str = "scenario.toml") -> Path:
    p = tmp_path / name
    p.write_text(data if isinstance(data, str) else dump_toml(data), encoding="utf-8")
    return p


def load(tmp_path: Path, data: dict | str):
    return load_scenario(write(tmp_path, data))


# --------------------------------------------------------------------------- valid files

MINIMAL = """
name = "minimal"

[ocean]
size = [10000.0, 8000.0]

[[vehicles]]
id = "auv1"
start = [100.0, 200.0]
speed = 1.5

[rendezvous]
point = [9000.0, 7000.0]
"""


def test_minimal_2d_scenario_takes_the_documented_defaults(tmp_path):
    s = load(tmp_path, MINIMAL)
    assert s.name == "minimal"
    assert s.seed == 0
    assert s.dims == 2
    assert s.source == str(tmp_path / "scenario.toml")
    assert s.terrain is None
    assert len(s.obstacles) == 0
    # ocean: 50 Lamb vortices on a 100 x 100 grid over the given extent
    assert s.ocean.size == (10000.0, 8000.0)
    assert s.ocean.grid == (100, 100)
    assert s.ocean.vortices is not None and s.ocean.vortices.vortices == 50
    assert s.ocean.vortices.peak_speed == (0.15, 0.45)
    assert s.ocean.uniform is None and s.ocean.file is None
    # vehicle
    (v,) = s.vehicles
    assert (v.id, v.kind, v.start, v.speed, v.drag_constant) == ("auv1", "auv", (100.0, 200.0),
                                                                  1.5, 1.0)
    # rendezvous
    assert s.rendezvous.scheme == "fixed"
    assert s.rendezvous.point == (9000.0, 7000.0)
    assert s.rendezvous.waiting_weight == 1.0
    # planner (Table 3.2 settings)
    p = s.planner
    assert p.algorithm == "qpso-polish" and p.algorithm_default   # one 2D vehicle, fixed point
    assert p.budget.population == 1000
    assert p.budget.iterations == 100
    assert p.budget.beta == (1.0, 0.5)
    assert p.budget.stop_tolerance is None
    assert p.path.control_points == 6
    assert p.path.samples == 1152
    assert p.path.order == 4
    assert p.path.decomposition == "ssd"
    assert p.path.per_shell == 1
    assert p.path.opening_angle == pytest.approx(math.pi / 3)


def test_empty_planner_table_gives_the_same_defaults_as_no_planner_table(tmp_path):
    a = load(tmp_path, MINIMAL).planner
    b = load(tmp_path, MINIMAL + "\n[planner]\n").planner
    assert a == b


def test_every_given_2d_value_is_read(tmp_path):
    d = base_2d()
    d["planner"].update(algorithm="qpso", decomposition="fs", order=3, points_per_shell=2,
                        opening_angle=0.5, beta=[0.9, 0.4], stop_tolerance=1e-3)
    d["rendezvous"]["waiting_weight"] = 2.5
    d["vehicles"][0]["drag_constant"] = 3.0
    d["obstacles"][0].update(velocity=[0.1, -0.2], sigma_growth=0.01)
    s = load(tmp_path, d)
    assert s.seed == 3
    assert [v.id for v in s.vehicles] == ["auv1", "asv1"]
    assert [v.kind for v in s.vehicles] == ["auv", "asv"]
    assert s.vehicles[0].drag_constant == 3.0
    assert s.vehicles[1].start == (2800.0, 200.0)
    assert s.rendezvous.waiting_weight == 2.5
    np.testing.assert_array_equal(s.obstacles.position, [[1500.0, 2500.0, 0.0]])
    np.testing.assert_array_equal(s.obstacles.velocity, [[0.1, -0.2, 0.0]])
    np.testing.assert_array_equal(s.obstacles.sigma, [100.0])
    np.testing.assert_array_equal(s.obstacles.sigma_growth, [0.01])
    p = s.planner
    assert (p.budget.population, p.budget.iterations) == (30, 10)
    assert (p.budget.beta, p.budget.stop_tolerance) == ((0.9, 0.4), 1e-3)
    assert (p.path.control_points, p.path.samples, p.path.order) == (6, 200, 3)
    assert (p.path.decomposition, p.path.per_shell, p.path.opening_angle) == ("fs", 2, 0.5)


def test_3d_scenario_parses(tmp_path):
    s = load(tmp_path, base_3d())
    assert s.dims == 3
    assert s.ocean.size == (3000.0, 3000.0, 300.0)
    assert s.ocean.grid == (20, 20, 4)
    assert s.vehicles[0].start == (200.0, 200.0, -50.0)
    assert s.vehicles[1].kind == "asv" and s.vehicles[1].start[2] == 0.0
    assert s.rendezvous.point == (2500.0, 2500.0, -20.0)
    np.testing.assert_array_equal(s.obstacles.position, [[1500.0, 1500.0, -100.0]])
    assert s.ocean.vortices.profile is not None  # layered in 3D


def test_3d_default_grid_has_five_layers(tmp_path):
    d = base_3d()
    del d["ocean"]["grid"]
    assert load(tmp_path, d).ocean.grid == (100, 100, 5)


@pytest.mark.parametrize("path", sorted((REPO / "scenarios").glob("*.toml")), ids=lambda p: p.name)
def test_shipped_scenarios_parse(path):
    s = load_scenario(path)
    assert s.dims in (2, 3)
    assert len(s.vehicles) >= 1
    assert all(len(v.start) == s.dims for v in s.vehicles)
    if s.rendezvous.scheme == "fixed":
        assert len(s.rendezvous.point) == s.dims
    else:
        assert s.rendezvous.point is None and len(s.vehicles) >= 2


@pytest.mark.parametrize("given,expected", [("asd", "ssd"), ("cs", "cc"), ("ssd", "ssd"),
                                            ("cc", "cc"), ("fs", "fs")])
def test_decomposition_aliases(tmp_path, given, expected):
    d = base_2d()
    d["planner"]["decomposition"] = given
    assert load(tmp_path, d).planner.path.decomposition == expected


@pytest.mark.parametrize("algorithm", ["qpso", "reference", "grid32", "grid8"])
def test_known_algorithms_parse(tmp_path, algorithm):
    d = base_2d()
    d["planner"]["algorithm"] = algorithm
    assert load(tmp_path, d).planner.algorithm == algorithm


def test_integer_values_are_accepted_where_numbers_are_expected(tmp_path):
    d = base_2d()
    d["vehicles"][0]["speed"] = 2
    d["ocean"]["size"] = [3000, 3000]
    s = load(tmp_path, d)
    assert s.vehicles[0].speed == 2.0 and isinstance(s.vehicles[0].speed, float)
    assert s.ocean.size == (3000.0, 3000.0)


def test_opening_angle_of_exactly_pi_is_allowed(tmp_path):
    d = base_2d()
    d["planner"]["opening_angle"] = math.pi
    assert load(tmp_path, d).planner.path.opening_angle == math.pi


# --------------------------------------------------------------------------- bad input

def _set(path: str, value):
    """A mutation that sets a dotted key path (list indices allowed: vehicles[1].colour)."""
    def apply(d: dict) -> None:
        node = d
        parts = path.split(".")
        for part in parts[:-1]:
            if "[" in part:
                name, idx = part[:-1].split("[")
                node = node[name][int(idx)]
            else:
                node = node.setdefault(part, {})
        node[parts[-1]] = value
    return apply


def _delete(path: str):
    def apply(d: dict) -> None:
        node = d
        parts = path.split(".")
        for part in parts[:-1]:
            node = node[part]
        del node[parts[-1]]
    return apply


def _both(*fs):
    def apply(d: dict) -> None:
        for f in fs:
            f(d)
    return apply


# (id, base, mutation, key path, the value as shown, a fragment of what was expected)
BAD_2D = [
    ("unknown-top-level", _set("colour", "red"), "colour", "'red'", "valid here: "),
    ("unknown-ocean-key", _set("ocean.bogus", 1), "ocean.bogus", "1", "valid here: "),
    ("unknown-key-2nd-vehicle", _set("vehicles[1].colour", "red"), "vehicles[1].colour", "'red'",
     "valid here: "),
    ("unknown-obstacle-key", _set("obstacles[0].radius", 5.0), "obstacles[0].radius", "5.0",
     "valid here: "),
    ("unknown-planner-key", _set("planner.particles", 10), "planner.particles", "10",
     "valid here: "),
    ("unknown-rendezvous-key", _set("rendezvous.time", 10), "rendezvous.time", "10",
     "valid here: "),
    ("unknown-table", _set("weather", {"wind": 3}), "weather", "{...}", "valid here: "),
    ("population-type", _set("planner.population", "many"), "planner.population", "'many'",
     "an integer"),
    ("population-float", _set("planner.population", 30.0), "planner.population", "30.0",
     "an integer"),
    ("population-one", _set("planner.population", 1), "planner.population", "1",
     "an integer >= 2"),
    ("iterations-zero", _set("planner.iterations", 0), "planner.iterations", "0",
     "an integer >= 1"),
    ("control-points-too-many", _set("planner.control_points", 65), "planner.control_points", "65",
     "[1, 64]"),
    ("samples-one", _set("planner.samples", 1), "planner.samples", "1", "an integer in [2,"),
    ("order-nine", _set("planner.order", 9), "planner.order", "9", "[2, 8]"),
    ("speed-zero", _set("vehicles[0].speed", 0.0), "vehicles[0].speed", "0.0", "a number > 0"),
    ("speed-negative", _set("vehicles[0].speed", -1.0), "vehicles[0].speed", "-1.0",
     "a number > 0"),
    ("speed-string", _set("vehicles[1].speed", "fast"), "vehicles[1].speed", "'fast'", "a number"),
    ("speed-bool", _set("vehicles[0].speed", True), "vehicles[0].speed", "True", "a number"),
    ("speed-nan", _set("vehicles[0].speed", float("nan")), "vehicles[0].speed", "nan",
     "a finite number"),
    ("speed-inf", _set("vehicles[0].speed", float("inf")), "vehicles[0].speed", "inf",
     "a finite number"),
    ("size-inf", _set("ocean.size", [float("inf"), 3000.0]), "ocean.size[0]", "inf",
     "a finite number"),
    ("start-nan", _set("vehicles[0].start", [200.0, float("nan")]), "vehicles[0].start[1]", "nan",
     "a finite number"),
    ("drag-zero", _set("vehicles[0].drag_constant", 0.0), "vehicles[0].drag_constant", "0.0",
     "a number > 0"),
    ("grid-with-a-one", _set("ocean.grid", [30, 1]), "ocean.grid[1]", "1", "an integer >= 2"),
    ("grid-floats", _set("ocean.grid", [30.0, 30.0]), "ocean.grid", "[30.0, 30.0]",
     "a list of 2 integers"),
    ("grid-length", _set("ocean.grid", [30, 30, 4]), "ocean.grid", "[30, 30, 4]",
     "a list of 2 integers"),
    ("size-negative", _set("ocean.size", [-3000.0, 3000.0]), "ocean.size[0]", "-3000.0",
     "a number > 0"),
    ("size-zero", _set("ocean.size", [3000.0, 0.0]), "ocean.size[1]", "0.0", "a number > 0"),
    ("size-missing", _delete("ocean.size"), "ocean.size", "(missing)", "extents in metres"),
    ("vortices-negative", _set("ocean.vortices", -1), "ocean.vortices", "-1", "an integer >= 0"),
    ("peak-speed-reversed", _set("ocean.peak_speed", [0.6, 0.2]), "ocean.peak_speed",
     "[0.6, 0.2]", "min <= max"),
    ("uniform-length", _set("ocean.uniform", [0.5, 0.0, 0.0]), "ocean.uniform", "[0.5, 0.0, 0.0]",
     "a list of 2 numbers"),
    ("sigma-zero", _set("obstacles[0].sigma", 0.0), "obstacles[0].sigma", "0.0", "a number > 0"),
    ("sigma-missing", lambda d: d["obstacles"][0].pop("sigma"), "obstacles[0].sigma", "(missing)",
     "required"),
    ("sigma-growth-negative", _set("obstacles[0].sigma_growth", -0.1), "obstacles[0].sigma_growth",
     "-0.1", "a number >= 0"),
    ("obstacle-velocity-length", _set("obstacles[0].velocity", [0.0]), "obstacles[0].velocity",
     "[0.0]", "a list of 2 numbers"),
    ("points-per-shell-not-dividing", _set("planner.points_per_shell", 4),
     "planner.points_per_shell", "4", "a divisor of control_points (6)"),
    ("opening-angle-above-pi", _set("planner.opening_angle", 3.5), "planner.opening_angle", "3.5",
     "a number in (0.0, 3.14159"),
    ("opening-angle-zero", _set("planner.opening_angle", 0.0), "planner.opening_angle", "0.0",
     "a number in (0.0, 3.14159"),
    ("beta-zero", _set("planner.beta", [1.0, 0.0]), "planner.beta[1]", "0.0", "a number > 0"),
    ("hurst-one", _set("terrain", {"kind": "fbm", "hurst": 1.0}), "terrain.hurst", "1.0",
     "a number in (0, 1)"),
    ("hurst-zero", _set("terrain", {"hurst": 0.0}), "terrain.hurst", "0.0", "a number > 0"),
    ("land-fraction-one", _set("terrain", {"land_fraction": 1.0}), "terrain.land_fraction", "1.0",
     "[0, 1)"),
    ("terrain-kind", _set("terrain", {"kind": "rocky"}), "terrain.kind", "'rocky'",
     "one of 'fbm', 'flat'"),
    ("flat-terrain-needs-depth", _set("terrain", {"kind": "flat"}), "terrain.depth", "(missing)",
     "required"),
    ("start-three-numbers", _set("vehicles[0].start", [200.0, 200.0, 0.0]), "vehicles[0].start",
     "[200.0, 200.0, 0.0]", "a list of 2 numbers"),
    ("start-not-a-list", _set("vehicles[0].start", 200.0), "vehicles[0].start", "200.0",
     "a list of 2 numbers"),
    ("point-one-number", _set("rendezvous.point", [1500.0]), "rendezvous.point", "[1500.0]",
     "a list of 2 numbers"),
    ("duplicate-ids", _set("vehicles[1].id", "auv1"), "vehicles[1].id", "'auv1'", "a unique id"),
    ("service-id", _set("vehicles[1].id", "sim"), "vehicles[1].id", "'sim'",
     "an id that is not a service's"),
    ("coordinator-id", _set("vehicles[0].id", "coordinator-2"), "vehicles[0].id",
     "'coordinator-2'", "an id that is not a service's"),
    ("bad-id", _set("vehicles[0].id", "auv 1"), "vehicles[0].id", "'auv 1'", "letters, digits"),
    ("id-too-long", _set("vehicles[0].id", "a" * 33), "vehicles[0].id", "'" + "a" * 33 + "'",
     "1-32"),
    ("id-missing", lambda d: d["vehicles"][0].pop("id"), "vehicles[0].id", "(missing)", "required"),
    ("kind-unknown", _set("vehicles[0].kind", "glider"), "vehicles[0].kind", "'glider'",
     "one of 'auv', 'asv'"),
    ("no-vehicles", _delete("vehicles"), "vehicles", "[]", "at least one [[vehicles]] entry"),
    ("empty-vehicles", _set("vehicles", []), "vehicles", "[]", "at least one [[vehicles]] entry"),
    ("vehicles-not-array", _set("vehicles", {"id": "a"}), "vehicles", "{'id': 'a'}",
     "an array of tables"),
    ("missing-rendezvous", _delete("rendezvous"), "rendezvous", "(missing)", "required"),
    ("missing-ocean", _delete("ocean"), "ocean", "(missing)", "required"),
    ("ocean-not-a-table", _set("ocean", 5), "ocean", "5", "a table"),
    ("missing-name", _delete("name"), "name", "(missing)", "required"),
    ("name-not-a-string", _set("name", 5), "name", "5", "a string"),
    ("missing-fixed-point", _delete("rendezvous.point"), "rendezvous.point", "(missing)",
     "required"),
    ("scheme-unknown", _set("rendezvous.scheme", "nearest"), "rendezvous.scheme", "'nearest'",
     "one of 'fixed', 'centroid', 'mass-centre', 'optimized-full-scale', 'optimized-mass-centre'"),
    ("scheme-centroid-with-point", _set("rendezvous.scheme", "centroid"), "rendezvous.point",
     "[1500.0, 1500.0]", "no point: the centroid scheme chooses it"),
    ("scheme-mass-centre-with-point", _set("rendezvous.scheme", "mass-centre"),
     "rendezvous.point", "[1500.0, 1500.0]", "no point: the mass-centre scheme chooses it"),
    ("waiting-weight-negative", _set("rendezvous.waiting_weight", -1.0),
     "rendezvous.waiting_weight", "-1.0", "a number >= 0"),
    ("dims-four", _set("dims", 4), "dims", "4", "an integer in [2, 3]"),
    ("dims-one", _set("dims", 1), "dims", "1", "an integer in [2, 3]"),
    ("dims-string", _set("dims", "2"), "dims", "'2'", "an integer"),
    ("seed-negative", _set("seed", -1), "seed", "-1", "an integer >= 0"),
    ("seed-float", _set("seed", 1.5), "seed", "1.5", "an integer"),
    ("seed-bool", _set("seed", True), "seed", "True", "an integer"),
    ("algorithm-unknown", _set("planner.algorithm", "simplex"), "planner.algorithm", "'simplex'",
     "one of 'qpso'"),
    ("decomposition-unknown", _set("planner.decomposition", "grid"), "planner.decomposition",
     "'grid'", "one of 'fs', 'cc', 'ssd'"),
    ("origin-latitude", _set("origin", [95.0, 10.0]), "origin[0]", "95.0", "latitude"),
    ("stop-tolerance-zero", _set("planner.stop_tolerance", 0.0), "planner.stop_tolerance", "0.0",
     "a number > 0"),
]

BAD_3D = [
    ("asv-below-surface", _set("vehicles[1].start", [2800.0, 200.0, -5.0]), "vehicles[1].start[2]",
     "-5.0", "0.0 (an ASV stays at the surface)"),
    ("asv-above-surface", _set("vehicles[1].start", [2800.0, 200.0, 5.0]), "vehicles[1].start[2]",
     "5.0", "0.0 (an ASV stays at the surface)"),
    ("auv-above-surface", _set("vehicles[0].start", [200.0, 200.0, 10.0]), "vehicles[0].start[2]",
     "10.0", "z <= 0"),
    ("point-above-surface", _set("rendezvous.point", [2500.0, 2500.0, 1.0]), "rendezvous.point[2]",
     "1.0", "z <= 0"),
    ("start-two-numbers", _set("vehicles[0].start", [200.0, 200.0]), "vehicles[0].start",
     "[200.0, 200.0]", "a list of 3 numbers"),
    ("size-two-numbers", _set("ocean.size", [3000.0, 3000.0]), "ocean.size", "[3000.0, 3000.0]",
     "a list of 3 numbers"),
    ("grid-two-numbers", _set("ocean.grid", [20, 20]), "ocean.grid", "[20, 20]",
     "a list of 3 integers"),
    ("obstacle-2d-position", _set("obstacles[0].position", [1.0, 2.0]), "obstacles[0].position",
     "[1.0, 2.0]", "a list of 3 numbers"),
    ("decay-depth-zero", _set("ocean.decay_depth", 0.0), "ocean.decay_depth", "0.0",
     "a number > 0"),
]

CASES = [pytest.param(base_2d, *c[1:], id=c[0]) for c in BAD_2D] + [
    pytest.param(base_3d, *c[1:], id="3d-" + c[0]) for c in BAD_3D]


@pytest.mark.parametrize("base,mutate,key,shown,expected", CASES)
def test_bad_input_names_key_value_and_expectation(tmp_path, base, mutate, key, shown, expected):
    d = copy.deepcopy(base())
    mutate(d)
    path = write(tmp_path, d)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    err = info.value
    assert isinstance(err, FleetInputError)
    assert err.key == key
    assert err.source == str(path)
    text = str(err)
    if isinstance(err, UnknownKeyError):
        assert text.startswith(f"{path}: unknown key {key!r} = {shown} ("), text
    else:
        assert text.startswith(f"{path}: {key} = {shown}: expected "), text
    assert expected in text, text
    assert "\n" not in text


def test_case_table_is_consistent():
    """Every bad case above must start from a valid base (else the case tests nothing)."""
    for base in (base_2d, base_3d):
        s = parse_scenario(tomllib.loads(dump_toml(base())), "ok.toml")
        assert s.name in ("tiny", "tiny3d")


def test_unknown_key_error_lists_the_valid_keys(tmp_path):
    d = base_2d()
    d["planner"]["swarm_size"] = 30      # nothing like a valid key: the list of them
    with pytest.raises(ScenarioError) as info:
        load(tmp_path, d)
    text = str(info.value)
    for valid in ("population", "iterations", "control_points", "samples", "decomposition"):
        assert valid in text.split("valid here:")[1]


@pytest.mark.parametrize("table,bogus,optional_valid_key", [
    ("planner", "swarm_size", "stop_tolerance"),
    ("", "colour", "origin"),
    ("ocean", "eddies", "core_radius"),
])
def test_unknown_key_error_lists_optional_keys_as_valid(tmp_path, table, bogus,
                                                        optional_valid_key):
    """The 'valid here' list must include every accepted key, not only those present.

    BUG: _Table.has() does not mark a key as known, so keys probed with has() before being
    read (origin, core_radius, stop_tolerance, ...) are missing from the list when absent.
    """
    d = base_2d()
    (d[table] if table else d)[bogus] = 1
    with pytest.raises(ScenarioError) as info:
        load(tmp_path, d)
    valid = str(info.value).split("valid here:")[1]
    assert optional_valid_key in valid


def test_vehicle_id_with_trailing_newline_is_rejected(tmp_path):
    """An id must be 1-32 of [A-Za-z0-9_-]; a newline is not one of them.

    BUG: fleet/scenario.py uses _ID.match with a pattern ending in '$', which also matches
    just before a trailing newline, so id = "auv1\\n" is accepted.
    """
    d = base_2d()
    d["vehicles"][0]["id"] = "auv1\n"
    with pytest.raises(ScenarioError) as info:
        load(tmp_path, d)
    assert info.value.key == "vehicles[0].id"


KNOWN = {
    "": {"name", "seed", "dims", "description", "origin", "ocean", "obstacles", "terrain",
         "vehicles", "rendezvous", "planner"},
    "ocean": {"size", "grid", "file", "uniform", "vortices", "peak_speed", "core_radius",
              "centre_drift", "strength_drift", "radius_drift", "time_step", "horizon",
              "decay_depth", "layer_shift", "vertical_scale"},
    "planner": {"algorithm", "decomposition", "population", "iterations", "control_points",
                "samples", "order", "points_per_shell", "opening_angle", "beta",
                "stop_tolerance"},
    "rendezvous": {"scheme", "point", "waiting_weight"},
    "vehicles[0]": {"id", "kind", "start", "speed", "drag_constant"},
    "obstacles[0]": {"position", "velocity", "sigma", "sigma_growth"},
}


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(table=st.sampled_from(sorted(KNOWN)),
       name=st.from_regex(r"[a-z][a-z0-9_]{0,15}", fullmatch=True))
def test_any_unknown_key_is_an_error_naming_its_path(table, name):
    if name in KNOWN[table]:
        return
    d = base_2d()
    if table == "":
        d[name] = 1
    elif table.endswith("[0]"):
        d[table[:-3]][0][name] = 1
    else:
        d[table][name] = 1
    with pytest.raises(ScenarioError) as info:
        parse_scenario(tomllib.loads(dump_toml(d)), "h.toml")
    expected_key = f"{table}.{name}" if table else name
    assert info.value.key == expected_key
    assert str(info.value).startswith(f"h.toml: unknown key {expected_key!r} = 1 (")


@settings(max_examples=40, deadline=None)
@given(population=st.integers(-5, 50))
def test_population_is_valid_exactly_when_at_least_two(population):
    d = base_2d()
    d["planner"]["population"] = population
    data = tomllib.loads(dump_toml(d))
    if population >= 2:
        assert parse_scenario(data).planner.budget.population == population
    else:
        with pytest.raises(ScenarioError) as info:
            parse_scenario(data)
        assert info.value.key == "planner.population"


def test_invalid_toml_syntax_is_an_input_error_naming_the_file(tmp_path):
    path = write(tmp_path, 'name = "x"\n[ocean\nsize = [1.0, 2.0]\n', name="broken-syntax.toml")
    with pytest.raises(FleetInputError) as info:
        load_scenario(path)
    assert not isinstance(info.value, ScenarioError)
    assert "broken-syntax.toml" in str(info.value)
    assert "not valid TOML" in str(info.value)


def test_missing_scenario_file_is_an_input_error_naming_the_file(tmp_path):
    with pytest.raises(FleetInputError) as info:
        load_scenario(tmp_path / "no-such-scenario.toml")
    assert "no-such-scenario.toml" in str(info.value)


# --------------------------------------------------------------------------- the world

def _uv(scenario):
    c = build_world(scenario).currents
    return c.u, c.v


def test_build_world_is_deterministic_for_a_seed(tmp_path):
    a = load(tmp_path, base_2d())
    b = load(tmp_path, base_2d())
    ua, va = _uv(a)
    ub, vb = _uv(b)
    np.testing.assert_array_equal(ua, ub)
    np.testing.assert_array_equal(va, vb)
    assert np.abs(ua).max() > 0.01  # three vortices make a real field


def test_build_world_differs_for_another_seed(tmp_path):
    d = base_2d()
    u1, v1 = _uv(load(tmp_path, d))
    d["seed"] = 4
    u2, v2 = _uv(load(tmp_path, d))
    assert u1.shape == u2.shape
    assert np.abs(u1 - u2).max() > 1e-3
    assert np.abs(v1 - v2).max() > 1e-3


def test_currents_do_not_depend_on_other_sections(tmp_path):
    """Each random draw has its own stream: adding terrain or vehicles leaves the ocean alone."""
    d = base_2d()
    u1, v1 = _uv(load(tmp_path, d))
    d["terrain"] = {"kind": "fbm", "land_fraction": 0.0}
    d["vehicles"].append({"id": "auv2", "start": [100.0, 100.0], "speed": 1.0})
    d["planner"]["population"] = 40
    u2, v2 = _uv(load(tmp_path, d))
    np.testing.assert_array_equal(u1, u2)
    np.testing.assert_array_equal(v1, v2)


def test_terrain_is_deterministic_for_a_seed(tmp_path):
    d = base_2d()
    d["terrain"] = {"kind": "fbm", "land_fraction": 0.2}
    e1 = build_world(load(tmp_path, d)).terrain.elevation
    e2 = build_world(load(tmp_path, d)).terrain.elevation
    np.testing.assert_array_equal(e1, e2)
    d["seed"] = 9
    e3 = build_world(load(tmp_path, d)).terrain.elevation
    assert np.abs(e1 - e3).max() > 0.0


def test_world_grid_and_area_match_the_scenario(tmp_path):
    d = base_2d()
    d["ocean"]["grid"] = [30, 20]
    d["ocean"]["size"] = [3000.0, 2000.0]
    w = build_world(load(tmp_path, d))
    c = w.currents
    assert c.x.shape == (30,) and c.y.shape == (20,)
    assert (c.x[0], c.x[-1], c.y[0], c.y[-1]) == (0.0, 3000.0, 0.0, 2000.0)
    assert c.u.shape == (1, 1, 20, 30)
    np.testing.assert_array_equal(w.lower, [0.0, 0.0])
    np.testing.assert_array_equal(w.upper, [3000.0, 2000.0])
    assert len(w.obstacles) == 1


def test_uniform_ocean(tmp_path):
    d = base_2d()
    d["ocean"] = {"size": [3000.0, 2000.0], "grid": [31, 21], "uniform": [0.5, 0.0]}
    s = load(tmp_path, d)
    assert s.ocean.uniform == (0.5, 0.0)
    c = build_world(s).currents
    assert c.u.shape == (1, 1, 21, 31)
    np.testing.assert_array_equal(c.u, 0.5)
    np.testing.assert_array_equal(c.v, 0.0)
    np.testing.assert_array_equal(c.w, 0.0)
    got = c.sample(np.array([[123.0, 456.0], [2999.0, 1.0]]))
    np.testing.assert_allclose(got, [[0.5, 0.0, 0.0], [0.5, 0.0, 0.0]])


def test_uniform_ocean_3d(tmp_path):
    d = base_3d()
    d["ocean"] = {"size": [3000.0, 3000.0, 300.0], "grid": [10, 10, 3], "uniform": [0.1, 0.2, 0.0]}
    c = build_world(load(tmp_path, d)).currents
    assert c.dims == 3
    assert (c.z[0], c.z[-1]) == (-300.0, 0.0)
    np.testing.assert_array_equal(c.u, 0.1)
    np.testing.assert_array_equal(c.v, 0.2)


def test_3d_world_is_layered(tmp_path):
    c = build_world(load(tmp_path, base_3d())).currents
    assert c.dims == 3
    assert c.u.shape == (1, 4, 20, 20)
    np.testing.assert_allclose(c.z, np.linspace(-300.0, 0.0, 4))


def test_missing_ocean_file_names_ocean_file(tmp_path):
    d = base_2d()
    d["ocean"] = {"file": "nope.nc"}
    s = load(tmp_path, d)  # the file is looked for when the world is built
    assert s.ocean.file == tmp_path / "nope.nc"  # relative to the scenario file
    with pytest.raises(ScenarioError) as info:
        build_world(s)
    assert info.value.key == "ocean.file"
    assert "nope.nc" in str(info.value)
    assert "ocean.file" in str(info.value)


def test_ocean_file_with_other_ocean_keys_is_an_error(tmp_path):
    d = base_2d()
    d["ocean"] = {"file": "nope.nc", "vortices": 3}
    with pytest.raises(ScenarioError) as info:
        load(tmp_path, d)
    assert info.value.key == "ocean.vortices"


def test_unreadable_ocean_file_is_an_input_error(tmp_path):
    (tmp_path / "garbage.nc").write_text("this is not NetCDF\n")
    d = base_2d()
    d["ocean"] = {"file": "garbage.nc"}
    with pytest.raises(FleetInputError) as info:
        build_currents(load(tmp_path, d))
    assert "garbage.nc" in str(info.value)
