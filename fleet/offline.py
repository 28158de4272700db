"""``fleet plan``: plan every vehicle's path in one process, no Zenoh, and report it.

A single vehicle to a fixed point is the path-planning problem of chapters 2-3. A fleet (or
any scheme that chooses the point) planned with a population optimiser is one DSSD rendezvous
problem (chapter 5): paths, point and speeds together. The graph and sampling planners plan each
vehicle on its own to the scheme's deterministic point. The fleet figures follow (5-2)..(5-11):
M = sum of travel times, S = sum of waits for the last arrival, E = sum V^3 K T, waiting
energy e = sum V^3 K dT, fitness F = sum of per-vehicle fitness + p S (p = ``waiting_weight``).
With a separation every vehicle plans to its own slot about the point
(:mod:`coordinator.planning.slots`), and the figures are measured to the slots.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from coordinator.planning.intercept import Intercept, plan_intercept
from coordinator.planning.path import PathPlan, PathProblem
from coordinator.planning.planners import POLISHED, POPULATION, optimiser, plan
from coordinator.planning.rendezvous import (FleetFigures, FleetVehicle, RendezvousProblem,
                                             RendezvousScheme, base_point, plan_rendezvous)
from fleet.errors import ScenarioError
from fleet.random_streams import Stream, stream
from fleet.scenario.specs import Scenario
from fleet.scenario.world import chart_world
from sim_ocean.model.world import World

Progress = Callable[[str, int, int, float], None]


@dataclass(frozen=True, eq=False)
class FleetPlan(FleetFigures):
    scenario: Scenario
    world: World
    plans: dict[str, PathPlan]
    rendezvous_point: np.ndarray
    planner_seconds: float
    joint_fitness: float | None = None
    history: np.ndarray | None = None
    search_radius: float | None = None
    departures: dict[str, float] | None = None
    intercept: Intercept | None = None     # how the point was found, with a moving target
    slots: dict[str, np.ndarray] | None = None

    @property
    def e(self) -> float:
        """(5-11): energy spent waiting for the last arrival."""
        return self.waiting_energy({v.id: v.drag_constant for v in self.scenario.vehicles})

    @property
    def fitness(self) -> float:
        if self.joint_fitness is not None:
            return self.joint_fitness
        return float(sum(p.fitness for p in self.plans.values())
                     + self.scenario.rendezvous.waiting_weight * self.S)

    def reason(self) -> str | None:
        for vid, p in self.plans.items():
            if not p.feasible:
                return f"{vid}: {p.reason}"
        return None


def fleet_vehicles(scenario: Scenario) -> tuple[FleetVehicle, ...]:
    """The scenario's vehicles as the rendezvous planner takes them."""
    return tuple(FleetVehicle(v.id, np.asarray(v.start, float), v.speed, v.kind, v.speed_window,
                              v.drag_constant, v.departure_window) for v in scenario.vehicles)


def check_places(scenario: Scenario, world: World) -> None:
    """Every start, and a fixed rendezvous point, where a vehicle can be at t = 0: clear of
    obstacles and land (the checks of ``fleet plan`` for a fleet, and of ``fleet run`` before
    it launches anything).

    Raises
    ------
    ScenarioError
        Naming the key, the point and why it cannot be there (exit 2).
    """
    for i, v in enumerate(scenario.vehicles):
        why = world.point_problem(np.asarray(v.start, float))
        if why:
            raise ScenarioError(scenario.source, f"vehicles[{i}].start", list(v.start),
                                f"a start clear of obstacles and land for {v.id} ({why})")
    point = scenario.rendezvous.point
    if scenario.rendezvous.scheme == RendezvousScheme.FIXED and point is not None:
        why = world.point_problem(np.asarray(point, float))
        if why:
            raise ScenarioError(scenario.source, "rendezvous.point", list(point),
                                f"a rendezvous point clear of obstacles and land ({why})")


def plan_scenario(scenario: Scenario, progress: Progress | None = None,
                  world: World | None = None) -> FleetPlan:
    """Plan all vehicles of ``scenario`` with its planner settings, on ``world`` or on what
    the fleet knows at the start (:func:`~fleet.scenario.world.chart_world`: the charted
    obstacles only)."""
    world = world or chart_world(scenario)
    spec = scenario.planner
    rv = scenario.rendezvous
    joint = spec.algorithm in POPULATION and (len(scenario.vehicles) > 1
                                              or rv.scheme != RendezvousScheme.FIXED
                                              or scenario.target is not None
                                              or any(v.departure_window != (0.0, 0.0)
                                                     for v in scenario.vehicles))
    problem = RendezvousProblem(world=world, vehicles=fleet_vehicles(scenario), terms=rv)
    if joint:
        check_places(scenario, world)
        report = None
        if progress is not None:
            def report(it: int, best: float) -> None:
                progress("fleet", it, spec.budget.iterations, best)
        started = time.perf_counter()
        rng = stream(scenario.seed, Stream.PLANNER, 0)
        how = None
        if scenario.target is None:
            result = plan_rendezvous(problem, spec.path, optimiser(spec.algorithm, spec.budget),
                                     rng, report)
        else:   # the point is where the target will be when the fleet gets there
            result, _, how = plan_intercept(
                problem, scenario.target.target,
                lambda p, k: (plan_rendezvous(p, spec.path, optimiser(spec.algorithm,
                                                                       spec.budget),
                                              rng, report), None),
                scenario.target.replan_distance)
        return FleetPlan(scenario, world, result.plans, result.point,
                         time.perf_counter() - started, result.fitness, result.history,
                         result.search_radius, result.departures, how, result.slots)
    point = base_point(problem)
    slots = point[None, :] + problem.slot_offsets(point)
    plans: dict[str, PathPlan] = {}
    started = time.perf_counter()
    for index, vehicle in enumerate(scenario.vehicles):
        problem = PathProblem(world, np.asarray(vehicle.start, dtype=float), slots[index],
                              vehicle.speed, drag_constant=vehicle.drag_constant)
        report = None
        if progress is not None:
            def report(it: int, best: float, vid: str = vehicle.id) -> None:
                progress(vid, it, spec.budget.iterations, best)
        plans[vehicle.id] = plan(spec.algorithm, problem, spec.path, spec.budget,
                                 stream(scenario.seed, Stream.PLANNER, index), report)
    return FleetPlan(scenario, world, plans, point, time.perf_counter() - started,
                     slots={v.id: slots[i] for i, v in enumerate(scenario.vehicles)})


def _num(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def plan_report(fleet: FleetPlan) -> dict:
    """The JSON object of ``fleet plan --json`` (DESIGN.md section 4, plus extras)."""
    arrivals = fleet.arrivals()
    finite = all(math.isfinite(t) for t in arrivals.values())
    last = max(arrivals.values()) if finite else float("nan")
    departures = fleet.departures or {}
    slots = fleet.slots or {}
    vehicles = {}
    for vid, p in fleet.plans.items():
        slot = slots.get(vid, fleet.rendezvous_point)
        vehicles[vid] = {
            "slot": [float(v) for v in slot],
            "departure_s": float(departures.get(vid, 0.0)),
            "arrival_s": _num(arrivals[vid]),
            "travel_time_s": _num(p.travel_time),
            "speed_mps": float(p.speed),
            "energy": _num(p.energy),
            "path_length_m": _num(p.length),
            "path": np.round(p.path, 3).tolist(),
            "feasible": bool(p.feasible),
            "violation_m": _num(p.violation),
            "waiting_s": _num(last - arrivals[vid]),
            "iterations": int(p.iterations),
            "evaluations": int(p.evaluations),
            "convergence": [float(f) for f in p.history],
        }
        if p.reason:
            vehicles[vid]["reason"] = p.reason
        if p.error_estimate is not None:
            vehicles[vid]["reference_error_estimate_s"] = float(p.error_estimate)
    spec = fleet.scenario.planner
    out = {
        "feasible": fleet.feasible,
        "fitness": _num(fleet.fitness),
        "M": _num(fleet.M),
        "S": _num(fleet.S),
        "E": _num(fleet.E),
        "e": _num(fleet.e) if fleet.feasible else None,
        "rendezvous_point": [float(v) for v in fleet.rendezvous_point],
        "separation_m": float(fleet.scenario.rendezvous.separation),
        "scheme": fleet.scenario.rendezvous.scheme,
        "planner_seconds": float(fleet.planner_seconds),
        "scenario": fleet.scenario.name,
        "seed": fleet.scenario.seed,
        "algorithm": spec.algorithm,
        "algorithm_default": spec.algorithm_default,
        "decomposition": (spec.path.decomposition if spec.algorithm in POPULATION + POLISHED
                          else None),
        "vehicles": vehicles,
    }
    if fleet.intercept is not None:
        how = fleet.intercept
        out["target"] = {"aimed_at_s": how.aimed_at, "meet_s": _num(how.meet_time),
                         "gap_m": _num(how.gap), "rounds": how.rounds,
                         "point": [float(v) for v in how.point]}
    if not fleet.feasible:
        out["reason"] = fleet.reason()
    return out
