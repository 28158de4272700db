"""Meeting a moving target (2-12..2-15): the rendezvous point is where the target will be.

A mother ship or an ASV on a predicted track (:class:`sim_ocean.model.target.MovingTarget`,
constant speed and rate of turn) is the rendezvous: the fleet is planned to the target's
predicted position at the fleet's meeting time, a fixed point for that plan. The meeting time
depends on the plan, so the point and the plan are found together by a fixed-point iteration
(:func:`plan_intercept`):

1. a first meeting time T0: the earliest time at which every vehicle, leaving at the start of
   its departure window and going straight at full speed (currents ignored), can be where the
   target will be then (:func:`first_meeting`);
2. plan the rendezvous to the point G(T_k) (the ``fixed`` scheme); its meeting time T_{k+1} is
   the last arrival (departure plus travel time, 5.4);
3. stop once the target at T_{k+1} is within ``tolerance`` of the point planned to (the plan
   is consistent: the fleet arrives where the target is), else aim anew and go to 2, at most
   ``rounds`` plans. The new aim solves h(T) = meeting(T) - T = 0 by the secant through the
   last two plans (the first time, and whenever the secant is not a clear descent, the plain
   fixed-point step T = meeting(T)).

The ship is at the point: with a separation every vehicle's slot is on the ring about it
(:mod:`coordinator.planning.slots`, ``target_at_centre``), an offset that rides with the ship.

As the target reports its state the coordinator predicts again; when the prediction of the
meeting point moves by more than the tolerance it re-plans (4.3.2.2: a moving target reshapes
the shells, here the DSSD re-plan from the previous population). Pure: no clock, no I/O.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import TypeVar

import numpy as np

from coordinator.planning.fleet_replanning import (FleetReplan, FleetReplanState,
                                                   replan_rendezvous)
from coordinator.planning.path import PathSettings
from coordinator.planning.population import OptimiserSettings
from coordinator.planning.rendezvous import (RendezvousPlan, RendezvousProblem,
                                             RendezvousScheme)
from sim_ocean.model.target import MovingTarget

Result = TypeVar("Result")


def target_point(target: MovingTarget, t: float, dims: int) -> np.ndarray:
    """The target's predicted position at time t (at the surface in 3D).

    Parameters
    ----------
    target : MovingTarget
        The target as last reported.
    t : float
        The time, s.
    dims : int
        The world's dimension d.

    Returns
    -------
    numpy.ndarray
        (d,) m.
    """
    xy = target.predict(t)
    return xy if dims == 2 else np.array([xy[0], xy[1], 0.0])


def first_meeting(problem: RendezvousProblem, target: MovingTarget, horizon: float,
                  steps: int = 4000) -> float:
    """The earliest time (s) at which every vehicle can reach the target in a straight line.

    Vehicle i, leaving at ``t0 + departure_window[0]`` at its full speed, reaches the target at
    T when ``|G(T) - start_i| <= speed_i (T - t0 - d_i)``; currents are ignored (this is only
    the iteration's start). Searched on ``steps`` times over ``horizon`` seconds; when no time
    there works (a target faster than a vehicle and running away), the slowest straight run to
    where the target is now.

    Parameters
    ----------
    problem : RendezvousProblem
        The fleet at ``problem.t0``.
    target : MovingTarget
        The target.
    horizon : float
        How far ahead to search (s).
    steps : int
        Times tried.

    Returns
    -------
    float
        The absolute time, s.
    """
    t0, dims = problem.t0, problem.world.dims
    times = t0 + np.linspace(0.0, horizon, steps)
    xy = np.stack([target.predict(float(t)) for t in times])                     # (K, 2)
    ok = np.ones(len(times), dtype=bool)
    for v in problem.vehicles:
        start = np.asarray(v.start, float)
        goal = np.zeros((len(times), dims))
        goal[:, :2] = xy
        reach = np.linalg.norm(goal - start[None, :dims], axis=1)
        ok &= reach <= v.speed * (times - t0 - v.departure_window[0])
    if ok.any():
        return float(times[int(np.argmax(ok))])
    now = target_point(target, t0, dims)
    return t0 + max(float(np.linalg.norm(now - np.asarray(v.start, float)[:dims])) / v.speed
                    + v.departure_window[0] for v in problem.vehicles)


def meeting_time(problem: RendezvousProblem, plan: RendezvousPlan) -> float:
    """When a plan has the fleet together: t0 plus the last arrival (departure plus travel)."""
    return problem.t0 + max(plan.arrivals().values())


@dataclass(frozen=True, eq=False)
class Intercept:
    """How the plan to a moving target was found.

    Attributes
    ----------
    point : numpy.ndarray
        (d,) the point planned to: the target's predicted position at ``aimed_at``.
    aimed_at : float
        The meeting time the point was predicted for (s).
    meet_time : float
        The plan's meeting time (s); nan when the plan is infeasible.
    gap : float
        The distance (m) from ``point`` to the target's predicted position at ``meet_time``
        (how far the fleet would be from the target when it arrives); nan when infeasible.
    rounds : int
        Plans made.
    tolerance : float
        The gap (m) the iteration stopped at (:func:`plan_intercept`'s).
    """

    point: np.ndarray
    aimed_at: float
    meet_time: float
    gap: float
    rounds: int
    tolerance: float

    @property
    def converged(self) -> bool:
        """Whether the last plan is feasible and meets the target within ``tolerance`` (not
        only: the rounds ran out)."""
        return self.gap <= self.tolerance        # False for nan (an infeasible plan)


def plan_intercept(problem: RendezvousProblem, target: MovingTarget,
                   plan: Callable[[RendezvousProblem, int], tuple[RendezvousPlan, Result]],
                   tolerance: float, rounds: int = 4, horizon: float | None = None,
                   aim: float | None = None) -> tuple[RendezvousPlan, Result, Intercept]:
    """Plan the fleet to meet a moving target (the module docstring's iteration).

    Parameters
    ----------
    problem : RendezvousProblem
        The fleet, the world and the terms (the scheme is replaced by ``fixed``).
    target : MovingTarget
        The target as last reported.
    plan : callable
        ``plan(problem, k)`` plans round k and returns the plan and whatever the caller wants
        back (the coordinator: the re-planning state); rounds after the first start from
        the previous one's population when the caller keeps it.
    tolerance : float
        Stop once the target at the plan's meeting time is this close to the point (m).
    rounds : int
        At most this many plans.
    horizon : float, optional
        The search horizon of :func:`first_meeting` (s); default: three times the slowest
        straight run across the operating area's diagonal.
    aim : float, optional
        The meeting time to aim at first (the previous plan's, when re-planning); default
        :func:`first_meeting`.

    Returns
    -------
    tuple of (RendezvousPlan, object, Intercept)
        The last plan, what ``plan`` returned with it, and how it was found.
    """
    if rounds < 1:
        raise ValueError(f"rounds must be >= 1, got {rounds}")
    world, dims = problem.world, problem.world.dims
    if horizon is None:
        assert world.lower is not None and world.upper is not None   # set by World
        diagonal = float(np.linalg.norm(world.upper[:2] - world.lower[:2]))
        horizon = 3.0 * diagonal / min(v.speed for v in problem.vehicles)
    t_aim = aim if aim is not None and aim > problem.t0 else first_meeting(problem, target,
                                                                         horizon)
    previous: tuple[float, float] | None = None     # (aim, h) of the round before
    for k in range(rounds):
        point = target_point(target, t_aim, dims)
        terms = replace(problem.terms, scheme=RendezvousScheme.FIXED,
                        point=tuple(float(x) for x in point))
        result, extra = plan(replace(problem, terms=terms, target_at_centre=True), k)
        if not result.feasible:
            return result, extra, Intercept(point, t_aim, math.nan, math.nan, k + 1, tolerance)
        meet = meeting_time(problem, result)
        gap = float(np.linalg.norm(target_point(target, meet, dims) - point))
        if gap <= tolerance or k == rounds - 1:
            return result, extra, Intercept(point, t_aim, meet, gap, k + 1, tolerance)
        t_aim, previous = next_aim(t_aim, meet - t_aim, previous, problem.t0), (t_aim, meet - t_aim)
    raise AssertionError("unreachable")


def next_aim(aim: float, h: float, previous: tuple[float, float] | None, t0: float) -> float:
    """The next meeting time to aim at, from this round's aim and h = meeting - aim.

    The secant through the previous round's (aim, h) when its slope dh/dT is a clear descent
    (below -0.05: the meeting time moves less than the aim does, as when the vehicles are
    faster than the target), else the fixed-point step aim + h; never before t0."""
    step = aim + h
    if previous is not None and previous[0] != aim:
        slope = (h - previous[1]) / (aim - previous[0])
        if slope < -0.05:
            step = aim - h / slope
    return max(step, t0)


def replan_to_target(problem: RendezvousProblem, target: MovingTarget,
                     state: FleetReplanState | None, settings: PathSettings,
                     first: OptimiserSettings, later: OptimiserSettings,
                     rng: np.random.Generator, tolerance: float, aim: float | None = None,
                     rounds: int = 4) -> tuple[FleetReplan, Intercept]:
    """The fleet re-planned (:func:`~coordinator.planning.fleet_replanning.replan_rendezvous`)
    to meet ``target``: :func:`plan_intercept` with each round starting from the previous
    round's population (the first from ``state``), the first round on ``first``'s budget and
    the later ones on ``later``'s.

    Parameters
    ----------
    problem : RendezvousProblem
        The fleet at ``problem.t0``.
    target : MovingTarget
        The target as last reported.
    state : FleetReplanState or None
        The previous cycle's population (None: the first plan).
    settings : PathSettings
        The path representation.
    first, later : OptimiserSettings
        The budgets of the first and of the later rounds.
    rng : numpy.random.Generator
        The source of every draw.
    tolerance, aim, rounds
        As :func:`plan_intercept` takes them.

    Returns
    -------
    tuple of (FleetReplan, Intercept)
        The last round's re-plan (its state for the next cycle) and how it was found.
    """
    held = [state]

    def one(p: RendezvousProblem, k: int) -> tuple[RendezvousPlan, FleetReplan]:
        replanned = replan_rendezvous(p, held[0], settings, first if k == 0 else later, rng)
        held[0] = replanned.state
        return replanned.plan, replanned

    _, replanned, how = plan_intercept(problem, target, one, tolerance, rounds, aim=aim)
    return replanned, how
