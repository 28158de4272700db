"""B-spline paths by uniform subdivision, (2-28)..(2-35).

Uniform subdivision of order epsilon (Lane-Riesenfeld): each round doubles the polygon, the even
points being the old ones and the odd ones midpoints (2-35), then averages neighbours
epsilon - 2 times (2-34). Its limit is the uniform B-spline of order epsilon (2-28)..(2-33).
The end points are repeated epsilon - 1 times, a multiplicity each round preserves, so the curve
starts exactly at the start and ends exactly at the goal.

Subdivision is linear in the control points, so the whole map from the control polygon to the
``samples`` path points is one matrix, built once per (points, order, samples) and applied to
every particle with a matrix product.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np


def _subdivide(poly: np.ndarray, order: int) -> np.ndarray:
    doubled = np.empty((2 * len(poly) - 1, poly.shape[1]))
    doubled[0::2] = poly
    doubled[1::2] = 0.5 * (poly[:-1] + poly[1:])
    for _ in range(order - 2):
        doubled = 0.5 * (doubled[:-1] + doubled[1:])
    return doubled


@lru_cache(maxsize=64)
def _matrix(n_points: int, order: int, samples: int) -> np.ndarray:
    mult = order - 1
    eye = np.eye(n_points)
    poly = np.vstack([eye[:1]] * (mult - 1) + [eye] + [eye[-1:]] * (mult - 1))
    while len(poly) - 2 * (mult - 1) < samples:
        poly = _subdivide(poly, order)
    if mult > 1:
        poly = poly[mult - 1: len(poly) - (mult - 1)]
    # Resample uniformly in the subdivision parameter to exactly ``samples`` rows.
    where = np.linspace(0.0, len(poly) - 1.0, samples)
    lo = np.minimum(np.floor(where).astype(int), len(poly) - 2)
    frac = (where - lo)[:, None]
    out = (1.0 - frac) * poly[lo] + frac * poly[lo + 1]
    out[0] = eye[0]
    out[-1] = eye[-1]
    out.setflags(write=False)
    return out


def subdivision_matrix(n_points: int, order: int = 4, samples: int = 1152) -> np.ndarray:
    """The subdivision matrix S with path = S @ polygon, (2-34), (2-35).

    Parameters
    ----------
    n_points : int
        Points of the whole control polygon (start, control points, goal).
    order : int
        The B-spline order epsilon (4 = cubic).
    samples : int
        Path samples N.

    Returns
    -------
    numpy.ndarray
        S (N, n_points), read-only; rows sum to one and the first and last rows pick the
        start and the goal exactly.
    """
    if order < 2:
        raise ValueError(f"B-spline order must be >= 2, got {order}")
    if n_points < 2:
        raise ValueError(f"a path needs at least 2 polygon points, got {n_points}")
    if samples < 2:
        raise ValueError(f"a path needs at least 2 samples, got {samples}")
    return _matrix(int(n_points), int(order), int(samples))


def path_points(polygons: np.ndarray, order: int = 4, samples: int = 1152) -> np.ndarray:
    """Path samples of the B-splines of control polygons, (2-28)..(2-35).

    Parameters
    ----------
    polygons : numpy.ndarray
        Control polygons (P, n, d), or one polygon (n, d).
    order : int
        The B-spline order epsilon.
    samples : int
        Path samples N.

    Returns
    -------
    numpy.ndarray
        Paths (P, N, d), or (N, d) for one polygon.
    """
    polys = np.asarray(polygons, dtype=float)
    single = polys.ndim == 2
    if single:
        polys = polys[None]
    s = subdivision_matrix(polys.shape[1], order, samples)
    out = np.einsum("sn,pnd->psd", s, polys)
    return out[0] if single else out


def path_coordinates(polygons: np.ndarray, order: int, samples: int) -> tuple[np.ndarray, ...]:
    """Path samples axis by axis: the layout the cost kernel reads.

    Parameters
    ----------
    polygons : numpy.ndarray
        Control polygons (P, n, d).
    order : int
        The B-spline order epsilon.
    samples : int
        Path samples N.

    Returns
    -------
    tuple of numpy.ndarray
        d contiguous arrays (P, N), one per axis.
    """
    s = subdivision_matrix(polygons.shape[1], order, samples)
    st = np.ascontiguousarray(s.T)
    return tuple(np.ascontiguousarray(polygons[:, :, k] @ st) for k in range(polygons.shape[2]))


@dataclass(frozen=True, eq=False)
class SubdivisionBand:
    """The subdivision matrix in banded form for compiled kernels.

    Attributes
    ----------
    points : int
        Points of the control polygon.
    first : numpy.ndarray
        (N,) int64: the first polygon point of each row's band.
    weights : numpy.ndarray
        (N, band): row i of the matrix is ``weights[i]`` on polygon points ``first[i]`` ..
        ``first[i] + band - 1``.
    """

    points: int
    first: np.ndarray
    weights: np.ndarray


@lru_cache(maxsize=64)
def subdivision_band(n_points: int, order: int = 4, samples: int = 1152) -> SubdivisionBand:
    """:func:`subdivision_matrix` in banded form (cached).

    Parameters
    ----------
    n_points : int
        Points of the whole control polygon.
    order : int
        The B-spline order epsilon.
    samples : int
        Path samples N.

    Returns
    -------
    SubdivisionBand
        The same matrix as its non-zero band, read-only.
    """
    s = subdivision_matrix(n_points, order, samples)
    nonzero = np.abs(s) > 0
    first = np.argmax(nonzero, axis=1)
    last = n_points - 1 - np.argmax(nonzero[:, ::-1], axis=1)
    width = int((last - first).max()) + 1
    first = np.minimum(first, n_points - width)
    cols = first[:, None] + np.arange(width)[None, :]
    weights = np.take_along_axis(s, cols, axis=1)
    first.setflags(write=False)
    weights = np.ascontiguousarray(weights)
    weights.setflags(write=False)
    return SubdivisionBand(n_points, first.astype(np.int64), weights)
