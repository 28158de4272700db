"""Each fleet component as a process: build its service from the scenario, serve on Zenoh.

``fleet sim``, ``fleet coordinator``, ``fleet agent --id ID`` and ``fleet recorder`` all go
through :func:`serve`: parse at the edge (scenario, endpoints), open one Zenoh session, run the
service until SIGINT/SIGTERM (or until it is done), close, and write its statistics as JSON when
asked. A session that cannot reach its endpoint exits 1 within the connect timeout. With a
ready file, the component writes the endpoints it really listens on there once its session is
open and its service built (``--listen tcp/127.0.0.1:0``: the port the system gave it), which
is how ``fleet run`` learns the hub's endpoint and that each component has started.
"""

from __future__ import annotations

import asyncio
import json
import logging
import os
import signal
import socket
import sys
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from fleet import lifecycle
from fleet.errors import FleetInputError
from fleet.random_streams import Stream, stream
from fleet.scenario.specs import Scenario
from fleet.scenario.world import build_world, chart_obstacles, chart_world
from protocols.executor import DaemonExecutor
from protocols.zenoh_bus import Endpoints, TransportError, ZenohBus, listening, open_session

MAVLINK_KEY_ENV = "FLEET_MAVLINK_KEY"   # passphrase of the fleet's MAVLink signing key
# A test hook: wall seconds added to every plan of the coordinator and of the agents' local
# planners, to show that a slow planner changes no result (lockstep waits for it).
PLANNER_DELAY_ENV = "FLEET_PLANNER_DELAY"
LAUNCHER_PID_ENV = "FLEET_LAUNCHER_PID"


def follow_launcher() -> None:
    """Started by ``fleet run``: have the kernel SIGTERM this process when the launcher dies
    (Linux PR_SET_PDEATHSIG), so that a launcher killed outright leaves no component behind."""
    parent = os.environ.get(LAUNCHER_PID_ENV)
    if not parent or not sys.platform.startswith("linux"):
        return
    try:
        import ctypes
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)   # PR_SET_PDEATHSIG
    except (OSError, AttributeError) as exc:
        logging.getLogger("components").warning("cannot follow the launcher (%s)", exc)
        return
    if os.getppid() != int(parent):    # it died before the request took effect
        os.kill(os.getpid(), signal.SIGTERM)


@dataclass(frozen=True)
class Edge:
    """What every component is told on its command line."""

    endpoints: Endpoints
    stats: Path | None = None
    log_level: str = "INFO"
    ready_file: Path | None = None     # written once the session is open and the service built


def report_ready(path: Path, name: str, session, endpoints: Endpoints) -> dict:
    """Write ``{"component", "pid", "listen": [the endpoints really listened on]}`` to
    ``path`` (whole or not at all: written aside, then renamed); the report."""
    report = {"component": name, "pid": os.getpid(),
              "listen": list(listening(session, endpoints.mode))}
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        aside = path.with_name(path.name + ".part")
        aside.write_text(json.dumps(report))
        aside.replace(path)
    except OSError as exc:
        raise TransportError(f"cannot write the ready file {path}: {exc}") from None
    return report


def setup_logging(name: str, level: str) -> None:
    logging.basicConfig(level=getattr(logging, level.upper(), logging.INFO), stream=sys.stderr,
                        format=f"%(asctime)s {name} %(levelname)s %(message)s")


def serve(name: str, edge: Edge, build: Callable[[ZenohBus], object]) -> int:
    """Run ``build(bus).run(stop)`` on a fresh Zenoh session until stopped; exit code."""
    setup_logging(name, edge.log_level)
    log = logging.getLogger(name)
    follow_launcher()

    async def main() -> dict:
        loop = asyncio.get_running_loop()
        # Calls still running when the component stops (a local plan) are abandoned, so the
        # process exits at once; the coordinator's planner has its own DaemonExecutor.
        loop.set_default_executor(DaemonExecutor(8, thread_name_prefix="executor"))
        stop = asyncio.Event()
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, stop.set)
        if lifecycle.requested:          # asked to stop while still starting up
            stop.set()
        session = await loop.run_in_executor(None, open_session, edge.endpoints)
        bus = ZenohBus(name, session, loop, block_timeout_s=edge.endpoints.block_timeout_s)
        try:
            service = build(bus)
            if edge.ready_file is not None:   # the session is open and the service built
                await loop.run_in_executor(None, report_ready, edge.ready_file, name, session,
                                           edge.endpoints)
            stats = await service.run(stop)
        finally:
            bus.close()
        return {**stats, "bus": bus.stats()}

    try:
        stats = asyncio.run(main())
    except TransportError as exc:   # one line on stderr (the log goes there too)
        print(f"fleet {name}: {exc}", file=sys.stderr)
        return 1
    finally:
        ignore_stop_signals()
    stats = {"component": name, "pid": os.getpid(), "host": socket.gethostname(), **stats}
    if edge.stats is not None:
        edge.stats.parent.mkdir(parents=True, exist_ok=True)
        edge.stats.write_text(json.dumps(stats, indent=1, default=_jsonable))
    log.info("stopped")
    return 0


def ignore_stop_signals() -> None:
    """Ignore SIGINT and SIGTERM from now on: the component's loop has ended and taken its
    handlers with it, so a SIGTERM (the launcher stopping a component that has just finished
    by itself) would kill the process mid-exit (exit code -15, seen once in 20 back-to-back
    runs). Not a Python handler: the interpreter resets those to the default as it finalises,
    but leaves an ignored signal ignored."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_IGN)


def _jsonable(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    return str(value)


# ---- the services, built from a scenario -----------------------------------------------------

def sim_service(scenario: Scenario, bus, time_limit: float | None = None,
                wait_for: tuple[str, ...] = (), soak: bool = False):
    from sim_ocean.model.sea import Hull, initial_sea
    from sim_ocean.service.simulator import OceanSimulator, SimSettings
    run = scenario.run
    world = build_world(scenario)
    hulls = {v.id: Hull(v.id, v.kind, v.speed, v.drag_constant, v.motion, v.dynamics)
             for v in scenario.vehicles}
    sea = initial_sea(world, {v.id: np.asarray(v.start, float) for v in scenario.vehicles},
                      scenario.target.target if scenario.target is not None else None)
    limit = time_limit or run.time_limit or default_time_limit(scenario)
    settings = SimSettings(dt=run.dt, lockstep=run.lockstep, warp=run.warp, time_limit=limit,
                           forecast=run.forecast, adcp_range=run.adcp_range,
                           adcp_bins=run.adcp_bins, adcp_period=run.adcp_period,
                           sensor_range=run.sensor_range, obstacle_noise=run.obstacle_noise,
                           participants=("coordinator", "coordinator-standby")
                           if run.lockstep else (),
                           required=("coordinator",) if run.lockstep else (),
                           round_period=run.state_period,
                           wait_for=wait_for, stop_on_complete=not soak)
    return OceanSimulator(bus, sea, hulls, settings, stream(scenario.seed, Stream.SIM))


def default_time_limit(scenario: Scenario) -> float:
    """Three times the slowest vehicle's straight run across the operating area's diagonal."""
    world_size = np.asarray(scenario.ocean.size if scenario.ocean.size else (1e5, 1e5))[:2]
    slowest = min(v.speed for v in scenario.vehicles)
    return float(3.0 * np.linalg.norm(world_size) / slowest)


def planner_delay() -> float:
    """The ``FLEET_PLANNER_DELAY`` test hook (seconds, default 0); bad values are bad input."""
    text = os.environ.get(PLANNER_DELAY_ENV, "")
    if not text:
        return 0.0
    try:
        value = float(text)
    except ValueError:
        value = -1.0
    if not 0.0 <= value <= 3600.0:
        raise FleetInputError(f"{PLANNER_DELAY_ENV}={text!r}: expected seconds in [0, 3600]")
    return value


def coordinator_settings(scenario: Scenario, name: str = "coordinator", epoch: int = 1,
                         standby: bool = False):
    from coordinator.planning.planners import Algorithm, Budget, optimiser
    from coordinator.service.coordinator import CoordinatorSettings
    from fleet.offline import fleet_vehicles
    spec = scenario.planner
    if spec.algorithm_default:
        # The default's qpso-polish plans one path once; the coordinator plans and re-plans
        # with a population it keeps (Algorithm 4.1), so a run keeps the thesis's QPSO.
        spec = replace(spec, algorithm=Algorithm.QPSO)
    if spec.algorithm not in (Algorithm.QPSO, Algorithm.PSO, Algorithm.GA):
        raise FleetInputError(f"{scenario.source}: planner.algorithm = "
                              f"{str(spec.algorithm)!r}: the coordinator plans rendezvous with a "
                              "population optimiser (qpso, pso or ga)")
    run = scenario.run
    b = spec.budget
    replan = Budget(run.replan_population or b.population, run.replan_iterations or b.iterations,
                    b.stop_tolerance, b.beta, b.rrt_iterations)
    return CoordinatorSettings(
        vehicles=fleet_vehicles(scenario), rendezvous=scenario.rendezvous, path=spec.path,
        first_plan=optimiser(spec.algorithm, b), replan=optimiser(spec.algorithm, replan),
        replan_period=run.replan_period, state_period=run.state_period, name=name, epoch=epoch,
        standby=standby, planner_delay=planner_delay(),
        target=scenario.target.target if scenario.target is not None else None,
        target_tolerance=scenario.target.replan_distance if scenario.target is not None
        else 50.0)


def coordinator_service(scenario: Scenario, bus, name: str = "coordinator", epoch: int = 1,
                        standby: bool = False):
    from coordinator.service.coordinator import Coordinator
    settings = coordinator_settings(scenario, name, epoch, standby)
    chart = chart_world(scenario)      # the charted obstacles only: never the truth
    seed = scenario.seed
    return Coordinator(bus, settings, chart, lambda k: stream(seed, Stream.PLANNER, k))


def agent_settings(scenario: Scenario, vid: str):
    from agents.agent import AgentSettings
    from agents.guidance import GuidanceSettings
    from agents.separation import SeparationSettings
    vehicle = next((v for v in scenario.vehicles if v.id == vid), None)
    if vehicle is None:
        raise FleetInputError(f"{scenario.source}: no vehicle {vid!r} (vehicles: "
                              f"{', '.join(v.id for v in scenario.vehicles)})")
    run = scenario.run
    guidance = GuidanceSettings(lookahead=run.lookahead, acceptance_radius=run.acceptance_radius,
                                apart=SeparationSettings(scenario.rendezvous.separation))
    return AgentSettings(vid, vehicle.kind, vehicle.speed, guidance, run.state_period,
                         run.lost_link, run.lost_link_after, recovery_at=vehicle.recovery_at,
                         target=scenario.target is not None)


def check_inputs(scenario: Scenario, coordinator: bool = False, agents: tuple[str, ...] = (),
                 holders: int = 1) -> None:
    """What the components would refuse, refused before any session opens: every agent's
    vehicle id, the coordinator's planner, and the sizes (``check_scenario`` of
    :mod:`fleet.scenario.budget`: the field, held by ``holders`` processes, and one plan when
    the coordinator or an agent's local planner plans). ``fleet sim``, ``coordinator`` and
    ``agent`` check their part with it, ``fleet run`` (:func:`check_run`) every part.

    Raises
    ------
    FleetInputError
        Naming what is wrong (exit 2).
    """
    from fleet.scenario.budget import check_scenario
    for vid in agents:
        agent_settings(scenario, vid)
    if coordinator:
        coordinator_settings(scenario)
    local = bool(agents) and scenario.run.agent_replan_period > 0
    check_scenario(scenario, plan=coordinator or local, joint=True if coordinator else None,
                   holders=holders)


def check_run(scenario: Scenario, standby: bool = False) -> None:
    """What the components of a ``fleet run`` would refuse (:func:`check_inputs` for all of
    them, the field counted once in every process that holds it) and the places (every start,
    a fixed rendezvous point: the checks of ``fleet plan``), so that bad input is exit 2 in a
    second, not a launch failure, nor a mission that cannot succeed."""
    from fleet.offline import check_places
    holders = 2 + standby + (len(scenario.vehicles) if scenario.run.agent_replan_period > 0
                             else 0)
    check_inputs(scenario, coordinator=True, agents=tuple(v.id for v in scenario.vehicles),
                 holders=holders)
    check_places(scenario, build_world(scenario))


def agent_service(scenario: Scenario, bus, vid: str):
    from agents.agent import VehicleAgent
    from agents.local_planner import LocalPlanner, LocalPlanning
    from sim_ocean.model.picture import charted_picture
    settings = agent_settings(scenario, vid)
    memory = charted_picture(chart_obstacles(scenario))   # what it knows at the start
    local = None
    if scenario.run.agent_replan_period > 0:
        index = [v.id for v in scenario.vehicles].index(vid)
        seed = scenario.seed
        spec = scenario.local_planner
        local = LocalPlanner(chart_world(scenario), settings.full_speed,
                             LocalPlanning(scenario.run.agent_replan_period, spec.speed_window,
                                           spec.settings, delay=planner_delay()),
                             lambda k: stream(seed, Stream.AGENT, index, k))
    telemetry = None
    if scenario.run.mavlink_period > 0:
        from agents.telemetry import MavlinkTelemetry
        from protocols.mavlink_codec import MavlinkSender, fleet_key, system_id
        index = [v.id for v in scenario.vehicles].index(vid)
        secret = os.environ.get(MAVLINK_KEY_ENV)
        sender = MavlinkSender(system_id(index), scenario.origin,
                               fleet_key(secret) if secret else None)
        telemetry = MavlinkTelemetry(sender, bus, vid, scenario.run.mavlink_period)
    return VehicleAgent(bus, settings, telemetry=telemetry, local=local, memory=memory)


class Together:
    """Several services in one process on one session (the coordinator inside the ASV's
    agent): each runs until ``stop``; their statistics are returned by name."""

    def __init__(self, services: dict[str, object]) -> None:
        self.services = services

    async def run(self, stop: asyncio.Event) -> dict:
        results = await asyncio.gather(*(s.run(stop) for s in self.services.values()))
        return dict(zip(self.services, results, strict=False))

