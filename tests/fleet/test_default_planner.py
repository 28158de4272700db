"""The default planner (no ``[planner] algorithm``): qpso-polish for one 2D vehicle to a fixed
point, qpso for everything else; a key that is given is kept; ``fleet plan --json`` names the
planner that planned, and ``fleet run``'s coordinator keeps QPSO (it re-plans with a swarm)."""

from __future__ import annotations

import copy

import pytest

from coordinator.planning.planners import Algorithm
from coordinator.planning.qpso import QPSOSettings
from fleet.components import coordinator_settings
from fleet.errors import FleetInputError
from fleet.offline import plan_report, plan_scenario
from fleet.scenario.reader import parse_scenario

ONE = {
    "name": "default-one", "seed": 2, "dims": 2,
    "ocean": {"size": [6000.0, 6000.0], "uniform": [0.3, 0.1]},
    "obstacles": [{"position": [3000.0, 3100.0], "sigma": 200.0}],
    "vehicles": [{"id": "auv1", "start": [500.0, 500.0], "speed": 1.5}],
    "rendezvous": {"scheme": "fixed", "point": [5500.0, 5400.0]},
    "planner": {"population": 40, "iterations": 10, "samples": 256},
}


def one(**changes) -> dict:
    d = copy.deepcopy(ONE)
    for key, value in changes.items():
        d[key] = value
    return d


def test_one_2d_vehicle_to_a_fixed_point_gets_qpso_polish():
    planner = parse_scenario(one(), "t").planner
    assert planner.algorithm == Algorithm.QPSO_POLISH and planner.algorithm_default
    no_table = {k: v for k, v in ONE.items() if k != "planner"}
    assert parse_scenario(no_table, "t").planner.algorithm == Algorithm.QPSO_POLISH


@pytest.mark.parametrize("why", ["fleet", "3d", "departure"])
def test_the_rest_gets_qpso(why):
    if why == "fleet":
        d = one(vehicles=ONE["vehicles"] + [{"id": "asv1", "kind": "asv",
                                             "start": [5500.0, 500.0], "speed": 1.0}])
    elif why == "3d":
        d = one(dims=3, ocean={"size": [6000.0, 6000.0, 200.0], "uniform": [0.3, 0.1, 0.0]},
                obstacles=[], vehicles=[{"id": "auv1", "start": [500.0, 500.0, -20.0],
                                         "speed": 1.5}],
                rendezvous={"scheme": "fixed", "point": [5500.0, 5400.0, -20.0]})
    else:
        d = one(vehicles=[{**ONE["vehicles"][0], "departure_window": [0.0, 600.0]}])
    planner = parse_scenario(d, "t").planner
    assert planner.algorithm == Algorithm.QPSO and planner.algorithm_default


@pytest.mark.parametrize("given", ["qpso", "qpso-polish", "pso"])
def test_a_given_algorithm_is_kept(given):
    planner = parse_scenario(one(planner={**ONE["planner"], "algorithm": given}), "t").planner
    assert planner.algorithm == given and not planner.algorithm_default


def test_fleet_plan_reports_the_planner_the_default_chose():
    report = plan_report(plan_scenario(parse_scenario(one(), "t")))
    assert report["algorithm"] == "qpso-polish" and report["algorithm_default"] is True
    assert report["feasible"]
    given = plan_report(plan_scenario(parse_scenario(
        one(planner={**ONE["planner"], "algorithm": "qpso"}), "t")))
    assert given["algorithm"] == "qpso" and given["algorithm_default"] is False
    # seeded: the hug of the disc makes qpso-polish's path the faster one
    assert (report["vehicles"]["auv1"]["travel_time_s"]
            < given["vehicles"]["auv1"]["travel_time_s"])


def test_the_coordinator_of_a_run_keeps_qpso_under_the_default():
    settings = coordinator_settings(parse_scenario(one(), "t"))
    assert isinstance(settings.first_plan, QPSOSettings)
    assert isinstance(settings.replan, QPSOSettings)
    explicit = one(planner={**ONE["planner"], "algorithm": "qpso-polish"})
    with pytest.raises(FleetInputError, match="population optimiser"):
        coordinator_settings(parse_scenario(explicit, "t"))
