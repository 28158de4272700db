"""Obstacles with Gaussian position uncertainty growing linearly in time, (2-8)..(2-11).

The planner predicts each obstacle by the deterministic part of (2-10): the centre moves at its
velocity (zero for a quasi-static obstacle) and sigma grows at d_U; the keep-out region at time
t is the disc/ball of radius k sigma(t), k = ``keep_out_sigmas`` (the scenario's
``[planner] keep_out_sigmas``, default 2: 95.4 % confidence in 2D per axis). The simulator
propagates the truth with the random-walk disturbance X of (2-10) through :func:`propagate`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

KEEP_OUT_SIGMAS = 2.0


@dataclass(frozen=True, eq=False)
class Obstacles:
    """K obstacles with Gaussian position uncertainty, (2-8)..(2-11); validated, read-only.

    Attributes
    ----------
    position, velocity : ndarray, shape (K, 3)
        Centres (m) and their velocities (m/s) at ``t0``; (K, 2) input gets z = 0.
    sigma : ndarray, shape (K,)
        1-sigma position uncertainty at ``t0``, m, >= 0.
    sigma_growth : ndarray, shape (K,)
        Its linear growth d_U, m/s, >= 0.
    t0 : float
        The time the arrays hold at, s.
    keep_out_sigmas : float
        k of the keep-out radius k sigma(t), > 0 (:data:`KEEP_OUT_SIGMAS` by default).

    Raises
    ------
    ValueError
        On construction, for mismatched lengths, negative sigmas, a keep-out factor <= 0 or
        non-finite values.
    """

    position: np.ndarray
    velocity: np.ndarray
    sigma: np.ndarray
    sigma_growth: np.ndarray
    t0: float = 0.0
    keep_out_sigmas: float = KEEP_OUT_SIGMAS

    def __post_init__(self) -> None:
        pos = _as3(self.position)
        vel = _as3(self.velocity)
        sig = np.asarray(self.sigma, dtype=float).reshape(-1)
        growth = np.asarray(self.sigma_growth, dtype=float).reshape(-1)
        if not (len(pos) == len(vel) == len(sig) == len(growth)):
            raise ValueError("obstacle arrays must have one entry per obstacle")
        if np.any(sig < 0) or np.any(growth < 0):
            raise ValueError("obstacle sigma and sigma_growth must be >= 0")
        if not (math.isfinite(self.keep_out_sigmas) and self.keep_out_sigmas > 0):
            raise ValueError(f"keep_out_sigmas must be > 0, got {self.keep_out_sigmas}")
        for name, a in (("position", pos), ("velocity", vel), ("sigma", sig),
                        ("sigma_growth", growth)):
            if not np.all(np.isfinite(a)):
                raise ValueError(f"obstacle {name} holds non-finite values")
            a.setflags(write=False)
        object.__setattr__(self, "position", pos)
        object.__setattr__(self, "velocity", vel)
        object.__setattr__(self, "sigma", sig)
        object.__setattr__(self, "sigma_growth", growth)

    @classmethod
    def none(cls, keep_out_sigmas: float = KEEP_OUT_SIGMAS) -> Obstacles:
        """No obstacles."""
        return cls(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), np.zeros(0),
                   keep_out_sigmas=keep_out_sigmas)

    def __len__(self) -> int:
        return len(self.sigma)

    def centres(self, t: float) -> np.ndarray:
        """Predicted centres O_P + (t - t0) O_V.

        Parameters
        ----------
        t : float
            Time, s.

        Returns
        -------
        ndarray, shape (K, 3)
            m.
        """
        return self.position + (t - self.t0) * self.velocity

    def sigmas(self, t: float) -> np.ndarray:
        """Predicted 1-sigma position uncertainty O_U + (t - t0) d_U (no shrinking before t0).

        Parameters
        ----------
        t : float
            Time, s.

        Returns
        -------
        ndarray, shape (K,)
            m.
        """
        return self.sigma + max(t - self.t0, 0.0) * self.sigma_growth

    def keep_out_radius(self, t: float) -> np.ndarray:
        """Radius of the keep-out disc/ball, ``keep_out_sigmas`` sigma(t).

        Parameters
        ----------
        t : float
            Time, s.

        Returns
        -------
        ndarray, shape (K,)
            m.
        """
        return self.keep_out_sigmas * self.sigmas(t)

    @property
    def radius_growth(self) -> np.ndarray:
        """How fast each keep-out radius grows, k d_U (m/s), (K,): from (2-10)/(2-11)."""
        return self.keep_out_sigmas * self.sigma_growth

    def clearance(self, points: np.ndarray, t: float | np.ndarray) -> np.ndarray:
        """How far each point lies outside each keep-out region: its distance from the
        predicted centre less the keep-out radius, both at the point's time.

        The one test of "is this point inside a keep-out region at time t" outside the
        compiled kernels (:func:`~sim_ocean.model.world.point_blocked` is theirs): a point is
        inside where its clearance is < 0 (strictly, as the kernels), and within ``range``
        of a region where it is <= ``range``.

        Parameters
        ----------
        points : ndarray, shape (N, 2) or (N, 3)
            Positions, m ((N, 2) gets z = 0).
        t : float or ndarray, shape (N,)
            Time, s: one for every point, or each point's own (a timed path).

        Returns
        -------
        ndarray, shape (N, K)
            m; negative inside.
        """
        p = _as3(points)
        tau = np.broadcast_to(np.asarray(t, dtype=float) - self.t0, (len(p),))[:, None]
        centres = self.position[None] + tau[:, :, None] * self.velocity[None]     # (N, K, 3)
        radius = self.keep_out_sigmas * (self.sigma[None]
                                         + np.maximum(tau, 0.0) * self.sigma_growth[None])
        return np.linalg.norm(p[:, None, :] - centres, axis=2) - radius

    def contains(self, points: np.ndarray, t: float) -> np.ndarray:
        """Which points lie inside any keep-out region (:meth:`clearance` < 0).

        Parameters
        ----------
        points : ndarray, shape (N, 2) or (N, 3)
            Positions, m.
        t : float
            Time, s.

        Returns
        -------
        ndarray of bool, shape (N,)
            True inside.
        """
        return np.any(self.clearance(points, t) < 0.0, axis=1)

    def kernel_args(self) -> tuple:
        """(position, velocity, radius, radius_growth, t0) for the compiled kernels: the
        keep-out radius k sigma at ``t0`` and its growth k d_U, so the kernels need no k."""
        return (self.position, self.velocity, self.keep_out_radius(self.t0), self.radius_growth,
                float(self.t0))


def metres_inside(points: np.ndarray, times: np.ndarray, obstacles: Obstacles,
                  sigmas: float | None = None) -> float:
    """Metres of a timed polyline that lie inside any obstacle's keep-out region.

    The ONE definition of "metres driven inside keep-out" (the study, ``fleet analyze``).
    Along segment i, from ``points[i]`` at ``times[i]`` to ``points[i+1]`` at ``times[i+1]``, the
    vehicle moves linearly, p(s) = p_i + s (p_i+1 - p_i), t(s) = t_i + s (t_i+1 - t_i), s in
    [0, 1]. Obstacle k is predicted by the deterministic part of (2-10) with (2-11): its centre
    O_P + (t - t0) O_V and its keep-out radius k (O_U + max(t - t0, 0) d_U). So the
    offset p(s) - centre(t(s)) and the radius are both linear in s (segments that straddle t0
    are split there), and ``|offset(s)| - radius(s)`` is convex in s: the part of a segment
    inside one region is one interval, bounded by roots of the quadratic
    ``|offset(s)|^2 = radius(s)^2``. The intervals of all obstacles are united per segment (an
    overlap of two regions counts once) and weighted by the segment's length, so a chord through
    a region counts however coarsely the track is sampled, and a track that only touches a
    boundary (distance == radius) counts 0. "Inside" is strict, as in :meth:`Obstacles.contains`.

    For a truth that random-walks by :func:`propagate`, pass the truth of the step a segment
    starts in: within one step the truth moves exactly linearly, so per-step calls are exact.

    Parameters
    ----------
    points : ndarray, shape (N, 3) or (N, 2)
        Positions driven, m ((N, 2) gets z = 0).
    times : ndarray, shape (N,)
        When each point is driven, s; non-decreasing.
    obstacles : Obstacles
        The regions (their state at ``obstacles.t0``).
    sigmas : float, optional
        k of the keep-out radius, >= 0; default the obstacles' own ``keep_out_sigmas`` (pass
        one only for obstacles that do not carry the run's, as a log's).

    Returns
    -------
    float
        Metres inside, >= 0 (0.0 for fewer than two points or no obstacles).

    Raises
    ------
    ValueError
        For mismatched lengths, non-finite values, decreasing times or a negative ``sigmas``.
    """
    return float(np.sum(segment_metres_inside(points, times, obstacles, sigmas)))


def segment_metres_inside(points: np.ndarray, times: np.ndarray, obstacles: Obstacles,
                          sigmas: float | None = None) -> np.ndarray:
    """Metres of each segment of a timed polyline that lie inside any keep-out region.

    :func:`metres_inside` is their sum; see it for the definition. A guard uses the first
    segment with metres inside as the predicted entry into a region.

    Parameters
    ----------
    points, times, obstacles, sigmas
        As for :func:`metres_inside`.

    Returns
    -------
    ndarray, shape (N - 1,)
        Metres inside per segment (empty for fewer than two points).

    Raises
    ------
    ValueError
        As :func:`metres_inside`.
    """
    if sigmas is None:
        sigmas = obstacles.keep_out_sigmas
    p = _as3(points)
    t = np.asarray(times, dtype=float).reshape(-1)
    if len(t) != len(p):
        raise ValueError(f"metres_inside: {len(p)} points but {len(t)} times")
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(t))):
        raise ValueError("metres_inside: points and times must be finite")
    if not np.isfinite(sigmas) or sigmas < 0:
        raise ValueError(f"metres_inside: sigmas must be finite and >= 0, got {sigmas}")
    if len(p) and np.any(np.diff(t) < 0):
        raise ValueError("metres_inside: times must be non-decreasing")
    if len(p) < 2 or len(obstacles) == 0 or sigmas == 0:
        return np.zeros(max(len(p) - 1, 0))
    t0 = float(obstacles.t0)
    owner = np.arange(len(p) - 1)                                # original segment of each piece
    cut = np.flatnonzero((t[:-1] < t0) & (t[1:] > t0))
    if len(cut):  # split segments at t0 so the radius is linear on each
        owner = np.insert(owner, cut + 1, owner[cut])
        frac = (t0 - t[cut]) / (t[cut + 1] - t[cut])
        p = np.insert(p, cut + 1, p[cut] + frac[:, None] * (p[cut + 1] - p[cut]), axis=0)
        t = np.insert(t, cut + 1, np.full(len(cut), t0))
    seg = np.diff(p, axis=0)                                     # (M, 3)
    length = np.linalg.norm(seg, axis=1)                         # (M,)
    ta, dt = t[:-1], np.diff(t)
    # offset(s) = a + s b and radius(s) = r0 + s r1, per segment (M) and obstacle (K)
    a = p[:-1, None, :] - (obstacles.position[None] + (ta[:, None, None] - t0)
                           * obstacles.velocity[None])          # (M, K, 3)
    b = seg[:, None, :] - dt[:, None, None] * obstacles.velocity[None]
    after = (ta >= t0)[:, None]
    r0 = sigmas * (obstacles.sigma[None] + np.where(after, ta[:, None] - t0, 0.0)
                   * obstacles.sigma_growth[None])
    r1 = sigmas * np.where(after, dt[:, None], 0.0) * obstacles.sigma_growth[None]
    qa = np.einsum("mkj,mkj->mk", b, b) - r1 ** 2
    qb = 2.0 * (np.einsum("mkj,mkj->mk", a, b) - r0 * r1)
    qc = np.einsum("mkj,mkj->mk", a, a) - r0 ** 2
    disc = qb ** 2 - 4.0 * qa * qc
    root = np.sqrt(np.maximum(disc, 0.0))
    q = -0.5 * (qb + np.where(qb >= 0, root, -root))             # the stable quadratic roots
    with np.errstate(divide="ignore", invalid="ignore"):
        s1 = np.where(qa != 0, q / qa, np.nan)
        s2 = np.where(q != 0, qc / q, np.nan)
    real = disc >= 0
    s1 = np.where(real & np.isfinite(s1), np.clip(s1, 0.0, 1.0), 0.0)
    s2 = np.where(real & np.isfinite(s2), np.clip(s2, 0.0, 1.0), 0.0)
    # [0, 1] cut at the roots: on each piece the sign of |offset| - radius is constant
    cuts = np.sort(np.stack([np.zeros_like(s1), s1, s2, np.ones_like(s1)], axis=2), axis=2)
    lo, hi = cuts[..., :-1], cuts[..., 1:]                       # (M, K, 3)
    mid = 0.5 * (lo + hi)
    off = a[:, :, None, :] + mid[..., None] * b[:, :, None, :]
    inside = np.linalg.norm(off, axis=3) < r0[..., None] + mid * r1[..., None]
    inside &= hi > lo
    lo = np.where(inside, lo, 0.0).reshape(len(length), -1)
    hi = np.where(inside, hi, 0.0).reshape(len(length), -1)
    order = np.argsort(lo, axis=1)                               # union of the intervals
    lo = np.take_along_axis(lo, order, axis=1)
    hi = np.take_along_axis(hi, order, axis=1)
    reach = np.maximum.accumulate(hi, axis=1)
    before = np.concatenate([np.zeros((len(length), 1)), reach[:, :-1]], axis=1)
    covered = np.maximum(hi - np.maximum(lo, before), 0.0).sum(axis=1)
    return np.bincount(owner, weights=np.minimum(covered, 1.0) * length,
                       minlength=int(owner[-1]) + 1)


def propagate(obstacles: Obstacles, dt: float, velocity_noise: float,
              rng: np.random.Generator) -> Obstacles:
    """One step of (2-10): O_P += dt O_V; O_V += X ~ N(0, velocity_noise); O_U += dt d_U.

    Parameters
    ----------
    obstacles : Obstacles
        The truth at ``t0``.
    dt : float
        Step, s.
    velocity_noise : float
        Standard deviation of the velocity's random walk per step, m/s (vertical only for
        obstacles that already move vertically).
    rng : numpy.random.Generator
        The simulator's stream.

    Returns
    -------
    Obstacles
        The truth at ``t0 + dt``.
    """
    noise = rng.normal(0.0, velocity_noise, size=obstacles.velocity.shape)
    if obstacles.position.shape[1] == 3:
        noise[:, 2] = 0.0 if np.all(obstacles.velocity[:, 2] == 0) else noise[:, 2]
    return replace(obstacles, position=obstacles.position + dt * obstacles.velocity,
                   velocity=obstacles.velocity + noise,
                   sigma=obstacles.sigma + dt * obstacles.sigma_growth, t0=obstacles.t0 + dt)


def _as3(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    if a.size == 0:
        return np.zeros((0, 3))
    a = np.atleast_2d(a)
    if a.shape[1] == 2:
        a = np.column_stack([a, np.zeros(len(a))])
    if a.shape[1] != 3:
        raise ValueError(f"expected (K, 2) or (K, 3) vectors, got shape {a.shape}")
    return np.ascontiguousarray(a)
