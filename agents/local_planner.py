"""The agent's own on-line re-planning (chapter 4): keep the rendezvous with what it measures.

Between the coordinator's plans, every ``period`` seconds of sim time the agent re-plans its
path from where it is to the rendezvous point, to arrive at the fleet's rendezvous time
(choosing its speed in its window), on its forecast corrected by its own H-ADCP profiles
(:func:`sim_ocean.model.measurement.assimilate`, 4.4.2) and with the obstacles it knows of
(4.4.5): the agent's memory (:mod:`sim_ocean.model.picture`), which the agent sets as
``obstacles`` before each cycle. The first local cycle plans afresh; later ones reuse the
population (Algorithm 4.1). A new coordinator plan resets it. The planning call itself is pure
(:class:`coordinator.planning.replanning.Replanner`) and runs in an executor.

The path ends at the vehicle's own slot about the point (the track's ``slot``). A re-planned
track that would come closer than the separation to another vehicle's predicted track (its last
report at constant velocity, over the next ten minutes) and closer than the old track is
refused (:meth:`LocalPlanner.respects_others`); the guidance keeps apart on the way
(:mod:`agents.separation`).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from agents.guidance import Track
from agents.separation import Neighbour, SeparationSettings, crowds
from coordinator.planning.replanning import (Replan, Replanner, ReplanProblem, ReplanSettings,
                                             ReplanState, follow)
from protocols.messages import CurrentForecast, CurrentProfile
from sim_ocean.model.measurement import Forecast, assimilate
from sim_ocean.model.obstacles import Obstacles
from sim_ocean.model.world import World
from sim_ocean.wire import measured_profile, refreshed_forecast, to_3d

log = logging.getLogger("agent.local")


@dataclass(frozen=True)
class LocalPlanning:
    period: float = 600.0                 # s of sim time between local cycles
    speed_window: tuple[float, float] = (0.5, 1.0)
    settings: ReplanSettings = field(default_factory=ReplanSettings)
    delay: float = 0.0                    # wall s added to every cycle (a test hook: slow planner)


class LocalPlanner:
    """The agent's forecast, the obstacles it plans around and its re-planning state."""

    def __init__(self, chart: World, full_speed: float, config: LocalPlanning,
                 rng: Callable[[int], np.random.Generator]) -> None:
        self.chart = chart
        self.full_speed = full_speed
        self.config = config
        self.rng = rng
        self.replanner = Replanner(config.settings)
        self.forecast: Forecast | None = None
        self.obstacles: Obstacles = chart.obstacles
        self.state: ReplanState | None = None
        self.last_t = -np.inf
        self.cycles = 0
        self.applied = 0
        self.kept = 0
        self.infeasible = 0
        self.crowded = 0   # re-plans refused for coming too close to another vehicle

    # ---- inputs ------------------------------------------------------------------------------
    def take_forecast(self, msg: CurrentForecast) -> None:
        base = self.forecast or Forecast(self.chart.currents)
        self.forecast = refreshed_forecast(base, msg)

    def take_profile(self, msg: CurrentProfile, t: float) -> None:
        if self.forecast is None:
            return
        self.forecast = assimilate(self.forecast, measured_profile(msg, t, self.chart.dims))

    @property
    def rejected(self) -> int:
        return self.forecast.rejected if self.forecast is not None else 0

    # ---- cycles ------------------------------------------------------------------------------
    def reset(self) -> None:
        """A new plan from the coordinator: the next local cycle starts afresh."""
        self.state = None

    def due(self, t: float) -> bool:
        return self.forecast is not None and t - self.last_t >= self.config.period - 1e-9

    def problem(self, track: Track, position: np.ndarray, t: float) -> ReplanProblem:
        d = self.chart.dims
        world = replace(self.chart, currents=self.forecast.currents, obstacles=self.obstacles)
        lo, hi = self.config.speed_window
        return ReplanProblem(world, np.asarray(position, float)[:d], t,
                             np.asarray(track.slot, float)[:d], self.full_speed,
                             track.rendezvous_time, (lo, hi))

    def plan(self, problem: ReplanProblem) -> Replan:
        """The pure cycle (safe in an executor)."""
        return self.replanner.plan(problem, self.state, self.rng(self.cycles))

    def adopt(self, result: Replan, problem: ReplanProblem, old: Track, hint: int,
              unsafe: bool = False) -> Track | None:
        """Record the cycle; the new track, or None to keep following the old one.

        The new path is taken only when, on the current forecast and at full speed, it reaches
        the point no later than what is left of the old one: a small per-cycle budget must not
        make a good path worse; when the old track is ``unsafe`` (it enters a known keep-out
        region) any feasible new path is taken. Its clock is then stretched to end at the
        rendezvous time.
        """
        t = problem.time
        self.cycles += 1
        self.last_t = t
        if result.status != "ok" or len(result.path) < 2:
            self.infeasible += result.status == "infeasible"
            return None
        self.state = result.state
        d = self.chart.dims
        rest = np.vstack([problem.position[None], old.points[hint + 1:, :d]])
        new_full = follow(result.path, self.full_speed, problem.world, t)[0]
        old_full = follow(rest, self.full_speed, problem.world, t)[0]
        if not np.isfinite(new_full[-1]) or (new_full[-1] > old_full[-1] and not unsafe):
            self.kept += 1
            return None
        self.applied += 1
        pts = to_3d(result.path)
        meet = old.rendezvous_time
        times, speed = new_full, self.full_speed
        if meet > new_full[-1] > t:
            ratio = (new_full[-1] - t) / (meet - t)
            times, speed = t + (new_full - t) / ratio, self.full_speed * ratio
        return Track(pts, times, speed, old.rendezvous_point, max(meet, float(times[-1])),
                     old.slot)

    def respects_others(self, new: Track, old: Track, neighbours: tuple[Neighbour, ...],
                        t: float, rule: SeparationSettings) -> bool:
        """Whether a track :meth:`adopt` took keeps apart from the other vehicles: a local
        re-plan that would bring the vehicle closer than the separation to another one's
        predicted track within the rule's horizon, and closer than the old track, is refused
        (:func:`agents.separation.crowds`) and counted as the old track kept."""
        if not crowds(new.points, new.times, old.points, old.times, t, neighbours, rule):
            return True
        self.applied -= 1
        self.kept += 1
        self.crowded += 1
        return False

    def stats(self) -> dict:
        return {"cycles": self.cycles, "applied": self.applied, "kept_old": self.kept,
                "infeasible": self.infeasible, "refused_crowding": self.crowded,
                "measurements_rejected": self.rejected}
