"""The simulated sea moves a moving rendezvous target by (2-14), seeded."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim_ocean.model.grid import uniform_grid
from sim_ocean.model.obstacles import Obstacles
from sim_ocean.model.sea import Hull, advance, initial_sea
from sim_ocean.model.target import MovingTarget
from sim_ocean.model.world import World

HULLS = {"auv1": Hull("auv1", "auv", 1.5)}


def _sail(ship: MovingTarget, seed: int, ticks: int = 300) -> MovingTarget:
    world = World(uniform_grid((8000.0, 8000.0), (0.0, 0.0), (5, 5)), Obstacles.none())
    sea = initial_sea(world, {"auv1": np.array([1000.0, 1500.0])}, ship)
    rng = np.random.default_rng(seed)
    for _ in range(ticks):
        sea = advance(sea, HULLS, {}, 10.0, 0.0, rng)
    assert sea.t == 10.0 * ticks and sea.target.t0 == sea.t
    return sea.target


def test_without_disturbances_the_sea_moves_the_target_along_its_predicted_course():
    ship = MovingTarget((7000.0, 6500.0), 1.0, -2.4)
    end = _sail(ship, 3)
    np.testing.assert_allclose(end.position, ship.predict(3000.0), atol=1e-6)
    np.testing.assert_allclose(end.position,
                               [7000.0 + 3000.0 * np.cos(-2.4), 6500.0 + 3000.0 * np.sin(-2.4)])


def test_with_disturbances_the_target_wanders_off_its_prediction_the_same_way_for_a_seed():
    ship = MovingTarget((7000.0, 6500.0), 1.0, -2.4, speed_noise=0.002, heading_noise=0.0005)
    a, b = _sail(ship, 11), _sail(ship, 11)
    assert a.position == b.position and a.heading == b.heading
    off = float(np.linalg.norm(np.array(a.position) - ship.predict(3000.0)))
    # The speed walk, 0.002 m/s per sqrt(s), spreads the position by about
    # 0.002 * 3000^1.5 / sqrt(3) = 190 m (1 sigma) after 3000 s.
    assert 1.0 < off < 1000.0
    assert a.position != _sail(ship, 12).position


@pytest.mark.parametrize("turn_rate", [0.0, 0.004])
def test_the_predicted_velocity_is_the_derivative_of_the_predicted_position(turn_rate):
    ship = MovingTarget((100.0, -50.0), 1.5, 0.7, turn_rate, t0=20.0)
    for t in (20.0, 400.0, 1500.0):
        h = 1e-3
        numeric = (ship.predict(t + h) - ship.predict(t - h)) / (2 * h)
        np.testing.assert_allclose(ship.velocity(t), numeric, atol=1e-6)
        assert np.linalg.norm(ship.velocity(t)) == pytest.approx(1.5)
    turned = ship.velocity(20.0 + 1000.0)
    heading = 0.7 + 1000.0 * turn_rate
    np.testing.assert_allclose(turned, 1.5 * np.array([math.cos(heading), math.sin(heading)]))
