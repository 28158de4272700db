"""Each vehicle's own slot about the rendezvous point (issue 15, part 3): geometry, the
assignment that minimises the fleet's estimated travel time, and M and S measured to slots."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from coordinator.planning.path import PathSettings
from coordinator.planning.qpso import QPSOSettings
from coordinator.planning.rendezvous import (FleetVehicle, RendezvousProblem, RendezvousTerms,
                                             encode, fleet_cost, plan_rendezvous)
from coordinator.planning.slots import (SLOT_SPACING, assign_slots, fleet_time, layout,
                                        min_spacing, ring_radius)
from sim_ocean.model.grid import uniform_grid
from sim_ocean.model.world import World


def _pairwise(points: np.ndarray) -> np.ndarray:
    d = np.linalg.norm(points[:, None] - points[None], axis=2)
    return d[np.triu_indices(len(points), 1)]


@pytest.mark.parametrize("n", [2, 3, 4, 7, 50])
@pytest.mark.parametrize("with_asv", [True, False])
@pytest.mark.parametrize("dims", [2, 3])
def test_slots_are_apart_and_the_asv_is_at_the_centre(n, with_asv, dims):
    rng = np.random.default_rng(n + 10 * dims + 100 * with_asv)
    point = np.array([20000.0, 15000.0, 0.0][:dims])
    starts = point + rng.uniform(-15000, 15000, (n, dims))
    if dims == 3:
        starts[:, 2] = -rng.uniform(10, 200, n)
    kinds = ["auv"] * n
    if with_asv:
        kinds[n // 2] = "asv"
    separation = 50.0
    offsets = assign_slots(point, starts, rng.uniform(1.0, 3.0, n), kinds, separation)
    assert offsets.shape == (n, dims)
    gaps = _pairwise(point + offsets)
    assert gaps.min() >= separation                              # at least the separation
    assert gaps.min() == pytest.approx(SLOT_SPACING * separation, rel=1e-9)   # 75 m apart
    if with_asv:
        np.testing.assert_allclose(offsets[n // 2], 0.0, atol=1e-12)         # ASV on the point
        ring = np.delete(offsets, n // 2, axis=0)
        assert np.linalg.norm(ring, axis=1).min() >= SLOT_SPACING * separation - 1e-9
    else:
        assert np.linalg.norm(offsets, axis=1).min() > 0          # the centre stays free
    if dims == 3:
        np.testing.assert_allclose(offsets[:, 2], 0.0)           # a horizontal ring


@pytest.mark.parametrize("n", [1, 2, 3, 7])
@pytest.mark.parametrize("with_asv", [True, False])
def test_a_moving_target_takes_the_centre_and_every_vehicle_rings_it(n, with_asv):
    rng = np.random.default_rng(7 * n + with_asv)
    point = np.array([5000.0, 4000.0])
    starts = point + rng.uniform(-4000, 4000, (n, 2))
    kinds = ["auv"] * n
    if with_asv:
        kinds[0] = "asv"
    speeds = rng.uniform(1.0, 3.0, n)
    separation = 50.0
    gap = SLOT_SPACING * separation
    offsets = assign_slots(point, starts, speeds, kinds, separation, target_at_centre=True)
    # the ship is on the point: every slot, an ASV's too, is at least 75 m from it ...
    assert np.linalg.norm(offsets, axis=1).min() >= gap - 1e-9
    if n > 1:                                                    # ... and from each other
        assert _pairwise(point + offsets).min() >= gap - 1e-9
    # two AUVs about an empty centre share a 37.5 m ring; about the ship, a 75 m one
    if n == 2 and not with_asv:
        free = assign_slots(point, starts, speeds, kinds, separation)
        np.testing.assert_allclose(np.linalg.norm(free, axis=1), [gap / 2, gap / 2])
        np.testing.assert_allclose(np.linalg.norm(offsets, axis=1), [gap, gap])
    # held slots stay as they are, the centre still the ship's
    held = {0: offsets[0]}
    again = assign_slots(point, starts, speeds, kinds, separation, held, target_at_centre=True)
    np.testing.assert_allclose(again[0], offsets[0])
    assert np.linalg.norm(again, axis=1).min() >= gap - 1e-9


def test_ring_radius_and_layout():
    assert ring_radius(1, 75.0, False) == 0.0                    # a lone vehicle: the point
    assert ring_radius(1, 75.0, True) == 75.0
    assert ring_radius(2, 75.0, False) == pytest.approx(37.5)    # opposite, 75 m apart
    assert ring_radius(2, 75.0, True) == 75.0                    # kept 75 m from the ASV too
    assert ring_radius(6, 75.0, False) == pytest.approx(75.0)    # hexagon: side = radius
    assert ring_radius(50, 75.0, False) == pytest.approx(75.0 / (2 * math.sin(math.pi / 50)))
    offsets, centre = layout(["asv", "auv", "auv", "auv"], 50.0, 2, rotation=0.3)
    assert centre
    np.testing.assert_allclose(offsets[0], 0.0)
    np.testing.assert_allclose(np.arctan2(offsets[1:, 1], offsets[1:, 0]),
                               [0.3, 0.3 + 2 * np.pi / 3, 0.3 - 2 * np.pi / 3])
    zero = assign_slots(np.zeros(2), np.array([[100.0, 0.0], [0.0, 100.0]]), np.ones(2),
                        ["auv", "auv"], 0.0)
    np.testing.assert_array_equal(zero, 0.0)                    # no separation: the point


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_assignment_is_optimal_on_a_small_case(seed):
    # An ASV and three AUVs at random ranges and speeds: the chosen slots are at least as
    # cheap as every assignment over a 0.1-degree sweep of ring rotations (brute force).
    rng = np.random.default_rng(seed)
    point = np.array([5000.0, 5000.0])
    starts = rng.uniform(0.0, 10000.0, (4, 2))
    speeds = rng.uniform(1.0, 3.0, 4)
    kinds = ["asv", "auv", "auv", "auv"]
    chosen = fleet_time(starts, speeds, point + assign_slots(point, starts, speeds, kinds, 50.0))
    best = math.inf
    for rotation in np.linspace(0.0, 2 * np.pi, 3601):
        slots, _ = layout(kinds, 50.0, 2, rotation)
        for perm in itertools.permutations(range(1, 4)):
            order = [0, *perm]                     # the ASV on the centre
            best = min(best, fleet_time(starts, speeds, point + slots[order]))
    assert chosen <= best + 1e-6


def test_each_vehicle_takes_the_slot_on_its_own_side():
    point = np.array([0.0, 0.0])
    starts = np.array([[-9000.0, 0.0], [9000.0, 100.0], [0.0, 9000.0]])
    offsets = assign_slots(point, starts, np.full(3, 2.0), ["auv", "auv", "auv"], 100.0)
    bearings = np.arctan2(starts[:, 1], starts[:, 0])
    slot_bearings = np.arctan2(offsets[:, 1], offsets[:, 0])
    diff = np.angle(np.exp(1j * (slot_bearings - bearings)))
    assert np.all(np.abs(diff) < np.radians(35))


def test_held_slots_are_kept_and_a_newcomer_gets_a_free_one():
    point = np.array([0.0, 0.0])
    starts = np.array([[-9000.0, 0.0], [9000.0, 0.0], [0.0, 9000.0]])
    kinds = ["asv", "auv", "auv"]
    first = assign_slots(point, starts[:2], np.full(2, 2.0), kinds[:2], 50.0)
    # The AUV joins later (a recovery request); the ASV has arrived and is not re-planned:
    # its centre slot is held from outside, the first AUV keeps its slot.
    later = assign_slots(point, starts[1:], np.full(2, 2.0), kinds[1:], 50.0,
                         held={0: first[1], -1: first[0]})
    np.testing.assert_allclose(later[0], first[1])
    everyone = np.vstack([first[0], later])
    assert min_spacing(everyone) >= SLOT_SPACING * 50.0 - 1e-6


def test_m_and_s_are_measured_to_the_slots():
    # Two vehicles meet half way in a 0.5 m/s current along x, flat out (p < 1 makes them go
    # straight and wait). With a 1000 m separation their slots are 1500 m apart on the line,
    # 750 m short of the point on their own sides: T = 17250 / (2 +- 0.5) s.
    world = World(uniform_grid((40000.0, 20000.0), (0.5, 0.0)))
    a = FleetVehicle("a", np.array([2000.0, 10000.0]), 2.0)
    b = FleetVehicle("b", np.array([38000.0, 10000.0]), 2.0)
    point = np.array([20000.0, 10000.0])
    problem = RendezvousProblem(world=world, vehicles=(a, b), terms=RendezvousTerms(
        scheme="fixed", point=point, waiting_weight=0.5, separation=1000.0))
    plan = plan_rendezvous(problem, PathSettings(4, 300), QPSOSettings(200, 60),
                           np.random.default_rng(1))
    assert plan.feasible
    np.testing.assert_allclose(plan.point, point)
    np.testing.assert_allclose(plan.slots["a"], [19250.0, 10000.0], atol=1e-6)
    np.testing.assert_allclose(plan.slots["b"], [20750.0, 10000.0], atol=1e-6)
    for vid in ("a", "b"):
        np.testing.assert_allclose(plan.plans[vid].path[-1], plan.slots[vid], atol=1e-6)
    ta, tb = 17250.0 / 2.5, 17250.0 / 1.5
    assert plan.plans["a"].travel_time == pytest.approx(ta, rel=2e-3)
    assert plan.plans["b"].travel_time == pytest.approx(tb, rel=2e-3)
    assert pytest.approx(ta + tb, rel=2e-3) == plan.M
    assert pytest.approx(tb - ta, rel=5e-3) == plan.S
    assert plan.M < 18000.0 / 2.5 + 18000.0 / 1.5 - 100.0    # not to the shared point
    # the cost the optimiser minimised is the same: its paths end on the slots
    enc = encode(problem, PathSettings(4, 300))
    polygons = enc.polygons(enc.initial(3, np.random.default_rng(0)),
                            np.broadcast_to(point, (3, 2)))
    np.testing.assert_allclose(polygons[:, 0, -1], np.broadcast_to(plan.slots["a"], (3, 2)))
    np.testing.assert_allclose(polygons[:, 1, -1], np.broadcast_to(plan.slots["b"], (3, 2)))
    assert np.all(np.isfinite(fleet_cost(enc, enc.initial(3, np.random.default_rng(0))).fitness))


def test_a_slot_inside_an_obstacle_makes_that_plan_infeasible():
    from sim_ocean.model.obstacles import Obstacles
    world = World(uniform_grid((40000.0, 20000.0), (0.0, 0.0)),
                  Obstacles(np.array([[20750.0, 10000.0]]), np.zeros((1, 2)), np.array([100.0]),
                            np.zeros(1)))
    a = FleetVehicle("a", np.array([2000.0, 10000.0]), 2.0)
    b = FleetVehicle("b", np.array([38000.0, 10000.0]), 2.0)
    problem = RendezvousProblem(world=world, vehicles=(a, b), terms=RendezvousTerms(
        scheme="fixed", point=(20000.0, 10000.0), separation=1000.0))
    plan = plan_rendezvous(problem, PathSettings(4, 200), QPSOSettings(30, 5),
                           np.random.default_rng(0))
    assert plan.plans["a"].feasible
    assert not plan.plans["b"].feasible
    assert plan.plans["b"].reason.startswith("rendezvous slot of b:")


def _crowding_reference(positions: np.ndarray, clock: np.ndarray, targets: np.ndarray,
                        separation: float, approach: float) -> np.ndarray:
    """The separation constraint (5-1) by brute force: every sample of every pair."""
    p_count, n, samples, dims = positions.shape
    out = np.zeros((p_count, n))
    for p in range(p_count):
        for a in range(n):
            for b in range(a + 1, n):
                for i in range(1, samples):
                    tau = clock[p, a, i]
                    if tau > clock[p, b, -1]:
                        break
                    xb = np.array([np.interp(tau, clock[p, b], positions[p, b, :, k])
                                   for k in range(dims)])
                    xa = positions[p, a, i]
                    if (np.linalg.norm(xa - targets[p, a]) < approach
                            or np.linalg.norm(xb - targets[p, b]) < approach):
                        continue
                    if np.linalg.norm(xa - xb) < separation:
                        seg = np.linalg.norm(xa - positions[p, a, i - 1])
                        out[p, a] += seg
                        out[p, b] += seg
    return out


def test_the_crowding_kernel_skips_far_pairs_exactly():
    # Random fleets whose paths cross: the kernel that skips ahead over pairs too far apart to
    # meet in time counts the same metres as the brute force over every sample.
    from coordinator.planning.bspline import path_points, subdivision_band
    from coordinator.planning.rendezvous import _separation
    rng = np.random.default_rng(4)
    p_count, n, m, samples = 6, 5, 4, 120
    polygons = rng.uniform(0.0, 3000.0, (p_count, n, m + 2, 2))
    band = subdivision_band(m + 2, 4, samples)
    positions = np.array([[path_points(polygons[p, a], 4, samples) for a in range(n)]
                          for p in range(p_count)])
    steps = np.linalg.norm(np.diff(positions, axis=2), axis=3)
    speeds = rng.uniform(1.0, 3.0, (p_count, n, 1))
    clock = np.concatenate([np.zeros((p_count, n, 1)), np.cumsum(steps / speeds, axis=2)], axis=2)
    clock += rng.uniform(0.0, 200.0, (p_count, n, 1))          # departures
    targets = positions[:, :, -1]
    for separation, approach in ((150.0, 300.0), (400.0, 0.0)):
        fast = _separation(np.ascontiguousarray(polygons), band.first, band.weights, clock,
                           np.ascontiguousarray(targets), separation, approach)
        slow = _crowding_reference(positions, clock, targets, separation, approach)
        assert slow.sum() > 0                                   # there is crowding to count
        np.testing.assert_allclose(fast, slow, rtol=1e-9, atol=1e-6)
