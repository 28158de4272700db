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
from coordinator.planning.rendezvous import (DSSDEncoding, FleetVehicle, RendezvousPlan,
                                             RendezvousProblem, encode, plan_rendezvous)
from coordinator.planning.replanning import SCHEMES, ReplanScheme


@dataclass(frozen=True, eq=False)
class FleetReplanState:
    """A cycle's DSSD population in world coordinates, for the next cycle to reuse.

    Attributes
    ----------
    ids : tuple of str
        The vehicle ids in particle order.
    control_points : numpy.ndarray
        (P, n, m, d) every vehicle's control points, per particle.
    points : numpy.ndarray
        (P, d) the rendezvous points.
    speeds, departures : numpy.ndarray
        (P, n) speed fractions and departure delays (s).
    cycle : int
        Cycles since the first plan.
    """

    ids: tuple[str, ...]
    control_points: np.ndarray
    points: np.ndarray
    speeds: np.ndarray
    departures: np.ndarray
    cycle: int = 0


@dataclass(frozen=True, eq=False)
class FleetReplan:
    """The fleet's re-planned rendezvous.

    Attributes
    ----------
    plan : RendezvousPlan
        The plan.
    state : FleetReplanState
        For the next cycle.
    kept, total : int
        Control points of the previous population kept, and in all.
    """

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


def _reused_points(enc: DSSDEncoding, points: np.ndarray, fresh: np.ndarray,
                   out: np.ndarray) -> None:
    """Write the previous absolute rendezvous points (P, d) into ``out``'s point block in the
    new parametrisation (5-7 or 5-8), where they fall inside its bounds; elsewhere the block
    keeps the ``fresh`` draw."""
    block = enc.point_block
    n_point = enc.point_lower.size
    if not n_point:
        return
    if enc.problem.terms.scheme == "optimized-full-scale":
        q = points[:, :n_point]
    else:
        rel = points - enc.centre
        rho = np.linalg.norm(rel, axis=1)
        theta = np.arctan2(rel[:, 1], rel[:, 0]) % (2 * np.pi)
        cols = [rho, theta]
        if n_point == 3:
            cols.append(np.arccos(np.clip(np.divide(rel[:, 2], rho, out=np.zeros_like(rho),
                                                    where=rho > 0), -1, 1)))
        q = np.stack(cols, axis=1)
    ok = np.all((q >= enc.point_lower) & (q <= enc.point_upper), axis=1)
    out[:, block] = np.where(ok[:, None], q, fresh[:, block])


def _shell_coordinates(enc: DSSDEncoding, vehicle: FleetVehicle, controls: np.ndarray,
                       goals: np.ndarray) -> np.ndarray:
    """Control points (P, m, d) in world coordinates as the encoding's relative shell
    coordinates (P, m, k) about ``vehicle``'s start and its slot ``goals`` (P, d) (5.5):
    (s / l, theta - theta_G[, phi - phi_G])."""
    k = enc.k
    delta = goals - vehicle.start
    dist = np.maximum(np.linalg.norm(delta, axis=1), 1e-9)
    heading = np.arctan2(delta[:, 1], delta[:, 0])
    rel = controls - vehicle.start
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
    return coords


def _reused_controls(enc: DSSDEncoding, index: int, controls: np.ndarray, goals: np.ndarray,
                     out: np.ndarray) -> int:
    """Write the previous control points (P, m, d) of vehicle ``index`` into its control block
    of ``out``, shell by shell; returns how many were kept.

    The shells are relative (s / l): as the vehicle closes in they widen, so an old control
    point may now belong to another shell. Each new shell takes the first old point of the
    particle that lies inside it (points behind the vehicle fall outside every shell and are
    dropped); a shell left empty keeps ``out``'s fresh draw (4-2, 4-3).
    """
    count = len(out)
    m, k = enc.shell_lower.shape
    coords = _shell_coordinates(enc, enc.problem.vehicles[index], controls,
                                enc.targets(goals)[:, index])
    lo, hi = enc.shell_lower[None, :, None], enc.shell_upper[None, :, None]
    inside = np.all((coords[:, None] >= lo) & (coords[:, None] <= hi), axis=3)  # (P, m, m)
    has = inside.any(axis=2)
    chosen = coords[np.arange(count)[:, None], inside.argmax(axis=2)]
    block = enc.control_block(index)
    fresh = out[:, block].reshape(count, m, k)
    out[:, block] = np.where(has[:, :, None], chosen, fresh).reshape(count, -1)
    return int(has.sum())


def _reused_fleet(enc: DSSDEncoding, previous: FleetReplanState, count: int,
                  rng: np.random.Generator) -> tuple[np.ndarray, int, int]:
    """Re-express the previous fleet population in the new particle layout (Algorithm 4.1).

    Every particle's rendezvous point, then every vehicle's control points about its new
    position and the particle's point (5.5's relative shells), its speed fraction and its
    departure are kept where inside the new bounds, and regenerated (4-2, 4-3) where not or
    where the vehicle is new to the fleet.

    Parameters
    ----------
    enc : DSSDEncoding
        The new cycle's particle layout and bounds.
    previous : FleetReplanState
        The previous cycle's population in world coordinates.
    count : int
        Particles to return; the previous ones are repeated in order when fewer.
    rng : numpy.random.Generator
        Draws the regenerated values.

    Returns
    -------
    tuple of (numpy.ndarray, int, int)
        The particles (count, D), the control points kept and the control points in all.
    """
    fresh = enc.initial(count, rng)
    lower, upper = enc.lower, enc.upper
    take = np.arange(count) % len(previous.points)
    out = fresh.copy()
    _reused_points(enc, previous.points[take], fresh, out)
    goals = enc.points(out)
    kept = 0
    index = {vid: i for i, vid in enumerate(previous.ids)}
    for i, vehicle in enumerate(enc.problem.vehicles):
        j = index.get(vehicle.id)
        if j is None:
            continue
        kept += _reused_controls(enc, i, previous.control_points[take, j], goals, out)
        # Speed fraction and departure: kept where still inside their windows.
        for col, prev in ((enc.speed_column(i), previous.speeds[take, j]),
                          (enc.departure_column(i),
                           np.zeros(count) if previous.departures.size == 0
                           else previous.departures[take, j])):
            ok = (prev >= lower[col]) & (prev <= upper[col])
            out[:, col] = np.where(ok, prev, fresh[:, col])
    return out, kept, count * enc.n_vehicles * enc.shell_lower.shape[0]


def replan_rendezvous(problem: RendezvousProblem, state: FleetReplanState | None,
                      settings: PathSettings, optimiser: OptimiserSettings,
                      rng: np.random.Generator,
                      scheme: str = ReplanScheme.REPLAN) -> FleetReplan:
    """Re-plan the fleet's rendezvous from every vehicle's current (predicted) state.

    The point (a ``fixed`` one may move) and the speeds are chosen again by DSSD-QPSO
    (chapter 5). Vehicles are matched by id; a vehicle new to the fleet gets fresh control
    points. A vehicle inside an obstacle's keep-out region plans its way out (its plan is
    flagged infeasible with the violation) rather than failing the fleet.

    Parameters
    ----------
    problem : RendezvousProblem
        The fleet with every vehicle's ``start`` at its position at ``problem.t0`` (= t + dt).
    state : FleetReplanState or None
        The previous cycle's population; None for the first plan.
    settings : PathSettings
        The path representation.
    optimiser : OptimiserSettings
        The population optimiser and this cycle's budget.
    rng : numpy.random.Generator
        The source of every draw.
    scheme : str
        "replan": start from the previous population (Algorithm 4.1); "reactive": draw it
        afresh (4.3.1).

    Returns
    -------
    FleetReplan
        The plan, the state for the next cycle and how much of the population was kept.
    """
    if scheme not in SCHEMES:
        raise ValueError(f"unknown re-planning scheme {scheme!r}; valid: {', '.join(SCHEMES)}")
    enc = encode(problem, settings)
    initial, kept, total = None, 0, 0
    if state is not None and scheme == ReplanScheme.REPLAN:
        initial, kept, total = _reused_fleet(enc, state, optimiser.population, rng)
    plan = plan_rendezvous(problem, settings, optimiser, rng, initial=initial,
                           start_in_obstacle=True)
    population = plan.population if plan.population is not None else enc.initial(2, rng)
    new_state = _fleet_state(enc, population, 0 if state is None else state.cycle + 1)
    return FleetReplan(plan, new_state, kept, total)
