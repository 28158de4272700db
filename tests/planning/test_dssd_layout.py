"""The DSSD particle layout of Figure 5.3: named column blocks and the bounds they cover."""

from __future__ import annotations

import numpy as np

from coordinator.planning.path import PathSettings
from coordinator.planning.rendezvous import (FleetVehicle, RendezvousProblem, RendezvousTerms,
                                             encode)
from sim_ocean.model.grid import uniform_grid
from sim_ocean.model.world import World

WORLD_2D = World(uniform_grid((1000.0, 1000.0), (0.0, 0.0)))
VEHICLES = (FleetVehicle("a", np.array([10.0, 10.0]), 3.0, departure_window=(0.0, 60.0)),
            FleetVehicle("b", np.array([900.0, 100.0]), 2.0, speed_window=(0.8, 1.0)),
            FleetVehicle("c", np.array([500.0, 900.0]), 2.5))


def test_blocks_follow_figure_5_3_controls_then_point_then_speeds_then_departures():
    # 3 vehicles x 6 control points x (s / l, theta) = 36 columns, then (rho, theta) of 5-8,
    # 3 speed fractions and 3 departures: 44 in all.
    enc = encode(RendezvousProblem(world=WORLD_2D, vehicles=VEHICLES), PathSettings(6, 64))
    assert enc.control_size == 12
    assert [enc.control_block(i) for i in range(3)] == [slice(0, 12), slice(12, 24),
                                                        slice(24, 36)]
    assert enc.controls_block == slice(0, 36)
    assert enc.point_block == slice(36, 38)
    assert enc.speed_block == slice(38, 41)
    assert enc.departure_block == slice(41, 44)
    assert [enc.speed_column(i) for i in range(3)] == [38, 39, 40]
    assert [enc.departure_column(i) for i in range(3)] == [41, 42, 43]
    assert enc.lower.size == enc.upper.size == 44
    # Each block holds its own bounds.
    np.testing.assert_array_equal(enc.lower[enc.control_block(1)], enc.shell_lower.reshape(-1))
    np.testing.assert_array_equal(enc.upper[enc.point_block], [enc.radius, 2 * np.pi])
    np.testing.assert_array_equal(enc.lower[enc.speed_block], [0.9, 0.8, 0.9])
    np.testing.assert_array_equal(enc.upper[enc.departure_block], [60.0, 0.0, 0.0])


def test_a_fixed_point_has_an_empty_point_block_and_the_readers_use_the_blocks():
    problem = RendezvousProblem(world=WORLD_2D, vehicles=VEHICLES[:2],
                                terms=RendezvousTerms(scheme="fixed", point=(500.0, 500.0)))
    enc = encode(problem, PathSettings(4, 64))
    assert enc.point_block == slice(16, 16)
    assert enc.speed_block == slice(16, 18) and enc.departure_block == slice(18, 20)
    particles = np.arange(40.0).reshape(2, 20)
    np.testing.assert_array_equal(enc.speed_fractions(particles), [[16, 17], [36, 37]])
    np.testing.assert_array_equal(enc.departures(particles), [[18, 19], [38, 39]])
    np.testing.assert_array_equal(enc.points(particles), [[500.0, 500.0], [500.0, 500.0]])
