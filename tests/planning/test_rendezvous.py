"""The DSSD rendezvous planner (thesis chapter 5): points, speeds, simultaneity."""

from __future__ import annotations

import numpy as np
import pytest

from coordinator.planning.path import PathSettings
from coordinator.planning.qpso import QPSOSettings
from coordinator.planning.rendezvous import (FleetVehicle, RendezvousProblem, RendezvousScheme,
                                             RendezvousTerms, centroid, encode, mass_centre,
                                             plan_rendezvous)
from sim_ocean.model.grid import uniform_grid
from sim_ocean.model.ocean import VortexOcean, vortex_ocean
from sim_ocean.model.world import World


def test_centroid_and_mass_centre_formulas():
    starts = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 30.0]])
    np.testing.assert_allclose(centroid(starts), [10.0 / 3, 10.0])                      # (5-5)
    np.testing.assert_allclose(mass_centre(starts, np.array([3.0, 1.0, 2.0])),
                               [10.0 / 6, 60.0 / 6])                                     # (5-6)


def test_two_vehicles_in_a_uniform_current_meet_at_the_known_point_and_time():
    # A 0.5 m/s current along x; both vehicles 2 m/s; the meeting point fixed half way in x.
    # F = M + p S = (1 - p) ta + (1 + p) tb when a (with the current) is early:
    # p < 1 rewards a short ta (straight, flat out, then wait), p > 1 a long one (a spends
    # the wait travelling: slower or a longer path), so that S -> 0.
    world = World(uniform_grid((40000.0, 20000.0), (0.5, 0.0)))
    a = FleetVehicle("a", np.array([2000.0, 10000.0]), 2.0)
    b = FleetVehicle("b", np.array([38000.0, 10000.0]), 2.0)
    point = np.array([20000.0, 10000.0])
    plans = {}
    for p in (0.5, 2.0):
        problem = RendezvousProblem(world=world, vehicles=(a, b), terms=RendezvousTerms(
            scheme="fixed", point=point, waiting_weight=p))
        plans[p] = plan_rendezvous(problem, PathSettings(4, 300), QPSOSettings(200, 60),
                                   np.random.default_rng(1))
    hurry, together = plans[0.5], plans[2.0]
    assert hurry.feasible and together.feasible
    # p < 1: both straight at full speed; the closed forms L/(V + c) and L/(V - c).
    assert hurry.plans["a"].speed == pytest.approx(2.0, rel=1e-3)
    assert hurry.plans["a"].travel_time == pytest.approx(18000.0 / 2.5, rel=2e-3)
    assert hurry.plans["b"].travel_time == pytest.approx(18000.0 / 1.5, rel=2e-3)
    ta, tb = hurry.plans["a"].travel_time, hurry.plans["b"].travel_time
    va, vb = hurry.plans["a"].speed, hurry.plans["b"].speed
    assert pytest.approx(tb - ta, rel=1e-9) == hurry.S
    assert pytest.approx(va ** 3 * ta + vb ** 3 * tb, rel=1e-12) == hurry.E
    # p > 1: b cannot be faster than L/(V - c); a arrives with it.
    assert together.plans["b"].travel_time == pytest.approx(18000.0 / 1.5, rel=2e-3)
    assert together.S <= 0.01 * together.M


def test_optimised_point_makes_the_arrivals_simultaneous():
    world = World(uniform_grid((40000.0, 20000.0), (0.5, 0.0)))
    a = FleetVehicle("a", np.array([2000.0, 10000.0]), 2.0)
    b = FleetVehicle("b", np.array([38000.0, 10000.0]), 2.0)
    problem = RendezvousProblem(world=world, vehicles=(a, b), terms=RendezvousTerms(
        scheme="optimized-full-scale", optimise_speed=False))
    plan = plan_rendezvous(problem, PathSettings(4, 300), QPSOSettings(300, 80),
                           np.random.default_rng(2))
    # Same speed, the current carries a: they meet where x_a / (V + c) = x_b / (V - c).
    # Any point on that locus with straight paths; times equal.
    assert plan.S <= 0.005 * plan.M
    ta = plan.plans["a"].travel_time
    x = plan.point[0]
    assert ta == pytest.approx(np.hypot(x - 2000.0, plan.point[1] - 10000.0) / 2.5, rel=0.01)


@pytest.fixture(scope="module")
def eddies():
    grid = vortex_ocean(VortexOcean((60000.0, 60000.0), (61, 61), 25), np.random.default_rng(8))
    world = World(grid)
    vehicles = (FleetVehicle("auv1", np.array([5000.0, 5000.0]), 2.5),
                FleetVehicle("auv2", np.array([20000.0, 55000.0]), 1.5),
                FleetVehicle("asv", np.array([55000.0, 25000.0]), 2.0, "asv"))
    return world, vehicles


@pytest.mark.parametrize("seed", [0, 1])
def test_optimised_mass_centre_never_worse_than_the_mass_centre(eddies, seed):
    world, vehicles = eddies
    settings = PathSettings(6, 400)
    results = {}
    for scheme in ("mass-centre", "optimized-mass-centre"):
        problem = RendezvousProblem(world=world, vehicles=vehicles,
                                    terms=RendezvousTerms(scheme=scheme))
        results[scheme] = plan_rendezvous(problem, settings, QPSOSettings(300, 60),
                                          np.random.default_rng(seed))
    assert results["optimized-mass-centre"].fitness <= results["mass-centre"].fitness
    assert results["optimized-mass-centre"].S < results["mass-centre"].S
    opt = results["optimized-mass-centre"]
    g_m = mass_centre(np.stack([v.start for v in vehicles]), np.array([v.speed for v in vehicles]))
    assert np.linalg.norm(opt.point - g_m) <= opt.search_radius * (1 + 1e-9)


def test_speed_module_stays_within_each_window(eddies):
    world, vehicles = eddies
    vehicles = tuple(FleetVehicle(v.id, v.start, v.speed, v.kind, (0.6, 0.8)) for v in vehicles)
    problem = RendezvousProblem(world=world, vehicles=vehicles,
                                terms=RendezvousTerms(scheme="centroid"))
    plan = plan_rendezvous(problem, PathSettings(6, 300), QPSOSettings(100, 20),
                           np.random.default_rng(3))
    for v in vehicles:
        assert 0.6 * v.speed - 1e-12 <= plan.plans[v.id].speed <= 0.8 * v.speed + 1e-12
    enc = encode(problem, PathSettings(6, 300))
    parts = enc.initial(500, np.random.default_rng(4))
    fractions = enc.speed_fractions(parts)
    assert fractions.min() >= 0.6 and fractions.max() <= 0.8


def test_asv_stays_on_the_surface_in_3d():
    world = World(uniform_grid((10000.0, 10000.0, 300.0), (0.1, 0.0, 0.0)))
    vehicles = (FleetVehicle("auv", np.array([1000.0, 1000.0, -150.0]), 1.5),
                FleetVehicle("asv", np.array([9000.0, 8000.0, 0.0]), 2.0, "asv"))
    problem = RendezvousProblem(world=world, vehicles=vehicles,
                                terms=RendezvousTerms(scheme="optimized-mass-centre"))
    plan = plan_rendezvous(problem, PathSettings(6, 300), QPSOSettings(100, 20),
                           np.random.default_rng(5))
    assert plan.point[2] == 0.0                        # an ASV meets at the surface
    np.testing.assert_array_equal(plan.plans["asv"].path[:, 2], 0.0)
    assert plan.plans["auv"].path[-1, 2] == 0.0


def test_fleet_vehicle_starting_in_an_obstacle_exits_2_naming_it(tmp_path, capsys):
    from fleet.cli import main
    path = tmp_path / "fleet.toml"
    path.write_text("""
name = "fleet"
[ocean]
size = [20000.0, 20000.0]
grid = [21, 21]
uniform = [0.0, 0.0]
[[obstacles]]
position = [15000.0, 15000.0]
sigma = 500.0
[[vehicles]]
id = "a"
start = [1000.0, 1000.0]
speed = 2.0
[[vehicles]]
id = "b"
start = [15200.0, 15000.0]
speed = 2.0
[rendezvous]
scheme = "centroid"
[planner]
population = 10
iterations = 2
""")
    assert main(["plan", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert "vehicles[1].start" in err and "for b" in err and "obstacle" in err
    assert len(err.splitlines()) == 1


def _closest_approach(plan, world, point, approach):
    from coordinator.planning.cost import evaluate_paths
    pa, pb = plan.plans["a"].path, plan.plans["b"].path
    ca = evaluate_paths(pa[None], plan.plans["a"].speed, world, record=True).clock[0]
    cb = evaluate_paths(pb[None], plan.plans["b"].speed, world, record=True).clock[0]
    times = np.linspace(0.0, min(ca[-1], cb[-1]), 2000)
    xa = np.column_stack([np.interp(times, ca, pa[:, k]) for k in range(2)])
    xb = np.column_stack([np.interp(times, cb, pb[:, k]) for k in range(2)])
    far = ((np.linalg.norm(xa - point, axis=1) > approach)
           & (np.linalg.norm(xb - point, axis=1) > approach))
    return float(np.min(np.linalg.norm(xa - xb, axis=1)[far]))


def test_separation_keeps_vehicles_apart_at_equal_times():
    # Two vehicles 2 km apart head for the same point 16 km away: flying straight they close
    # in steadily and are within 1.5 km of each other from 12 km out. With the separation
    # (5-1) they must stay 1.5 km apart until the final approach (3 km from the point).
    world = World(uniform_grid((20000.0, 20000.0), (0.0, 0.0)))
    a = FleetVehicle("a", np.array([2000.0, 9000.0]), 2.0)
    b = FleetVehicle("b", np.array([2000.0, 11000.0]), 2.0)
    point = np.array([18000.0, 10000.0])
    plans = {}
    for separation in (0.0, 1500.0):
        problem = RendezvousProblem(world=world, vehicles=(a, b), terms=RendezvousTerms(
            scheme="fixed", point=point, separation=separation, approach_radius=3000.0,
            optimise_speed=False))
        plans[separation] = plan_rendezvous(problem, PathSettings(6, 300), QPSOSettings(300, 80),
                                            np.random.default_rng(0))
    free, apart = plans[0.0], plans[1500.0]
    assert free.feasible and apart.feasible
    assert _closest_approach(free, world, point, 3000.0) < 1000.0
    assert all(v == 0.0 for v in apart.crowding.values())
    assert _closest_approach(apart, world, point, 3000.0) >= 1500.0 * 0.98
    assert apart.M > free.M            # keeping apart costs time


def test_departure_window_waits_for_the_favourable_tide():
    # An along-track current that turns from -0.5 to +0.5 m/s between t = 3 h and 4 h.
    # Vehicle a may leave any time in the first 5 h; with p = 0 only travel time counts, so it
    # should wait for the tide to turn (with p > 0 leaving earlier shortens b's wait).
    from sim_ocean.model.grid import CurrentGrid
    x = np.linspace(0.0, 40000.0, 5)
    y = np.linspace(0.0, 20000.0, 3)
    times = np.array([0.0, 3 * 3600.0, 4 * 3600.0, 48 * 3600.0])
    along = np.array([-0.5, -0.5, 0.5, 0.5])[:, None, None, None] * np.ones((4, 1, 3, 5))
    world = World(CurrentGrid(x, y, np.zeros(1), times, along, along * 0, along * 0))
    a = FleetVehicle("a", np.array([2000.0, 10000.0]), 1.5, departure_window=(0.0, 5 * 3600.0))
    b = FleetVehicle("b", np.array([2000.0, 12000.0]), 1.5)
    point = np.array([30000.0, 11000.0])
    problem = RendezvousProblem(world=world, vehicles=(a, b), terms=RendezvousTerms(
        scheme="fixed", point=point, waiting_weight=0.0, optimise_speed=False))
    plan = plan_rendezvous(problem, PathSettings(4, 300), QPSOSettings(200, 60),
                           np.random.default_rng(2))
    assert plan.feasible
    assert plan.departures["b"] == 0.0
    assert plan.departures["a"] >= 4 * 3600.0 - 60.0          # after the tide has turned
    assert plan.plans["a"].travel_time == pytest.approx(28000.0 / 2.0, rel=0.01)
    assert plan.arrivals()["a"] == pytest.approx(plan.departures["a"] + plan.plans["a"].travel_time)


def test_rendezvous_terms_are_built_by_keyword_and_checked():
    terms = RendezvousTerms(scheme="fixed", point=np.array([1500.0, 2500.0]), separation=200.0)
    assert terms.scheme is RendezvousScheme.FIXED and terms.scheme == "fixed"
    assert terms.point == (1500.0, 2500.0) and isinstance(terms.point[0], float)
    assert terms.approach == 1000.0                       # five separations by default
    assert RendezvousTerms(separation=200.0, approach_radius=300.0).approach == 300.0
    assert terms == RendezvousTerms(scheme="fixed", point=(1500.0, 2500.0), separation=200.0)
    with pytest.raises(TypeError):
        RendezvousTerms("fixed", (1500.0, 2500.0))        # type: ignore[misc]
    with pytest.raises(ValueError, match="the fixed scheme needs a rendezvous point"):
        RendezvousTerms(scheme="fixed")
    with pytest.raises(ValueError, match="unknown rendezvous scheme 'nearest'; valid: fixed, "
                                         "centroid, mass-centre, optimized-full-scale, "
                                         "optimized-mass-centre"):
        RendezvousTerms(scheme="nearest")
    with pytest.raises(ValueError, match=r"separation must be >= 0, got -1\.0"):
        RendezvousTerms(separation=-1.0)
    world = World(uniform_grid((4000.0, 2000.0), (0.0, 0.0)))
    a = FleetVehicle("a", np.array([100.0, 100.0]), 2.0)
    problem = RendezvousProblem(world=world, vehicles=(a,), terms=terms, t0=60.0)
    assert problem.terms is terms and problem.t0 == 60.0
    with pytest.raises(ValueError, match="at least one vehicle"):
        RendezvousProblem(world=world, vehicles=(), terms=terms)


def test_rendezvous_schemes_are_their_names():
    assert [s.value for s in RendezvousScheme] == [
        "fixed", "centroid", "mass-centre", "optimized-full-scale", "optimized-mass-centre"]
    assert [s for s in RendezvousScheme if s.optimised] == [
        RendezvousScheme.OPTIMIZED_FULL_SCALE, RendezvousScheme.OPTIMIZED_MASS_CENTRE]
    assert f"{RendezvousScheme.MASS_CENTRE}" == "mass-centre"
    assert RendezvousTerms(scheme=RendezvousScheme.CENTROID) == RendezvousTerms(scheme="centroid")
