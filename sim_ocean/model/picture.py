"""An obstacle picture: what a planner knows of the obstacles, and how that knowledge ages.

The simulator alone holds the truth. A planner (the coordinator, an agent) knows the charted
obstacles from the start and the ones the vehicles' sensors have reported since, each as a
*track* with its own id. A track holds the obstacle's state as last seen: centre O_P, velocity
O_V, 1-sigma uncertainty O_U and its growth d_U, (2-9). Between sightings it is predicted by
the deterministic part of (2-10) with the matrices of (2-11), for an elapsed time tau since it
was last seen:

    O_P(t) = O_P + tau O_V,    O_U(t) = O_U + tau d_U,    tau = t - t_seen >= 0,

so its uncertainty grows with the time since it was last seen, not since the mission began,
and it is never forgotten when it leaves sensor range.

Fusion (:func:`fuse`): a detection is associated with the nearest track whose predicted
keep-out region overlaps its own (one detection per track per report); a newer sighting
replaces the track's state (a pertinent observation resets the uncertainty to the measured
one); two sightings at the same instant (two vehicles) fuse conservatively, into the smallest
disc/ball that covers both keep-out regions; a detection that associates with no track starts a
new one. The planner's view of the picture at time t (:func:`obstacles_at`) is an
:class:`~sim_ocean.model.obstacles.Obstacles` with every track predicted to t.

:func:`first_conflict` is the one safety test of a path against a picture, for the
coordinator's committed plans and the agents' active tracks alike.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from sim_ocean.model.obstacles import KEEP_OUT_SIGMAS, Obstacles


@dataclass(frozen=True, eq=False)
class ObstacleTrack:
    """One obstacle as last seen, (2-9).

    Attributes
    ----------
    track_id : str
        Its name in the picture (``chart<k>`` for the chart's k-th obstacle, ``track<n>`` for a
        detected one).
    position, velocity : ndarray, shape (3,)
        Centre (m) and its velocity (m/s) when last seen.
    sigma, sigma_growth : float
        1-sigma position uncertainty (m) when last seen and its growth d_U (m/s).
    last_seen : float
        Sim time of the last sighting, s (the chart's time for a charted obstacle never seen).
    charted : bool
        Whether it came from the chart.
    seen_by : tuple of str
        Who has reported it, in order of first report.
    """

    track_id: str
    position: np.ndarray
    velocity: np.ndarray
    sigma: float
    sigma_growth: float
    last_seen: float
    charted: bool = False
    seen_by: tuple[str, ...] = ()

    def centre(self, t: float) -> np.ndarray:
        """O_P + (t - t_seen) O_V, m."""
        return self.position + (t - self.last_seen) * self.velocity

    def sigma_at(self, t: float) -> float:
        """O_U + max(t - t_seen, 0) d_U, m: it grows with the time since last seen."""
        return float(self.sigma + max(t - self.last_seen, 0.0) * self.sigma_growth)


@dataclass(frozen=True, eq=False)
class ObstaclePicture:
    """Every obstacle a planner knows of, as tracks; ``keep_out_sigmas`` is the k of the
    keep-out radius k sigma(t); ``next_id`` numbers the next new track."""

    tracks: tuple[ObstacleTrack, ...] = ()
    keep_out_sigmas: float = KEEP_OUT_SIGMAS
    next_id: int = 1

    def __len__(self) -> int:
        return len(self.tracks)

    @property
    def ids(self) -> tuple[str, ...]:
        return tuple(tr.track_id for tr in self.tracks)


def charted_picture(chart: Obstacles) -> ObstaclePicture:
    """The picture at the start: the chart's obstacles, as seen at the chart's time.

    Parameters
    ----------
    chart : Obstacles
        The charted obstacles (never the simulator's truth); their ``keep_out_sigmas`` is the
        picture's.

    Returns
    -------
    ObstaclePicture
        One charted track per obstacle, ``chart0``, ``chart1``, ...
    """
    tracks = tuple(
        ObstacleTrack(f"chart{k}", chart.position[k].copy(), chart.velocity[k].copy(),
                      float(chart.sigma[k]), float(chart.sigma_growth[k]), float(chart.t0), True,
                      ("chart",))
        for k in range(len(chart)))
    return ObstaclePicture(tracks, chart.keep_out_sigmas)


def _cover(c1: np.ndarray, r1: float, c2: np.ndarray, r2: float) -> tuple[np.ndarray, float]:
    """The smallest disc/ball that covers both (c1, r1) and (c2, r2)."""
    d = float(np.linalg.norm(c2 - c1))
    if d + r2 <= r1:
        return c1, r1
    if d + r1 <= r2:
        return c2, r2
    r = 0.5 * (d + r1 + r2)
    return c1 + (r - r1) / d * (c2 - c1), r


def fuse(picture: ObstaclePicture, detections: Obstacles, source: str) -> ObstaclePicture:
    """The picture after one sensor report.

    Parameters
    ----------
    picture : ObstaclePicture
        The picture so far.
    detections : Obstacles
        What the sensor reported, as at ``detections.t0`` (the report's time).
    source : str
        Who reported it (a vehicle id).

    Returns
    -------
    ObstaclePicture
        Associated tracks updated (a newer sighting replaces the prediction; one at the same
        instant as the last fuses into the covering region; an older one changes nothing), the
        rest new tracks ``track<n>``.
    """
    t = float(detections.t0)
    k = picture.keep_out_sigmas
    tracks = list(picture.tracks)
    taken: set[int] = set()
    next_id = picture.next_id
    centres = [tr.centre(t) for tr in tracks]
    radii = [k * tr.sigma_at(t) for tr in tracks]
    order = np.argsort(detections.sigma, kind="stable")
    for j in order:
        c = detections.position[j]
        r = k * float(detections.sigma[j])
        best, best_d = -1, np.inf
        for i in range(len(tracks)):
            if i in taken:
                continue
            d = float(np.linalg.norm(centres[i] - c))
            if d <= radii[i] + r and d < best_d:
                best, best_d = i, d
        seen = (source,)
        if best < 0:
            tracks.append(ObstacleTrack(f"track{next_id}", c.copy(),
                                        detections.velocity[j].copy(),
                                        float(detections.sigma[j]),
                                        float(detections.sigma_growth[j]), t, False, seen))
            next_id += 1
            taken.add(len(tracks) - 1)
            continue
        taken.add(best)
        old = tracks[best]
        seen_by = old.seen_by + tuple(s for s in seen if s not in old.seen_by)
        if t < old.last_seen:          # a late report: the track knows better already
            tracks[best] = replace(old, seen_by=seen_by)
        elif t > old.last_seen:        # a pertinent observation: the state as measured
            tracks[best] = replace(old, position=c.copy(), velocity=detections.velocity[j].copy(),
                                   sigma=float(detections.sigma[j]),
                                   sigma_growth=float(detections.sigma_growth[j]),
                                   last_seen=t, seen_by=seen_by)
        else:                          # seen by another at the same instant: cover both
            centre, radius = _cover(old.position, k * old.sigma, c, r)
            tracks[best] = replace(old, position=centre,
                                   velocity=0.5 * (old.velocity + detections.velocity[j]),
                                   sigma=radius / k,
                                   sigma_growth=max(old.sigma_growth,
                                                    float(detections.sigma_growth[j])),
                                   seen_by=seen_by)
    return replace(picture, tracks=tuple(tracks), next_id=next_id)


def obstacles_at(picture: ObstaclePicture, t: float) -> Obstacles:
    """The picture as a planner takes it: every track predicted to time t.

    Parameters
    ----------
    picture : ObstaclePicture
        The picture.
    t : float
        Sim time, s (at or after every track's last sighting: the planner's now).

    Returns
    -------
    Obstacles
        Centres and sigmas at t (``t0 = t``), the tracks' velocities and growths, the picture's
        ``keep_out_sigmas``; in the order of :attr:`ObstaclePicture.tracks`.
    """
    if not picture.tracks:
        return Obstacles.none(picture.keep_out_sigmas)
    return Obstacles(np.array([tr.centre(t) for tr in picture.tracks]),
                     np.array([tr.velocity for tr in picture.tracks]),
                     np.array([tr.sigma_at(t) for tr in picture.tracks]),
                     np.array([tr.sigma_growth for tr in picture.tracks]), float(t),
                     picture.keep_out_sigmas)


def first_conflict(points: np.ndarray, times: np.ndarray, obstacles: Obstacles,
                   leaving: bool = False) -> tuple[int, int] | None:
    """The first point of a timed path inside a keep-out region
    (:meth:`~sim_ocean.model.obstacles.Obstacles.clearance` < 0 at the point's time).

    With ``leaving``, a path that starts inside a region (a vehicle a region grew or drifted
    onto) may drive out of it: the leading run of points inside a region its first point is
    in does not count; entering that region again after leaving it does, as does any point
    inside another region.

    Parameters
    ----------
    points : ndarray, shape (N, 2) or (N, 3)
        The path, m.
    times : ndarray, shape (N,)
        When the vehicle is at each point, s.
    obstacles : Obstacles
        The keep-out regions (a planner's picture, never the truth).
    leaving : bool
        Excuse the way out of the regions the path starts in.

    Returns
    -------
    tuple of (int, int) or None
        (point index, obstacle index) of the first point inside, or None when the whole path is
        clear.
    """
    if len(obstacles) == 0 or len(points) == 0:
        return None
    inside = obstacles.clearance(points, times) < 0.0                          # (N, K)
    if leaving:
        run = np.logical_and.accumulate(inside, axis=0)     # still inside since the start
        inside &= ~run
    hit = np.flatnonzero(inside.any(axis=1))
    if not len(hit):
        return None
    i = int(hit[0])
    return i, int(np.flatnonzero(inside[i])[0])
