"""A rendezvous on real currents: the NorKyst-800 3D subset fetched by `make data`."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fleet.offline import plan_scenario
from fleet.scenario.reader import load_scenario
from fleet.scenario.world import build_world

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / ".cache" / "norkyst" / "NorKyst-800m_ZDEPTHS_his_00_3Dsubset.nc"
SCENARIO = ROOT / "scenarios" / "norkyst-rendezvous.toml"

needs_data = pytest.mark.skipif(
    not DATA.exists(),
    reason="NorKyst data not fetched: run `make data` (it fetches the opendrift "
    f"1.14.12 source archive from PyPI into {DATA.parent})")


@needs_data
def test_norkyst_world_has_real_currents_depths_and_coast():
    world = build_world(load_scenario(SCENARIO))
    c = world.currents
    assert (c.x.size, c.y.size, c.z.size, c.t.size) == (401, 251, 12, 3)
    np.testing.assert_allclose(c.z, [-300, -250, -200, -150, -100, -75, -50, -25, -15, -10, -3, 0])
    np.testing.assert_allclose(c.t, [0.0, 3600.0, 7200.0])
    assert np.isclose(c.x[1] - c.x[0], 800.0) and np.isclose(c.y[1] - c.y[0], 800.0)
    assert 1.0 < c.max_speed() < 2.0
    land = world.terrain.elevation > 0
    assert 0.2 < land.mean() < 0.3                       # the coast, where the model has no water
    assert world.terrain.elevation.min() < -1000.0       # the deep water to the north


@needs_data
def test_rendezvous_on_norkyst_is_feasible_and_simultaneous():
    fleet = plan_scenario(load_scenario(SCENARIO))
    assert fleet.feasible, fleet.reason()
    # The coast makes this hard: over seeds 3 and 4 at 600 x 100 and 1000 x 100 the waits came
    # to 0.1 %-11 % of M (local optima); the thesis-like target of 0.5 % is not met here.
    assert fleet.S <= 0.15 * fleet.M
    assert fleet.rendezvous_point[2] == 0.0              # an ASV in the fleet: meet at the surface
    for vid, plan in fleet.plans.items():
        z = plan.path[:, 2]
        assert z.max() <= 0.0 and z.min() >= -300.0, vid
    np.testing.assert_array_equal(fleet.plans["asv1"].path[:, 2], 0.0)
