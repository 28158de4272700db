"""Line-of-sight path following with time keeping, pure (called by :mod:`agents.mission`).

The plan is a polyline with the time at which the vehicle should pass each point. Every tick:

1. project the vehicle onto the path, searching forward from the last projection only, so a
   path that comes back near itself is not short-cut;
2. aim at the point ``lookahead`` metres further along (line-of-sight guidance);
3. pick the water speed that keeps the schedule: the planned speed, scaled by how far the
   vehicle lags the plan's clock at its projection, within [min, max] of full speed;
4. crab into the current: the water velocity that makes the vehicle track the line of sight,
   the ground-speed solution (2-17..2-24) in :func:`sim_ocean.model.kinematics.water_heading`,
   the same formula the planner costs paths with.

Within ``acceptance_radius`` of its slot (the track's last point: its own place about the
rendezvous point, :mod:`coordinator.planning.slots`) the vehicle has arrived and keeps station
there: its water velocity cancels the current and closes the remaining offset. When the
rendezvous is a moving target the slot moves with it (the ship's position plus the slot's
offset, ``goal``): near the end of the track the vehicle aims at where its slot is now, and it
keeps station on the moving slot, its water velocity carrying the slot's velocity too. Keeping apart
from the other vehicles is a separate step on the command (:mod:`agents.separation`).

Guidance honours the keep-out regions the vehicle knows of (its obstacle memory, charted and
detected, never the simulator's truth; radius ``keep_out_sigmas`` sigma(t)). Within
``keep_out_band`` metres of a region's boundary, now or ``keep_out_horizon`` seconds ahead, the
part of the line-of-sight direction that points into the region is taken out, fully at the
boundary (:func:`keep_clear`): the vehicle turns along the boundary instead of cutting into
it, as line-of-sight guidance would on a path that hugs it. :func:`track_hazard` finds where
the track ahead enters a known region; :mod:`agents.mission` holds short of it
(:func:`standoff`) until a safe track arrives. Holding short is safe only from a region that
does not come to the vehicle: one that has it inside, or that grows or drifts to within
``escape_gap`` of it within ``keep_out_horizon`` seconds, is escaped (:func:`escape`): the
vehicle drives out at full speed the way that takes it clear of every known region soonest,
for a single growing disc straight out along its radius.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from agents.separation import SeparationSettings
from sim_ocean.model.kinematics import water_heading
from sim_ocean.model.obstacles import Obstacles
from sim_ocean.model.picture import first_conflict


@dataclass(frozen=True)
class GuidanceSettings:
    lookahead: float = 200.0            # m
    acceptance_radius: float = 100.0    # m
    schedule_horizon: float = 600.0     # s: a lag of this much doubles (or zeroes) the speed
    min_speed_fraction: float = 0.3     # of full speed, while keeping the schedule
    station_gain: float = 0.01          # 1/s, closing speed per metre of offset when holding
    keep_out_band: float = 100.0        # m: turn away within this of a known keep-out region
    keep_out_horizon: float = 60.0      # s: the regions as they will be this much later, too
    guard_distance: float = 300.0       # m: hold short when the track enters a known region
                                        # deeper than keep_out_band within this distance
    escape_gap: float = 150.0           # m: drive out of a region that comes this close
    escape_headings: int = 72           # ground directions tried for the way out
    apart: SeparationSettings = field(default_factory=SeparationSettings)   # keeping apart


@dataclass(frozen=True, eq=False)
class Track:
    """A plan as the agent follows it: points (K, 3), their times (K,) in s, the planned water
    speed, the rendezvous point (3,) and time (s), and the vehicle's own slot (3,) about the
    point, where it arrives and keeps station (default: the last point)."""

    points: np.ndarray
    times: np.ndarray
    speed: float
    rendezvous_point: np.ndarray
    rendezvous_time: float
    slot: np.ndarray | None = None

    def __post_init__(self) -> None:
        pts = np.asarray(self.points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 2:
            raise ValueError("a track needs at least two 3-D points")
        if len(self.times) != len(pts):
            raise ValueError("a track needs one time per point")
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "times", np.asarray(self.times, dtype=float))
        object.__setattr__(self, "arc", np.concatenate([[0.0], np.cumsum(seg)]))
        slot = pts[-1] if self.slot is None else np.asarray(self.slot, dtype=float)
        object.__setattr__(self, "slot", slot)

    @property
    def length(self) -> float:
        return float(self.arc[-1])

    @property
    def slot_offset(self) -> np.ndarray:
        """(3,) the slot relative to the rendezvous point (m): where the vehicle is about a
        moving target, whose position stands in for the point."""
        assert self.slot is not None   # set by __post_init__
        return self.slot - np.asarray(self.rendezvous_point, dtype=float)


@dataclass(frozen=True)
class Steer:
    """One tick's decision: the water velocity (3,) to hold, where the vehicle is on the track
    (segment index, metres along it, cross-track error) and its lag behind the plan (s)."""

    water_velocity: np.ndarray
    segment: int
    along: float
    cross_track: float
    lag: float
    arrived: bool


def project(track: Track, position: np.ndarray, hint: int,
            window: int = 64) -> tuple[int, float, float]:
    """(segment, arc length, distance) of the closest point of segments hint-2 .. hint+window."""
    lo = max(0, hint - 2)
    hi = min(len(track.points) - 1, hint + window)
    a = track.points[lo:hi]
    b = track.points[lo + 1:hi + 1]
    d = b - a
    dd = np.einsum("ij,ij->i", d, d)
    u = np.clip(np.einsum("ij,ij->i", position - a, d) / np.where(dd > 0, dd, 1.0), 0.0, 1.0)
    closest = a + u[:, None] * d
    dist = np.linalg.norm(closest - position, axis=1)
    k = int(np.argmin(dist))
    seg = lo + k
    along = float(track.arc[seg] + u[k] * math.sqrt(dd[k]))
    return seg, along, float(dist[k])


def point_at(track: Track, along: float) -> np.ndarray:
    s = min(max(along, 0.0), track.length)
    k = int(np.clip(np.searchsorted(track.arc, s, side="right") - 1, 0, len(track.points) - 2))
    span = track.arc[k + 1] - track.arc[k]
    f = 0.0 if span <= 0 else (s - track.arc[k]) / span
    return track.points[k] + f * (track.points[k + 1] - track.points[k])


def time_at(track: Track, along: float) -> float:
    return float(np.interp(along, track.arc, track.times))


def keep_station(point: np.ndarray, position: np.ndarray, current: np.ndarray,
                 full_speed: float, gain: float,
                 point_velocity: np.ndarray | None = None) -> np.ndarray:
    """Hold a point: cancel the current and close the offset, capped at full speed; a point
    that moves (``point_velocity``, m/s) is followed at its velocity as well."""
    want = -current + gain * (point - position)
    if point_velocity is not None:
        want = want + point_velocity
    n = float(np.linalg.norm(want))
    return want if n <= full_speed else want * (full_speed / n)


@dataclass(frozen=True)
class Hazard:
    """Where the track ahead enters a known keep-out region: ``distance`` metres along it from
    the vehicle's projection, at track point ``point``, obstacle ``obstacle`` of the memory;
    ``depth`` is how far inside that region the track ahead goes at most, m."""

    distance: float
    point: int
    obstacle: int
    depth: float


def track_hazard(track: Track, position: np.ndarray, t: float, hint: int,
                 obstacles: Obstacles | None) -> Hazard | None:
    """The first point of the track still ahead that lies inside a known keep-out region, at
    the time the vehicle will be there if it keeps the plan's pace from now on.

    Parameters
    ----------
    track : Track
        The active track.
    position : ndarray, shape (3,)
        The vehicle, m.
    t : float
        Now, s.
    hint : int
        The segment guidance last projected on.
    obstacles : Obstacles or None
        The vehicle's obstacle memory (:func:`sim_ocean.model.picture.obstacles_at`).

    Returns
    -------
    Hazard or None
        None when the rest of the track is clear.
    """
    if obstacles is None or len(obstacles) == 0:
        return None
    seg, along, _ = project(track, np.asarray(position, dtype=float), hint)
    here = point_at(track, along)
    pts = np.vstack([here[None], track.points[seg + 1:]])
    arcs = np.concatenate([[along], track.arc[seg + 1:]])
    times = t + np.concatenate([[0.0], track.times[seg + 1:] - time_at(track, along)])
    hit = first_conflict(pts, np.maximum(times, t), obstacles)
    if hit is None:
        return None
    i, k = hit
    depth = -float(np.min(obstacles.clearance(pts[i:], np.maximum(times[i:], t))[:, k]))
    return Hazard(float(arcs[i] - along), int(seg + i), k, depth)


def keep_clear(direction: np.ndarray, position: np.ndarray, t: float,
               obstacles: Obstacles | None, settings: GuidanceSettings) -> np.ndarray:
    """The ground direction with what points into a nearby keep-out region taken out.

    Within ``keep_out_band`` of a region's boundary (now, and ``keep_out_horizon`` seconds
    later) the inward component of ``direction`` is scaled down linearly, to nothing at the
    boundary; inside a region the direction is straight out of it. The result is not
    normalised: its length (<= 1) scales the speed, so a vehicle heading straight at a region
    slows as it nears the boundary and stops there instead of overshooting by a tick.

    Parameters
    ----------
    direction : ndarray, shape (3,)
        The wanted ground direction (unit).
    position : ndarray, shape (3,)
        The vehicle, m.
    t : float
        Now, s.
    obstacles : Obstacles or None
        The vehicle's obstacle memory.
    settings : GuidanceSettings
        The band and the horizon.

    Returns
    -------
    ndarray, shape (3,)
        The direction to steer times the fraction of the speed to keep (length <= 1), or zero
        where no direction is clear (hold).
    """
    e = np.asarray(direction, dtype=float).copy()
    if obstacles is None or len(obstacles) == 0:
        return e
    p = np.asarray(position, dtype=float)
    band = settings.keep_out_band
    later = t + settings.keep_out_horizon
    offsets = np.stack([p - obstacles.centres(t), p - obstacles.centres(later)])     # (2, K, 3)
    radii = np.stack([obstacles.keep_out_radius(t), obstacles.keep_out_radius(later)])
    dist = np.linalg.norm(offsets, axis=2)
    for k in range(len(obstacles)):
        w = int(np.argmin(dist[:, k] - radii[:, k]))      # now or later, whichever is nearer
        d = float(dist[w, k])
        clearance = d - float(radii[w, k])
        if clearance >= band or d < 1e-9:
            continue
        n = offsets[w, k] / d
        if clearance < 0.0:           # inside (strictly, as Obstacles.contains): straight out
            return n
        inward = -float(e @ n)
        if inward > 0.0:
            e = e + inward * (1.0 - clearance / band) * n
    length = float(np.linalg.norm(e))
    return e if length > 1e-6 else np.zeros(3)


def standoff(point: np.ndarray, t: float, obstacles: Obstacles | None,
             settings: GuidanceSettings) -> np.ndarray:
    """Where to keep station while holding short of a keep-out region: ``point``, or, where a
    known region (now or ``keep_out_horizon`` later) comes within half the guard distance of
    it, the point on its radial line that far outside the boundary (the vehicle backs away
    from a region that grows or drifts towards it)."""
    q = np.asarray(point, dtype=float).copy()
    if obstacles is None or len(obstacles) == 0:
        return q
    gap = 0.5 * settings.guard_distance
    for when in (t, t + settings.keep_out_horizon):
        centres = obstacles.centres(when)
        radii = obstacles.keep_out_radius(when)
        for k in range(len(radii)):
            off = q - centres[k]
            d = float(np.linalg.norm(off))
            if d < radii[k] + gap:
                n = off / d if d > 1e-9 else np.array([1.0, 0.0, 0.0])
                q = centres[k] + (float(radii[k]) + gap) * n
    return q


def escape(position: np.ndarray, t: float, obstacles: Obstacles | None, speed: float,
           settings: GuidanceSettings) -> np.ndarray | None:
    """The ground direction out of the known regions that have the vehicle or come to it.

    A region threatens when the vehicle is inside it now, or when it grows or drifts towards
    the vehicle (its clearance ``keep_out_horizon`` seconds later is smaller than now) to
    within ``escape_gap`` of it. For each of ``escape_headings`` ground directions, and the
    radial directions out of every threatening region, the vehicle is predicted driving
    straight at ``speed`` while every known region moves and grows by (2-10)/(2-11); the way
    out is the direction that first has it ``escape_gap`` clear of every threatening region
    and outside every other one (ties: the least turning from the radial of the nearest
    threat). For one growing disc this is straight out along its radius, the shortest way
    out, which the vehicle beats while its speed exceeds the radius's growth k d_U.

    Parameters
    ----------
    position : ndarray, shape (3,)
        The vehicle, m.
    t : float
        Now, s.
    obstacles : Obstacles or None
        The vehicle's obstacle memory.
    speed : float
        Its ground speed over the escape, m/s (> 0).
    settings : GuidanceSettings
        ``escape_gap``, ``keep_out_horizon``, ``escape_headings``.

    Returns
    -------
    ndarray, shape (3,) or None
        A unit horizontal direction, or None when no region threatens (holding is safe).
    """
    if obstacles is None or len(obstacles) == 0 or speed <= 0:
        return None
    p = np.asarray(position, dtype=float)
    gap = settings.escape_gap
    later = t + settings.keep_out_horizon
    now = obstacles.clearance(p[None], t)[0]
    ahead = obstacles.clearance(p[None], later)[0]
    threat = (now < 0.0) | ((ahead < gap) & (ahead < now - 1e-9))
    if not threat.any():
        return None
    centres = obstacles.centres(t)
    radial = p[None, :2] - centres[threat, :2]
    dist = np.linalg.norm(radial, axis=1)
    radial = np.where(dist[:, None] > 1e-9, radial / np.maximum(dist, 1e-9)[:, None],
                      np.array([1.0, 0.0]))
    angles = np.linspace(0.0, 2.0 * np.pi, settings.escape_headings, endpoint=False)
    heads = np.vstack([radial, np.column_stack([np.cos(angles), np.sin(angles)])])   # (H, 2)
    # How long the way out can take: across the widest threatening region and back out of its
    # growth, at the speed left over.
    grow = float(np.max(obstacles.radius_growth[threat]))
    reach = float(np.max(obstacles.keep_out_radius(t)[threat])) + gap
    horizon = 2.0 * reach / max(speed - grow, 0.1 * speed)
    steps = np.linspace(0.0, horizon, 200)                                          # (S,)
    pts = p[None, None, :2] + speed * steps[None, :, None] * heads[:, None, :]      # (H, S, 2)
    flat = np.column_stack([pts.reshape(-1, 2), np.full(pts.shape[0] * pts.shape[1], p[2])])
    when = np.tile(t + steps, len(heads))
    clear = obstacles.clearance(flat, when).reshape(len(heads), len(steps), -1)     # (H, S, K)
    ok = np.all(np.where(threat[None, None, :], clear >= gap, clear >= 0.0), axis=2)  # (H, S)
    first = np.where(ok.any(axis=1), np.argmax(ok, axis=1), len(steps))
    nearest = radial[int(np.argmin(now[threat]))]
    turn = -heads @ nearest                                        # -cos: less is straighter
    best = int(np.lexsort((turn, first))[0])
    if first[best] == len(steps):      # no way out in time: the one that stays clearest
        best = int(np.argmax(np.min(np.where(threat[None, :], clear[:, -1] - gap,
                                             clear[:, -1]), axis=1)))
    out = np.zeros(3)
    out[:2] = heads[best]
    return out


def steer(track: Track, position: np.ndarray, t: float, current: np.ndarray, full_speed: float,
          hint: int, settings: GuidanceSettings, obstacles: Obstacles | None = None,
          goal: np.ndarray | None = None, goal_velocity: np.ndarray | None = None) -> Steer:
    """The water velocity that follows ``track`` on schedule from ``position`` at time t, to
    the track's slot, clear of the keep-out regions in ``obstacles`` (:func:`keep_clear`).
    ``goal``: where the slot is now when it moves (a moving target's ring), with its velocity
    ``goal_velocity`` (m/s); default the track's slot, at rest."""
    position = np.asarray(position, dtype=float)
    current = np.asarray(current, dtype=float)
    if goal is None:
        goal = track.slot
    assert goal is not None   # set by Track
    to_goal = float(np.linalg.norm(goal - position))
    seg, along, cross = project(track, position, hint)
    lag = t - time_at(track, along)
    if to_goal <= settings.acceptance_radius:
        hold = keep_station(goal, position, current, full_speed, settings.station_gain,
                            goal_velocity)
        return Steer(hold, seg, along, cross, lag, True)
    aim = point_at(track, along + settings.lookahead)
    if track.length - along < settings.lookahead:
        aim = goal
    e = aim - position
    n = float(np.linalg.norm(e))
    if n < 1e-9:
        e, n = goal - position, to_goal
    e = keep_clear(e / n, position, t, obstacles, settings)
    clear = float(np.linalg.norm(e))
    if clear < 1e-6:          # no clear direction: hold until the track or the regions change
        hold = keep_station(position, position, current, full_speed, settings.station_gain)
        return Steer(hold, seg, along, cross, lag, False)
    e = e / clear
    factor = 1.0 + lag / settings.schedule_horizon
    speed = float(np.clip(track.speed * factor, settings.min_speed_fraction * full_speed,
                          full_speed)) * min(clear, 1.0)
    wx, wy, wz = water_heading(e[0], e[1], e[2], current[0], current[1], current[2], speed)
    return Steer(np.array([wx, wy, wz]), seg, along, cross, lag, False)
