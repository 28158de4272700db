"""Dynamic shell space decomposition for on-line re-planning (thesis 4.3, 4.3.2.2, 6.3.2).

The off-line plan decomposes the space between the start S0 and the goal into omega shells
(annuli in 2D, spherical shells in 3D) of width w = l0 / omega about S0 (3-16, 3-17), each
holding q control points within +/- the opening angle of the goal heading (3-13..3-15,
3-19..3-24). The on-line planner keeps that geometry in the world frame and, every cycle:

* removes the shells behind the vehicle's predicted position (radius rho_P = |P - S0| at or
  beyond a shell's outer radius) together with their control points, and trims the shell the
  vehicle is in back to [rho_P, outer] (4-2..4-4, Figure 4.3);
* when the target moves (4.3.2.2, Figure 4.5): if it comes closer by more than one shell
  (rho_G inside the next-to-last shell) the outermost shell becomes redundant and is removed;
  if it moves beyond the outermost shell a shell is added, with q new control points;
* points the angular bounds at the goal's current heading from S0 and, optionally, narrows
  the opening angle as the vehicle closes on the target (6.3.2).

Control point j of the remaining shells lies in shell ``first + j // q``. Shell ids are the
global indices k of the shells [k w, (k + 1) w], so that a control point keeps its identity
from one cycle to the next (the population filter of Algorithm 4.1).

Decisions where the thesis is silent: a trimmed shell thinner than ``min_fraction`` of a shell
width is removed with the shells behind (a control point squeezed against the vehicle would
only kink the path); when no shell is left ahead of the vehicle but the target is not reached
(it moved behind the vehicle) the shells are rebuilt about the vehicle's position.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from coordinator.planning.decomposition import (DEFAULT_OPENING_ANGLE, Decomposition,
                                                DecompositionKind)

#: A trimmed shell thinner than this fraction of the shell width is removed.
MIN_SHELL_FRACTION = 0.1


@dataclass(frozen=True, eq=False)
class DynamicShells:
    """The shells left ahead of the vehicle (module docstring).

    Attributes
    ----------
    origin : numpy.ndarray
        (d,) S0, the centre of every shell (the off-line start).
    goal : numpy.ndarray
        (d,) the goal the angular bounds point at.
    width : float
        w = l0 / omega, the shell width (m).
    first, count : int
        The global ids of the shells left: first .. first + count - 1.
    inner : float
        The trimmed inner radius of the first shell (m).
    per_shell : int
        q, control points per shell.
    opening_angle : float
        The half-angle about the heading from ``origin`` to ``goal`` (rad).
    """

    origin: np.ndarray
    goal: np.ndarray
    width: float
    first: int
    count: int
    inner: float
    per_shell: int = 1
    opening_angle: float = DEFAULT_OPENING_ANGLE

    @property
    def dims(self) -> int:
        """Space dimensions d, 2 or 3."""
        return self.origin.size

    @property
    def control_points(self) -> int:
        """Control points m = count q."""
        return self.count * self.per_shell

    @property
    def ids(self) -> np.ndarray:
        """The global shell id of every control point (m,)."""
        return self.first + np.arange(self.control_points) // self.per_shell

    @property
    def outer(self) -> float:
        """Outer radius of the outermost shell."""
        return (self.first + self.count) * self.width

    @property
    def radii(self) -> np.ndarray:
        """Shell boundaries (count + 1,): the trimmed inner radius, then the outer radii."""
        return np.concatenate([[self.inner],
                               (self.first + 1 + np.arange(self.count)) * self.width])

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Per-control-point bounds about the origin, (4-4).

        Returns
        -------
        tuple of numpy.ndarray
            Lower and upper bounds (m, k) in (s, theta[, phi]).
        """
        r = self.radii
        shell = np.arange(self.control_points) // self.per_shell
        s_lo, s_hi = r[shell], r[shell + 1]
        delta = self.goal - self.origin
        theta_goal = math.atan2(delta[1], delta[0])
        half = self.opening_angle
        m = self.control_points
        lo = [s_lo, np.full(m, theta_goal - half)]
        hi = [s_hi, np.full(m, theta_goal + half)]
        if self.dims == 3:
            length = float(np.linalg.norm(delta))
            phi_goal = (math.acos(max(-1.0, min(1.0, delta[2] / length))) if length > 0
                        else 0.5 * math.pi)
            lo.append(np.full(m, max(phi_goal - half, 0.0)))
            hi.append(np.full(m, min(phi_goal + half, math.pi)))
        return np.stack(lo, axis=1), np.stack(hi, axis=1)

    def decomposition(self, start: np.ndarray) -> Decomposition:
        """The shells as a :class:`Decomposition`.

        Parameters
        ----------
        start : numpy.ndarray
            (d,) where the path starts (the vehicle's predicted position).

        Returns
        -------
        Decomposition
            From ``start`` to the goal, coordinates about the shells' origin.
        """
        lower, upper = self.bounds()
        for a in (lower, upper):
            a.setflags(write=False)
        return Decomposition(DecompositionKind.SSD, np.asarray(start, dtype=float), self.goal,
                             lower, upper, self.radii, self.origin)


def initial_shells(start: np.ndarray, goal: np.ndarray, control_points: int, per_shell: int = 1,
                   opening_angle: float = DEFAULT_OPENING_ANGLE) -> DynamicShells:
    """The off-line decomposition (3-16, 3-17): omega = m / q shells from start to goal.

    Parameters
    ----------
    start, goal : numpy.ndarray
        (d,) distinct points.
    control_points : int
        m.
    per_shell : int
        q; must divide m.
    opening_angle : float
        The half-angle about the goal heading (rad).

    Returns
    -------
    DynamicShells
        All omega shells, about ``start``.
    """
    start = np.asarray(start, dtype=float)
    goal = np.asarray(goal, dtype=float)
    if control_points < 1 or per_shell < 1 or control_points % per_shell:
        raise ValueError(f"points per shell ({per_shell}) must divide control_points "
                         f"({control_points})")
    length = float(np.linalg.norm(goal - start))
    if length == 0.0:
        raise ValueError("start and goal coincide")
    omega = control_points // per_shell
    return DynamicShells(start, goal, length / omega, 0, omega, 0.0, per_shell, opening_angle)


def adaptive_angle(distance: float, initial_distance: float, wide: float, narrow: float) -> float:
    """The opening half-angle narrowing as the vehicle closes on the target (6.3.2).

    Parameters
    ----------
    distance : float
        The vehicle's distance to the target now (m).
    initial_distance : float
        Its distance at the first plan (m).
    wide, narrow : float
        The half-angle at the start and at the target (rad).

    Returns
    -------
    float
        The half-angle, linear in the remaining fraction of the distance.
    """
    frac = min(max(distance / initial_distance, 0.0), 1.0) if initial_distance > 0 else 0.0
    return narrow + (wide - narrow) * frac


def advance_shells(shells: DynamicShells, position: np.ndarray, goal: np.ndarray,
                   opening_angle: float | None = None,
                   min_fraction: float = MIN_SHELL_FRACTION) -> DynamicShells:
    """The shells for the next cycle (4-2..4-4, 4.3.2.2).

    Shells behind the vehicle's predicted position are removed and the one it is in trimmed;
    one shell is removed or added per shell width the target moved.

    Parameters
    ----------
    shells : DynamicShells
        This cycle's shells.
    position : numpy.ndarray
        (d,) the vehicle's predicted position.
    goal : numpy.ndarray
        (d,) the goal (the target's predicted position).
    opening_angle : float, optional
        A new half-angle (6.3.2); None keeps the shells' own.
    min_fraction : float
        A trimmed shell thinner than this fraction of the width is removed.

    Returns
    -------
    DynamicShells
        The next shells; ``count == 0`` when the vehicle is at or beyond the target's shell
        (nothing left to search: arrived, or see :func:`rebuild_shells`).
    """
    position = np.asarray(position, dtype=float)
    goal = np.asarray(goal, dtype=float)
    w = shells.width
    rho_p = float(np.linalg.norm(position - shells.origin))
    rho_g = float(np.linalg.norm(goal - shells.origin))
    first, last = shells.first, shells.first + shells.count          # shells first .. last-1
    # The target (4.3.2.2): it must lie in the outermost shell [(last-1) w, last w].
    while last - first > 0 and rho_g < (last - 1) * w:
        last -= 1                                                     # Figure 4.5(a)
    while rho_g > last * w:
        last += 1                                                     # Figure 4.5(b)
    # The vehicle (4-2..4-4): shells wholly behind it go, the one it is in is trimmed.
    while first < last and (first + 1) * w - max(rho_p, first * w) < min_fraction * w:
        first += 1
    inner = max(rho_p, first * w)
    if rho_p >= rho_g:
        first = last
    angle = shells.opening_angle if opening_angle is None else opening_angle
    return replace(shells, goal=goal, first=first, count=max(last - first, 0), inner=inner,
                   opening_angle=angle)


def rebuild_shells(shells: DynamicShells, position: np.ndarray,
                   goal: np.ndarray) -> DynamicShells:
    """Fresh shells about the vehicle, when the target has moved behind it.

    Parameters
    ----------
    shells : DynamicShells
        The old shells (their width, q and opening angle are kept).
    position : numpy.ndarray
        (d,) the vehicle's position, the new origin.
    goal : numpy.ndarray
        (d,) the goal.

    Returns
    -------
    DynamicShells
        round(l / w) shells (at least one) of about the old width.
    """
    position = np.asarray(position, dtype=float)
    goal = np.asarray(goal, dtype=float)
    length = float(np.linalg.norm(goal - position))
    omega = max(1, int(round(length / shells.width)))
    return DynamicShells(position, goal, length / omega, 0, omega, 0.0, shells.per_shell,
                         shells.opening_angle)
