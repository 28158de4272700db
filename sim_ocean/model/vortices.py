"""Analytic currents from superposed viscous Lamb vortices, (2-2)..(2-7).

A field is a set of vortices (centre, circulation, core radius); it is sampled onto a
:class:`~sim_ocean.model.grid.CurrentGrid` for the planner and the simulator, and evolves in
time by the Gaussian random walk of (2-4)..(2-7).

Physical defaults (documented in scenarios/README.md): each vortex has a core radius drawn
uniformly in [2 %, 6 %] of the larger horizontal extent and a peak azimuthal speed drawn in
[0.15, 0.45] m/s with a random sense of rotation. Fifty such vortices on 100 km give peak
currents of about 1.0-1.6 m/s (median 1.33 m/s over 20 seeds), comparable to an AUV's 1-2 m/s.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from sim_ocean.model.grid import CurrentGrid

#: Peak azimuthal speed of a Lamb vortex is LAMB_PEAK * circulation / (2 pi core radius),
#: reached at r = 1.1209 core radius.
LAMB_PEAK = 0.638_173


@dataclass(frozen=True, eq=False)
class LambVortices:
    """N Lamb vortices; validated.

    Attributes
    ----------
    centres : ndarray, shape (N, 2)
        m.
    circulation : ndarray, shape (N,)
        Signed circulation eta, m^2/s (positive: counter-clockwise).
    core_radius : ndarray, shape (N,)
        Core radius zeta, m, > 0.
    """

    centres: np.ndarray
    circulation: np.ndarray
    core_radius: np.ndarray

    def __post_init__(self) -> None:
        c = np.asarray(self.centres, dtype=float).reshape(-1, 2)
        g = np.asarray(self.circulation, dtype=float).reshape(-1)
        r = np.asarray(self.core_radius, dtype=float).reshape(-1)
        if not (len(c) == len(g) == len(r)):
            raise ValueError("centres, circulation and core_radius must have one entry per vortex")
        if np.any(r <= 0):
            raise ValueError("vortex core radii must be positive")
        object.__setattr__(self, "centres", c)
        object.__setattr__(self, "circulation", g)
        object.__setattr__(self, "core_radius", r)

    def __len__(self) -> int:
        return len(self.circulation)

    def velocity(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Horizontal current of the superposed vortices, (2-2).

        Parameters
        ----------
        x, y : array_like
            Positions, m, of any shapes that broadcast together.

        Returns
        -------
        u, v : ndarray
            m/s, of the broadcast shape.
        """
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        u = np.zeros(np.broadcast(x, y).shape)
        v = np.zeros_like(u)
        vortices = zip(self.centres, self.circulation, self.core_radius, strict=True)
        for (x0, y0), eta, zeta in vortices:
            dx = x - x0
            dy = y - y0
            r2 = dx * dx + dy * dy
            q = r2 / (zeta * zeta)
            # (1 - exp(-r^2/zeta^2)) / r^2, continued smoothly to 1/zeta^2 at the centre.
            with np.errstate(divide="ignore", invalid="ignore"):
                factor = np.where(q > 1e-12, -np.expm1(-q) / np.where(r2 > 0, r2, 1.0),
                                  1.0 / (zeta * zeta))
            scale = eta / (2.0 * np.pi) * factor
            u -= scale * dy
            v += scale * dx
        return u, v

    def vertical_velocity(self, x: np.ndarray, y: np.ndarray, gamma: float) -> np.ndarray:
        """Vertical current w at x, y from the Gaussian profile (2-3), scaled by gamma.

        w = gamma * zeta * eta * N(R; R0, zeta^2 I): the peak is gamma * eta / (2 pi zeta),
        i.e. gamma / LAMB_PEAK times the vortex's peak horizontal speed, signed like eta.

        Parameters
        ----------
        x, y : array_like
            Positions, m, of any shapes that broadcast together.
        gamma : float
            The vertical scale.

        Returns
        -------
        ndarray
            w, m/s, of the broadcast shape.
        """
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        w = np.zeros(np.broadcast(x, y).shape)
        vortices = zip(self.centres, self.circulation, self.core_radius, strict=True)
        for (x0, y0), eta, zeta in vortices:
            r2 = (x - x0) ** 2 + (y - y0) ** 2
            w += gamma * zeta * eta * np.exp(-0.5 * r2 / zeta ** 2) / (2.0 * np.pi * zeta ** 2)
        return w

    def peak_speeds(self) -> np.ndarray:
        """Each vortex's own peak azimuthal speed (m/s)."""
        return LAMB_PEAK * np.abs(self.circulation) / (2.0 * np.pi * self.core_radius)


@dataclass(frozen=True)
class VortexDrift:
    """Random-walk rates of (2-4)..(2-6): standard deviations per second of sim time.

    Zero everywhere is a static field.

    Attributes
    ----------
    centre : float
        Centre displacement, m/s.
    circulation : float
        Fraction of each vortex's initial circulation per second.
    core_radius : float
        Core radius change, m/s.
    """

    centre: float = 0.0
    circulation: float = 0.0
    core_radius: float = 0.0

    @property
    def is_static(self) -> bool:
        """True when nothing drifts."""
        return self.centre == 0.0 and self.circulation == 0.0 and self.core_radius == 0.0


def place_vortices(count: int, extent: tuple[float, float], rng: np.random.Generator,
                   peak_speed: tuple[float, float] = (0.15, 0.45),
                   core_radius: tuple[float, float] | None = None) -> LambVortices:
    """Place vortices uniformly over the area with the documented defaults (module docstring).

    Parameters
    ----------
    count : int
        How many, >= 0.
    extent : tuple of float
        (x, y) extent, m: centres are uniform over [0, extent].
    rng : numpy.random.Generator
        The ocean's stream.
    peak_speed : tuple of float
        Range of peak azimuthal speeds, m/s (the sense of rotation is random).
    core_radius : tuple of float, optional
        Range of core radii, m (None: 2 % to 6 % of the larger extent).

    Returns
    -------
    LambVortices
        The vortices.
    """
    if count < 0:
        raise ValueError("vortex count must be >= 0")
    if core_radius is None:
        big = max(extent)
        core_radius = (0.02 * big, 0.06 * big)
    centres = rng.uniform((0.0, 0.0), extent, size=(count, 2))
    radius = rng.uniform(core_radius[0], core_radius[1], size=count)
    speed = rng.uniform(peak_speed[0], peak_speed[1], size=count)
    sense = rng.choice((-1.0, 1.0), size=count)
    circulation = sense * speed * 2.0 * np.pi * radius / LAMB_PEAK
    return LambVortices(centres, circulation, radius)


def evolve(vortices: LambVortices, reference: LambVortices, drift: VortexDrift, dt: float,
           rng: np.random.Generator) -> LambVortices:
    """One step of the random walk (2-4)..(2-7): R_i = R_{i-1} + dt X^R, and alike for eta, zeta.

    Parameters
    ----------
    vortices : LambVortices
        The vortices now.
    reference : LambVortices
        Their initial state: its circulations scale the circulation noise, and core radii
        never fall below a tenth of its own.
    drift : VortexDrift
        The rates.
    dt : float
        Step, s.
    rng : numpy.random.Generator
        The ocean's stream.

    Returns
    -------
    LambVortices
        The vortices ``dt`` later.
    """
    n = len(vortices)
    centres = vortices.centres + dt * rng.normal(0.0, 1.0, size=(n, 2)) * drift.centre
    circulation = vortices.circulation + dt * rng.normal(0.0, 1.0, size=n) * (
        drift.circulation * np.abs(reference.circulation))
    radius = vortices.core_radius + dt * rng.normal(0.0, 1.0, size=n) * drift.core_radius
    floor = 0.1 * reference.core_radius
    return replace(vortices, centres=centres, circulation=circulation,
                   core_radius=np.maximum(radius, floor))


@dataclass(frozen=True)
class LayerProfile:
    """How a 2D vortex set becomes a layered 3D field (3-D variant of 2-2 with 2-3).

    Layer k at depth d_k keeps the vortices with circulation scaled by exp(-d_k / decay_depth)
    and centres displaced by a random walk of ``shift`` metres per layer; its vertical current
    is (2-3) with scale ``gamma``.

    Attributes
    ----------
    decay_depth : float
        m.
    shift : float
        Standard deviation of the centres' displacement per layer, m.
    gamma : float
        The vertical current's scale.
    """

    decay_depth: float
    shift: float
    gamma: float = 0.01


def layer_vortices(base: LambVortices, depths: np.ndarray, profile: LayerProfile,
                   rng: np.random.Generator) -> list[LambVortices]:
    """The vortex set of every layer.

    Parameters
    ----------
    base : LambVortices
        The surface vortices.
    depths : ndarray
        Layer depths, m, positive down, surface first.
    profile : LayerProfile
        How layers differ.
    rng : numpy.random.Generator
        The ocean's stream.

    Returns
    -------
    list of LambVortices
        One set per depth.
    """
    layers = []
    offset = np.zeros_like(base.centres)
    for depth in depths:
        layers.append(replace(base, centres=base.centres + offset,
                              circulation=base.circulation * np.exp(-depth / profile.decay_depth)))
        offset = offset + rng.normal(0.0, profile.shift, size=offset.shape)
    return layers


def grid_vortices(snapshots: list[list[LambVortices]], x: np.ndarray, y: np.ndarray,
                  z: np.ndarray, times: np.ndarray, gamma: float = 0.0) -> CurrentGrid:
    """Sample vortex sets onto a grid.

    Parameters
    ----------
    snapshots : list of list of LambVortices
        ``snapshots[time][layer]``, layers ordered like ``z``.
    x, y, z : ndarray
        The grid's axes, m.
    times : ndarray
        The snapshots' times, s.
    gamma : float
        The vertical current's scale (3D only; 0: w = 0).

    Returns
    -------
    CurrentGrid
        The sampled field.

    Raises
    ------
    ValueError
        When a snapshot does not have one set per level.
    """
    xx, yy = np.meshgrid(x, y)
    nt, nz = len(snapshots), len(z)
    shape = (nt, nz, y.size, x.size)
    u = np.zeros(shape)
    v = np.zeros(shape)
    w = np.zeros(shape)
    for k, layers in enumerate(snapshots):
        if len(layers) != nz:
            raise ValueError(f"snapshot {k} has {len(layers)} layers, expected {nz}")
        for j, vort in enumerate(layers):
            u[k, j], v[k, j] = vort.velocity(xx, yy)
            if nz > 1 and gamma != 0.0:
                w[k, j] = vort.vertical_velocity(xx, yy, gamma)
    return CurrentGrid(x, y, z, times, u, v, w)
