"""Shared fixtures: small seeded worlds for fast tests."""

from __future__ import annotations

import numpy as np
import pytest

from sim_ocean.model.grid import uniform_grid
from sim_ocean.model.ocean import VortexOcean, vortex_ocean
from sim_ocean.model.world import World


@pytest.fixture
def calm_world() -> World:
    return World(uniform_grid((20000.0, 20000.0), (0.0, 0.0)))


@pytest.fixture
def eddy_world() -> World:
    grid = vortex_ocean(VortexOcean((30000.0, 30000.0), (31, 31), 12), np.random.default_rng(5))
    return World(grid)
