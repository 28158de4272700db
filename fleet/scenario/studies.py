"""The study tables of a scenario file: ``[montecarlo]`` and ``[replanning]``.

``[montecarlo]`` says what ``fleet montecarlo`` (:mod:`studies.montecarlo`) re-draws for every
run; ``[replanning]`` how an on-line re-planning mission of chapter 4 (:mod:`studies.replanning`)
is played. Both are checked with the rest of the scenario by
:func:`fleet.scenario.reader.parse_scenario`; the keys are documented in scenarios/README.md.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path

from fleet.scenario.table import Table

#: A box [[lo x, lo y(, lo z)], [hi x, hi y(, hi z)]] in metres.
Box = tuple[tuple[float, ...], tuple[float, ...]]


class Variation(StrEnum):
    """What a Monte Carlo run re-draws from its own seed stream (``[montecarlo] vary``)."""

    START_GOAL = "start-goal"
    CURRENTS = "currents"
    OBSTACLES = "obstacles"


@dataclass(frozen=True)
class MonteCarloSpec:
    """What ``fleet montecarlo`` re-draws for every run (the scenario classes of Table 3.3).

    Regions are boxes [[lo...], [hi...]] in metres; obstacle counts and sigmas are ranges.
    """

    vary: tuple[Variation, ...] = ()
    start_region: Box | None = None
    goal_region: Box | None = None
    obstacle_region: Box | None = None
    obstacles: tuple[int, int] = (3, 8)
    obstacle_sigma: tuple[float, float] = (500.0, 2000.0)
    stop_tolerance: float = 1e-6


def parse_montecarlo(t: Table, dims: int) -> MonteCarloSpec:
    """The ``[montecarlo]`` table of a ``dims``-dimensional scenario."""
    vary = t.raw("vary", [])
    if not isinstance(vary, list) or any(v not in tuple(Variation) for v in vary):
        raise t.error("vary", vary, "a list drawn from " + ", ".join(repr(v.value)
                                                                     for v in Variation))
    start_region = _box(t, "start_region", dims)
    goal_region = _box(t, "goal_region", dims)
    obstacle_region = _box(t, "obstacle_region", dims)
    count = t.int_vector("obstacles", 2, [3, 8], lo=0)
    if count[0] > count[1]:
        raise t.error("obstacles", list(count), "[min, max] with min <= max")
    sigma = t.interval("obstacle_sigma", [500.0, 2000.0], lo=0.0, lo_open=True)
    tol = t.number("stop_tolerance", 1e-6, lo=0.0, lo_open=True)
    t.done()
    return MonteCarloSpec(vary=tuple(Variation(v) for v in vary), start_region=start_region,
                          goal_region=goal_region, obstacle_region=obstacle_region,
                          obstacles=(count[0], count[1]), obstacle_sigma=sigma,
                          stop_tolerance=tol)


def _box(t: Table, name: str, dims: int) -> Box | None:
    """The region ``name`` of the table, or None when it has none."""
    if not t.has(name):
        return None
    v = t.raw(name)
    if not (isinstance(v, list) and len(v) == 2 and all(isinstance(c, list) and len(c) == dims
                                                         for c in v)):
        raise t.error(name, v,
                      f"[[lo x, lo y{', lo z' if dims == 3 else ''}], [hi ...]] in metres")
    corners = Table(t.source, t.key(name), {"lo": v[0], "hi": v[1]})
    a, b = corners.vector("lo", dims), corners.vector("hi", dims)
    if any(x > y for x, y in zip(a, b, strict=True)):
        raise t.error(name, v, "lo <= hi on every axis")
    return a, b


# -- [replanning]: the on-line re-planning missions of chapter 4 (studies.replanning) ------


@dataclass(frozen=True)
class MovingTargetSpec:
    position: tuple[float, float]
    speed: float
    heading: float
    turn_rate: float = 0.0
    speed_noise: float = 0.0
    heading_noise: float = 0.0


@dataclass(frozen=True)
class ReplanningSpec:
    """How a chapter-4 mission is played (the ``[replanning]`` table, scenarios/README.md):
    the refresh period dt (4.2), the per-cycle and off-line QPSO iterations (4.4.1), the
    obstacle sensor range (4.4.5; None = every obstacle known), the H-ADCP (4.1), the random
    walk of the true obstacles (2-10), the adaptive opening angle (6.3.2) and a moving target
    (2-12..2-15; ``target`` None = the fixed rendezvous point)."""

    refresh_period: float = 64.0
    cycle_iterations: int = 10
    initial_iterations: int = 50
    sensor_range: float | None = None
    hadcp_range: float = 100.0
    hadcp_bins: int = 10
    measurement_noise: bool = True
    obstacle_velocity_noise: float = 0.0
    adaptive_angle: bool = False
    narrowest_angle: float = math.pi / 6
    max_cycles: int = 100
    target: MovingTargetSpec | None = None


def parse_replanning(t: Table | None) -> ReplanningSpec | None:
    """The ``[replanning]`` table, or None when the scenario has none."""
    if t is None:
        return None
    d = ReplanningSpec()
    sensor = t.optional_number("sensor_range", lo=0.0, lo_open=True)
    flags = {name: t.flag(name, getattr(d, name))
             for name in ("measurement_noise", "adaptive_angle")}
    target = _parse_target(t.table("target"))
    spec = ReplanningSpec(
        refresh_period=t.number("refresh_period", d.refresh_period, lo=0.0, lo_open=True),
        cycle_iterations=t.integer("cycle_iterations", d.cycle_iterations, lo=1),
        initial_iterations=t.integer("initial_iterations", d.initial_iterations, lo=1),
        sensor_range=sensor,
        hadcp_range=t.number("hadcp_range", d.hadcp_range, lo=0.0, lo_open=True),
        hadcp_bins=t.integer("hadcp_bins", d.hadcp_bins, lo=1, hi=1000),
        obstacle_velocity_noise=t.number("obstacle_velocity_noise", d.obstacle_velocity_noise,
                                         lo=0.0),
        narrowest_angle=t.number("narrowest_angle", d.narrowest_angle, lo=0.0, lo_open=True,
                                 hi=math.pi),
        max_cycles=t.integer("max_cycles", d.max_cycles, lo=1),
        target=target, **flags)
    t.done()
    return spec


def _parse_target(t: Table | None) -> MovingTargetSpec | None:
    """The ``[replanning.target]`` table: a target moving as (2-12..2-15)."""
    if t is None:
        return None
    x, y = t.vector("position", 2)
    target = MovingTargetSpec(position=(x, y), speed=t.number("speed", lo=0.0),
                              heading=t.number("heading"), turn_rate=t.number("turn_rate", 0.0),
                              speed_noise=t.number("speed_noise", 0.0, lo=0.0),
                              heading_noise=t.number("heading_noise", 0.0, lo=0.0))
    t.done()
    return target


def load_replanning(path: str | Path) -> ReplanningSpec | None:
    """The ``[replanning]`` table of a scenario file (after
    :func:`fleet.scenario.reader.load_scenario` checked it)."""
    p = Path(path)
    data = tomllib.loads(p.read_text(encoding="utf-8"))
    table = data.get("replanning")
    return parse_replanning(None if table is None else Table(str(p), "replanning", table))
