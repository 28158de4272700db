"""The key-by-key reader of scenario tables, and enum-valued keys that read and serialise as
their strings."""

from __future__ import annotations

import json

import pytest

from agents.lost_link import LostLinkPolicy
from coordinator.planning.planners import Algorithm
from fleet.errors import ScenarioError
from fleet.scenario.reader import parse_scenario
from fleet.scenario.table import Table
from protocols.vehicles import VehicleKind

MINIMAL = {"name": "t", "ocean": {"size": [1000.0, 1000.0], "uniform": [0.1, 0.0]},
           "vehicles": [{"id": "a", "start": [100.0, 100.0], "speed": 2.0}],
           "rendezvous": {"point": [900.0, 900.0]}}


def test_choice_gives_the_member_and_names_the_values_on_error():
    t = Table("x.toml", "vehicles[0]", {"kind": "asv"})
    assert t.choice("kind", VehicleKind, "auv") is VehicleKind.ASV
    assert t.choice("missing", VehicleKind, "auv") is VehicleKind.AUV
    bad = Table("x.toml", "run", {"lost_link": "drift"})
    with pytest.raises(ScenarioError) as info:
        bad.choice("lost_link", LostLinkPolicy)
    assert str(info.value) == ("x.toml: run.lost_link = 'drift': expected one of 'continue', "
                               "'hold', 'surface'")


def test_flag_and_optional_number():
    t = Table("x.toml", "run", {"lockstep": False, "time_limit": 3600, "warp": "fast"})
    assert t.flag("lockstep", True) is False and t.flag("other", True) is True
    assert t.optional_number("time_limit", lo=0.0, lo_open=True) == 3600.0
    assert t.optional_number("absent", lo=0.0) is None
    with pytest.raises(ScenarioError, match=r"run\.warp = 'fast': expected true or false"):
        t.flag("warp", False)
    with pytest.raises(ScenarioError, match=r"run\.time_limit = 3600\.0: expected a number > 4000"):
        t.optional_number("time_limit", lo=4000.0, lo_open=True)


def test_enum_keys_compare_and_serialise_as_their_strings():
    s = parse_scenario(MINIMAL, "x.toml")
    assert s.planner.algorithm is Algorithm.QPSO_POLISH and s.vehicles[0].kind is VehicleKind.AUV
    fields = {"algorithm": s.planner.algorithm, "decomposition": s.planner.path.decomposition,
              "scheme": s.rendezvous.scheme, "kind": s.vehicles[0].kind,
              "motion": s.vehicles[0].motion, "forecast": s.run.forecast,
              "lost_link": s.run.lost_link}
    assert json.dumps(fields) == ('{"algorithm": "qpso-polish", "decomposition": "ssd", '
                                  '"scheme": "fixed", "kind": "auv", "motion": "kinematic", '
                                  '"forecast": "truth", "lost_link": "continue"}')
    assert fields == {"algorithm": "qpso-polish", "decomposition": "ssd", "scheme": "fixed",
                      "kind": "auv", "motion": "kinematic", "forecast": "truth",
                      "lost_link": "continue"}
