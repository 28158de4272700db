"""Rendezvous planning for a fleet: DSSD-QPSO with the rendezvous point and the speeds as
decision variables (thesis chapter 5).

A particle (Figure 5.3) holds, for every vehicle, m control points in that vehicle's own shells
(the distributed shell space decomposition of 5.5), then the rendezvous point's coordinates
(when the scheme optimises it), then the speed module: one operational-speed fraction per
vehicle (5.4.2). The shells are stored *relative* to the particle's own rendezvous point: a
control point is (s / l, theta - theta_G[, phi - phi_G]) with l the distance from the vehicle's
start to the particle's point and theta_G, phi_G its heading; so each particle's shells follow
its point, and the bounds stay fixed boxes for the optimiser.

Rendezvous point schemes (5.4.1): ``fixed`` (given), ``centroid`` (5-5), ``mass-centre``
(5-6), ``optimized-full-scale`` (5-7: anywhere in the box spanned by the starts) and
``optimized-mass-centre`` (5-8: within radius R of the mass centre). With an ASV in the fleet
the point is at the surface (z = 0), and an ASV's control points stay at z = 0.

Cost (5-2)..(5-4): F = M + p S + the infeasibility penalties of
:mod:`coordinator.planning.cost`, with M the sum of travel times and S the sum of waits for
the last arrival; energy (5-9), (5-10) and waiting energy (5-11) are reported.

Slots: with a separation, each vehicle's path ends at its own slot about the point
(:mod:`coordinator.planning.slots`: the ASV on the point, the AUVs on a ring), assigned once
per problem about the scheme's deterministic point and carried along with each particle's
point; M, S and E are measured to the slots.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from enum import StrEnum

import numba
import numpy as np

from coordinator.planning.bspline import path_points, subdivision_band
from coordinator.planning.cost import evaluate_polygons, fitness
from coordinator.planning.decomposition import decompose
from coordinator.planning.path import PathPlan, PathSettings, finish_plan, infeasible_plan
from coordinator.planning.path import PathProblem
from coordinator.planning.population import OnIteration, OptimiserSettings
from coordinator.planning.slots import assign_slots
from protocols.vehicles import VehicleKind
from sim_ocean.model.obstacles import Obstacles
from sim_ocean.model.world import World



class RendezvousScheme(StrEnum):
    """Where the fleet meets (5.4.1; the module docstring)."""

    FIXED = "fixed"
    CENTROID = "centroid"                               # (5-5)
    MASS_CENTRE = "mass-centre"                         # (5-6)
    OPTIMIZED_FULL_SCALE = "optimized-full-scale"       # (5-7)
    OPTIMIZED_MASS_CENTRE = "optimized-mass-centre"     # (5-8)

    @property
    def optimised(self) -> bool:
        """The point is a decision variable of the optimiser."""
        return self in (RendezvousScheme.OPTIMIZED_FULL_SCALE,
                        RendezvousScheme.OPTIMIZED_MASS_CENTRE)


DEFAULT_SPEED_WINDOW = (0.9, 1.0)


@dataclass(frozen=True, eq=False)
class FleetVehicle:
    """One vehicle of the fleet.

    Attributes
    ----------
    id : str
        The vehicle's id.
    start : numpy.ndarray
        (d,) where it starts (at t0).
    speed : float
        Full water speed (m/s).
    kind : str
        "auv", or "asv" (stays at the surface).
    speed_window : tuple of float
        The fractions of full speed it may choose (5.4.2).
    drag_constant : float
        K of (5-9).
    departure_window : tuple of float
        Earliest and latest departure, s after t0 (6.3.3).
    """

    id: str
    start: np.ndarray
    speed: float
    kind: VehicleKind = VehicleKind.AUV
    speed_window: tuple[float, float] = DEFAULT_SPEED_WINDOW
    drag_constant: float = 1.0
    departure_window: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", np.asarray(self.start, dtype=float))
        lo, hi = self.speed_window
        if not self.speed > 0:
            raise ValueError(f"vehicle {self.id}: speed must be > 0, got {self.speed}")
        if not 0.0 < lo <= hi:
            raise ValueError(f"vehicle {self.id}: speed window {self.speed_window} needs "
                             "0 < min <= max")
        d_lo, d_hi = self.departure_window
        if not 0.0 <= d_lo <= d_hi:
            raise ValueError(f"vehicle {self.id}: departure window {self.departure_window} needs "
                             "0 <= earliest <= latest (seconds after t0)")


@dataclass(frozen=True, kw_only=True)
class RendezvousTerms:
    """Where and how the fleet meets (a scenario's ``[rendezvous]``, thesis 5.4).

    ``scheme`` chooses the point (5.4.1; ``point`` is the ``fixed`` one's), ``search_radius``
    is R of (5-8) (None: :func:`default_search_radius`), ``waiting_weight`` is p of (5-2),
    ``optimise_speed`` makes the speeds decision variables (5.4.2), and ``separation`` (m) is
    kept between vehicles at the same time (5-1) outside the final approach, within
    ``approach_radius`` of the point (None: five separations). Built by keyword only.
    """

    scheme: RendezvousScheme = RendezvousScheme.OPTIMIZED_MASS_CENTRE
    point: tuple[float, ...] | None = None
    search_radius: float | None = None
    waiting_weight: float = 1.0
    optimise_speed: bool = True
    separation: float = 0.0
    approach_radius: float | None = None

    def __post_init__(self) -> None:
        if self.scheme not in tuple(RendezvousScheme):
            raise ValueError(f"unknown rendezvous scheme {self.scheme!r}; "
                             f"valid: {', '.join(RendezvousScheme)}")
        object.__setattr__(self, "scheme", RendezvousScheme(self.scheme))
        if self.point is not None:
            object.__setattr__(self, "point", tuple(float(v) for v in self.point))
        if self.scheme == RendezvousScheme.FIXED and self.point is None:
            raise ValueError("the fixed scheme needs a rendezvous point")
        if self.separation < 0:
            raise ValueError(f"separation must be >= 0, got {self.separation}")

    @property
    def approach(self) -> float:
        """Within this distance of the point the separation constraint is lifted (the final
        approach); default five separations."""
        return self.approach_radius if self.approach_radius is not None else 5.0 * self.separation


@dataclass(frozen=True, eq=False, kw_only=True)
class RendezvousProblem:
    """Bring ``vehicles`` together through ``world`` on the given ``terms``, planning at
    ``t0`` (s). Built by keyword only.

    ``held_slots`` (id -> offset from the point, m) are slots already given out: a vehicle of
    the problem listed there keeps its slot, and the slots of vehicles outside the problem (an
    arrived one keeping station) are kept clear; the others get slots by
    :func:`coordinator.planning.slots.assign_slots`. ``target_at_centre``: the point is a
    moving target's predicted position (:mod:`coordinator.planning.intercept`), and the ship
    there takes the centre, so every vehicle's slot is on the ring about it.
    """

    world: World
    vehicles: tuple[FleetVehicle, ...]
    terms: RendezvousTerms = field(default_factory=RendezvousTerms)
    t0: float = 0.0
    held_slots: Mapping[str, np.ndarray] | None = None
    target_at_centre: bool = False

    def __post_init__(self) -> None:
        if not self.vehicles:
            raise ValueError("a rendezvous needs at least one vehicle")

    @property
    def dims(self) -> int:
        return self.world.dims

    @property
    def surface(self) -> bool:
        """True when the point must be at the surface (an ASV takes part, or the world is 2D)."""
        return self.dims == 2 or any(v.kind == VehicleKind.ASV for v in self.vehicles)

    def starts(self) -> np.ndarray:
        return np.stack([v.start for v in self.vehicles])

    def speeds(self) -> np.ndarray:
        return np.array([v.speed for v in self.vehicles])

    def slot_offsets(self, point: np.ndarray) -> np.ndarray:
        """(n, d) each vehicle's slot offset from the rendezvous point (zeros without a
        separation), assigned about ``point`` (:func:`~coordinator.planning.slots.assign_slots`)
        with the ``held_slots`` kept."""
        index = {v.id: i for i, v in enumerate(self.vehicles)}
        held: dict[int, np.ndarray] = {}
        outside = -1
        for vid, offset in (self.held_slots or {}).items():
            if vid in index:
                held[index[vid]] = np.asarray(offset, dtype=float)
            else:
                held[outside] = np.asarray(offset, dtype=float)
                outside -= 1
        return assign_slots(point, self.starts(), self.speeds(),
                            [v.kind for v in self.vehicles], self.terms.separation, held,
                            self.target_at_centre)


def centroid(starts: np.ndarray) -> np.ndarray:
    """The centroid of the starts, (5-5).

    Parameters
    ----------
    starts : numpy.ndarray
        (n, d) start positions.

    Returns
    -------
    numpy.ndarray
        (d,) their mean.
    """
    return np.asarray(starts, dtype=float).mean(axis=0)


def mass_centre(starts: np.ndarray, speeds: np.ndarray) -> np.ndarray:
    """The mass centre of the starts, (5-6), each weighted by its vehicle's speed.

    Parameters
    ----------
    starts : numpy.ndarray
        (n, d) start positions.
    speeds : numpy.ndarray
        (n,) the vehicles' speeds.

    Returns
    -------
    numpy.ndarray
        (d,) the weighted mean.
    """
    w = np.asarray(speeds, dtype=float)
    return (np.asarray(starts, dtype=float) * w[:, None]).sum(axis=0) / w.sum()


def base_point(problem: RendezvousProblem) -> np.ndarray:
    """The deterministic point of the scheme (the centre of the search for the optimised ones)."""
    return scheme_point(problem.terms, problem.starts(), problem.speeds(), problem.surface)


def scheme_point(terms: RendezvousTerms, starts: np.ndarray, speeds: np.ndarray,
                 surface: bool) -> np.ndarray:
    """The deterministic point of ``terms.scheme`` for vehicles at ``starts`` with ``speeds``:
    the fixed point, the centroid (5-5) or the mass centre (5-6); at z = 0 in 3D when
    ``surface`` (:attr:`RendezvousProblem.surface`)."""
    scheme = terms.scheme
    if scheme == RendezvousScheme.FIXED:
        g = np.asarray(terms.point, dtype=float)
    elif scheme in (RendezvousScheme.CENTROID, RendezvousScheme.OPTIMIZED_FULL_SCALE):
        g = centroid(starts)
    else:
        g = mass_centre(starts, speeds)
    if surface and g.size == 3:
        g = g.copy()
        g[2] = 0.0
    return g


def default_search_radius(problem: RendezvousProblem) -> float:
    """R of (5-8) when none is given.

    Parameters
    ----------
    problem : RendezvousProblem
        The problem.

    Returns
    -------
    float
        The mean distance from the starts to the mass centre (5-6) (m).
    """
    g = mass_centre(problem.starts(), problem.speeds())
    return float(np.mean(np.linalg.norm(problem.starts() - g, axis=1)))


@dataclass(frozen=True, eq=False)
class DSSDEncoding:
    """The particle layout of Figure 5.3 and its bounds (see the module docstring).

    A particle (D,) is, in order: every vehicle's control-point block (:meth:`control_block`,
    m k values in its relative shells), the rendezvous-point block (:attr:`point_block`, empty
    unless the scheme optimises the point), the speed block (:attr:`speed_block`, one speed
    fraction per vehicle, 5.4.2) and the departure block (:attr:`departure_block`, one delay
    per vehicle, 6.3.3).
    """

    problem: RendezvousProblem
    settings: PathSettings
    shell_lower: np.ndarray   # (m, k) normalised shell bounds, shared by every vehicle
    shell_upper: np.ndarray
    point_lower: np.ndarray   # bounds of the rendezvous-point variables (empty when fixed)
    point_upper: np.ndarray
    speed_lower: np.ndarray   # (n,) speed fractions
    speed_upper: np.ndarray
    depart_lower: np.ndarray  # (n,) departure delays after t0, s (6.3.3)
    depart_upper: np.ndarray
    centre: np.ndarray        # the scheme's deterministic point
    radius: float
    offsets: np.ndarray | None = None   # (n, d) each vehicle's slot offset from the point

    def targets(self, goals: np.ndarray) -> np.ndarray:
        """Where each vehicle's path ends: its slot about each particle's point.

        Parameters
        ----------
        goals : numpy.ndarray
            (P, d) the particles' rendezvous points (:meth:`points`).

        Returns
        -------
        numpy.ndarray
            (P, n, d) the point plus each vehicle's slot offset.
        """
        offsets = self.offsets if self.offsets is not None else \
            np.zeros((self.n_vehicles, goals.shape[1]))
        return goals[:, None, :] + offsets[None, :, :]

    @property
    def n_vehicles(self) -> int:
        """Vehicles n."""
        return len(self.problem.vehicles)

    @property
    def k(self) -> int:
        """Coordinates per control point: (s / l, theta) in 2D, (s / l, theta, phi) in 3D."""
        return self.shell_lower.shape[1]

    @property
    def control_size(self) -> int:
        """Values in one vehicle's control-point block: m control points times k coordinates."""
        return self.shell_lower.size

    def control_block(self, vehicle: int) -> slice:
        """The particle columns of one vehicle's control points, (m k) in shell order.

        Parameters
        ----------
        vehicle : int
            The vehicle's index in ``problem.vehicles``.

        Returns
        -------
        slice
            Columns ``vehicle * m k`` up to ``(vehicle + 1) * m k`` (Figure 5.3).
        """
        return slice(vehicle * self.control_size, (vehicle + 1) * self.control_size)

    @property
    def controls_block(self) -> slice:
        """The particle columns of every vehicle's control points, vehicle after vehicle."""
        return slice(0, self.n_vehicles * self.control_size)

    @property
    def point_block(self) -> slice:
        """The particle columns of the rendezvous-point variables (empty unless optimised)."""
        start = self.controls_block.stop
        return slice(start, start + self.point_lower.size)

    @property
    def speed_block(self) -> slice:
        """The particle columns of the speed module: one speed fraction per vehicle (5.4.2)."""
        start = self.point_block.stop
        return slice(start, start + self.n_vehicles)

    @property
    def departure_block(self) -> slice:
        """The particle columns of the departure delays after t0, one per vehicle (6.3.3)."""
        start = self.speed_block.stop
        return slice(start, start + self.n_vehicles)

    def speed_column(self, vehicle: int) -> int:
        """The particle column of one vehicle's speed fraction."""
        return self.speed_block.start + vehicle

    def departure_column(self, vehicle: int) -> int:
        """The particle column of one vehicle's departure delay."""
        return self.departure_block.start + vehicle

    @property
    def lower(self) -> np.ndarray:
        """(D,) the lower bound of every particle column, block by block."""
        return np.concatenate([np.tile(self.shell_lower.reshape(-1), self.n_vehicles),
                               self.point_lower, self.speed_lower, self.depart_lower])

    @property
    def upper(self) -> np.ndarray:
        """(D,) the upper bound of every particle column, block by block."""
        return np.concatenate([np.tile(self.shell_upper.reshape(-1), self.n_vehicles),
                               self.point_upper, self.speed_upper, self.depart_upper])

    def initial(self, count: int, rng: np.random.Generator) -> np.ndarray:
        """Particles drawn uniformly inside the bounds.

        Parameters
        ----------
        count : int
            Particles P.
        rng : numpy.random.Generator
            The source of the draws.

        Returns
        -------
        numpy.ndarray
            (P, D) particles.
        """
        lo, hi = self.lower, self.upper
        return lo + rng.random((count, lo.size)) * (hi - lo)

    def points(self, particles: np.ndarray) -> np.ndarray:
        """The rendezvous point of every particle (5.4.1).

        Parameters
        ----------
        particles : numpy.ndarray
            (P, D) particles.

        Returns
        -------
        numpy.ndarray
            (P, d) points: the scheme's centre, a point of the box (5-7), or G_m + R A of
            (5-8), held in the water column.
        """
        q = particles[:, self.point_block]
        p = len(particles)
        scheme = self.problem.terms.scheme
        if not scheme.optimised:
            return np.broadcast_to(self.centre, (p, self.centre.size)).copy()
        if scheme == RendezvousScheme.OPTIMIZED_FULL_SCALE:
            out = np.broadcast_to(self.centre, (p, self.centre.size)).copy()
            out[:, :q.shape[1]] = q
            return out
        # optimized-mass-centre (5-8): G = G_m + R A with R = rho, angles theta (and phi).
        rho, theta = q[:, 0], q[:, 1]
        out = np.broadcast_to(self.centre, (p, self.centre.size)).copy()
        if q.shape[1] == 3:
            phi = q[:, 2]
            out += np.stack([rho * np.cos(theta) * np.sin(phi), rho * np.sin(theta) * np.sin(phi),
                             rho * np.cos(phi)], axis=1)
            # The search ball (5-8) reaches far above the surface and below the seabed when R
            # exceeds the depth: keep the point in the water column, as the control points are.
            world = self.problem.world
            assert world.lower is not None and world.upper is not None   # set by World
            np.clip(out[:, 2], world.lower[2], world.upper[2], out=out[:, 2])
        else:
            out[:, 0] += rho * np.cos(theta)
            out[:, 1] += rho * np.sin(theta)
        return out

    def speed_fractions(self, particles: np.ndarray) -> np.ndarray:
        """Each vehicle's speed fraction (5.4.2).

        Parameters
        ----------
        particles : numpy.ndarray
            (P, D) particles.

        Returns
        -------
        numpy.ndarray
            (P, n) a view of the particles' speed block.
        """
        return particles[:, self.speed_block]

    def departures(self, particles: np.ndarray) -> np.ndarray:
        """Each vehicle's departure delay after t0 (6.3.3).

        Parameters
        ----------
        particles : numpy.ndarray
            (P, D) particles.

        Returns
        -------
        numpy.ndarray
            (P, n) delays (s), a view of the particles' departure block.
        """
        return particles[:, self.departure_block]

    def polygons(self, particles: np.ndarray, goals: np.ndarray) -> np.ndarray:
        """Every vehicle's control polygon, its shells relative to the particle's point (5.5).

        Parameters
        ----------
        particles : numpy.ndarray
            (P, D) particles.
        goals : numpy.ndarray
            (P, d) their rendezvous points (:meth:`points`).

        Returns
        -------
        numpy.ndarray
            (P, n, m + 2, d): each vehicle's start, control points and its slot, the shells
            radiating from the start towards the slot.
        """
        p = len(particles)
        m, k = self.shell_lower.shape
        d = self.problem.dims
        ctrl = particles[:, self.controls_block].reshape(p, self.n_vehicles, m, k)
        out = np.empty((p, self.n_vehicles, m + 2, d))
        targets = self.targets(goals)
        for i, vehicle in enumerate(self.problem.vehicles):
            delta = targets[:, i] - vehicle.start
            dist = np.linalg.norm(delta, axis=1)
            heading = np.arctan2(delta[:, 1], delta[:, 0])
            s = ctrl[:, i, :, 0] * dist[:, None]
            theta = heading[:, None] + ctrl[:, i, :, 1]
            if d == 2:
                offset = np.stack([s * np.cos(theta), s * np.sin(theta)], axis=2)
            else:
                polar = np.arccos(np.clip(np.divide(delta[:, 2], dist, out=np.zeros_like(dist),
                                                    where=dist > 0), -1.0, 1.0))
                if vehicle.kind == VehicleKind.ASV:    # horizontal shells: the ASV stays at z = 0
                    offset = np.stack([s * np.cos(theta), s * np.sin(theta), np.zeros_like(s)],
                                      axis=2)
                else:
                    phi = np.clip(polar[:, None] + ctrl[:, i, :, 2], 0.0, np.pi)
                    offset = np.stack([s * np.sin(phi) * np.cos(theta),
                                       s * np.sin(phi) * np.sin(theta), s * np.cos(phi)], axis=2)
            out[:, i, 0] = vehicle.start
            out[:, i, 1:-1] = vehicle.start + offset
            out[:, i, -1] = targets[:, i]
        if d == 3:
            # Ocean domains are flat (hundreds of metres deep, tens of km wide): shells that
            # open as far vertically as horizontally would leave the water column, so control
            # points are held inside it; the B-spline stays in their convex hull.
            z = out[:, :, 1:-1, 2]
            world = self.problem.world
            assert world.lower is not None and world.upper is not None   # set by World
            np.clip(z, world.lower[2], world.upper[2], out=z)
        return out


def encode(problem: RendezvousProblem, settings: PathSettings) -> DSSDEncoding:
    """The DSSD particle layout for a rendezvous problem (Figure 5.3).

    Parameters
    ----------
    problem : RendezvousProblem
        The fleet, the world and the point scheme.
    settings : PathSettings
        The path representation shared by every vehicle.

    Returns
    -------
    DSSDEncoding
        The layout and its bounds: the shells (3-16, 3-17) normalised by l, the point's box
        (5-7) or ball (5-8), the speed and departure windows.
    """
    d = problem.dims
    unit = np.zeros(d)
    unit[0] = 1.0
    shells = decompose(settings.decomposition, np.zeros(d), unit, settings.control_points,
                       settings.per_shell, settings.opening_angle)
    lower = shells.lower.copy()
    upper = shells.upper.copy()
    if d == 3:   # polar angles as offsets from the heading's own polar angle (pi/2 for +x)
        lower[:, 2] -= np.pi / 2
        upper[:, 2] -= np.pi / 2
    centre = base_point(problem)
    radius = 0.0
    terms = problem.terms
    scheme = terms.scheme
    starts = problem.starts()
    if scheme == RendezvousScheme.OPTIMIZED_FULL_SCALE:
        p_lo, p_hi = starts.min(axis=0), starts.max(axis=0)            # (5-7)
        if problem.surface and d == 3:
            p_lo, p_hi = p_lo[:2], p_hi[:2]
    elif scheme == RendezvousScheme.OPTIMIZED_MASS_CENTRE:
        radius = terms.search_radius if terms.search_radius is not None else \
            default_search_radius(problem)
        if d == 3 and not problem.surface:
            p_lo, p_hi = np.array([0.0, 0.0, 0.0]), np.array([radius, 2 * np.pi, np.pi])
        else:
            p_lo, p_hi = np.array([0.0, 0.0]), np.array([radius, 2 * np.pi])
    else:
        p_lo, p_hi = np.zeros(0), np.zeros(0)
    n = len(problem.vehicles)
    if terms.optimise_speed:
        s_lo = np.array([v.speed_window[0] for v in problem.vehicles])
        s_hi = np.array([v.speed_window[1] for v in problem.vehicles])
    else:
        s_lo = s_hi = np.ones(n)
    d_lo = np.array([v.departure_window[0] for v in problem.vehicles], dtype=float)
    d_hi = np.array([v.departure_window[1] for v in problem.vehicles], dtype=float)
    return DSSDEncoding(problem, settings, lower, upper, np.asarray(p_lo, float),
                        np.asarray(p_hi, float), s_lo, s_hi, d_lo, d_hi, centre, radius,
                        problem.slot_offsets(centre))


@dataclass(frozen=True, eq=False)
class FleetCost:
    """The fleet's cost, per particle and vehicle.

    Attributes
    ----------
    time : numpy.ndarray
        (P, n) travel times (s).
    violation : numpy.ndarray
        (P, n) violations (m): obstacles, land, area edge and no headway, plus crowding.
    crowding : numpy.ndarray
        (P, n) metres closer than the separation to another vehicle at the same time (5-1).
    speed : numpy.ndarray
        (P, n) water speeds (m/s).
    fitness : numpy.ndarray
        (P,) F of (5-2).
    """

    time: np.ndarray        # (P, n)
    violation: np.ndarray   # (P, n)
    crowding: np.ndarray    # (P, n)
    speed: np.ndarray       # (P, n) m/s
    fitness: np.ndarray     # (P,)


@numba.njit(parallel=True, cache=True)
def _separation(polygons: np.ndarray, first: np.ndarray,  # noqa: C901 (a numba kernel)
                weights: np.ndarray, clock: np.ndarray, targets: np.ndarray, separation: float,
                approach: float) -> np.ndarray:
    """Metres of each vehicle's path closer than ``separation`` to another vehicle at the same
    time, outside the final approach (the constraint of 5-1): a pair counts unless one of them
    is within ``approach`` of its own slot (``targets``, (P, n, d)). Vehicle b's position at
    a's sample times is interpolated along b's own samples.

    Pairs far apart are skipped, exactly: two paths whose bounding boxes are more than the
    separation apart are never checked, and neither vehicle moves faster than its fastest
    segment (length over time), so from a distance d at time tau the two cannot come within
    the separation before tau + (d - separation) / (v_a + v_b); the samples before that are
    not looked at (large fleets converge from far away: most pairs are kilometres apart)."""
    n_particles, n_vehicles, _, dims = polygons.shape
    n_samples = first.size
    band = weights.shape[1]
    out = np.zeros((n_particles, n_vehicles))
    for p in numba.prange(n_particles):
        # Every vehicle's samples once per particle (the banded subdivision matrix).
        pos = np.zeros((n_vehicles, n_samples, 3))
        vmax = np.zeros(n_vehicles)
        lo = np.full((n_vehicles, 3), math.inf)
        hi = np.full((n_vehicles, 3), -math.inf)
        for a in range(n_vehicles):
            for i in range(n_samples):
                for k in range(dims):
                    acc = 0.0
                    for b in range(band):
                        acc += weights[i, b] * polygons[p, a, first[i] + b, k]
                    pos[a, i, k] = acc
                    lo[a, k] = min(lo[a, k], acc)
                    hi[a, k] = max(hi[a, k], acc)
            for i in range(1, n_samples):
                step = 0.0
                for k in range(dims):
                    step += (pos[a, i, k] - pos[a, i - 1, k]) ** 2
                dt = clock[p, a, i] - clock[p, a, i - 1]
                v = math.sqrt(step) / dt if dt > 0 else (0.0 if step == 0 else math.inf)
                vmax[a] = max(vmax[a], v)
        for a in range(n_vehicles):
            pa = pos[a]
            for other in range(a + 1, n_vehicles):
                gap2 = 0.0
                for k in range(dims):
                    gap = max(lo[a, k] - hi[other, k], lo[other, k] - hi[a, k], 0.0)
                    gap2 += gap * gap
                if gap2 >= separation * separation:
                    continue
                pb = pos[other]
                vsum = vmax[a] + vmax[other]
                j = 0
                resume = -math.inf
                for i in range(1, n_samples):
                    tau = clock[p, a, i]
                    if tau > clock[p, other, n_samples - 1]:
                        break
                    if tau < resume:
                        continue
                    while j < n_samples - 2 and clock[p, other, j + 1] < tau:
                        j += 1
                    span = clock[p, other, j + 1] - clock[p, other, j]
                    w = (tau - clock[p, other, j]) / span if span > 0 else 0.0
                    w = min(max(w, 0.0), 1.0)
                    d2 = 0.0
                    g2a = 0.0
                    g2b = 0.0
                    for k in range(dims):
                        xb = pb[j, k] + w * (pb[j + 1, k] - pb[j, k])
                        d2 += (pa[i, k] - xb) ** 2
                        g2a += (pa[i, k] - targets[p, a, k]) ** 2
                        g2b += (xb - targets[p, other, k]) ** 2
                    if d2 >= separation * separation and 0.0 < vsum < math.inf:
                        resume = tau + (math.sqrt(d2) - separation) / vsum
                    if g2a < approach * approach or g2b < approach * approach:
                        continue
                    if d2 < separation * separation:
                        seg = 0.0
                        for k in range(dims):
                            seg += (pa[i, k] - pa[i - 1, k]) ** 2
                        seg = math.sqrt(seg)
                        out[p, a] += seg
                        out[p, other] += seg
    return out


def fleet_cost(encoding: DSSDEncoding, particles: np.ndarray) -> FleetCost:
    """Decode, subdivide and score every vehicle's path: F = M + p S + penalties (5-2).

    Parameters
    ----------
    encoding : DSSDEncoding
        The particle layout.
    particles : numpy.ndarray
        (P, D) particles.

    Returns
    -------
    FleetCost
        Per particle and vehicle; with the separation between vehicles (5-1) when the
        problem asks for one.
    """
    problem = encoding.problem
    settings = encoding.settings
    goals = encoding.points(particles)
    targets = encoding.targets(goals)
    polygons = encoding.polygons(particles, goals)
    p, n = polygons.shape[:2]
    speeds = encoding.speed_fractions(particles) * problem.speeds()[None, :]
    band = subdivision_band(settings.control_points + 2, settings.order, settings.samples)
    terms = problem.terms
    separate = terms.separation > 0 and n > 1
    departs = encoding.departures(particles)
    costs = evaluate_polygons(polygons.reshape(p * n, *polygons.shape[2:]), band,
                              speeds.reshape(-1), problem.world,
                              (problem.t0 + departs).reshape(-1), record=separate)
    time = costs.time.reshape(p, n)
    violation = costs.violation.reshape(p, n)
    crowding = np.zeros((p, n))
    if separate:
        assert costs.clock is not None   # recorded when separate
        crowding = _separation(np.ascontiguousarray(polygons), band.first, band.weights,
                               np.add(costs.clock.reshape(p, n, -1), departs[:, :, None],
                                      order="C"),   # one layout: one compiled signature
                               np.ascontiguousarray(targets),
                               float(terms.separation), float(terms.approach))
        violation = violation + crowding
        costs = replace(costs, violation=violation.reshape(-1))
    length = np.linalg.norm(targets - problem.starts()[None], axis=2)
    full = np.broadcast_to(problem.speeds()[None, :], (p, n))
    per_vehicle = fitness(costs, length.reshape(-1), full.reshape(-1)).reshape(p, n)
    arrival = departs + time
    waits = arrival.max(axis=1, keepdims=True) - arrival
    total = per_vehicle.sum(axis=1) + terms.waiting_weight * waits.sum(axis=1)   # (5-2)..(5-4)
    return FleetCost(time, violation, crowding, speeds, total)


class FleetFigures:
    """The figures of chapter 5 from ``plans`` (id -> PathPlan) and ``departures`` (id -> s
    after the mission start, or None): the one place they are computed."""

    plans: dict[str, PathPlan]
    departures: dict[str, float] | None

    @property
    def feasible(self) -> bool:
        return all(p.feasible for p in self.plans.values())

    @property
    def M(self) -> float:
        """(5-3): the sum of travel times."""
        return float(sum(p.travel_time for p in self.plans.values()))

    def arrivals(self) -> dict[str, float]:
        """Arrival times after the mission start: departure delay plus travel time."""
        dep = self.departures or {}
        return {k: dep.get(k, 0.0) + p.travel_time for k, p in self.plans.items()}

    def waits(self) -> dict[str, float]:
        """Each vehicle's wait for the last arrival."""
        arrivals = self.arrivals()
        last = max(arrivals.values())
        return {k: last - t for k, t in arrivals.items()}

    @property
    def S(self) -> float:
        """(5-4): the sum of waits for the last arrival."""
        return float(sum(self.waits().values()))

    @property
    def E(self) -> float:
        """(5-10): the fleet's propulsion energy."""
        return float(sum(p.energy for p in self.plans.values()))

    def waiting_energy(self, drag: dict[str, float]) -> float:
        """(5-11): e = sum V^3 K dT."""
        waits = self.waits()
        return float(sum(p.speed ** 3 * drag.get(k, 1.0) * waits[k]
                         for k, p in self.plans.items()))


@dataclass(frozen=True, eq=False)
class RendezvousPlan(FleetFigures):
    """The fleet's plan: the point, each vehicle's path and speed, and the figures of ch. 5.

    Attributes
    ----------
    point : numpy.ndarray
        (d,) the rendezvous point.
    plans : dict of str to PathPlan
        Each vehicle's path, by id.
    fitness : float
        F of (5-2).
    history : numpy.ndarray
        The best fitness before the first and after each iteration.
    iterations, evaluations : int
        Iterations run and particles scored.
    scheme : str
        The point scheme.
    search_radius : float
        R of (5-8) (0 for the other schemes).
    waiting_weight : float
        p of (5-2).
    crowding : dict of str to float or None
        Metres within the separation of another vehicle, by id.
    departures : dict of str to float or None
        Departure delays after t0 (s), by id.
    population : numpy.ndarray or None
        The final personal bests (P, D), for re-planning.
    slots : dict of str to numpy.ndarray or None
        Each vehicle's slot (d,), where its path ends (the point itself without a separation).
    """

    point: np.ndarray
    plans: dict[str, PathPlan]
    fitness: float
    history: np.ndarray
    iterations: int
    evaluations: int
    scheme: RendezvousScheme
    search_radius: float
    waiting_weight: float
    crowding: dict[str, float] | None = None
    departures: dict[str, float] | None = None
    population: np.ndarray | None = None   # the final personal bests (P, D), for re-planning
    slots: dict[str, np.ndarray] | None = None


def plan_rendezvous(problem: RendezvousProblem, settings: PathSettings,
                    optimiser: OptimiserSettings, rng: np.random.Generator,
                    on_iteration: OnIteration | None = None,
                    initial: np.ndarray | None = None,
                    start_in_obstacle: bool = False) -> RendezvousPlan:
    """Plan the fleet's rendezvous with DSSD and a population optimiser (chapter 5).

    Parameters
    ----------
    problem : RendezvousProblem
        The fleet, the world and the point scheme.
    settings : PathSettings
        The path representation shared by every vehicle.
    optimiser : OptimiserSettings
        The population optimiser and its budget.
    rng : numpy.random.Generator
        The source of every draw.
    on_iteration : callable, optional
        Called with (iteration, best fitness) after each iteration.
    initial : numpy.ndarray, optional
        (P, D) initial particles (on-line re-planning reuses the previous cycle's population,
        Algorithm 4.1); None draws them uniformly inside the bounds.
    start_in_obstacle : bool
        Allow a start inside an obstacle's keep-out region (on-line: the vehicle is there and
        plans its way out, the stretch inside counting as violation); otherwise such a start
        makes the plan infeasible.

    Returns
    -------
    RendezvousPlan
        The point, every vehicle's path, speed and departure, and the figures (5-2)..(5-4).
    """
    for v in problem.vehicles:
        check = replace(problem.world, obstacles=Obstacles.none()) if start_in_obstacle \
            else problem.world
        why = check.point_problem(v.start, problem.t0)
        if why:
            return _infeasible(problem, f"{v.id} start: {why}")
    enc = encode(problem, settings)

    def objective(particles: np.ndarray, bound: np.ndarray | None = None) -> np.ndarray:
        return fleet_cost(enc, particles).fitness

    if initial is None:
        initial = enc.initial(optimiser.population, rng)
    result = optimiser.minimise(objective, enc.lower, enc.upper, initial, rng, on_iteration)
    best = result.best[None]
    goals = enc.points(best)
    goal = goals[0]
    targets = enc.targets(goals)[0]
    polygons = enc.polygons(best, goals)[0]
    speeds = enc.speed_fractions(best)[0] * problem.speeds()
    departs = enc.departures(best)[0]
    crowded = fleet_cost(enc, best).crowding[0]
    plans = {}
    separate = problem.terms.separation > 0 and len(problem.vehicles) > 1
    for i, v in enumerate(problem.vehicles):
        sub = PathProblem(problem.world, v.start, targets[i], float(speeds[i]),
                          problem.t0 + float(departs[i]), v.drag_constant)
        why = problem.world.point_problem(targets[i], problem.t0)
        if why:
            where = f"rendezvous slot of {v.id}" if separate else "rendezvous point"
            plans[v.id] = infeasible_plan(sub, f"{where}: {why}")
            continue
        path = path_points(polygons[i], settings.order, settings.samples)
        plan = finish_plan(sub, path, polygons[i, 1:-1], result.history, result.iterations,
                           result.evaluations)
        if crowded[i] > 0 and plan.feasible:
            plan = replace(plan, feasible=False, violation=float(crowded[i]),
                           reason=f"{crowded[i]:.0f} m of the path within "
                                  f"{problem.terms.separation:g} m of another vehicle at the "
                                  "same time")
        plans[v.id] = plan
    return RendezvousPlan(goal, plans, float(result.best_fitness), result.history,
                          result.iterations, result.evaluations, problem.terms.scheme,
                          enc.radius, problem.terms.waiting_weight,
                          {v.id: float(crowded[i]) for i, v in enumerate(problem.vehicles)},
                          {v.id: float(departs[i]) for i, v in enumerate(problem.vehicles)},
                          result.pbest,
                          {v.id: targets[i].copy() for i, v in enumerate(problem.vehicles)})


def _infeasible(problem: RendezvousProblem, reason: str) -> RendezvousPlan:
    goal = base_point(problem)
    slots = goal[None, :] + problem.slot_offsets(goal)
    plans = {v.id: infeasible_plan(PathProblem(problem.world, v.start, slots[i], v.speed,
                                               problem.t0, v.drag_constant), reason)
             for i, v in enumerate(problem.vehicles)}
    return RendezvousPlan(goal, plans, float("inf"), np.zeros(0), 0, 0, problem.terms.scheme,
                          0.0, problem.terms.waiting_weight,
                          slots={v.id: slots[i].copy() for i, v in enumerate(problem.vehicles)})
