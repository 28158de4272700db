"""Each vehicle's own slot about the rendezvous point: the fleet meets apart (issue 15, part 3).

The rendezvous point G (5.4.1) is the centre of the meeting, not a place every vehicle drives
to: each vehicle is given a slot, and its path, its travel time (M of 5-3), its wait (S of
5-4) and its energy (5-10) are measured to that slot.

Geometry (:func:`layout`), with L = :data:`SLOT_SPACING` x the separation:

- the ASV (one of them, when several) takes the centre G itself;
- every other vehicle is on one horizontal ring about G, evenly spaced, of radius
  r = L / (2 sin(pi / k)) for k vehicles on the ring (neighbours L apart), and at least L
  when the centre is taken; with no ASV the centre is left free (a lone vehicle takes it);
- the ring lies in the horizontal plane of G: in 3D with an ASV the point is at the surface,
  so the AUVs surface beside the ASV, never beneath it (stacked depths would bring an AUV up
  under the ship it is to meet); without an ASV the ring is at the point's depth.

With a moving rendezvous target (a ship under way, :mod:`coordinator.planning.intercept`) the
ship itself is at G: the centre is taken, as by an ASV, so every vehicle of the fleet (an ASV
too) is on the ring, at least L from the ship (``target_at_centre``). The offsets are
north-up, fixed in the world's axes: each slot is the ship's predicted position plus its
offset, and the ring moves with the ship without turning with it (docs/rendezvous.md).

So any two slots are at least L apart. L is 1.5 separations, so a vehicle keeping station
within a quarter separation of its slot still keeps guidance's buffer (1.25 separations, see
:mod:`agents.separation`) from its neighbours' slots.

Assignment (:func:`assign_slots`): the ring's rotation and which vehicle takes which slot are
chosen to minimise the fleet's estimated travel time, the sum over vehicles of the straight
distance from its start to its slot over its speed (the far-field version of M): for every
candidate rotation a linear assignment (:func:`scipy.optimize.linear_sum_assignment`, the
Hungarian method) over that cost matrix, an ASV's column for the centre cheap and an AUV's
forbidden. The candidate rotations put a slot on each vehicle's bearing from G, then on the
bearing that best lines the chosen assignment up with the approach directions. Slots held
already (a vehicle that has arrived keeps its slot when the others are re-planned) stay as
they are; a newcomer gets a free slot of the layout, at least L from every held one.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np
from scipy.optimize import linear_sum_assignment, minimize_scalar

from protocols.vehicles import VehicleKind

SLOT_SPACING = 1.5   # slots are this many separations apart (the module docstring)
_FORBIDDEN = 1e18    # cost of an AUV on the centre slot reserved for an ASV


def spacing(separation: float) -> float:
    """The distance between neighbouring slots, m: :data:`SLOT_SPACING` separations."""
    return SLOT_SPACING * float(separation)


def ring_radius(count: int, gap: float, centre_taken: bool) -> float:
    """Radius (m) of a ring of ``count`` evenly spaced slots ``gap`` apart, at least ``gap``
    from the centre when the centre is taken; 0 for a lone vehicle with the centre free."""
    if count <= 0 or gap <= 0:
        return 0.0
    if count == 1:
        return gap if centre_taken else 0.0
    r = gap / (2.0 * math.sin(math.pi / count))
    return max(r, gap) if centre_taken else r


def layout(kinds: Sequence[str], separation: float, dims: int,
           rotation: float = 0.0) -> tuple[np.ndarray, bool]:
    """The slots of a fleet relative to the rendezvous point.

    Parameters
    ----------
    kinds : sequence of str
        The vehicles' kinds ("auv" / "asv"); only how many there are and whether one is an ASV
        matter.
    separation : float
        The separation (m); 0 puts every slot on the point.
    dims : int
        2 or 3.
    rotation : float
        The angle (rad, from east, counter-clockwise) of the first ring slot.

    Returns
    -------
    offsets : numpy.ndarray
        (n, dims) one slot per vehicle: the centre first when an ASV takes part, then the ring.
    centre : bool
        Whether the first slot is the centre reserved for an ASV.
    """
    n = len(kinds)
    centre = any(k == VehicleKind.ASV for k in kinds)
    offsets = np.zeros((n, dims))
    ring = n - 1 if centre else n
    r = ring_radius(ring, spacing(separation), centre)
    if r > 0:
        angles = rotation + 2.0 * np.pi * np.arange(ring) / ring
        first = 1 if centre else 0
        offsets[first:, 0] = r * np.cos(angles)
        offsets[first:, 1] = r * np.sin(angles)
    return offsets, centre


def fleet_time(starts: np.ndarray, speeds: np.ndarray, slots: np.ndarray) -> float:
    """The estimate the assignment minimises: sum of |start - slot| / speed, s."""
    return float(np.sum(np.linalg.norm(starts - slots, axis=1) / speeds))


def _assign(starts: np.ndarray, speeds: np.ndarray, asv: np.ndarray, slots: np.ndarray,
            centre_col: int | None) -> tuple[np.ndarray, float]:
    """The cheapest assignment of vehicles (rows) to ``slots`` (columns, at least as many):
    the column of each vehicle, and the cost."""
    cost = np.linalg.norm(starts[:, None, :] - slots[None, :, :], axis=2) / speeds[:, None]
    if centre_col is not None:
        cost[~asv, centre_col] = _FORBIDDEN
    rows, cols = linear_sum_assignment(cost)
    out = np.empty(len(starts), dtype=int)
    out[rows] = cols
    return out, float(cost[rows, cols].sum())


def _best_rotation(point: np.ndarray, starts: np.ndarray, speeds: np.ndarray,
                   angles: np.ndarray, radius: float, rotation: float, step: float) -> float:
    """The rotation, within half a slot step of ``rotation``, that minimises the estimated time
    (:func:`fleet_time`) of the vehicles to their ring slots at ``angles`` (one per vehicle,
    before rotation) on a ring of ``radius``, the assignment held."""

    ring = ~np.isnan(angles)
    starts, speeds, angles = starts[ring], speeds[ring], angles[ring]

    def cost(phi: float) -> float:
        slots = np.zeros_like(starts)
        slots[:, 0] = radius * np.cos(angles + phi)
        slots[:, 1] = radius * np.sin(angles + phi)
        return fleet_time(starts, speeds, point + slots)

    found = minimize_scalar(cost, bounds=(rotation - step / 2, rotation + step / 2),
                            method="bounded", options={"xatol": 1e-7})
    return float(found.x)


def assign_slots(point: np.ndarray, starts: np.ndarray, speeds: np.ndarray,
                 kinds: Sequence[str], separation: float,
                 held: Mapping[int, np.ndarray] | None = None,
                 target_at_centre: bool = False) -> np.ndarray:
    """Every vehicle's slot offset from the rendezvous point, chosen to minimise the fleet's
    estimated travel time (the module docstring).

    Parameters
    ----------
    point : numpy.ndarray
        (d,) the rendezvous point G.
    starts : numpy.ndarray
        (n, d) where the vehicles are.
    speeds : numpy.ndarray
        (n,) their speeds (m/s), weighting the distances into times.
    kinds : sequence of str
        Their kinds; an ASV may take the centre, an AUV never.
    separation : float
        The separation (m); 0 gives every vehicle the point itself.
    held : mapping of int to numpy.ndarray, optional
        Offsets already held: index (into ``starts``) -> offset for vehicles that keep their
        slot; index -1, -2, ... for slots held by vehicles outside this problem (arrived ones),
        which are only kept clear.
    target_at_centre : bool
        The centre is the moving target's (the ship the fleet meets): no vehicle takes it, and
        every slot is at least L from it.

    Returns
    -------
    numpy.ndarray
        (n, d) the offsets, slot i = point + offsets[i].
    """
    point = np.asarray(point, dtype=float)
    starts = np.asarray(starts, dtype=float)
    speeds = np.asarray(speeds, dtype=float)
    n, d = starts.shape
    offsets = np.zeros((n, d))
    if separation <= 0 or n == 0:
        return offsets
    held = {int(k): np.asarray(v, dtype=float)[:d] for k, v in (held or {}).items()}
    if target_at_centre:   # the ship holds the centre, as a vehicle outside the problem would
        held[min([-1, *held]) - 1] = np.zeros(d)
    for i, off in held.items():
        if 0 <= i < n:
            offsets[i] = off
    free = [i for i in range(n) if i not in held]
    if not free:
        return offsets
    taken = np.array(list(held.values())).reshape(-1, d)
    total = n + sum(1 for i in held if i < 0)
    asv = np.array([kinds[i] == VehicleKind.ASV for i in free])
    centre_held = bool(len(taken)) and bool(np.any(np.linalg.norm(taken, axis=1) < 1e-6))
    any_asv = bool(np.any(asv)) or centre_held
    kinds_all = [VehicleKind.ASV if any_asv else VehicleKind.AUV] + [VehicleKind.AUV] * (total - 1)
    rel = starts[free] - point
    bearings = np.arctan2(rel[:, 1], rel[:, 0])
    ring = total - 1 if any_asv else total
    step = 2.0 * math.pi / max(ring, 1)
    on_ring = [t for t in taken if np.linalg.norm(t[:2]) > 1e-6]
    rotations = [float(math.atan2(t[1], t[0])) for t in on_ring] + [float(b) for b in bearings]
    gap = spacing(separation)
    best: tuple[float, np.ndarray] | None = None
    tried: set[float] = set()
    while rotations:
        rot = rotations.pop(0) % step
        if round(rot, 9) in tried:
            continue
        tried.add(round(rot, 9))
        found = _candidate(point, starts[free], speeds[free], asv, kinds_all, separation, rot,
                           taken, gap)
        if found is None or (best is not None and found[0] >= best[0] - 1e-9):
            continue
        best = (found[0], found[1])
        angles = found[2]
        if angles is not None and not np.all(np.isnan(angles)):   # refine the rotation
            radius = float(np.max(np.linalg.norm(found[1][:, :2], axis=1)))
            rotations.append(_best_rotation(point, starts[free], speeds[free], angles, radius,
                                            rot, step))
    if best is None:   # no free slot far enough from the held ones: an outer ring
        best = (0.0, _outer(point, starts[free], speeds[free], taken, gap))
    offsets[free] = best[1]
    return offsets


def _candidate(point: np.ndarray, starts: np.ndarray, speeds: np.ndarray, asv: np.ndarray,
               kinds: Sequence[str], separation: float, rotation: float, taken: np.ndarray,
               gap: float) -> tuple[float, np.ndarray, np.ndarray | None] | None:
    """The cheapest assignment of the free vehicles to the layout rotated by ``rotation``,
    among the slots at least ``gap`` from every held one: (cost, their offsets, the unrotated
    ring angle of each vehicle's slot, NaN for a vehicle on the centre, or None without a
    ring to turn); None when too few slots are free."""
    offsets, centre = layout(kinds, separation, starts.shape[1], rotation)
    ok = np.ones(len(offsets), dtype=bool)
    if len(taken):
        dist = np.linalg.norm(offsets[:, None, :] - taken[None, :, :], axis=2)
        ok = np.all(dist >= gap - 1e-6, axis=1)
    cols = np.flatnonzero(ok)
    if len(cols) < len(starts):
        return None
    centre_col = int(np.flatnonzero(cols == 0)[0]) if centre and ok[0] else None
    chosen, cost = _assign(starts, speeds, asv, point + offsets[cols], centre_col)
    slots = offsets[cols[chosen]]
    ring = len(kinds) - 1 if centre else len(kinds)
    first = 1 if centre else 0
    if ring < 2:
        return cost, slots, None
    angles = np.where(cols[chosen] >= first, 2.0 * np.pi * (cols[chosen] - first) / ring, np.nan)
    return cost, slots, angles


def _outer(point: np.ndarray, starts: np.ndarray, speeds: np.ndarray, taken: np.ndarray,
           gap: float) -> np.ndarray:
    """Slots on rings outside every held one, ``gap`` apart, for the vehicles that found no
    free slot of the layout (the held slots came from a smaller fleet)."""
    d = starts.shape[1]
    reach = float(np.max(np.linalg.norm(taken[:, :2], axis=1))) if len(taken) else 0.0
    radius = reach + gap
    while True:
        count = max(int(math.floor(2.0 * math.pi * radius / gap)), 1)
        if count >= len(starts):
            angles = 2.0 * np.pi * np.arange(count) / count
            ring = np.zeros((count, d))
            ring[:, 0] = radius * np.cos(angles)
            ring[:, 1] = radius * np.sin(angles)
            chosen, _ = _assign(starts, speeds, np.zeros(len(starts), bool), point + ring, None)
            return ring[chosen]
        radius += gap


def min_spacing(slots: np.ndarray) -> float:
    """The smallest distance between two slots (m); inf for fewer than two."""
    slots = np.asarray(slots, dtype=float)
    if len(slots) < 2:
        return math.inf
    dist = np.linalg.norm(slots[:, None, :] - slots[None, :, :], axis=2)
    return float(dist[np.triu_indices(len(slots), 1)].min())
