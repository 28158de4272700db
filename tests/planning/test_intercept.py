"""Meeting a moving target (coordinator.planning.intercept): point and meeting time together."""

from __future__ import annotations

import math

import numpy as np
import pytest

from coordinator.planning.intercept import (first_meeting, meeting_time, next_aim,
                                            plan_intercept, replan_to_target, target_point)
from coordinator.planning.path import PathSettings
from coordinator.planning.qpso import QPSOSettings
from coordinator.planning.rendezvous import (FleetVehicle, RendezvousProblem, RendezvousTerms,
                                             plan_rendezvous)
from sim_ocean.model.grid import uniform_grid
from sim_ocean.model.target import MovingTarget
from sim_ocean.model.world import World

CALM = World(uniform_grid((10000.0, 10000.0), (0.0, 0.0), (11, 11)))
# A ship from (5000, 1000) westward at 1 m/s; a vehicle at (1000, 1000) at 2 m/s meets it
# where 2 T = 4000 - T: T = 4000 / 3 s, at x = 5000 - 4000 / 3 = 3666.7 m.
SHIP = MovingTarget((5000.0, 1000.0), 1.0, math.pi)
ONE = (FleetVehicle("a", np.array([1000.0, 1000.0]), 2.0, speed_window=(1.0, 1.0)),)


def _problem(vehicles=ONE, t0: float = 0.0) -> RendezvousProblem:
    return RendezvousProblem(world=CALM, vehicles=vehicles, terms=RendezvousTerms(
        scheme="fixed", point=(5000.0, 1000.0), optimise_speed=False), t0=t0)


def test_the_first_meeting_is_the_straight_line_intercept_after_the_earliest_departure():
    assert first_meeting(_problem(), SHIP, 4000.0, steps=40001) == pytest.approx(4000.0 / 3,
                                                                                  abs=0.1)
    # Leaving 600 s later: 2 (T - 600) = 4000 - T, T = 5200 / 3 s.
    late = (FleetVehicle("a", np.array([1000.0, 1000.0]), 2.0, departure_window=(600.0, 900.0)),)
    assert first_meeting(_problem(late), SHIP, 4000.0, steps=40001) == pytest.approx(
        5200.0 / 3, abs=0.1)
    # A ship running away faster than the vehicle is never caught in a straight line: the
    # straight run to where it is now.
    away = MovingTarget((5000.0, 1000.0), 3.0, 0.0)
    assert first_meeting(_problem(), away, 4000.0) == pytest.approx(2000.0)


def test_the_next_aim_takes_the_secant_when_it_descends_and_the_plain_step_otherwise():
    assert next_aim(1000.0, 200.0, None, 0.0) == 1200.0                  # the first: fixed point
    # h(1000) = 200, h(1200) = 80: slope -0.6, root at 1200 + 80 / 0.6.
    assert next_aim(1200.0, 80.0, (1000.0, 200.0), 0.0) == pytest.approx(1200.0 + 80.0 / 0.6)
    # A flat secant (slope -0.01) is not trusted: the plain step.
    assert next_aim(1200.0, 198.0, (1000.0, 200.0), 0.0) == 1398.0
    assert next_aim(100.0, -500.0, None, 50.0) == 50.0                   # never before t0


def test_the_fleet_is_planned_to_where_the_ship_will_be_when_it_gets_there():
    rng = np.random.default_rng(4)
    calls = []

    def plan(p, k):
        calls.append(np.array(p.terms.point))
        return plan_rendezvous(p, PathSettings(3, 200), QPSOSettings(40, 30), rng), k

    result, last_round, how = plan_intercept(_problem(), SHIP, plan, tolerance=5.0, rounds=6)
    assert result.feasible and how.converged and how.gap <= 5.0
    assert last_round == how.rounds - 1 == len(calls) - 1
    np.testing.assert_allclose(result.point, how.point)
    np.testing.assert_allclose(how.point, target_point(SHIP, how.aimed_at, 2))
    # The straight intercept: (3666.7, 1000) at 1333 s (the planned path is near straight).
    assert how.point == pytest.approx([5000.0 - 4000.0 / 3, 1000.0], abs=15.0)
    assert how.meet_time == pytest.approx(4000.0 / 3, abs=10.0)
    assert how.meet_time == pytest.approx(meeting_time(_problem(), result))
    # The ship at the planned meeting time is where the vehicle arrives.
    assert np.linalg.norm(target_point(SHIP, how.meet_time, 2) - result.point) == how.gap
    # Out of rounds before the gap is within the tolerance: a feasible plan, not converged.
    _, _, short = plan_intercept(_problem(), SHIP, plan, tolerance=1e-6, rounds=1)
    assert short.rounds == 1 and short.gap > 1e-6 and not short.converged


def test_with_a_separation_the_ship_is_at_the_centre_of_the_fleets_slots():
    # Two vehicles meet the westbound ship; 50 m apart: each plans to its own slot on a ring
    # about where the ship will be, 75 m from it (the ship takes the centre, as an ASV would).
    rng = np.random.default_rng(5)
    pair = (FleetVehicle("a", np.array([1000.0, 1000.0]), 2.0, speed_window=(1.0, 1.0)),
            FleetVehicle("b", np.array([1000.0, 4000.0]), 2.0, speed_window=(1.0, 1.0)))
    problem = RendezvousProblem(world=CALM, vehicles=pair, terms=RendezvousTerms(
        scheme="fixed", point=(5000.0, 1000.0), optimise_speed=False, separation=50.0))

    def plan(p, k):
        assert p.target_at_centre
        return plan_rendezvous(p, PathSettings(3, 200), QPSOSettings(40, 30), rng), k

    result, _, how = plan_intercept(problem, SHIP, plan, tolerance=10.0, rounds=6)
    assert result.feasible
    np.testing.assert_allclose(result.point, target_point(SHIP, how.aimed_at, 2))
    ring = {vid: np.linalg.norm(slot - result.point) for vid, slot in result.slots.items()}
    assert ring == pytest.approx({"a": 75.0, "b": 75.0})
    assert np.linalg.norm(result.slots["a"] - result.slots["b"]) >= 75.0
    for vid, p in result.plans.items():
        np.testing.assert_allclose(p.path[-1], result.slots[vid], atol=1e-6)   # paths end there


def test_an_infeasible_round_stops_the_iteration_and_says_so():
    def plan(p, k):
        out = plan_rendezvous(p, PathSettings(3, 200), QPSOSettings(10, 5),
                              np.random.default_rng(1))
        return out, None

    off = MovingTarget((9900.0, 1000.0), 5.0, 0.0)   # it leaves the area before anyone gets there
    result, _, how = plan_intercept(_problem(), off, plan, tolerance=5.0)
    assert not result.feasible and not how.converged and how.rounds == 1
    assert math.isnan(how.meet_time)


def test_re_planning_to_the_target_reuses_the_population_round_after_round():
    two = ONE + (FleetVehicle("b", np.array([1000.0, 3000.0]), 2.0, speed_window=(0.9, 1.0)),)
    problem = _problem(two)
    first, how = replan_to_target(problem, SHIP, None, PathSettings(3, 200), QPSOSettings(40, 30),
                                  QPSOSettings(20, 10), np.random.default_rng(5), 10.0)
    assert first.plan.feasible and how.gap <= 10.0
    assert first.state.cycle == how.rounds - 1      # each round went on from the one before
    # Planned again from that population, aiming at the meeting time found: one round.
    again, how2 = replan_to_target(problem, SHIP, first.state, PathSettings(3, 200),
                                   QPSOSettings(40, 30), QPSOSettings(20, 10),
                                   np.random.default_rng(6), 10.0, aim=how.meet_time)
    assert again.plan.feasible and how2.rounds == 1 and how2.aimed_at == how.meet_time
    assert again.kept == again.total                # Algorithm 4.1: every control point kept
    assert np.linalg.norm(again.plan.point - first.plan.point) <= 10.0
