"""Compile the numba kernels of a fleet run once, into numba's on-disk cache.

Every kernel of the planner (``coordinator.planning``) and of the world model
(``sim_ocean.model``) is declared ``cache=True``: the first process that calls one with a given
signature compiles it (for the planner, tens of seconds on a busy 2-core machine) and writes it
to ``__pycache__`` beside its source (or under ``NUMBA_CACHE_DIR``); every later process loads
it in a fraction of a second, for as long as the source file is unchanged. Without this step
the five processes of ``fleet run`` compile the same kernels at the same time, and the
simulator waits at t = 0 for the coordinator's first plan meanwhile.

``python -m fleet.warmup [SCENARIO]`` (``make install`` runs it for the demo's scenario)
compiles them by running the code the components run, in one process, with a small planner
budget: the offline plan of ``fleet plan``, a small plan by the time-optimal reference
(``algorithm = "reference"``: the level-set and polish kernels), then the simulator, the
coordinator and the agents on an in-memory bus (the same services and wire decoding as the
processes, so the same signatures) until a periodic re-plan and an agent's local re-plan have
run. ``fleet run`` calls :func:`cold_kernels` before it launches and runs this step first when
the cache is cold (a fresh clone, or a kernel's source changed since); ``python -m
fleet.warmup`` also when only the reference's kernels (:data:`REFERENCE_KERNELS`) are.
"""

from __future__ import annotations

import argparse
import asyncio
import importlib
import sys
import time
from dataclasses import replace
from pathlib import Path

from fleet.scenario.specs import Scenario

#: Kernels that every fleet run calls, whatever its scenario and planner (the cost that scores
#: every plan, the simulator's field sampling): when one of them has no cache entry for its
#: current source, the cache is cold.
CORE_KERNELS = (("coordinator.planning.cost", "_evaluate"),
                ("coordinator.planning.cost", "_evaluate_chunk"),
                ("sim_ocean.model.grid", "_sample_many"))
#: Kernels of the time-optimal reference planner (``algorithm = "reference"``): the level-set
#: front, the path walked back on it, the polish. ``python -m fleet.warmup`` compiles them too.
REFERENCE_KERNELS = (("coordinator.planning.levelset", "_march"),
                     ("coordinator.planning.levelset", "_backtrack"),
                     ("coordinator.planning.polish", "_objective"))
KERNEL_PACKAGES = ("coordinator.planning", "sim_ocean.model")
#: A small 2D crossing round a keep-out disc in eddies, planned by the reference: every kernel
#: of a ``reference`` plan, with the signatures ``fleet plan`` calls them with (a few seconds
#: of solving once compiled).
REFERENCE_WARM_UP = {
    "name": "warm-up-reference", "seed": 1, "dims": 2,
    "ocean": {"size": [3000.0, 3000.0], "grid": [31, 31], "vortices": 3},
    "obstacles": [{"position": [1500.0, 1600.0], "sigma": 150.0}],
    "vehicles": [{"id": "auv1", "kind": "auv", "start": [200.0, 1500.0], "speed": 2.0}],
    "rendezvous": {"scheme": "fixed", "point": [2800.0, 1500.0]},
    "planner": {"algorithm": "reference"},
}
WARM_ITERATIONS = 2        # the warm-up's plans are for the types, not the quality
WARM_WALL_LIMIT = 300.0    # wall seconds of the in-memory run at most (compiling included)


def _cached(kernel) -> bool:
    """Whether numba's cache holds an entry of ``kernel`` for its current source."""
    try:
        return bool(kernel._cache._cache_file._load_index())
    except Exception:    # numba's internals moved: call it cold, warm it again
        return False


def cold_kernels(kernels: tuple[tuple[str, str], ...] = CORE_KERNELS) -> list[str]:
    """The ``kernels`` (default :data:`CORE_KERNELS`) with no entry in numba's cache for their
    current source (none: the cache is warm). Imports the modules but compiles nothing (a
    fraction of a second)."""
    cold = []
    for module, name in kernels:
        if not _cached(getattr(importlib.import_module(module), name)):
            cold.append(f"{module}.{name}")
    return cold


def kernel_stats() -> tuple[int, int]:
    """(signatures compiled, signatures loaded from the cache) by this process's kernels."""
    from numba.core.dispatcher import Dispatcher
    compiled = loaded = 0
    for name, module in list(sys.modules.items()):
        if module is None or not name.startswith(KERNEL_PACKAGES):
            continue
        for value in vars(module).values():
            if isinstance(value, Dispatcher) and value.__module__ == name:
                compiled += sum(value.stats.cache_misses.values())
                loaded += sum(value.stats.cache_hits.values())
    return compiled, loaded


def warm_scenario(scenario: Scenario, population: int | None = None) -> Scenario:
    """The scenario with the smallest budget that still runs every code path: two iterations,
    at most one vehicle of each kind and motion model (at least two), a first plan of
    ``population`` particles (default: one more than a cost chunk, so the cost runs its
    parallel path) and re-plans of four (its one-chunk path, on the calling thread)."""
    from coordinator.planning.cost import CHUNK
    population = population or CHUNK + 1
    seen: set[tuple[str, str]] = set()
    vehicles = []
    for v in scenario.vehicles:
        kind = (str(v.kind), str(v.motion))
        if kind not in seen or len(vehicles) < 2:
            seen.add(kind)
            vehicles.append(v)
    budget = replace(scenario.planner.budget, population=population,
                     iterations=WARM_ITERATIONS)
    run = scenario.run
    horizon = max(run.replan_period, run.agent_replan_period) + 3 * run.state_period
    run = replace(run, replan_population=4, replan_iterations=WARM_ITERATIONS,
                  time_limit=min(run.time_limit or horizon, horizon), mavlink_period=0.0)
    return replace(scenario, vehicles=tuple(vehicles),
                   planner=replace(scenario.planner, budget=budget), run=run)


async def _memory_run(scenario: Scenario, wall_limit: float = WARM_WALL_LIMIT) -> None:
    """The simulator, the coordinator and every agent on one in-memory bus until the sim time
    limit, the end of the mission or ``wall_limit`` seconds (the processes of ``fleet run``, in
    one loop). A scenario the components refuse is left to ``fleet run`` to report."""
    from fleet.components import agent_service, coordinator_service, sim_service
    from fleet.errors import FleetInputError
    from protocols.bus import MemoryNetwork
    net = MemoryNetwork()
    try:
        sim = sim_service(scenario, net.bus("sim"))
        services = [coordinator_service(scenario, net.bus("coordinator"))]
        services += [agent_service(scenario, net.bus(v.id), v.id) for v in scenario.vehicles]
    except FleetInputError:
        return
    sim.settings = replace(sim.settings, start_timeout=30.0)
    stop = asyncio.Event()
    tasks = [asyncio.ensure_future(s.run(stop)) for s in services]
    try:
        await asyncio.wait_for(sim.run(stop), wall_limit)
    except TimeoutError:
        pass
    finally:
        stop.set()
        await asyncio.gather(*tasks, return_exceptions=True)


def warm(scenario: Scenario) -> tuple[int, int]:
    """Compile what a run of ``scenario`` compiles; (signatures compiled, loaded)."""
    import logging

    from fleet.errors import ScenarioError
    from fleet.offline import plan_scenario
    from fleet.scenario.reader import parse_scenario
    small = warm_scenario(scenario)
    logging.disable(logging.WARNING)        # the services' own reports of a toy mission
    try:
        try:
            plan_scenario(small)                        # fleet plan: the parallel cost
            plan_scenario(warm_scenario(scenario, 4))   # and the one-chunk cost
        except ScenarioError:                           # no plan: fleet plan reports why
            pass
        plan_scenario(parse_scenario(REFERENCE_WARM_UP, "fleet.warmup"))  # algorithm reference
        asyncio.run(_memory_run(small))                 # fleet run's components
    finally:
        logging.disable(logging.NOTSET)
    return kernel_stats()


def main(argv: list[str] | None = None) -> int:
    from fleet.errors import FleetInputError
    from fleet.launcher import DEFAULT_SCENARIO
    from fleet.scenario.reader import load_scenario
    parser = argparse.ArgumentParser(
        prog="python -m fleet.warmup",
        description="Compile the planner's and the simulator's numba kernels for SCENARIO into "
        "numba's on-disk cache, so that fleet run and fleet plan start planning at once.")
    parser.add_argument("scenario", nargs="?", help="scenario TOML file (default: the demo's)")
    parser.add_argument("--prefix", default="", help="text put before every line printed")
    args = parser.parse_args(argv)
    try:
        scenario = load_scenario(Path(args.scenario) if args.scenario else DEFAULT_SCENARIO)
    except FleetInputError as exc:
        print(f"python -m fleet.warmup: {exc}", file=sys.stderr)
        return 2
    if not cold_kernels() and not cold_kernels(REFERENCE_KERNELS):
        print(f"{args.prefix}compiled kernels: already in numba's cache", flush=True)
        return 0
    print(f"{args.prefix}compiling the planner's and the simulator's kernels (first run only, "
          "one to three minutes) ...", flush=True)
    started = time.monotonic()
    try:
        compiled, loaded = warm(scenario)
    except KeyboardInterrupt:
        print(f"{args.prefix}compiling interrupted", file=sys.stderr)
        return 130
    except Exception as exc:   # a warm-up that fails costs only time: the run compiles then
        print(f"{args.prefix}compiling stopped: {type(exc).__name__}: "
              f"{' '.join(str(exc).split())}", file=sys.stderr)
        return 1
    print(f"{args.prefix}compiled {compiled} kernel signatures in "
          f"{time.monotonic() - started:.0f} s ({loaded} were cached already)", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
