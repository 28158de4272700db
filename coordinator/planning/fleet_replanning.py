"""On-line re-planning of the fleet's rendezvous (thesis chapter 4 applied to chapter 5).

Every cycle the coordinator re-plans the rendezvous from each vehicle's predicted state with
DSSD-QPSO (:mod:`coordinator.planning.rendezvous`). Under the ``"replan"`` scheme the previous
cycle's population is carried over (Algorithm 4.1): each particle's rendezvous point, control
points, speed fractions and departures are re-expressed in the new particle layout about the
vehicles' new positions and kept where they fall inside the new bounds; the ``"reactive"``
scheme (4.3.1) draws the population afresh. The single-vehicle re-planner is
:mod:`coordinator.planning.replanning`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coordinator.planning.path import PathSettings
from coordinator.planning.population import OptimiserSettings
from coordinator.planning.rendezvous import (DSSDEncoding, RendezvousPlan, RendezvousProblem,
                                             encode, plan_rendezvous)
from coordinator.planning.replanning import SCHEMES


@dataclass(frozen=True, eq=False)
class FleetReplanState:
    """The previous cycle's DSSD population in world coordinates: per particle, every
    vehicle's control points (P, n, m, d), the rendezvous point (P, d), speed fractions and
    departures (P, n), and the vehicle ids in particle order."""

    ids: tuple[str, ...]
    control_points: np.ndarray
    points: np.ndarray
    speeds: np.ndarray
    departures: np.ndarray
    cycle: int = 0


@dataclass(frozen=True, eq=False)
class FleetReplan:
    """The fleet's re-planned rendezvous, the state for the next cycle, and how many control
    points of the previous population were kept."""

    plan: RendezvousPlan
    state: FleetReplanState
    kept: int
    total: int


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2 * np.pi) - np.pi


def _fleet_state(enc: DSSDEncoding, particles: np.ndarray, cycle: int) -> FleetReplanState:
    goals = enc.points(particles)
    polygons = enc.polygons(particles, goals)
    return FleetReplanState(tuple(v.id for v in enc.problem.vehicles), polygons[:, :, 1:-1].copy(),
                            goals, enc.speed_fractions(particles).copy(),
                            enc.departures(particles).copy(), cycle)


def _reused_fleet(enc: DSSDEncoding, previous: FleetReplanState, count: int,
                  rng: np.random.Generator) -> tuple[np.ndarray, int, int]:
    """The previous fleet population re-expressed about every vehicle's new position and the
    particle's point (5.5's relative shells), filtered into the new bounds (Algorithm 4.1):
    kept where inside, regenerated (4-2, 4-3) where not or where the vehicle is new."""
    problem = enc.problem
    d = problem.dims
    fresh = enc.initial(count, rng)
    lower, upper = enc.lower, enc.upper
    take = np.arange(count) % len(previous.points)
    out = fresh.copy()
    n_ctrl = enc.n_vehicles * enc.shell_lower.size
    n_point = enc.point_lower.size
    # The rendezvous point: the previous absolute point in the new parametrisation.
    pts = previous.points[take]
    if n_point:
        if problem.scheme == "optimized-full-scale":
            q = pts[:, :n_point]
        else:
            rel = pts - enc.centre
            rho = np.linalg.norm(rel, axis=1)
            theta = np.arctan2(rel[:, 1], rel[:, 0]) % (2 * np.pi)
            cols = [rho, theta]
            if n_point == 3:
                cols.append(np.arccos(np.clip(np.divide(rel[:, 2], rho, out=np.zeros_like(rho),
                                                        where=rho > 0), -1, 1)))
            q = np.stack(cols, axis=1)
        sl = slice(n_ctrl, n_ctrl + n_point)
        ok = np.all((q >= lower[sl]) & (q <= upper[sl]), axis=1)
        out[:, sl] = np.where(ok[:, None], q, fresh[:, sl])
    goals = enc.points(out)
    m, k = enc.shell_lower.shape
    kept = 0
    index = {vid: i for i, vid in enumerate(previous.ids)}
    for i, vehicle in enumerate(problem.vehicles):
        j = index.get(vehicle.id)
        if j is None:
            continue
        c = previous.control_points[take, j]                          # (P, m, d)
        delta = goals - vehicle.start
        dist = np.maximum(np.linalg.norm(delta, axis=1), 1e-9)
        heading = np.arctan2(delta[:, 1], delta[:, 0])
        rel = c - vehicle.start
        s = np.linalg.norm(rel, axis=2)
        cols = [s / dist[:, None], _wrap(np.arctan2(rel[:, :, 1], rel[:, :, 0]) - heading[:, None])]
        if k == 3:
            polar = np.arccos(np.clip(delta[:, 2] / dist, -1, 1))
            phi = np.arccos(np.clip(np.divide(rel[:, :, 2], s, out=np.zeros_like(s), where=s > 0),
                                    -1, 1))
            cols.append(phi - polar[:, None])
        coords = np.stack(cols, axis=2)                               # (P, m, k)
        if k == 3 and vehicle.kind == "asv":   # an ASV's polar offset is unused: keep it in bounds
            coords[:, :, 2] = 0.5 * (enc.shell_lower[:, 2] + enc.shell_upper[:, 2])
        # The shells are relative (s / l): as the vehicle closes in they widen, so an old
        # control point may now belong to another shell. Each new shell takes the first old
        # point of the particle that lies inside it (points behind the vehicle fall outside
        # every shell and are dropped); a shell left empty is regenerated.
        lo, hi = enc.shell_lower[None, :, None], enc.shell_upper[None, :, None]
        inside = np.all((coords[:, None] >= lo) & (coords[:, None] <= hi), axis=3)  # (P, m, m)
        has = inside.any(axis=2)
        chosen = coords[np.arange(count)[:, None], inside.argmax(axis=2)]
        sl = slice(i * m * k, (i + 1) * m * k)
        block = out[:, sl].reshape(count, m, k)
        out[:, sl] = np.where(has[:, :, None], chosen, block).reshape(count, -1)
        kept += int(has.sum())
        # Speed fraction and departure: kept where still inside their windows.
        for col, prev in ((n_ctrl + n_point + i, previous.speeds[take, j]),
                          (n_ctrl + n_point + enc.n_vehicles + i,
                           np.zeros(count) if previous.departures.size == 0
                           else previous.departures[take, j])):
            ok = (prev >= lower[col]) & (prev <= upper[col])
            out[:, col] = np.where(ok, prev, fresh[:, col])
    return out, kept, count * enc.n_vehicles * m


def replan_rendezvous(problem: RendezvousProblem, state: FleetReplanState | None,
                      settings: PathSettings, optimiser: OptimiserSettings,
                      rng: np.random.Generator, scheme: str = "replan") -> FleetReplan:
    """Re-plan the fleet's rendezvous from every vehicle's current (predicted) state: the
    vehicles' ``start`` are their positions at ``problem.t0`` (= t + dt), and the point (a
    ``fixed`` one may move) and speeds are chosen again by DSSD-QPSO (chapter 5), starting
    from the previous cycle's population (Algorithm 4.1) unless ``scheme`` is "reactive" or
    there is no ``state``. Vehicles are matched by id; a vehicle new to the fleet gets fresh
    control points. A vehicle inside an obstacle's keep-out region plans its way out (its
    plan is flagged infeasible with the violation) rather than failing the fleet."""
    if scheme not in SCHEMES:
        raise ValueError(f"unknown re-planning scheme {scheme!r}; valid: {', '.join(SCHEMES)}")
    enc = encode(problem, settings)
    initial, kept, total = None, 0, 0
    if state is not None and scheme == "replan":
        initial, kept, total = _reused_fleet(enc, state, optimiser.population, rng)
    plan = plan_rendezvous(problem, settings, optimiser, rng, initial=initial,
                           start_in_obstacle=True)
    population = plan.population if plan.population is not None else enc.initial(2, rng)
    new_state = _fleet_state(enc, population, 0 if state is None else state.cycle + 1)
    return FleetReplan(plan, new_state, kept, total)
