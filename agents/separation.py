"""Keeping apart at run time: the guidance's collision-avoidance rule, pure (issue 15, part 3).

Every tick, after the mode machine (:mod:`agents.mission`) has chosen its water velocity, the
command is checked against the other vehicles, as MOOS-IvP's collision-avoidance behaviours
check the helm's decision against the contacts:

1. **Contacts.** Each other vehicle's newest ``fleet/<id>/state`` report stamped before this
   tick (position and velocity over ground), extrapolated at constant velocity to now;
   reports older than ``max_age`` are dropped. Its slot (the end of its newest plan on
   ``fleet/<id>/plan``), when heard, is where it stops; one that holds station without a
   known slot stays where it is.
2. **Prediction.** For a candidate water velocity w, the own ground velocity is w plus the
   current at the vehicle; both vehicles are predicted at constant velocity, each stopping
   once it has covered the distance to its goal (its slot, or where it holds station). The
   distance is predicted every ``step`` seconds over ``horizon`` seconds, and more coarsely
   on to ``cpa_horizon`` (the closest point of approach, CPA, of a conflict that slowing
   down would only postpone).
3. **Floor.** Against a contact the vehicle must keep to ``distance`` (the separation) plus a
   ``buffer`` (a quarter separation by default) when it gives way, and the bare separation when
   it stands on; when it is already closer than that, it may not come closer than it is, and
   never closer than the separation (floor = clip(now, separation, separation + buffer)).
   The intrusion of a candidate is the metres-seconds predicted inside the floor over the
   horizon, plus the deepest intrusion beyond it (times ``step``).
4. **Priority.** A vehicle on its way (following its track, on a schedule) stands on against
   one that keeps station (arrived on its slot, or holding): that one moves aside and comes
   back, so a vehicle bound for the centre slot can always pass through a ring already
   occupied; between two of the same kind the smaller id stands on.
   The moving rendezvous target (the ship the fleet meets, 2-12..2-15) is a contact too, one
   that never gives way: it is not the fleet's to steer.
   So the give-way vehicle acts first and alone; the stand-on one acts only when the other's
   manoeuvre does not suffice (inside the bare separation), as COLREGs' last-moment rule.
5. **Decision.** When the planned command keeps every floor, it is kept unchanged. Otherwise
   the vehicle takes, among candidates (the planned heading turned by 0, +-15, ..., +-90, 135
   and 180 degrees, at 100, 75, 50, 25 and 0 % of full speed), the one with the least
   intrusion, then the least change from the planned command, starboard turns preferred on a
   tie: a small slow-down or a small lateral offset when that suffices. The vertical component
   of the command is kept.

The slots (:mod:`coordinator.planning.slots`) are 1.5 separations apart, so vehicles keeping
station on neighbouring slots do not trigger the rule.

With a moving target the slots ride with the ship. A vehicle bound for (or keeping station on)
its slot then predicts in the frame that moves with the ship (``frame_velocity``): every
velocity less the ship's, the slots at rest where they are now. It is the same prediction as
for a fixed rendezvous (a frame at rest), and vehicles keeping station on the moving ring are
not seen closing on each other.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from protocols.messages import Plan, VehicleState
from protocols.units import NS


@dataclass(frozen=True)
class SeparationSettings:
    """The rule's parameters (the module docstring); ``distance`` 0 turns it off."""

    distance: float = 0.0               # m, the separation kept between vehicles
    buffer: float = 0.25                # of the distance, added by the give-way vehicle
    horizon: float = 120.0              # s of CPA look-ahead, sampled every step
    cpa_horizon: float = 600.0          # s: beyond the horizon, sampled every 4 steps
    step: float = 5.0                   # s between predicted distances
    max_age: float = 120.0              # s: older reports are ignored
    turns_deg: tuple[float, ...] = (0.0, -15.0, 15.0, -30.0, 30.0, -45.0, 45.0, -60.0, 60.0,
                                    -90.0, 90.0, -135.0, 135.0, 180.0)
    speed_fractions: tuple[float, ...] = (1.0, 0.75, 0.5, 0.25, 0.0)
    track_horizon: float = 600.0        # s of a local re-plan checked against the others

    @property
    def active(self) -> bool:
        return self.distance > 0.0


@dataclass(frozen=True, eq=False)
class Neighbour:
    """Another vehicle as its last state report gives it: id, report time t (s), position and
    velocity over ground (3,), whether it keeps station (arrived on its slot, or holding), and
    its slot (3,) when known (it stops there); ``priority``: it never gives way (the moving
    rendezvous target); ``plan``: the (epoch, sequence) of the plan the report says it
    follows ((0, 0): none)."""

    vehicle: str
    t: float
    position: np.ndarray
    velocity: np.ndarray
    holding: bool = False
    slot: np.ndarray | None = None
    priority: bool = False
    plan: tuple[int, int] = (0, 0)


@dataclass(frozen=True, eq=False)
class Apart:
    """The rule's answer: the water velocity (3,), whether it changed the planned one, and the
    predicted closest approach (m) to any contact over the horizon with it (inf: none)."""

    water_velocity: np.ndarray
    adjusted: bool
    closest: float


def stands_on(own: str, own_holding: bool, other: Neighbour) -> bool:
    """Whether the vehicle ``own`` has priority over ``other`` (rule 4 of the module)."""
    if other.priority:
        return False
    if own_holding != other.holding:
        return other.holding
    return own < other.vehicle


def travel(velocity: np.ndarray, times: np.ndarray, reach: np.ndarray | float) -> np.ndarray:
    """Displacements after ``times`` (T,) at constant ``velocity`` (..., 3), stopping after
    ``reach`` metres (broadcast with the leading shape): (..., T, 3)."""
    velocity = np.asarray(velocity, dtype=float)
    speed = np.linalg.norm(velocity, axis=-1)[..., None]                  # (..., 1)
    covered = speed * times                                               # (..., T)
    scale = np.minimum(1.0, np.divide(np.asarray(reach, float)[..., None], covered,
                                      out=np.ones_like(covered), where=covered > 0))
    return velocity[..., None, :] * (times * scale)[..., None]


def _reach(position: np.ndarray, goal: np.ndarray | None) -> float:
    return math.inf if goal is None else float(np.linalg.norm(np.asarray(goal, float) - position))


def _their_motion(n: Neighbour, position: np.ndarray,
                  frame: np.ndarray) -> tuple[np.ndarray, float]:
    """A contact's velocity in the frame moving at ``frame`` (m/s) and how far it will go
    there: to its slot when known (at rest in that frame); one that holds station without a
    known slot stays where it is in the world; else on at its reported velocity."""
    if n.slot is None and n.holding:
        return -frame, (0.0 if not frame.any() else math.inf)
    velocity = np.asarray(n.velocity, float) - frame
    return velocity, (math.inf if n.slot is None else _reach(position, n.slot))


def contacts(neighbours: tuple[Neighbour, ...] | list[Neighbour], t: float,
             settings: SeparationSettings,
             frame_velocity: np.ndarray | None = None) -> list[tuple[Neighbour, np.ndarray]]:
    """The neighbours reported within ``max_age`` before t, each with its position at t
    predicted at constant velocity (stopping at its slot), in the frame moving at
    ``frame_velocity`` (default at rest) that coincides with the world's at t."""
    frame = np.zeros(3) if frame_velocity is None else np.asarray(frame_velocity, float)
    out = []
    for n in neighbours:
        age = t - n.t
        if 0.0 <= age <= settings.max_age:
            p = np.asarray(n.position, float) + frame * age   # where it was, in the frame
            velocity, reach = _their_motion(n, p, frame)
            out.append((n, p + travel(velocity, np.array([age]), reach)[0]))
    return out


def keep_apart(vehicle: str, holding: bool, position: np.ndarray, current: np.ndarray,
               planned: np.ndarray, full_speed: float, neighbours: tuple[Neighbour, ...],
               t: float, settings: SeparationSettings, goal: np.ndarray | None = None,
               frame_velocity: np.ndarray | None = None) -> Apart:
    """The water velocity that keeps ``vehicle`` apart from its ``neighbours`` (the module
    docstring), or ``planned`` unchanged when that already does.

    Parameters
    ----------
    vehicle : str
        The own id (for the priority).
    holding : bool
        Whether the own vehicle keeps station (arrived on its slot, or holding).
    position, current : numpy.ndarray
        (3,) the own position (m) and the current at it (m/s).
    planned : numpy.ndarray
        (3,) the water velocity the guidance chose (m/s).
    full_speed : float
        The own full water speed (m/s).
    neighbours : tuple of Neighbour
        The other vehicles' last reports.
    t : float
        Now, s.
    settings : SeparationSettings
        The rule's parameters.
    goal : numpy.ndarray, optional
        (3,) where the own vehicle stops (its slot, or its hold point); None: it goes on.
    frame_velocity : numpy.ndarray, optional
        (3,) m/s: predict in the frame moving at this velocity, in which the goal and the
        contacts' slots are at rest (a moving target's); default the world's.

    Returns
    -------
    Apart
        The command, whether it was adjusted, and its predicted closest approach.
    """
    planned = np.asarray(planned, dtype=float)
    frame = np.zeros(3) if frame_velocity is None else np.asarray(frame_velocity, float)
    seen = contacts(neighbours, t, settings, frame) if settings.active else []
    if not seen:
        return Apart(planned, False, math.inf)
    position = np.asarray(position, dtype=float)
    current = np.asarray(current, dtype=float)
    sep = settings.distance
    rel = np.array([position - q for _, q in seen])                 # (J, 3)
    now = np.linalg.norm(rel, axis=1)
    guard = np.array([sep if stands_on(vehicle, holding, n) else sep * (1 + settings.buffer)
                      for n, _ in seen])
    floor = np.clip(now, sep, guard)                                 # (J,)
    near = np.arange(1, int(round(settings.horizon / settings.step)) + 1) * settings.step
    far = np.arange(settings.horizon + 4 * settings.step, settings.cpa_horizon + 1e-9,
                    4 * settings.step)
    times = np.concatenate([near, far])
    motions = [_their_motion(n, q, frame) for n, q in seen]
    others = np.stack([travel(velocity, times, go) for velocity, go in motions])   # (J, T, 3)
    reach = _reach(position, goal)

    def score(water: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Intrusion (C,) in m s and closest approach (C,) of candidate water velocities."""
        own = travel(water + current - frame, times, reach)                  # (C, T, 3)
        dist = np.linalg.norm(rel[None, :, None, :] + own[:, None] - others[None], axis=3)
        inside = np.clip(floor[None, :, None] - dist, 0.0, None)            # (C, J, T)
        deferred = inside[:, :, len(near):].max(axis=2, initial=0.0).sum(axis=1)
        total = inside[:, :, :len(near)].sum(axis=(1, 2)) + deferred
        return total * settings.step, dist.min(axis=(1, 2))

    intrusion, closest = score(planned[None])
    if intrusion[0] <= 1e-9:
        return Apart(planned, False, float(closest[0]))
    candidates, turn = _candidates(planned, position, seen, full_speed, settings)
    intrusion, closest = score(candidates)
    change = np.linalg.norm(candidates - planned, axis=1)
    cost = 1e3 * intrusion + change + 1e-3 * (turn > 0)   # starboard (negative) turns first
    k = int(np.argmin(cost))
    return Apart(candidates[k], True, float(closest[k]))


def _candidates(planned: np.ndarray, position: np.ndarray, seen: list,
                full_speed: float, settings: SeparationSettings) -> tuple[np.ndarray, np.ndarray]:
    """The candidate water velocities (C, 3) and their turns from the planned heading (C,)
    (rad, positive to port): the planned heading, or away from the nearest contact when the
    planned command has no horizontal part, turned and slowed as the settings list."""
    horizontal = math.hypot(planned[0], planned[1])
    if horizontal > 1e-6:
        heading = math.atan2(planned[1], planned[0])
    else:
        nearest = min(seen, key=lambda s: float(np.linalg.norm(position - s[1])))[1]
        away = position - nearest
        heading = math.atan2(away[1], away[0])
    vz = float(np.clip(planned[2], -full_speed, full_speed))
    reach = math.sqrt(max(full_speed ** 2 - vz ** 2, 0.0))
    turns = np.radians(np.array(settings.turns_deg))
    fractions = np.array(settings.speed_fractions)
    ang = heading + turns[None, :]
    mag = reach * fractions[:, None]
    out = np.zeros((len(fractions) * len(turns) + 1, 3))
    out[:-1, 0] = (mag * np.cos(ang)).reshape(-1)
    out[:-1, 1] = (mag * np.sin(ang)).reshape(-1)
    out[:, 2] = vz
    out[-1] = planned
    turn = np.append(np.tile(turns, len(fractions)), 0.0)
    return out, turn


def track_clearance(points: np.ndarray, times: np.ndarray, t: float,
                    neighbours: tuple[Neighbour, ...], settings: SeparationSettings) -> float:
    """The closest a track comes to the other vehicles (m) over ``track_horizon`` seconds
    from t: the track's scheduled position (``points`` (K, 3) passed at ``times`` (K,)) against
    each neighbour predicted at constant velocity from its report; inf without neighbours.

    A local re-plan (:mod:`agents.local_planner`) is refused when this is below the
    separation and below what the track it would replace gives."""
    seen = contacts(neighbours, t, settings)
    if not seen:
        return math.inf
    points = np.asarray(points, dtype=float)
    times = np.asarray(times, dtype=float)
    horizon = min(settings.track_horizon, max(float(times[-1]) - t, 0.0))
    tau = t + np.arange(0.0, horizon + settings.step, settings.step)
    own = np.column_stack([np.interp(tau, times, points[:, k]) for k in range(points.shape[1])])
    best = math.inf
    for n, q in seen:
        other = q[None, :own.shape[1]] + (tau - t)[:, None] * \
            np.asarray(n.velocity, float)[None, :own.shape[1]]
        best = min(best, float(np.min(np.linalg.norm(own - other, axis=1))))
    return best


def crowds(new_points: np.ndarray, new_times: np.ndarray, old_points: np.ndarray,
           old_times: np.ndarray, t: float, neighbours: tuple[Neighbour, ...],
           settings: SeparationSettings) -> bool:
    """Whether a new track comes closer than the separation to another vehicle within the
    horizon, and closer than the old track would (:func:`track_clearance`)."""
    if not settings.active or not neighbours:
        return False
    new = track_clearance(new_points, new_times, t, neighbours, settings)
    if new >= settings.distance:
        return False
    return new < track_clearance(old_points, old_times, t, neighbours, settings) - 1e-6


HOLDING_MODES = ("arrived", "holding", "waiting-plan", "lost-link", "surveying", "surfacing")


class Contacts:
    """The other vehicles' last few state reports, by id, as the agent hears them
    (``fleet/*/state``), and their slots (the end of each of their last few plans on
    ``fleet/*/plan``, kept with that plan's rendezvous point); :meth:`before` gives each one's
    newest report stamped before a tick, with the slot of the plan that report names, so a
    decision never depends on whether a report of the same tick, or a plan newer than the
    report, arrived first. :meth:`missing` says which of the reports a tick names (companion
    flag ``NavSample.peers``) are not in yet."""

    def __init__(self, own: str, keep: int = 3) -> None:
        self.own = own
        self.keep = keep
        self.reports: dict[str, list[tuple[int, Neighbour]]] = {}
        self.slots: dict[str, dict[tuple[int, int], tuple[np.ndarray, np.ndarray]]] = {}

    def take_plan(self, plan: Plan) -> None:
        """Record another vehicle's slot from its plan (the last ``keep`` versions)."""
        if plan.vehicle == self.own or len(plan.path) == 0:
            return
        held = self.slots.setdefault(plan.vehicle, {})
        held[(plan.epoch, plan.sequence)] = (np.asarray(plan.path[-1], float),
                                             np.asarray(plan.rendezvous_point, float))
        for old in sorted(held)[:-self.keep]:
            del held[old]

    def take(self, state: VehicleState, stamp_ns: int) -> None:
        """Record ``state`` (another vehicle's report, stamped ``stamp_ns``)."""
        if state.vehicle == self.own:
            return
        kept = self.reports.setdefault(state.vehicle, [])
        if any(stamp == stamp_ns for stamp, _ in kept):
            return
        kept.append((stamp_ns, Neighbour(state.vehicle, stamp_ns / NS,
                                         np.asarray(state.position, float),
                                         np.asarray(state.velocity, float),
                                         state.mode in HOLDING_MODES,
                                         plan=(state.plan_epoch, state.plan_seq))))
        kept.sort(key=lambda r: r[0])
        del kept[:-self.keep]

    def missing(self, named: dict[str, int],
                lost_plans: frozenset[tuple[str, tuple[int, int]]] = frozenset()) -> list[str]:
        """The vehicles of ``named`` (id to the stamp of its report a tick waits for) whose
        report of that stamp (or a later one) is not in, or whose plan that report names is
        not (unless that plan is in ``lost_plans``: (vehicle, plan) given up on)."""
        reports_missing = self.reports_missing(named)
        plans = {vid for vid, _ in self.plans_missing(named) - lost_plans}
        return sorted(set(reports_missing) | plans)

    def reports_missing(self, named: dict[str, int]) -> list[str]:
        """The vehicles of ``named`` whose report of that stamp (or a later one) is not in."""
        return [vid for vid, stamp in sorted(named.items()) if vid != self.own
                and not any(s >= stamp for s, _ in self.reports.get(vid, []))]

    def plans_missing(self, named: dict[str, int]) -> set[tuple[str, tuple[int, int]]]:
        """(vehicle, plan) of the named reports that are in and name a plan not heard: plans
        are sent once, so one lost on its way is waited for once, not on every tick."""
        out = set()
        for vid, stamp in named.items():
            if vid == self.own:
                continue
            report = next((n for s, n in self.reports.get(vid, []) if s == stamp), None)
            if report is not None and report.plan != (0, 0) \
                    and report.plan not in self.slots.get(vid, {}):
                out.add((vid, tuple(report.plan)))
        return out

    def _slot(self, n: Neighbour) -> tuple[np.ndarray, np.ndarray] | None:
        """The slot and rendezvous point of the plan the report names; of the newest plan
        heard when that one is not in (a plan lost on its way)."""
        held = self.slots.get(n.vehicle)
        if not held:
            return None
        return held.get(n.plan, held[max(held)])

    def before(self, stamp_ns: int, target: np.ndarray | None = None,
               named: dict[str, int] | None = None) -> tuple[Neighbour, ...]:
        """Each other vehicle's newest report stamped strictly before ``stamp_ns`` (for a
        vehicle in ``named``, id to a stamp, its newest report stamped at most that: the one the
        tick names), with its slot: the last point of the plan the report names, or, when the
        rendezvous is a moving target now at ``target`` (3,), that position plus the slot's
        offset from the plan's point (the ring moves with the ship)."""
        named = named or {}
        out = []
        for vid in sorted(self.reports):
            upto = named.get(vid, stamp_ns - 1)
            earlier = [n for stamp, n in self.reports[vid] if stamp <= upto and stamp < stamp_ns]
            if earlier:
                held = self._slot(earlier[-1])
                slot = None
                if held is not None:
                    slot = held[0] if target is None else \
                        np.asarray(target, float) + (held[0] - held[1])
                out.append(replace(earlier[-1], slot=slot))
        return tuple(out)
