"""Reading a scenario file (TOML, DESIGN.md section 3): :func:`load_scenario`.

Every key is checked for type and range, unknown keys are errors, and every error names the
key path, the value and what was expected (:class:`fleet.errors.ScenarioError`, exit code 2).
The keys are documented in scenarios/README.md.
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import replace
from pathlib import Path

import numpy as np

from agents.lost_link import LostLinkPolicy
from coordinator.planning.decomposition import (DEFAULT_OPENING_ANGLE, KIND_ALIASES,
                                                DecompositionKind)
from coordinator.planning.path import PathSettings
from coordinator.planning.planners import PLANAR, Algorithm, Budget
from coordinator.planning.rendezvous import RendezvousScheme, RendezvousTerms
from fleet.errors import _MISSING, FleetInputError, ScenarioError
from fleet.scenario.comms import parse_comms
from fleet.scenario.specs import (OceanSpec, PlannerSpec, RunSpec, Scenario, TerrainKind,
                                  TerrainSpec, Vehicle)
from fleet.scenario.runtime_keys import (TargetSpec, parse_dynamics, parse_local_planner,
                                         parse_target)
from fleet.scenario.studies import MonteCarloSpec, parse_montecarlo, parse_replanning
from fleet.scenario.slots import check_slots
from fleet.scenario.table import Table
from protocols.authority import RESERVED_IDS, is_coordinator
from protocols.geodesy import GeodeticOrigin
from protocols.vehicles import VehicleKind
from sim_ocean.model.netcdf_units import QUANTITIES, SI, AssumedUnits, unit_problem
from sim_ocean.model.obstacles import KEEP_OUT_SIGMAS, Obstacles
from sim_ocean.model.ocean import VortexOcean
from sim_ocean.model.vessel import MotionModel
from sim_ocean.model.vortices import LayerProfile, VortexDrift
from sim_ocean.service.simulator import ForecastKind

_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_-]{0,31}$")
DEFAULT_SEPARATION = 50.0   # m, [rendezvous] separation (scenarios/README.md)


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file; raises :class:`ScenarioError` on any bad key."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as err:
        raise FleetInputError(f"{p}: cannot read the scenario file ({err.strerror})") from err
    except UnicodeDecodeError as err:
        raise FleetInputError(f"{p}: not a UTF-8 text file (byte 0x{err.object[err.start]:02x} "
                              f"at offset {err.start}); a scenario is TOML text") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise FleetInputError(f"{p}: not valid TOML ({err})") from err
    return parse_scenario(data, str(p), p.parent)


def parse_scenario(data: dict, source: str = "scenario", base: Path = Path(".")) -> Scenario:
    """Validate a scenario already read from TOML (see :func:`load_scenario`)."""
    top = Table(source, "", data)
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
    obstacles, uncharted = _parse_obstacles(top.tables("obstacles"), dims)
    terrain_table = top.table("terrain")
    terrain = _parse_terrain(terrain_table) if terrain_table is not None else None
    vehicles = _parse_vehicles(top, dims)
    rendezvous, target = _parse_rendezvous(top.table("rendezvous", required=True), dims)
    parse_replanning(top.table("replanning"))   # validated here, read by studies.replanning
    planner = _parse_planner(top.table("planner"), dims)
    mc_table = top.table("montecarlo")
    montecarlo = parse_montecarlo(mc_table, dims) if mc_table is not None else MonteCarloSpec()
    run_table = top.table("run")
    run = _parse_run(run_table) if run_table is not None else RunSpec()
    local_table = top.table("local_planner")
    local_planner = parse_local_planner(local_table)
    comms = parse_comms(top.table("comms"), [v.id for v in vehicles])
    if local_table is not None and run.agent_replan_period <= 0:
        raise ScenarioError(source, "local_planner", "(a table)", "[run] agent_replan_period > "
                            "0 (the agents' local planner is off; its keys would be ignored)")
    if planner.algorithm_default:
        planner = replace(planner, algorithm=default_algorithm(dims, vehicles, rendezvous,
                                                               target))
    _check_departures(source, vehicles, planner, run)
    if target is not None and planner.algorithm in PLANAR:
        raise ScenarioError(source, "planner.algorithm", planner.algorithm.value,
                            "a population optimiser (qpso, pso, ga, ...) to meet a "
                            "[rendezvous.target] (the meeting time is planned with the paths)")
    if rendezvous.scheme != RendezvousScheme.FIXED and len(vehicles) < 2:
        raise ScenarioError(source, "rendezvous.scheme", rendezvous.scheme.value,
                            "'fixed' for a single vehicle (the other schemes choose a meeting "
                            "point for two or more)")
    if rendezvous.scheme.optimised and planner.algorithm in PLANAR:
        raise ScenarioError(source, "planner.algorithm", planner.algorithm.value,
                            f"a population optimiser for the {rendezvous.scheme} scheme (the "
                            "point is a decision variable)")
    if dims == 3 and planner.algorithm in PLANAR:
        raise ScenarioError(source, "planner.algorithm", planner.algorithm.value,
                            "a population optimiser for a 3D scenario (the graph, sampling, "
                            "reference and qpso-polish planners plan in 2D)")
    top.done()
    obstacles = replace(obstacles, keep_out_sigmas=planner.keep_out_sigmas)
    _check_uncharted_starts(source, obstacles, uncharted, vehicles)
    scenario = Scenario(name=name, seed=seed, dims=dims, source=source, ocean=ocean,
                        obstacles=obstacles, terrain=terrain, vehicles=vehicles,
                        rendezvous=rendezvous, planner=planner, origin=origin,
                        description=description, montecarlo=montecarlo, run=run,
                        local_planner=local_planner, target=target,
                        uncharted=uncharted, comms=comms)
    check_slots(scenario)   # a rendezvous slot inside a charted obstacle: exit 2
    return scenario


def default_algorithm(dims: int, vehicles: tuple[Vehicle, ...], rendezvous: RendezvousTerms,
                      target: TargetSpec | None) -> Algorithm:
    """The planner of a scenario whose ``[planner]`` table has no ``algorithm``: qpso-polish
    where it plans (2D, one vehicle, a fixed point, no departure window, no moving target),
    measured within 0.1 % of the time-optimal reference where QPSO is up to 1 % above it
    (docs/planner.md, "Within 0.1 % of the reference: qpso-polish"); qpso otherwise."""
    single = (dims == 2 and len(vehicles) == 1 and target is None
              and rendezvous.scheme == RendezvousScheme.FIXED
              and all(v.departure_window == (0.0, 0.0) for v in vehicles))
    return Algorithm.QPSO_POLISH if single else Algorithm.QPSO


def _check_departures(source: str, vehicles: tuple[Vehicle, ...], planner: PlannerSpec,
                      run: RunSpec) -> None:
    """A departure window that a run could not keep is refused (6.3.3): one the graph and
    sampling planners would ignore, or one whose latest departure the simulator never reaches."""
    for i, v in enumerate(vehicles):
        if v.departure_window == (0.0, 0.0):
            continue
        key = f"vehicles[{i}].departure_window"
        if planner.algorithm in PLANAR:
            raise ScenarioError(source, key, list(v.departure_window),
                                f"[0, 0] with planner.algorithm = {planner.algorithm.value!r} "
                                "(only the population optimisers choose departures)")
        if run.time_limit is not None and v.departure_window[1] >= run.time_limit:
            raise ScenarioError(source, key, list(v.departure_window),
                                f"a latest departure before run.time_limit = "
                                f"{run.time_limit:g} s")


def _parse_ocean(t: Table, dims: int, base: Path) -> OceanSpec:
    size = t.vector("size", dims, None, lo=0.0, lo_open=True) if t.has("size") else None
    grid = t.int_vector("grid", dims, None, lo=2) if t.has("grid") else None
    if t.has("file"):
        f = Path(t.string("file"))
        f = f if f.is_absolute() else base / f
        assumed = _parse_assume_units(t.table("assume_units"))
        t.done()
        return OceanSpec(file=f, size=size, grid=grid, assume_units=assumed)
    if t.has("assume_units"):
        raise t.error("assume_units", t.raw("assume_units"), "no assume_units without "
                      "ocean.file (it states the units of a NetCDF file's variables)")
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


def _parse_assume_units(t: Table | None) -> AssumedUnits | None:
    """``[ocean] assume_units``: a UDUNITS string per quantity, in place of the file's."""
    if t is None:
        return None
    stated = {}
    for quantity in QUANTITIES:
        if t.has(quantity):
            text = t.string(quantity)
            problem = unit_problem(quantity, text)
            if problem is not None:
                raise t.error(quantity, text, f"{problem}, converted to {SI[quantity]}")
            stated[quantity] = text
    t.done()
    return AssumedUnits(**stated)


def _parse_obstacles(tables: list[Table], dims: int) -> tuple[Obstacles, tuple[int, ...]]:
    """Every ``[[obstacles]]`` entry (the truth) and the indices of the uncharted ones."""
    pos, vel, sig, grow, uncharted = [], [], [], [], []
    for k, t in enumerate(tables):
        pos.append(t.vector("position", dims))
        vel.append(t.vector("velocity", dims, [0.0] * dims))
        sig.append(t.number("sigma", lo=0.0, lo_open=True))
        grow.append(t.number("sigma_growth", 0.0, lo=0.0))
        if not t.flag("known", True):
            uncharted.append(k)
        t.done()
    if not tables:
        return Obstacles.none(), ()
    return Obstacles(np.array(pos), np.array(vel), np.array(sig), np.array(grow)), \
        tuple(uncharted)


def _check_uncharted_starts(source: str, obstacles: Obstacles, uncharted: tuple[int, ...],
                            vehicles: tuple[Vehicle, ...]) -> None:
    """A vehicle may not start inside an uncharted obstacle's keep-out region: no planner
    knows of it, so nothing could plan the vehicle out (exit 2 naming the obstacle's key)."""
    for k in uncharted:
        for i, v in enumerate(vehicles):
            p = np.zeros(3)
            p[:len(v.start)] = v.start
            d = float(np.linalg.norm(obstacles.position[k] - p))
            radius = float(obstacles.keep_out_radius(0.0)[k])
            if d < radius:
                raise ScenarioError(source, f"obstacles[{k}].known", False,
                                    f"true, or an uncharted obstacle clear of the starts: its "
                                    f"keep-out radius {radius:.0f} m at t = 0 covers "
                                    f"vehicles[{i}].start ({v.id}, {d:.0f} m from its centre)")


def _parse_terrain(t: Table) -> TerrainSpec:
    kind = t.choice("kind", TerrainKind, "fbm")
    clearance = t.number("clearance", 0.0, lo=0.0)
    if kind == TerrainKind.NETCDF:
        spec = TerrainSpec(TerrainKind.NETCDF, clearance=clearance)
    elif kind == TerrainKind.FLAT:
        spec = TerrainSpec(TerrainKind.FLAT, depth=t.number("depth", lo=0.0, lo_open=True),
                           clearance=clearance)
    else:
        hurst = t.number("hurst", 0.8, lo=0.0, lo_open=True)
        if hurst >= 1.0:
            raise t.error("hurst", hurst, "a number in (0, 1)")
        land = t.number("land_fraction", 0.1, lo=0.0)
        if land >= 1.0:
            raise t.error("land_fraction", land, "a number in [0, 1)")
        spec = TerrainSpec(TerrainKind.FBM, hurst=hurst, land_fraction=land,
                           max_depth=t.number("max_depth", 200.0, lo=0.0, lo_open=True),
                           max_height=t.number("max_height", 20.0, lo=0.0, lo_open=True),
                           clearance=clearance)
    t.done()
    return spec


def _parse_vehicles(top: Table, dims: int) -> tuple[Vehicle, ...]:
    tables = top.tables("vehicles")
    if not tables:
        raise top.error("vehicles", [], "at least one [[vehicles]] entry")
    out: list[Vehicle] = []
    seen: dict[str, str] = {}
    for t in tables:
        vid = t.string("id")
        if not _ID.fullmatch(vid):
            raise t.error("id", vid,
                          "1-32 letters, digits, '_' or '-', starting with a letter or digit")
        if vid in seen:
            raise t.error("id", vid, f"a unique id ({seen[vid]} has it already)")
        if vid in RESERVED_IDS or is_coordinator(vid):
            raise t.error("id", vid, "an id that is not a service's or the key space's "
                          f"({', '.join(RESERVED_IDS)}, coordinator*)")
        seen[vid] = t.path
        out.append(_parse_vehicle(t, vid, dims, out))
    return tuple(out)


def _parse_vehicle(t: Table, vid: str, dims: int, others: list[Vehicle]) -> Vehicle:
    """The ``[[vehicles]]`` entry ``vid`` (its id checked), starting apart from ``others``."""
    kind = t.choice("kind", VehicleKind, "auv")
    start = t.vector("start", dims)
    if kind == VehicleKind.ASV and dims == 3 and start[2] != 0.0:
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
    for other in others:
        if np.allclose(other.start, start):
            raise t.error("start", list(start), f"a start of its own ({other.id} starts "
                          "there too)")
    motion = t.choice("motion", MotionModel, "kinematic")
    recovery = t.optional_number("recovery_at", lo=0.0)
    if recovery is not None and kind != VehicleKind.AUV:
        raise t.error("recovery_at", recovery, f"no recovery_at for the {kind} {vid} (an AUV "
                      "on its own survey asks for recovery)")
    if recovery is not None and departure != (0.0, 0.0):
        raise t.error("departure_window", list(departure),
                      f"[0, 0] for {vid} with recovery_at (it sets out when it asks for "
                      "recovery, so a window after the mission start cannot be kept)")
    dynamics_table = t.table("dynamics")
    if dynamics_table is not None and motion != MotionModel.DYNAMIC:
        raise t.error("dynamics", "(a table)", f"motion = 'dynamic' for {vid} (the "
                      "kinematic point mass has no 3-DOF parameters)")
    dynamics = parse_dynamics(dynamics_table)
    t.done()
    return Vehicle(id=vid, kind=kind, start=start, speed=speed, drag_constant=drag,
                   speed_window=(window[0], window[1]),
                   departure_window=(departure[0], departure[1]), motion=motion,
                   recovery_at=recovery, dynamics=dynamics)


def _parse_run(t: Table) -> RunSpec:
    d = RunSpec()
    dt = t.number("dt", d.dt, lo=0.0, lo_open=True, hi=600.0)
    limit = t.optional_number("time_limit", lo=0.0, lo_open=True)
    pop = t.integer("replan_population", None, lo=2) if t.has("replan_population") else None
    its = t.integer("replan_iterations", None, lo=1) if t.has("replan_iterations") else None
    spec = RunSpec(
        dt=dt, lockstep=t.flag("lockstep", d.lockstep), warp=t.number("warp", d.warp, lo=0.0),
        time_limit=limit, state_period=t.number("state_period", d.state_period, lo=dt),
        acceptance_radius=t.number("acceptance_radius", d.acceptance_radius, lo=0.0, lo_open=True),
        forecast=t.choice("forecast", ForecastKind, d.forecast),
        replan_period=t.number("replan_period", d.replan_period, lo=0.0),
        replan_population=pop, replan_iterations=its,
        lost_link=t.choice("lost_link", LostLinkPolicy, d.lost_link),
        lost_link_after=t.number("lost_link_after", d.lost_link_after, lo=0.0, lo_open=True),
        adcp_range=t.number("adcp_range", d.adcp_range, lo=0.0, lo_open=True),
        adcp_bins=t.integer("adcp_bins", d.adcp_bins, lo=1, hi=1000),
        adcp_period=t.number("adcp_period", d.adcp_period, lo=0.0, lo_open=True),
        sensor_range=t.number("sensor_range", d.sensor_range, lo=0.0),
        obstacle_noise=t.number("obstacle_noise", d.obstacle_noise, lo=0.0),
        lookahead=t.number("lookahead", d.lookahead, lo=0.0, lo_open=True),
        agent_replan_period=t.number("agent_replan_period", d.agent_replan_period, lo=0.0),
        mavlink_period=t.number("mavlink_period", None, lo=0.0) if t.has("mavlink_period")
        else t.number("state_period", d.state_period, lo=dt),
        log_split_bytes=_log_split(t, "log_split_bytes", 65536, "an integer number of bytes"),
        log_split_seconds=_log_split(t, "log_split_seconds", 1.0, "seconds"))
    for name in ("state_period", "mavlink_period"):
        ratio = getattr(spec, name) / spec.dt
        if abs(ratio - round(ratio)) > 1e-9:
            raise t.error(name, getattr(spec, name), f"a whole multiple of dt = {spec.dt:g} s "
                          "(reports fall on ticks)")
    if not spec.lockstep and spec.warp <= 0.0:
        raise t.error("warp", spec.warp, "> 0 (times real time) when lockstep = false")
    t.done()
    return spec


def _log_split(t: Table, name: str, least: float, kind: str):
    """``[run] log_split_bytes`` / ``log_split_seconds``: 0 (never) or at least ``least``."""
    if not t.has(name):
        return None
    v = t.integer(name, lo=0) if name.endswith("bytes") else t.number(name, lo=0.0)
    if 0 < v < least:
        raise t.error(name, v, f"0 (never split) or {kind} >= {least:g}")
    return v


def _parse_rendezvous(t: Table, dims: int) -> tuple[RendezvousTerms, TargetSpec | None]:
    scheme = t.choice("scheme", RendezvousScheme, "fixed")
    target = parse_target(t.table("target"))
    if target is not None:
        if scheme != RendezvousScheme.FIXED:
            raise t.error("scheme", scheme.value, "'fixed' with a [rendezvous.target] (the "
                          "point is where the target will be)")
        if t.has("point"):
            raise t.error("point", t.raw("point"), "no point with a [rendezvous.target] (the "
                          "point is where the target will be)")
    point = t.vector("point", dims) if scheme == RendezvousScheme.FIXED and target is None else (
        t.vector("point", dims, None) if t.has("point") else None)
    if target is not None:   # until the coordinator predicts the meeting: where it is now
        point = tuple(target.target.position) + ((0.0,) if dims == 3 else ())
    if point is not None and scheme != RendezvousScheme.FIXED:
        raise t.error("point", list(point), f"no point: the {scheme} scheme chooses it")
    if dims == 3 and point is not None and point[2] > 0.0:
        raise t.error("point[2]", point[2], "z <= 0 (z is up; depth = -z)")
    weight = t.number("waiting_weight", 1.0, lo=0.0)
    radius = t.optional_number("search_radius", lo=0.0, lo_open=True)
    optimise = t.flag("optimise_speed", True)
    separation = t.number("separation", DEFAULT_SEPARATION, lo=0.0)
    approach = t.optional_number("approach_radius", lo=0.0, lo_open=True)
    t.done()
    return RendezvousTerms(scheme=scheme, point=point, search_radius=radius, waiting_weight=weight,
                           optimise_speed=optimise, separation=separation,
                           approach_radius=approach), target


def _parse_planner(t: Table | None, dims: int) -> PlannerSpec:
    if t is None:
        return PlannerSpec(Algorithm.QPSO, PathSettings(), Budget(), algorithm_default=True)
    given = t.has("algorithm")
    algorithm = t.choice("algorithm", Algorithm, "qpso")
    names = tuple(k.value for k in DecompositionKind) + tuple(KIND_ALIASES)
    raw = t.string("decomposition", "ssd", choices=names)
    decomposition = KIND_ALIASES.get(raw) or DecompositionKind(raw)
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
    tol = t.optional_number("stop_tolerance", lo=0.0, lo_open=True)
    rrt_iterations = t.integer("rrt_iterations", 200, lo=1)
    keep_out = t.number("keep_out_sigmas", KEEP_OUT_SIGMAS, lo=0.0, lo_open=True, hi=10.0)
    t.done()
    return PlannerSpec(algorithm,
                       PathSettings(control, samples, order, decomposition, per_shell, angle),
                       Budget(population, iterations, tol, (beta[0], beta[1]), rrt_iterations),
                       keep_out, algorithm_default=not given)
