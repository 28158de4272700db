"""The world the vehicles move in: currents, obstacles, terrain and the operating area."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sim_ocean.model.grid import CurrentGrid
from sim_ocean.model.obstacles import Obstacles
from sim_ocean.model.terrain import Terrain


@dataclass(frozen=True, eq=False)
class World:
    """Everything the planner and the simulator share about the environment.

    ``lower``/``upper`` bound the operating area (x, y[, z]); a point outside it is infeasible.
    ``terrain`` is optional: without it there is no land and (in 3D) the seabed is the bottom
    of the operating area.
    """

    currents: CurrentGrid
    obstacles: Obstacles = field(default_factory=Obstacles.none)
    terrain: Terrain | None = None
    lower: np.ndarray | None = None
    upper: np.ndarray | None = None
    terrain_clearance: float = 0.0

    def __post_init__(self) -> None:
        c = self.currents
        if self.lower is None:
            lo = [c.x[0], c.y[0]] + ([c.z[0]] if c.dims == 3 else [])
            object.__setattr__(self, "lower", np.array(lo, dtype=float))
        if self.upper is None:
            hi = [c.x[-1], c.y[-1]] + ([0.0] if c.dims == 3 else [])
            object.__setattr__(self, "upper", np.array(hi, dtype=float))
        lower = np.asarray(self.lower, dtype=float)
        upper = np.asarray(self.upper, dtype=float)
        if lower.shape != (c.dims,) or upper.shape != (c.dims,):
            raise ValueError(f"operating-area bounds must have {c.dims} entries")
        if np.any(upper <= lower):
            raise ValueError("operating-area upper bounds must exceed the lower bounds")
        object.__setattr__(self, "lower", lower)
        object.__setattr__(self, "upper", upper)

    @property
    def dims(self) -> int:
        return self.currents.dims

    def point_problem(self, point: np.ndarray, t: float = 0.0) -> str | None:
        """Why a vehicle cannot be at ``point`` at time t, or None when it can."""
        p = np.asarray(point, dtype=float)
        if p.shape != (self.dims,):
            return f"point {p.tolist()} must have {self.dims} coordinates"
        if np.any(p < self.lower - 1e-9) or np.any(p > self.upper + 1e-9):
            return (f"point {p.tolist()} is outside the operating area "
                    f"{self.lower.tolist()}..{self.upper.tolist()}")
        if self.terrain is not None:
            h = float(self.terrain.height(p[0], p[1]))
            z = p[2] if self.dims == 3 else 0.0
            if h > 0.0:
                return f"point {p.tolist()} is on land (elevation {h:.1f} m)"
            if z < h + self.terrain_clearance:
                return f"point {p.tolist()} is below the seabed (seabed at {h:.1f} m)"
        if len(self.obstacles) and bool(self.obstacles.contains(p[None], t)[0]):
            d = np.linalg.norm(self.obstacles.centres(t)[:, :self.dims] - p, axis=1)
            k = int(np.argmin(np.where(d < self.obstacles.keep_out_radius(t), d, np.inf)))
            return (f"point {p.tolist()} is inside obstacle {k}'s keep-out radius "
                    f"{self.obstacles.keep_out_radius(t)[k]:.0f} m at t = {t:g} s")
        return None
