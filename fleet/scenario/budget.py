"""What a scenario would cost, estimated before anything is allocated, and refused when it is
more than the machine has (exit 2 with the estimate and the limit; scenarios/README.md).

Two things are estimated from the scenario's keys alone, before any array exists:

- **the current field** (``[ocean]``): the sampled grid of ``grid`` points per layer, one
  snapshot every ``time_step`` over the ``horizon`` (one when static), its interpolation
  coefficients and the drawn vortices; its time from the vortex-point evaluations;
- **one plan** (``[planner]``, and the re-planning budget of ``[run]``): the swarm's particles
  and, for a fleet planned together, every path's samples; its time from the path samples the
  optimiser evaluates (population x (iterations + 1) x samples x vehicles), the tree of the
  sampling planners or the search grid of the graph planners.

The memory limit is half of this machine's physical memory (``os.sysconf``; a container's
cgroup limit when that is less), shared by every
process of a ``fleet run`` that holds the field; the time budget is an hour of estimated work
for each (``FLEET_TIME_BUDGET`` seconds to change it). The rates below were measured on a
2-core machine; they are upper figures of a busy one, so a refused scenario is refused by a
wide margin, not a close call.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, replace
from pathlib import Path

from coordinator.planning.planners import (GRAPH, LEVEL_SET, POLISHED, POPULATION, SAMPLING,
                                           Algorithm)
from coordinator.planning.rendezvous import RendezvousScheme
from fleet.errors import FleetInputError
from fleet.scenario.specs import Scenario

GIB = float(1 << 30)
MEMORY_SHARE = 0.5                 # of the machine's physical memory, for the whole command
TIME_BUDGET_S = 3600.0             # estimated seconds of work for the field, and for one plan
TIME_BUDGET_ENV = "FLEET_TIME_BUDGET"

# Memory, bytes
FIELD_DOUBLES_2D = 19      # per grid point and snapshot: u, v, w and the cell coefficients
FIELD_DOUBLES_3D = 27      # (measured with tracemalloc: 18.8-19.0 and 26.5)
VORTEX_BYTES = 48          # per vortex, layer and snapshot
TERRAIN_BYTES = 96         # per horizontal grid point (fBm: complex spectra)
PARTICLE_BYTES_PER_COORD = 64   # per control-point coordinate of a particle (measured 45-61)
PARTICLE_BYTES = 256
JOINT_SAMPLE_BYTES = 24    # per path sample of a fleet planned together (measured 16-24)
TREE_NODE_BYTES = 200      # per RRT iteration (measured ~100)
GRAPH_NODE_BYTES = 64      # per search-grid node (measured ~40)

# Time, seconds
VORTEX_POINT_S = 25e-9     # one vortex at one grid point (measured 12-25 ns)
VORTEX_STEP_S = 30e-6      # one vortex per layer and snapshot (the Python loop)
GRID_POINT_S = 300e-9      # per grid point and snapshot: coefficients, peak speed
PATH_SAMPLE_S = 25e-9      # one path sample, one vehicle planned alone (measured 4-25 ns)
JOINT_SAMPLE_S = 300e-9    # one path sample of a fleet planned together (measured 70-420 ns)
RRT_ITERATION_S = 20e-6    # RRT grows by one node (measured 15 us)
RRTSTAR_PAIR_S = 25e-9     # RRT* rewiring: per pair of nodes (quadratic: 7 s at 20,000)
GRAPH_EDGE_S = 2e-6        # one edge relaxed by the graph search (measured 1.3-1.9 us)
LEVEL_SET_NODE_STEP_S = 50e-9   # one node, one step of the level-set front (measured 30-43 ns)
LEVEL_SET_NODE_BYTES = 112      # per node of the finer solve: 14 arrays of doubles and flags
POLISH_PATH_S = 0.1        # qpso-polish beyond its swarms: front, polishes (measured 0.03-0.7 s)


@dataclass(frozen=True)
class Cost:
    """An estimate: bytes held at the peak, seconds of work, and what it is made of."""

    what: str          # "the current field", "one plan"
    bytes: float
    seconds: float
    made_of: str       # the keys it grows with, as a reader would check them


def memory_limit() -> float:
    """Bytes a command may plan to hold: :data:`MEMORY_SHARE` of the physical memory."""
    return MEMORY_SHARE * physical_memory()


CGROUP_LIMITS = ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes")


def physical_memory() -> float:
    """This machine's physical memory, bytes (8 GiB when the system does not say), or the
    container's memory limit (its cgroup's) when that is less."""
    try:
        memory = float(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        memory = 8 * GIB
    return min([memory] + [v for v in map(_cgroup_limit, CGROUP_LIMITS) if v is not None])


def _cgroup_limit(path: str) -> float | None:
    try:
        text = Path(path).read_text().strip()
    except OSError:
        return None
    return float(text) if text.isdigit() and int(text) > 0 else None


def time_budget() -> float:
    """Seconds of estimated work allowed for the field and for one plan."""
    text = os.environ.get(TIME_BUDGET_ENV, "")
    if not text:
        return TIME_BUDGET_S
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (value > 0 and math.isfinite(value)):
        raise FleetInputError(f"{TIME_BUDGET_ENV}={text!r}: expected seconds > 0")
    return value


def field_cost(scenario: Scenario) -> Cost | None:
    """The current field's estimate (None for a NetCDF file: its size is the file's)."""
    o = scenario.ocean
    if o.file is not None or o.grid is None:
        return None
    nx, ny = float(o.grid[0]), float(o.grid[1])
    points = nx * ny
    if o.uniform is not None:
        layers, snapshots, vortices = (2.0 if scenario.dims == 3 else 1.0), 1.0, 0.0
    else:
        v = o.vortices
        assert v is not None
        layers = float(v.grid[2]) if v.dims == 3 else 1.0
        static = v.drift.is_static or v.horizon <= 0.0
        steps = v.horizon / v.time_step        # as VortexOcean.times(), without its array
        snapshots = 1.0 if static else (math.ceil(steps) if steps < 1e15 else steps) + 1.0
        vortices = float(v.vortices)
    samples = snapshots * layers * points
    doubles = FIELD_DOUBLES_3D if layers > 1 else FIELD_DOUBLES_2D
    size = 8.0 * doubles * samples + VORTEX_BYTES * vortices * layers * snapshots
    if scenario.terrain is not None:
        size += TERRAIN_BYTES * points
    seconds = (samples * GRID_POINT_S
               + snapshots * layers * vortices * (VORTEX_STEP_S + points * VORTEX_POINT_S))
    grid = " x ".join(f"{n:,}" for n in o.grid)
    made_of = (f"ocean.grid = {grid}, {_count(snapshots, 'snapshot')} (ocean.horizon / "
               f"time_step), {_count(vortices, 'vortex', 'vortices')}")
    return Cost("the current field", size, seconds, made_of)


def plan_cost(scenario: Scenario, joint: bool | None = None) -> Cost:
    """One plan's estimate with the scenario's planner (the larger of the first plan's and
    the re-planning budget's). ``joint``: the vehicles planned together (None: as ``fleet
    plan`` does; the coordinator of ``fleet run`` always does)."""
    spec = scenario.planner
    n = float(len(scenario.vehicles))
    if joint is None:
        joint = n > 1 or scenario.rendezvous.scheme != RendezvousScheme.FIXED
    algorithm = spec.algorithm
    if algorithm in POLISHED:   # its swarms share the budget; the polish is a small addition
        swarms = plan_cost(replace(scenario, planner=replace(spec, algorithm=Algorithm.QPSO)),
                           joint=False)
        return Cost("one plan", swarms.bytes, swarms.seconds + n * POLISH_PATH_S,
                    swarms.made_of)
    if algorithm in POPULATION:
        run = scenario.run
        population = float(max(spec.budget.population, run.replan_population or 0))
        iterations = float(max(spec.budget.iterations, run.replan_iterations or 0))
        samples = float(spec.path.samples)
        coords = spec.path.control_points * scenario.dims
        particle = PARTICLE_BYTES + PARTICLE_BYTES_PER_COORD * coords
        size = population * n * (particle + (JOINT_SAMPLE_BYTES * samples if joint else 0.0))
        rate = JOINT_SAMPLE_S if joint else PATH_SAMPLE_S
        seconds = population * (iterations + 1.0) * samples * n * rate
        made_of = (f"planner.population = {population:,.0f} x (iterations = {iterations:,.0f} "
                   f"+ 1) x samples = {samples:,.0f} x {_count(n, 'vehicle')}")
        return Cost("one plan", size, seconds, made_of)
    if algorithm in SAMPLING:
        it = float(spec.budget.rrt_iterations)
        seconds = n * (it * RRT_ITERATION_S
                       + (it * it * RRTSTAR_PAIR_S if algorithm == Algorithm.RRTSTAR else 0.0))
        return Cost("one plan", TREE_NODE_BYTES * it, seconds,
                    f"planner.rrt_iterations = {it:,.0f} x {_count(n, 'vehicle')}")
    if algorithm in LEVEL_SET:
        return _level_set_cost(scenario, n)
    assert algorithm in GRAPH
    grid = scenario.ocean.grid
    if grid is None:
        return Cost("one plan", 0.0, 0.0, "")
    refinement = 4.0 if algorithm == Algorithm.GRID32 else 1.0
    headings = 32.0 if algorithm == Algorithm.GRID32 else 8.0
    nodes = (grid[0] * refinement) * (grid[1] * refinement)
    return Cost("one plan", GRAPH_NODE_BYTES * nodes, n * nodes * headings * GRAPH_EDGE_S,
                f"a search grid of {nodes:,.0f} nodes (ocean.grid x {refinement:.0f} per axis) "
                f"x {headings:.0f} headings x {_count(n, 'vehicle')}")


def _level_set_cost(scenario: Scenario, n: float) -> Cost:
    """The reference: two level-set solves, the second on ~4x the first's nodes (at most
    ReferenceSettings.max_nodes), ~4 (nx + ny) steps each; the polish is small beside them."""
    from coordinator.planning.reference import ReferenceSettings
    grid = scenario.ocean.grid or (129, 129)
    first = min(float(ReferenceSettings().max_nodes), max(float(grid[0] * grid[1]), 129.0 ** 2))
    fine = 4.0 * first
    steps = 8.0 * 2.0 * math.sqrt(fine)
    seconds = n * 1.125 * fine * steps * LEVEL_SET_NODE_STEP_S
    return Cost("one plan", LEVEL_SET_NODE_BYTES * fine, seconds,
                f"two level-set solves of {first:,.0f} and {fine:,.0f} nodes x "
                f"{_count(n, 'vehicle')}")


def check_scenario(scenario: Scenario, plan: bool = True, joint: bool | None = None,
                   holders: int = 1) -> None:
    """Refuse a scenario whose field (held by ``holders`` processes) or whose plan would need
    more memory than :func:`memory_limit` or more time than :func:`time_budget`.

    Raises
    ------
    FleetInputError
        Naming the estimate, what it is made of and the limit.
    """
    costs = [field_cost(scenario)] + ([plan_cost(scenario, joint)] if plan else [])
    limit, budget = memory_limit(), time_budget()
    field = costs[0].bytes if costs[0] is not None else 0.0
    for cost in costs:
        if cost is None:
            continue
        held = cost.bytes * (holders if cost is costs[0] else 1)
        if cost is not costs[0]:
            held += field
        if held > limit:
            shared = (f"{_bytes(cost.bytes)} in each of the {holders} processes that hold it; "
                      if holders > 1 and cost is costs[0] else "")
            raise FleetInputError(
                f"{scenario.source}: {cost.what} would need about {_bytes(held)} of memory "
                f"({shared}{cost.made_of}); the limit is {_bytes(limit)} (half of this "
                f"machine's {_bytes(physical_memory())})")
        if cost.seconds > budget:
            raise FleetInputError(
                f"{scenario.source}: {cost.what} would take about {_duration(cost.seconds)} "
                f"({cost.made_of}); the budget is {_duration(budget)} ({TIME_BUDGET_ENV})")


def _count(n: float, one: str, many: str | None = None) -> str:
    return f"{n:,.0f} {one if n == 1 else (many or one + 's')}"


def _bytes(n: float) -> str:
    for unit, scale in (("TiB", GIB * 1024), ("GiB", GIB), ("MiB", float(1 << 20))):
        if n >= scale:
            return f"{n / scale:,.1f} {unit}"
    return f"{n / 1024:,.0f} KiB"


def _duration(s: float) -> str:
    if s >= 86400 * 365:
        return f"{s / (86400 * 365):,.0f} years"
    if s >= 2 * 86400:
        return f"{s / 86400:,.0f} days"
    if s >= 3600:
        return f"{s / 3600:,.1f} h"
    if s >= 60:
        return f"{s / 60:,.0f} min"
    return f"{s:,.0f} s"
