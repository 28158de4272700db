"""Terrain: land and seabed elevation from fractional Brownian motion (thesis 4.4.6).

The elevation h(x, y) (m, z up) is a spectrally synthesised fBm surface: random phases with
amplitude |k|^-(H+1) for Hurst exponent H, i.e. a power spectrum |k|^-(2H+2). It is shifted so
that ``land_fraction`` of the area is above sea level and scaled so that the deepest point lies
at -max_depth. A point collides with terrain when its z is below h(x, y) + clearance; in 2D
(z = 0) that is exactly "on land".
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from sim_ocean.model.grid import _cell, _regular_cell, cell_coefficients


@dataclass(frozen=True, eq=False)
class Terrain:
    """Terrain elevation on a regular grid; validated, read-only.

    Attributes
    ----------
    x : ndarray, shape (nx,)
        Regular axis, m, at least 2 points.
    y : ndarray, shape (ny,)
        Regular axis, m, at least 2 points.
    elevation : ndarray, shape (ny, nx)
        h, m, z up: > 0 is land.
    """

    x: np.ndarray
    y: np.ndarray
    elevation: np.ndarray

    def __post_init__(self) -> None:
        x = np.asarray(self.x, dtype=float)
        y = np.asarray(self.y, dtype=float)
        h = np.ascontiguousarray(self.elevation, dtype=float)
        if h.shape != (y.size, x.size):
            raise ValueError(f"elevation has shape {h.shape}, "
                             f"expected (ny, nx) = {(y.size, x.size)}")
        if x.size < 2 or y.size < 2:
            raise ValueError("terrain needs at least 2 x 2 samples")
        if not np.all(np.isfinite(h)):
            raise ValueError("terrain elevation holds non-finite values")
        h.setflags(write=False)
        object.__setattr__(self, "x", x)
        object.__setattr__(self, "y", y)
        object.__setattr__(self, "elevation", h)

    def kernel_args(self) -> tuple:
        """The elevation packed for the compiled kernels (see :func:`terrain_height`)."""
        cached = self.__dict__.get("_kernel_args")
        if cached is None:
            coef = np.ascontiguousarray(cell_coefficients(self.elevation)[None, None])
            cached = (coef, float(self.x[0]), 1.0 / float(self.x[1] - self.x[0]), self.x.size,
                      float(self.y[0]), 1.0 / float(self.y[1] - self.y[0]), self.y.size)
            object.__setattr__(self, "_kernel_args", cached)
        return cached

    def height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Bilinear elevation.

        Parameters
        ----------
        x, y : array_like
            Positions, m, of shapes that broadcast together.

        Returns
        -------
        ndarray
            h, m, of the broadcast shape.
        """
        xs, ys = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        flat = _heights(self.kernel_args(), np.ascontiguousarray(xs.ravel()),
                        np.ascontiguousarray(ys.ravel()))
        return flat.reshape(xs.shape)

    def is_land(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Where the elevation is above sea level.

        Parameters
        ----------
        x, y : array_like
            Positions, m, of shapes that broadcast together.

        Returns
        -------
        ndarray of bool
            True on land.
        """
        return self.height(x, y) > 0.0


@numba.njit(cache=True, inline="always")
def terrain_height(terrain: tuple, x: float, y: float) -> float:
    """Bilinear terrain elevation at one point (callable from compiled code).

    Parameters
    ----------
    terrain : tuple
        :meth:`Terrain.kernel_args`.
    x, y : float
        Position, m.

    Returns
    -------
    float
        h, m.
    """
    h, x0, idx, nx, y0, idy, ny = terrain
    ix, fx = _regular_cell(x, x0, idx, nx)
    iy, fy = _regular_cell(y, y0, idy, ny)
    return _cell(h, 0, 0, iy, ix, fy, fx, 0)


@numba.njit(cache=True)
def _heights(terrain: tuple, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    out = np.empty(x.size)
    for i in range(x.size):
        out[i] = terrain_height(terrain, x[i], y[i])
    return out


def fbm_terrain(x: np.ndarray, y: np.ndarray, rng: np.random.Generator, hurst: float = 0.8,
                land_fraction: float = 0.1, max_depth: float = 200.0,
                max_height: float = 20.0) -> Terrain:
    """An fBm landscape (the module docstring).

    Parameters
    ----------
    x, y : ndarray
        Regular axes, m.
    rng : numpy.random.Generator
        The terrain's stream.
    hurst : float
        Hurst exponent H, in (0, 1).
    land_fraction : float
        Share of the area above sea level, in [0, 1).
    max_depth, max_height : float
        The deepest point and the highest, m.

    Returns
    -------
    Terrain
        The landscape.

    Raises
    ------
    ValueError
        For ``hurst`` or ``land_fraction`` out of range.
    """
    if not 0.0 < hurst < 1.0:
        raise ValueError(f"hurst must be in (0, 1), got {hurst}")
    if not 0.0 <= land_fraction < 1.0:
        raise ValueError(f"land_fraction must be in [0, 1), got {land_fraction}")
    ny, nx = y.size, x.size
    kx = np.fft.fftfreq(nx)[None, :]
    ky = np.fft.fftfreq(ny)[:, None]
    k = np.hypot(kx, ky)
    k[0, 0] = np.inf
    amplitude = k ** (-(hurst + 1.0))
    phase = rng.uniform(0.0, 2.0 * np.pi, size=(ny, nx))
    spectrum = amplitude * rng.normal(size=(ny, nx)) * np.exp(1j * phase)
    surface = np.real(np.fft.ifft2(spectrum))
    level = np.quantile(surface, 1.0 - land_fraction) if land_fraction > 0 else surface.max() + 1e-9
    surface = surface - level
    low = surface.min()
    high = surface.max()
    elevation = np.where(surface > 0, surface / high * max_height if high > 0 else 0.0,
                         surface / low * -max_depth if low < 0 else 0.0)
    return Terrain(x, y, elevation)


def flat_seabed(x: np.ndarray, y: np.ndarray, depth: float) -> Terrain:
    """A flat seabed everywhere (no land).

    Parameters
    ----------
    x, y : ndarray
        Regular axes, m.
    depth : float
        Its depth, m, positive down.

    Returns
    -------
    Terrain
        h = -depth.
    """
    return Terrain(x, y, np.full((y.size, x.size), -float(depth)))
