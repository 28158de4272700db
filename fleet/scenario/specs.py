"""What a scenario file says, as frozen dataclasses (DESIGN.md section 3, scenarios/README.md).

:class:`Scenario` holds the ocean, the obstacles, the terrain, the vehicles, the rendezvous,
the planner and how ``fleet run`` plays the mission; :mod:`fleet.scenario.reader` fills it from
TOML and :mod:`fleet.scenario.world` builds the world it describes.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path

from agents.lost_link import LostLinkPolicy
from coordinator.planning.path import PathSettings
from coordinator.planning.planners import Algorithm, Budget
from coordinator.planning.rendezvous import RendezvousTerms
from fleet.scenario.runtime_keys import LocalPlannerSpec, TargetSpec
from fleet.scenario.studies import MonteCarloSpec
from protocols.geodesy import GeodeticOrigin
from protocols.vehicles import VehicleKind
from sim_ocean.model.comms_channel import ChannelParams
from sim_ocean.model.netcdf_units import AssumedUnits
from sim_ocean.model.obstacles import KEEP_OUT_SIGMAS, Obstacles
from sim_ocean.model.ocean import VortexOcean
from sim_ocean.model.vessel import DynamicParams, MotionModel
from sim_ocean.service.simulator import ForecastKind


@dataclass(frozen=True)
class OceanSpec:
    """Where the currents come from: Lamb vortices, a uniform current or a NetCDF file."""

    vortices: VortexOcean | None = None
    uniform: tuple[float, ...] | None = None
    size: tuple[float, ...] | None = None
    grid: tuple[int, ...] | None = None
    file: Path | None = None
    assume_units: AssumedUnits | None = None   # [ocean] assume_units, for a file only


class TerrainKind(StrEnum):
    """Where the seabed comes from (``[terrain] kind``)."""

    FBM = "fbm"          # fractal, drawn from the seed
    FLAT = "flat"
    NETCDF = "netcdf"    # the bathymetry of the NetCDF ocean file


@dataclass(frozen=True)
class TerrainSpec:
    """The seabed: fractal (``fbm``), ``flat`` at ``depth``, or the bathymetry of the NetCDF
    ocean file (``netcdf``); paths keep ``clearance`` metres above it."""

    kind: TerrainKind
    hurst: float = 0.8
    land_fraction: float = 0.1
    max_depth: float = 200.0
    max_height: float = 20.0
    depth: float = 200.0
    clearance: float = 0.0


@dataclass(frozen=True)
class Vehicle:
    """One ``[[vehicles]]`` entry: full water speed (m/s), the windows of speed fractions and
    departure delays (s) the planner may choose in, the drag constant K of (5-9), and the
    3-DOF parameters of the ``dynamic`` motion model."""

    id: str
    kind: VehicleKind
    start: tuple[float, ...]
    speed: float
    drag_constant: float = 1.0
    speed_window: tuple[float, float] = (0.9, 1.0)
    departure_window: tuple[float, float] = (0.0, 0.0)
    motion: MotionModel = MotionModel.KINEMATIC
    recovery_at: float | None = None
    dynamics: DynamicParams = field(default_factory=DynamicParams)


@dataclass(frozen=True)
class PlannerSpec:
    """The ``[planner]`` table: the algorithm, the path representation and the budget;
    ``keep_out_sigmas`` is k of every keep-out radius k sigma(t), for every planner and for
    guidance."""

    algorithm: Algorithm
    path: PathSettings
    budget: Budget
    keep_out_sigmas: float = KEEP_OUT_SIGMAS
    #: True when ``algorithm`` was absent and the reader chose it
    #: (:func:`fleet.scenario.reader.default_algorithm`).
    algorithm_default: bool = False


@dataclass(frozen=True)
class RunSpec:
    """How ``fleet run`` plays the mission (the ``[run]`` table; see scenarios/README.md)."""

    dt: float = 5.0
    lockstep: bool = True
    warp: float = 0.0
    time_limit: float | None = None
    state_period: float = 10.0
    acceptance_radius: float = 100.0
    forecast: ForecastKind = ForecastKind.TRUTH
    replan_period: float = 1800.0
    replan_population: int | None = None
    replan_iterations: int | None = None
    lost_link: LostLinkPolicy = LostLinkPolicy.CONTINUE
    lost_link_after: float = 120.0
    adcp_range: float = 300.0
    adcp_bins: int = 10
    adcp_period: float = 60.0
    sensor_range: float = 2000.0
    obstacle_noise: float = 0.0
    lookahead: float = 200.0
    agent_replan_period: float = 0.0
    mavlink_period: float = 10.0
    log_split_bytes: int | None = None       # None: the recorder's default (1 GiB); 0: never
    log_split_seconds: float | None = None   # None: the recorder's default (3600 s); 0: never


@dataclass(frozen=True)
class Scenario:
    """A whole scenario file, checked (:func:`fleet.scenario.reader.load_scenario`)."""

    name: str
    seed: int
    dims: int
    source: str
    ocean: OceanSpec
    obstacles: Obstacles
    terrain: TerrainSpec | None
    vehicles: tuple[Vehicle, ...]
    rendezvous: RendezvousTerms
    planner: PlannerSpec
    origin: GeodeticOrigin | None = None
    description: str = ""
    montecarlo: MonteCarloSpec = field(default_factory=MonteCarloSpec)
    run: RunSpec = field(default_factory=RunSpec)
    local_planner: LocalPlannerSpec = field(default_factory=LocalPlannerSpec)
    target: TargetSpec | None = None     # a moving rendezvous target ([rendezvous.target])
    uncharted: tuple[int, ...] = ()    # indices of the obstacles with known = false
    comms: ChannelParams = field(default_factory=ChannelParams)   # [comms] (docs/comms.md)
