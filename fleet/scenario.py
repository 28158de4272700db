"""Scenario files (TOML, DESIGN.md section 3): strict parsing and building the world.

Every key is checked for type and range, unknown keys are errors, and every error names the
key path, the value and what was expected (:class:`fleet.errors.ScenarioError`, exit code 2).
The keys are documented in scenarios/README.md.
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from coordinator.planning.decomposition import DEFAULT_OPENING_ANGLE
from coordinator.planning.decomposition import KINDS as DECOMPOSITIONS
from coordinator.planning.path import PathSettings
from coordinator.planning.planners import ALGORITHMS, PLANAR, Budget
from fleet.errors import _MISSING, FleetInputError, ScenarioError
from fleet.random_streams import Stream, stream
from protocols.geodesy import GeodeticOrigin
from sim_ocean.model.grid import CurrentGrid, uniform_grid
from sim_ocean.model.obstacles import Obstacles
from sim_ocean.model.ocean import VortexOcean, vortex_ocean
from sim_ocean.model.terrain import Terrain, fbm_terrain, flat_seabed
from sim_ocean.model.vessel import MOTIONS
from sim_ocean.model.vortices import LayerProfile, VortexDrift
from sim_ocean.model.world import World

SCHEMES = ("fixed", "centroid", "mass-centre", "optimized-full-scale", "optimized-mass-centre")
DECOMPOSITION_ALIASES = {"asd": "ssd", "cs": "cc"}
VEHICLE_KINDS = ("auv", "asv")
_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_-]{0,31}$")

class _Table:
    """A TOML table read key by key; what is left unread at :meth:`done` is an unknown key."""

    def __init__(self, source: str, path: str, data: Any) -> None:
        self.source = source
        self.path = path
        if not isinstance(data, dict):
            raise ScenarioError(source, path or "(top level)", data, "a table")
        self.data = dict(data)
        self.seen: set[str] = set()

    def key(self, name: str) -> str:
        return f"{self.path}.{name}" if self.path else name

    def error(self, name: str, value: Any, expected: str) -> ScenarioError:
        return ScenarioError(self.source, self.key(name), value, expected)

    def has(self, name: str) -> bool:
        self.seen.add(name)
        return name in self.data

    def raw(self, name: str, default: Any = _MISSING) -> Any:
        self.seen.add(name)
        if name not in self.data:
            if default is _MISSING:
                raise self.error(name, _MISSING, "a value (this key is required)")
            return default
        return self.data[name]

    def string(self, name: str, default: Any = _MISSING, choices: tuple[str, ...] | None = None) -> str:
        v = self.raw(name, default)
        if not isinstance(v, str):
            raise self.error(name, v, "a string")
        if choices is not None and v not in choices:
            raise self.error(name, v, "one of " + ", ".join(repr(c) for c in choices))
        return v

    def integer(self, name: str, default: Any = _MISSING, lo: int | None = None,
                hi: int | None = None) -> int:
        v = self.raw(name, default)
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.error(name, v, "an integer")
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            raise self.error(name, v, _range_text("an integer", lo, hi))
        return v

    def number(self, name: str, default: Any = _MISSING, lo: float | None = None,
               hi: float | None = None, lo_open: bool = False) -> float:
        v = self.raw(name, default)
        return _check_number(self, name, v, lo, hi, lo_open)

    def vector(self, name: str, length: int | tuple[int, ...], default: Any = _MISSING,
               lo: float | None = None, lo_open: bool = False) -> tuple[float, ...]:
        v = self.raw(name, default)
        lengths = (length,) if isinstance(length, int) else length
        text = " or ".join(str(n) for n in lengths)
        if not isinstance(v, list) or len(v) not in lengths:
            raise self.error(name, v, f"a list of {text} numbers")
        out = []
        for i, item in enumerate(v):
            out.append(_check_number(self, f"{name}[{i}]", item, lo, None, lo_open))
        return tuple(out)

    def int_vector(self, name: str, length: int, default: Any = _MISSING, lo: int = 0) -> tuple[int, ...]:
        v = self.raw(name, default)
        if not isinstance(v, list) or len(v) != length or any(
                isinstance(i, bool) or not isinstance(i, int) for i in v):
            raise self.error(name, v, f"a list of {length} integers")
        for i, item in enumerate(v):
            if item < lo:
                raise self.error(f"{name}[{i}]", item, f"an integer >= {lo}")
        return tuple(v)

    def interval(self, name: str, default: Any = _MISSING, lo: float = 0.0,
                 lo_open: bool = False) -> tuple[float, float]:
        a, b = self.vector(name, 2, default, lo, lo_open)
        if a > b:
            raise self.error(name, [a, b], "[min, max] with min <= max")
        return a, b

    def table(self, name: str, required: bool = False) -> "_Table | None":
        if name not in self.data:
            if required:
                raise self.error(name, _MISSING, "a table (this section is required)")
            self.seen.add(name)
            return None
        return _Table(self.source, self.key(name), self.raw(name))

    def tables(self, name: str) -> list["_Table"]:
        v = self.raw(name, [])
        if not isinstance(v, list):
            raise self.error(name, v, f"an array of tables ([[{self.key(name)}]])")
        return [_Table(self.source, f"{self.key(name)}[{i}]", item) for i, item in enumerate(v)]

    def done(self) -> None:
        unknown = sorted(set(self.data) - self.seen)
        if unknown:
            k = unknown[0]
            raise ScenarioError(self.source, self.key(k), self.data[k],
                                "no such key (valid here: " + ", ".join(sorted(self.seen)) + ")")


def _range_text(kind: str, lo: float | None, hi: float | None, lo_open: bool = False) -> str:
    if lo is not None and hi is not None:
        return f"{kind} in {'(' if lo_open else '['}{lo}, {hi}]"
    if lo is not None:
        return f"{kind} {'>' if lo_open else '>='} {lo}"
    if hi is not None:
        return f"{kind} <= {hi}"
    return kind


def _check_number(t: _Table, name: str, v: Any, lo: float | None, hi: float | None,
                  lo_open: bool) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise t.error(name, v, "a number")
    v = float(v)
    if not math.isfinite(v):
        raise t.error(name, v, "a finite number")
    if lo is not None and (v < lo or (lo_open and v == lo)):
        raise t.error(name, v, _range_text("a number", lo, hi, lo_open))
    if hi is not None and v > hi:
        raise t.error(name, v, _range_text("a number", lo, hi, lo_open))
    return v


@dataclass(frozen=True)
class OceanSpec:
    """Where the currents come from: Lamb vortices, a uniform current or a NetCDF file."""

    vortices: VortexOcean | None = None
    uniform: tuple[float, ...] | None = None
    size: tuple[float, ...] | None = None
    grid: tuple[int, ...] | None = None
    file: Path | None = None


@dataclass(frozen=True)
class TerrainSpec:
    kind: str
    hurst: float = 0.8
    land_fraction: float = 0.1
    max_depth: float = 200.0
    max_height: float = 20.0
    depth: float = 200.0
    clearance: float = 0.0


@dataclass(frozen=True)
class Vehicle:
    id: str
    kind: str
    start: tuple[float, ...]
    speed: float
    drag_constant: float = 1.0
    speed_window: tuple[float, float] = (0.9, 1.0)
    departure_window: tuple[float, float] = (0.0, 0.0)
    motion: str = "kinematic"
    recovery_at: float | None = None


@dataclass(frozen=True)
class Rendezvous:
    scheme: str
    point: tuple[float, ...] | None
    waiting_weight: float = 1.0
    search_radius: float | None = None
    optimise_speed: bool = True
    separation: float = 0.0
    approach_radius: float | None = None


@dataclass(frozen=True)
class PlannerSpec:
    algorithm: str
    path: PathSettings
    budget: Budget


VARIATIONS = ("start-goal", "currents", "obstacles")


@dataclass(frozen=True)
class MonteCarloSpec:
    """What ``fleet montecarlo`` re-draws for every run (the scenario classes of Table 3.3).

    Regions are boxes [[lo...], [hi...]] in metres; obstacle counts and sigmas are ranges.
    """

    vary: tuple[str, ...] = ()
    start_region: tuple[tuple[float, ...], tuple[float, ...]] | None = None
    goal_region: tuple[tuple[float, ...], tuple[float, ...]] | None = None
    obstacle_region: tuple[tuple[float, ...], tuple[float, ...]] | None = None
    obstacles: tuple[int, int] = (3, 8)
    obstacle_sigma: tuple[float, float] = (500.0, 2000.0)
    stop_tolerance: float = 1e-6


LOST_LINK_POLICIES = ("continue", "hold", "surface")
FORECASTS = ("truth", "initial")


@dataclass(frozen=True)
class RunSpec:
    """How ``fleet run`` plays the mission (the ``[run]`` table; see scenarios/README.md)."""

    dt: float = 5.0
    lockstep: bool = True
    warp: float = 0.0
    time_limit: float | None = None
    state_period: float = 10.0
    acceptance_radius: float = 100.0
    forecast: str = "truth"
    replan_period: float = 1800.0
    replan_population: int | None = None
    replan_iterations: int | None = None
    lost_link: str = "continue"
    lost_link_after: float = 120.0
    adcp_range: float = 300.0
    adcp_bins: int = 10
    adcp_period: float = 60.0
    sensor_range: float = 2000.0
    obstacle_noise: float = 0.0
    lookahead: float = 200.0
    agent_replan_period: float = 0.0
    mavlink_period: float = 10.0


@dataclass(frozen=True)
class Scenario:
    name: str
    seed: int
    dims: int
    source: str
    ocean: OceanSpec
    obstacles: Obstacles
    terrain: TerrainSpec | None
    vehicles: tuple[Vehicle, ...]
    rendezvous: Rendezvous
    planner: PlannerSpec
    origin: GeodeticOrigin | None = None
    description: str = ""
    montecarlo: MonteCarloSpec = field(default_factory=MonteCarloSpec)
    run: RunSpec = field(default_factory=RunSpec)


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file; raises :class:`ScenarioError` on any bad key."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as err:
        raise FleetInputError(f"{p}: cannot read the scenario file ({err.strerror})") from err
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise FleetInputError(f"{p}: not valid TOML ({err})") from err
    return parse_scenario(data, str(p), p.parent)


def parse_scenario(data: dict, source: str = "scenario", base: Path = Path(".")) -> Scenario:
    """Validate a scenario already read from TOML (see :func:`load_scenario`)."""
    top = _Table(source, "", data)
    name = top.string("name")
    seed = top.integer("seed", 0, lo=0)
    dims = top.integer("dims", 2, lo=2, hi=3)
    description = top.string("description", "")
    origin = None
    if top.has("origin"):
        lat, lon = top.vector("origin", 2)
        if not -90 < lat < 90:
            raise top.error("origin[0]", lat, "a latitude in (-90, 90) degrees")
        if not -180 <= lon <= 360:
            raise top.error("origin[1]", lon, "a longitude in [-180, 360] degrees")
        origin = GeodeticOrigin(lat, lon)

    ocean = _parse_ocean(top.table("ocean", required=True), dims, base)
    obstacles = _parse_obstacles(top.tables("obstacles"), dims)
    terrain_table = top.table("terrain")
    terrain = _parse_terrain(terrain_table) if terrain_table is not None else None
    vehicles = _parse_vehicles(top, dims)
    rendezvous = _parse_rendezvous(top.table("rendezvous", required=True), dims)
    parse_replanning(top.table("replanning"))   # validated here, read by studies.replanning
    planner = _parse_planner(top.table("planner"), dims)
    mc_table = top.table("montecarlo")
    montecarlo = _parse_montecarlo(mc_table, dims) if mc_table is not None else MonteCarloSpec()
    run_table = top.table("run")
    run = _parse_run(run_table) if run_table is not None else RunSpec()
    if rendezvous.scheme != "fixed" and len(vehicles) < 2:
        raise ScenarioError(source, "rendezvous.scheme", rendezvous.scheme,
                            "'fixed' for a single vehicle (the other schemes choose a meeting "
                            "point for two or more)")
    if rendezvous.scheme.startswith("optimized") and planner.algorithm in PLANAR:
        raise ScenarioError(source, "planner.algorithm", planner.algorithm,
                            f"a population optimiser for the {rendezvous.scheme} scheme (the "
                            "point is a decision variable)")
    if dims == 3 and planner.algorithm in PLANAR:
        raise ScenarioError(source, "planner.algorithm", planner.algorithm,
                            "a population optimiser for a 3D scenario (the graph and sampling "
                            "planners search 2D grids and trees)")
    top.done()
    return Scenario(name, seed, dims, source, ocean, obstacles, terrain, vehicles, rendezvous,
                    planner, origin, description, montecarlo, run)


def _parse_ocean(t: _Table, dims: int, base: Path) -> OceanSpec:
    size = t.vector("size", dims, None, lo=0.0, lo_open=True) if t.has("size") else None
    grid = t.int_vector("grid", dims, None, lo=2) if t.has("grid") else None
    if t.has("file"):
        f = Path(t.string("file"))
        f = f if f.is_absolute() else base / f
        t.done()
        return OceanSpec(file=f, size=size, grid=grid)
    if size is None:
        raise t.error("size", _MISSING, f"a list of {dims} extents in metres")
    if grid is None:
        grid = tuple([100, 100] + ([5] if dims == 3 else []))
    if t.has("uniform"):
        current = t.vector("uniform", dims)
        t.done()
        return OceanSpec(uniform=current, size=size, grid=grid)
    count = t.integer("vortices", 50, lo=0)
    peak = t.interval("peak_speed", list(VortexOcean.peak_speed))
    core = t.interval("core_radius", None, lo_open=True) if t.has("core_radius") else None
    if core is not None and core[0] <= 0:
        raise t.error("core_radius", list(core), "[min, max] radii > 0 m")
    drift = VortexDrift(t.number("centre_drift", 0.0, lo=0.0),
                        t.number("strength_drift", 0.0, lo=0.0),
                        t.number("radius_drift", 0.0, lo=0.0))
    time_step = t.number("time_step", 3600.0, lo=0.0, lo_open=True)
    horizon = t.number("horizon", 0.0 if drift.is_static else 86400.0, lo=0.0)
    profile = None
    if dims == 3:
        profile = LayerProfile(decay_depth=t.number("decay_depth", size[2], lo=0.0, lo_open=True),
                               shift=t.number("layer_shift", 0.0 if count == 0 else 250.0, lo=0.0),
                               gamma=t.number("vertical_scale", 0.01, lo=0.0))
    t.done()
    return OceanSpec(vortices=VortexOcean(size, grid, count, peak, core, drift, time_step, horizon,
                                          profile), size=size, grid=grid)


def _parse_obstacles(tables: list[_Table], dims: int) -> Obstacles:
    pos, vel, sig, grow = [], [], [], []
    for t in tables:
        pos.append(t.vector("position", dims))
        vel.append(t.vector("velocity", dims, [0.0] * dims))
        sig.append(t.number("sigma", lo=0.0, lo_open=True))
        grow.append(t.number("sigma_growth", 0.0, lo=0.0))
        t.done()
    if not tables:
        return Obstacles.none()
    return Obstacles(np.array(pos), np.array(vel), np.array(sig), np.array(grow))


def _parse_terrain(t: _Table) -> TerrainSpec:
    kind = t.string("kind", "fbm", choices=("fbm", "flat", "netcdf"))
    clearance = t.number("clearance", 0.0, lo=0.0)
    if kind == "netcdf":
        spec = TerrainSpec("netcdf", clearance=clearance)
    elif kind == "flat":
        spec = TerrainSpec("flat", depth=t.number("depth", lo=0.0, lo_open=True), clearance=clearance)
    else:
        hurst = t.number("hurst", 0.8, lo=0.0, lo_open=True)
        if hurst >= 1.0:
            raise t.error("hurst", hurst, "a number in (0, 1)")
        land = t.number("land_fraction", 0.1, lo=0.0)
        if land >= 1.0:
            raise t.error("land_fraction", land, "a number in [0, 1)")
        spec = TerrainSpec("fbm", hurst, land, t.number("max_depth", 200.0, lo=0.0, lo_open=True),
                           t.number("max_height", 20.0, lo=0.0, lo_open=True), clearance=clearance)
    t.done()
    return spec


def _parse_vehicles(top: _Table, dims: int) -> tuple[Vehicle, ...]:
    tables = top.tables("vehicles")
    if not tables:
        raise top.error("vehicles", [], "at least one [[vehicles]] entry")
    out: list[Vehicle] = []
    seen: dict[str, str] = {}
    for t in tables:
        vid = t.string("id")
        if not _ID.fullmatch(vid):
            raise t.error("id", vid, "1-32 letters, digits, '_' or '-', starting with a letter or digit")
        if vid in seen:
            raise t.error("id", vid, f"a unique id ({seen[vid]} has it already)")
        seen[vid] = t.path
        kind = t.string("kind", "auv", choices=VEHICLE_KINDS)
        start = t.vector("start", dims)
        if kind == "asv" and dims == 3 and start[2] != 0.0:
            raise t.error("start[2]", start[2], "0.0 (an ASV stays at the surface)")
        if dims == 3 and start[2] > 0.0:
            raise t.error("start[2]", start[2], "z <= 0 (z is up; depth = -z)")
        speed = t.number("speed", lo=0.0, lo_open=True)
        drag = t.number("drag_constant", 1.0, lo=0.0, lo_open=True)
        window = t.vector("speed_window", 2, [0.9, 1.0], lo=0.0, lo_open=True)
        if window[0] > window[1]:
            raise t.error("speed_window", list(window),
                          f"[min, max] fractions of full speed with min <= max (vehicle {vid})")
        if window[1] > 1.0:
            raise t.error("speed_window[1]", window[1], "<= 1.0 (a fraction of the full speed)")
        departure = t.vector("departure_window", 2, [0.0, 0.0], lo=0.0)
        if departure[0] > departure[1]:
            raise t.error("departure_window", list(departure),
                          f"[earliest, latest] seconds after the start with earliest <= latest "
                          f"(vehicle {vid})")
        for other in out:
            if np.allclose(other.start, start):
                raise t.error("start", list(start), f"a start of its own ({other.id} starts "
                              "there too)")
        motion = t.string("motion", "kinematic", choices=MOTIONS)
        recovery = t.number("recovery_at", None, lo=0.0) if t.has("recovery_at") else None
        if recovery is not None and kind != "auv":
            raise t.error("recovery_at", recovery, f"no recovery_at for the {kind} {vid} (an AUV "
                          "on its own survey asks for recovery)")
        t.done()
        out.append(Vehicle(vid, kind, start, speed, drag, window, departure, motion, recovery))
    return tuple(out)


def _flag(t: _Table, name: str, default: bool) -> bool:
    value = t.raw(name, default)
    if not isinstance(value, bool):
        raise t.error(name, value, "true or false")
    return value


def _parse_run(t: _Table) -> RunSpec:
    d = RunSpec()
    dt = t.number("dt", d.dt, lo=0.0, lo_open=True, hi=600.0)
    limit = t.number("time_limit", None, lo=0.0, lo_open=True) if t.has("time_limit") else None
    pop = t.integer("replan_population", None, lo=2) if t.has("replan_population") else None
    its = t.integer("replan_iterations", None, lo=1) if t.has("replan_iterations") else None
    spec = RunSpec(
        dt=dt, lockstep=_flag(t, "lockstep", d.lockstep), warp=t.number("warp", d.warp, lo=0.0),
        time_limit=limit, state_period=t.number("state_period", d.state_period, lo=dt),
        acceptance_radius=t.number("acceptance_radius", d.acceptance_radius, lo=0.0, lo_open=True),
        forecast=t.string("forecast", d.forecast, choices=FORECASTS),
        replan_period=t.number("replan_period", d.replan_period, lo=0.0),
        replan_population=pop, replan_iterations=its,
        lost_link=t.string("lost_link", d.lost_link, choices=LOST_LINK_POLICIES),
        lost_link_after=t.number("lost_link_after", d.lost_link_after, lo=0.0, lo_open=True),
        adcp_range=t.number("adcp_range", d.adcp_range, lo=0.0, lo_open=True),
        adcp_bins=t.integer("adcp_bins", d.adcp_bins, lo=1, hi=1000),
        adcp_period=t.number("adcp_period", d.adcp_period, lo=0.0, lo_open=True),
        sensor_range=t.number("sensor_range", d.sensor_range, lo=0.0),
        obstacle_noise=t.number("obstacle_noise", d.obstacle_noise, lo=0.0),
        lookahead=t.number("lookahead", d.lookahead, lo=0.0, lo_open=True),
        agent_replan_period=t.number("agent_replan_period", d.agent_replan_period, lo=0.0),
        mavlink_period=t.number("mavlink_period", None, lo=0.0) if t.has("mavlink_period")
        else t.number("state_period", d.state_period, lo=dt))
    for name in ("state_period", "mavlink_period"):
        ratio = getattr(spec, name) / spec.dt
        if abs(ratio - round(ratio)) > 1e-9:
            raise t.error(name, getattr(spec, name), f"a whole multiple of dt = {spec.dt:g} s "
                          "(reports fall on ticks)")
    if not spec.lockstep and spec.warp <= 0.0:
        raise t.error("warp", spec.warp, "> 0 (times real time) when lockstep = false")
    t.done()
    return spec


def _parse_rendezvous(t: _Table, dims: int) -> Rendezvous:
    scheme = t.string("scheme", "fixed", choices=SCHEMES)
    point = t.vector("point", dims) if scheme == "fixed" else (
        t.vector("point", dims, None) if t.has("point") else None)
    if point is not None and scheme != "fixed":
        raise t.error("point", list(point), f"no point: the {scheme} scheme chooses it")
    if dims == 3 and point is not None and point[2] > 0.0:
        raise t.error("point[2]", point[2], "z <= 0 (z is up; depth = -z)")
    weight = t.number("waiting_weight", 1.0, lo=0.0)
    radius = t.number("search_radius", None, lo=0.0, lo_open=True) if t.has("search_radius") else None
    optimise = t.raw("optimise_speed", True)
    if not isinstance(optimise, bool):
        raise t.error("optimise_speed", optimise, "true or false")
    separation = t.number("separation", 0.0, lo=0.0)
    approach = t.number("approach_radius", None, lo=0.0, lo_open=True) if t.has("approach_radius") else None
    t.done()
    return Rendezvous(scheme, point, weight, radius, optimise, separation, approach)


def _parse_planner(t: _Table | None, dims: int) -> PlannerSpec:
    if t is None:
        return PlannerSpec("qpso", PathSettings(), Budget())
    algorithm = t.string("algorithm", "qpso", choices=ALGORITHMS)
    raw = t.string("decomposition", "ssd", choices=DECOMPOSITIONS + tuple(DECOMPOSITION_ALIASES))
    decomposition = DECOMPOSITION_ALIASES.get(raw, raw)
    population = t.integer("population", 1000, lo=2)
    iterations = t.integer("iterations", 100, lo=1)
    control = t.integer("control_points", 6, lo=1, hi=64)
    samples = t.integer("samples", 1152, lo=2, hi=1_000_000)
    order = t.integer("order", 4, lo=2, hi=8)
    per_shell = t.integer("points_per_shell", 1, lo=1)
    if control % per_shell:
        raise t.error("points_per_shell", per_shell, f"a divisor of control_points ({control})")
    angle = t.number("opening_angle", DEFAULT_OPENING_ANGLE, lo=0.0, lo_open=True, hi=math.pi)
    beta = t.vector("beta", 2, [1.0, 0.5], lo=0.0, lo_open=True)
    tol = t.number("stop_tolerance", None, lo=0.0, lo_open=True) if t.has("stop_tolerance") else None
    rrt_iterations = t.integer("rrt_iterations", 200, lo=1)
    t.done()
    return PlannerSpec(algorithm,
                       PathSettings(control, samples, order, decomposition, per_shell, angle),
                       Budget(population, iterations, tol, (beta[0], beta[1]), rrt_iterations))


def _parse_montecarlo(t: _Table, dims: int) -> MonteCarloSpec:
    vary = t.raw("vary", [])
    if not isinstance(vary, list) or any(v not in VARIATIONS for v in vary):
        raise t.error("vary", vary, "a list drawn from " + ", ".join(repr(v) for v in VARIATIONS))

    def box(name: str):
        if not t.has(name):
            return None
        v = t.raw(name)
        if not (isinstance(v, list) and len(v) == 2 and all(isinstance(c, list) and len(c) == dims
                                                             for c in v)):
            raise t.error(name, v, f"[[lo x, lo y{', lo z' if dims == 3 else ''}], [hi ...]] in metres")
        lo = _Table(t.source, t.key(name), {"lo": v[0], "hi": v[1]})
        a, b = lo.vector("lo", dims), lo.vector("hi", dims)
        if any(x > y for x, y in zip(a, b)):
            raise t.error(name, v, "lo <= hi on every axis")
        return a, b

    start_region = box("start_region")
    goal_region = box("goal_region")
    obstacle_region = box("obstacle_region")
    count = t.int_vector("obstacles", 2, [3, 8], lo=0)
    if count[0] > count[1]:
        raise t.error("obstacles", list(count), "[min, max] with min <= max")
    sigma = t.interval("obstacle_sigma", [500.0, 2000.0], lo=0.0, lo_open=True)
    tol = t.number("stop_tolerance", 1e-6, lo=0.0, lo_open=True)
    t.done()
    return MonteCarloSpec(tuple(vary), start_region, goal_region, obstacle_region, count, sigma, tol)


def build_currents(scenario: Scenario) -> CurrentGrid:
    """The current field of the scenario (drawn from the ocean stream of the seed)."""
    o = scenario.ocean
    if o.file is not None:
        return _load_netcdf(o.file, scenario)[0]
    if o.uniform is not None:
        return uniform_grid(o.size, o.uniform, (o.grid[0], o.grid[1]))
    assert o.vortices is not None
    return vortex_ocean(o.vortices, stream(scenario.seed, Stream.OCEAN))


def _load_netcdf(path: Path, scenario: Scenario) -> tuple[CurrentGrid, Terrain | None]:
    import xarray as xr

    from sim_ocean.model.netcdf import CurrentDataError, gridded_from_dataset
    if not path.exists():
        raise ScenarioError(scenario.source, "ocean.file", str(path), "an existing NetCDF file")
    try:
        with xr.open_dataset(path) as ds:
            grid, terrain = gridded_from_dataset(ds, scenario.origin)
    except CurrentDataError as err:
        raise FleetInputError(f"{path}: {err}") from err
    except (OSError, ValueError) as err:
        raise FleetInputError(f"{path}: cannot read as NetCDF ({err})") from err
    if grid.dims != scenario.dims:
        raise ScenarioError(scenario.source, "dims", scenario.dims,
                            f"{grid.dims} to match the {grid.dims}D currents in {path.name}")
    return grid, terrain


def build_terrain(scenario: Scenario, currents: CurrentGrid) -> Terrain | None:
    spec = scenario.terrain
    if spec is None:
        return None
    if spec.kind == "flat":
        return flat_seabed(currents.x, currents.y, spec.depth)
    return fbm_terrain(currents.x, currents.y, stream(scenario.seed, Stream.TERRAIN), spec.hurst,
                       spec.land_fraction, spec.max_depth, spec.max_height)


def build_world(scenario: Scenario) -> World:
    """Currents, obstacles and terrain of the scenario as the planner and simulator see them."""
    if scenario.terrain is not None and scenario.terrain.kind == "netcdf":
        if scenario.ocean.file is None:
            raise ScenarioError(scenario.source, "terrain.kind", "netcdf",
                                "'fbm' or 'flat' (netcdf takes the bathymetry of ocean.file)")
        currents, terrain = _load_netcdf(scenario.ocean.file, scenario)
        if terrain is None:
            raise FleetInputError(f"{scenario.ocean.file}: no bathymetry (sea_floor_depth_below_"
                                  "sea_level, h, bathymetry, deptho) for terrain.kind = 'netcdf'")
    else:
        currents = build_currents(scenario)
        terrain = build_terrain(scenario, currents)
    if len(scenario.obstacles) and scenario.dims == 2 and np.any(scenario.obstacles.position[:, 2]):
        raise FleetInputError("2D obstacles must not have a z coordinate")
    clearance = scenario.terrain.clearance if scenario.terrain is not None else 0.0
    world = World(currents, scenario.obstacles, terrain, terrain_clearance=clearance)
    _check_inside(scenario, world)
    return world


def _check_inside(scenario: Scenario, world: World) -> None:
    """Starts and the rendezvous point must lie in the operating area (exit 2 naming the key)."""
    places = [(f"vehicles[{i}].start", v.start) for i, v in enumerate(scenario.vehicles)]
    if scenario.rendezvous.point is not None:
        places.append(("rendezvous.point", scenario.rendezvous.point))
    for key, point in places:
        p = np.asarray(point, dtype=float)
        if np.any(p < world.lower - 1e-9) or np.any(p > world.upper + 1e-9):
            raise ScenarioError(scenario.source, key, list(point),
                                f"a point inside the operating area {world.lower.tolist()} .. "
                                f"{world.upper.tolist()}")


# -- [replanning]: the on-line re-planning missions of chapter 4 (studies.replanning) ------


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
    target: "MovingTargetSpec | None" = None


@dataclass(frozen=True)
class MovingTargetSpec:
    position: tuple[float, float]
    speed: float
    heading: float
    turn_rate: float = 0.0
    speed_noise: float = 0.0
    heading_noise: float = 0.0


def parse_replanning(t: _Table | None) -> ReplanningSpec | None:
    """The ``[replanning]`` table, or None when the scenario has none."""
    if t is None:
        return None
    d = ReplanningSpec()
    sensor = t.number("sensor_range", None, lo=0.0, lo_open=True) if t.has("sensor_range") else None
    flags = {}
    for name in ("measurement_noise", "adaptive_angle"):
        value = t.raw(name, getattr(d, name))
        if not isinstance(value, bool):
            raise t.error(name, value, "true or false")
        flags[name] = value
    target = None
    tt = t.table("target")
    if tt is not None:
        target = MovingTargetSpec(tt.vector("position", 2), tt.number("speed", lo=0.0),
                                  tt.number("heading"), tt.number("turn_rate", 0.0),
                                  tt.number("speed_noise", 0.0, lo=0.0),
                                  tt.number("heading_noise", 0.0, lo=0.0))
        tt.done()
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


def load_replanning(path: str | Path) -> ReplanningSpec | None:
    """The ``[replanning]`` table of a scenario file (after :func:`load_scenario` checked it)."""
    p = Path(path)
    data = tomllib.loads(p.read_text(encoding="utf-8"))
    table = data.get("replanning")
    return parse_replanning(None if table is None else _Table(str(p), "replanning", table))
