"""Where control points may lie: FS (3-1..3-5), CC/CS (3-6..3-12), ASD/SSD (3-13..3-36).

Every decomposition is a box in polar (2D: s, theta) or spherical (3D: s, theta, phi)
coordinates about the start, one box per control point: s is the distance from the start,
theta the azimuth counter-clockwise from east (x), phi the polar angle from up (+z). A particle
is the flat vector [s_1, theta_1, (phi_1), s_2, ...]; :meth:`Decomposition.decode` turns
particles into Cartesian control points.

* ``fs``: every control point anywhere in s in [0, l] and the whole opening angle.
  The thesis draws theta in [0, pi/2] for a goal to the north-east (3-5); here the quarter
  plane is generalised to theta_goal +/- pi/4 so that any heading works the same way.
* ``cc`` (2D) / ``cs`` (3D): control point j on the circle/sphere of radius j/(m+1) l (3-6).
* ``ssd`` (ASD in 2D, SSD in 3D): omega = m/q shells between radii (i-1)/omega l and
  i/omega l (3-16, 3-17), q control points per shell, within theta_goal +/- opening angle
  (3-13..3-15) and phi_goal +/- opening angle (3-19..3-24).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

import numba
import numpy as np



class DecompositionKind(StrEnum):
    """The decompositions of the module docstring."""

    FS = "fs"
    CC = "cc"     # CS in 3D
    SSD = "ssd"   # ASD in 2D


#: The thesis's other names for two of them: ASD is SSD in 2D, CS is CC in 3D.
KIND_ALIASES = {"asd": DecompositionKind.SSD, "cs": DecompositionKind.CC}
FS_HALF_ANGLE = np.pi / 4.0
#: Half-angle of the ASD/SSD shells about the goal heading. The thesis gives no value; pi/3
#: finds the reference planner's route more often than pi/4 or pi/2 (docs/planner.md).
DEFAULT_OPENING_ANGLE = np.pi / 3.0


@dataclass(frozen=True, eq=False)
class Decomposition:
    """Per-control-point bounds in (s, theta[, phi]) about a centre (module docstring).

    Attributes
    ----------
    kind : str
        "fs", "cc" or "ssd".
    start, goal : numpy.ndarray
        (d,) the path's ends.
    lower, upper : numpy.ndarray
        (m, k) bounds of each control point's coordinates, k = 2 (2D) or 3 (3D).
    radii : numpy.ndarray
        The radii of the circles or shell boundaries.
    origin : numpy.ndarray or None
        Where the coordinates are measured from; None = the start.
    """

    kind: DecompositionKind
    start: np.ndarray
    goal: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    radii: np.ndarray
    #: Where the polar/spherical coordinates are measured from; None = the start. The dynamic
    #: shells of on-line re-planning (4.3) keep the off-line start as their centre while the
    #: path starts at the vehicle's predicted position.
    origin: np.ndarray | None = None

    @property
    def centre(self) -> np.ndarray:
        """The point the coordinates (s, theta[, phi]) are measured from."""
        return self.start if self.origin is None else self.origin

    @property
    def dims(self) -> int:
        """Space dimensions d, 2 or 3."""
        return self.start.size

    @property
    def control_points(self) -> int:
        """Control points m."""
        return self.lower.shape[0]

    @property
    def dimension(self) -> int:
        """Length of one particle."""
        return self.lower.size

    @property
    def flat_lower(self) -> np.ndarray:
        """The lower bounds as one particle (m k,)."""
        return self.lower.reshape(-1)

    @property
    def flat_upper(self) -> np.ndarray:
        """The upper bounds as one particle (m k,)."""
        return self.upper.reshape(-1)

    @property
    def length(self) -> float:
        """l, the straight-line distance from start to goal (3-3, 3-18)."""
        return float(np.linalg.norm(self.goal - self.start))

    def initial(self, count: int, rng: np.random.Generator) -> np.ndarray:
        """Particles drawn uniformly inside the bounds, (3-33)..(3-35).

        Parameters
        ----------
        count : int
            Particles P.
        rng : numpy.random.Generator
            The source of the draws.

        Returns
        -------
        numpy.ndarray
            Particles (P, m k).
        """
        lo, hi = self.flat_lower, self.flat_upper
        return lo + rng.random((count, lo.size)) * (hi - lo)

    def within(self, particles: np.ndarray) -> np.ndarray:
        """Element-wise bound check, (3-29), (3-32).

        Parameters
        ----------
        particles : numpy.ndarray
            Particles (P, m k).

        Returns
        -------
        numpy.ndarray
            (P, m k) bool: True where a coordinate is inside its bounds.
        """
        return (particles >= self.flat_lower) & (particles <= self.flat_upper)

    def decode(self, particles: np.ndarray) -> np.ndarray:
        """Cartesian control points of particles, (3-1, 3-2) / (3-9..3-11).

        Parameters
        ----------
        particles : numpy.ndarray
            Particles (P, m k).

        Returns
        -------
        numpy.ndarray
            Control points (P, m, d).
        """
        return self.polygons(particles)[:, 1:-1]

    def encode(self, points: np.ndarray) -> np.ndarray:
        """The inverse of :meth:`decode`.

        Parameters
        ----------
        points : numpy.ndarray
            Cartesian control points (P, m, d).

        Returns
        -------
        numpy.ndarray
            Particles (P, m k) whose decoded control points are ``points``, azimuths taken
            within pi of the middle of their bounds.
        """
        d = np.asarray(points, dtype=float) - self.centre
        s = np.linalg.norm(d, axis=2)
        theta = np.arctan2(d[:, :, 1], d[:, :, 0])
        theta = self._unwrap(theta)
        if self.dims == 2:
            return np.stack([s, theta], axis=2).reshape(len(d), -1)
        phi = np.arccos(np.clip(np.divide(d[:, :, 2], s, out=np.zeros_like(s), where=s > 0), -1, 1))
        return np.stack([s, theta, phi], axis=2).reshape(len(d), -1)

    def polygons(self, particles: np.ndarray) -> np.ndarray:
        """Whole control polygons of particles.

        Parameters
        ----------
        particles : numpy.ndarray
            Particles (P, m k).

        Returns
        -------
        numpy.ndarray
            Polygons (P, m + 2, d): the start, the decoded control points, the goal.
        """
        p = np.ascontiguousarray(particles, dtype=float).reshape(len(particles), -1)
        return _polygons(p, self.control_points, self.start, self.goal, self.centre)

    def _unwrap(self, theta: np.ndarray) -> np.ndarray:
        centre = 0.5 * (self.lower[:, 1] + self.upper[:, 1])
        return centre + (theta - centre + np.pi) % (2 * np.pi) - np.pi


@numba.njit(cache=True)
def _polygons(particles: np.ndarray, m: int, start: np.ndarray, goal: np.ndarray,
              origin: np.ndarray) -> np.ndarray:
    """Start, control points from polar (3-1, 3-2) or spherical (3-9..3-11) coordinates about
    ``origin`` (the start, except for dynamic shells), goal."""
    n = particles.shape[0]
    d = start.size
    k = particles.shape[1] // m
    out = np.empty((n, m + 2, d))
    for i in range(n):
        out[i, 0] = start
        out[i, m + 1] = goal
        for j in range(m):
            s = particles[i, j * k]
            theta = particles[i, j * k + 1]
            if d == 2:
                out[i, j + 1, 0] = origin[0] + s * math.cos(theta)
                out[i, j + 1, 1] = origin[1] + s * math.sin(theta)
            else:
                phi = particles[i, j * k + 2]
                out[i, j + 1, 0] = origin[0] + s * math.sin(phi) * math.cos(theta)
                out[i, j + 1, 1] = origin[1] + s * math.sin(phi) * math.sin(theta)
                out[i, j + 1, 2] = origin[2] + s * math.cos(phi)
    return out


def decompose(kind: DecompositionKind, start: np.ndarray, goal: np.ndarray, control_points: int,
              per_shell: int = 1, opening_angle: float = DEFAULT_OPENING_ANGLE) -> Decomposition:
    """Build a decomposition from start to goal: FS (3-4), CC/CS (3-6) or ASD/SSD (3-16).

    Parameters
    ----------
    kind : str
        "fs", "cc" or "ssd".
    start, goal : numpy.ndarray
        (d,) the path's ends, d = 2 or 3, distinct.
    control_points : int
        Control points m.
    per_shell : int
        Control points per shell q of (3-17); must divide m.
    opening_angle : float
        The half-angle of (3-14), (3-15) for "ssd" and "cc" (rad).

    Returns
    -------
    Decomposition
        The bounds (read-only) about the start.
    """
    start = np.asarray(start, dtype=float)
    goal = np.asarray(goal, dtype=float)
    if kind not in tuple(DecompositionKind):
        raise ValueError(f"unknown decomposition {kind!r}; "
                         f"valid: {', '.join(DecompositionKind)}")
    kind = DecompositionKind(kind)
    if start.shape != goal.shape or start.size not in (2, 3):
        raise ValueError("start and goal must both be 2D or both 3D points")
    m = int(control_points)
    if m < 1:
        raise ValueError(f"control_points must be >= 1, got {m}")
    if per_shell < 1 or m % per_shell:
        raise ValueError(f"points per shell ({per_shell}) must divide control_points ({m})")
    if not 0.0 < opening_angle <= np.pi:
        raise ValueError(f"opening angle must be in (0, pi], got {opening_angle}")
    delta = goal - start
    length = float(np.linalg.norm(delta))
    if length == 0.0:
        raise ValueError("start and goal coincide")
    theta_goal = float(np.arctan2(delta[1], delta[0]))              # (3-13), (3-19)
    half = FS_HALF_ANGLE if kind == DecompositionKind.FS else opening_angle
    if kind == DecompositionKind.FS:
        s_lo = np.zeros(m)
        s_hi = np.full(m, length)                                     # (3-4)
        radii = np.array([0.0, length])
    elif kind == DecompositionKind.CC:
        r = np.arange(1, m + 1) / (m + 1) * length                     # (3-6)
        s_lo, s_hi = r, r.copy()                                      # (3-7)
        radii = np.concatenate([[0.0], r, [length]])
    else:
        omega = m // per_shell                                        # (3-17)
        radii = np.arange(omega + 1) / omega * length                 # (3-16)
        shell = np.arange(m) // per_shell
        s_lo, s_hi = radii[shell], radii[shell + 1]                   # (3-25), (3-26)
    t_lo = np.full(m, theta_goal - half)                              # (3-14), (3-27)
    t_hi = np.full(m, theta_goal + half)                              # (3-15), (3-28)
    cols_lo = [s_lo, t_lo]
    cols_hi = [s_hi, t_hi]
    if start.size == 3:
        phi_goal = float(np.arccos(np.clip(delta[2] / length, -1.0, 1.0)))   # (3-20)
        cols_lo.append(np.full(m, max(phi_goal - half, 0.0)))         # (3-23), (3-30)
        cols_hi.append(np.full(m, min(phi_goal + half, np.pi)))       # (3-24), (3-31)
    lower = np.stack(cols_lo, axis=1)
    upper = np.stack(cols_hi, axis=1)
    for a in (lower, upper, radii):
        a.setflags(write=False)
    return Decomposition(kind, start, goal, lower, upper, radii)
