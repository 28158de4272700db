"""The synthetic ocean of the thesis: Lamb vortices on a grid, layered in 3D, evolving in time."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sim_ocean.model.grid import CurrentGrid
from sim_ocean.model.vortices import (LayerProfile, VortexDrift, evolve, grid_vortices,
                                      layer_vortices, place_vortices)


@dataclass(frozen=True)
class VortexOcean:
    """Parameters of a Lamb-vortex ocean (2-2)..(2-7).

    Attributes
    ----------
    extent : tuple of float
        (x, y) or (x, y, depth), m.
    grid : tuple of int
        Samples per axis, (nx, ny) or (nx, ny, nz), at least 2 each.
    vortices : int
        How many Lamb vortices.
    peak_speed : tuple of float
        Range of the vortices' peak azimuthal speeds, m/s.
    core_radius : tuple of float, optional
        Range of their core radii, m (None: :func:`place_vortices`'s default).
    drift : VortexDrift
        How they evolve in time (zero: a static field).
    time_step, horizon : float
        The forecast covers [0, horizon] s in steps of ``time_step`` (one snapshot when
        static).
    profile : LayerProfile, optional
        How the layers of a 3D ocean differ (None: a default from the depth and core radii).
    """

    extent: tuple[float, ...]
    grid: tuple[int, ...]
    vortices: int = 50
    peak_speed: tuple[float, float] = (0.15, 0.45)
    core_radius: tuple[float, float] | None = None
    drift: VortexDrift = field(default_factory=VortexDrift)
    time_step: float = 3600.0
    horizon: float = 0.0
    profile: LayerProfile | None = None

    def __post_init__(self) -> None:
        if len(self.extent) not in (2, 3) or len(self.grid) != len(self.extent):
            raise ValueError("extent and grid must both have 2 or 3 entries")
        if any(e <= 0 for e in self.extent):
            raise ValueError("extent must be positive")
        if any(n < 2 for n in self.grid):
            raise ValueError("grid needs at least 2 samples per axis")

    @property
    def dims(self) -> int:
        """2 or 3."""
        return len(self.extent)

    def axes(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The grid's x, y and z axes, m (z = [0] in 2D, from -depth to 0 in 3D)."""
        x = np.linspace(0.0, self.extent[0], self.grid[0])
        y = np.linspace(0.0, self.extent[1], self.grid[1])
        z = np.linspace(-self.extent[2], 0.0, self.grid[2]) if self.dims == 3 else np.zeros(1)
        return x, y, z

    def times(self) -> np.ndarray:
        """The forecast's snapshot times, s ([0] when static or without a horizon)."""
        if self.drift.is_static or self.horizon <= 0.0:
            return np.zeros(1)
        steps = int(np.ceil(self.horizon / self.time_step))
        return np.arange(steps + 1) * self.time_step


def vortex_ocean(ocean: VortexOcean, rng: np.random.Generator) -> CurrentGrid:
    """Draw the vortices and sample the (possibly layered, evolving) field.

    Parameters
    ----------
    ocean : VortexOcean
        Its parameters.
    rng : numpy.random.Generator
        The scenario's ocean stream.

    Returns
    -------
    CurrentGrid
        The field on the ocean's grid and times.
    """
    x, y, z = ocean.axes()
    base = place_vortices(ocean.vortices, (ocean.extent[0], ocean.extent[1]), rng,
                          ocean.peak_speed, ocean.core_radius)
    gamma = 0.0
    if ocean.dims == 3:
        profile = ocean.profile or LayerProfile(decay_depth=ocean.extent[2],
                                                shift=0.05 * float(np.mean(base.core_radius))
                                                if len(base) else 0.0)
        gamma = profile.gamma
        depths_surface_first = -z[::-1]
        layers = layer_vortices(base, depths_surface_first, profile, rng)[::-1]
    else:
        layers = [base]
    times = ocean.times()
    snapshots = [layers]
    current = layers
    for _ in times[1:]:
        current = [evolve(v, ref, ocean.drift, ocean.time_step, rng)
                   for v, ref in zip(current, layers, strict=True)]
        snapshots.append(current)
    return grid_vortices(snapshots, x, y, z, times, gamma)
