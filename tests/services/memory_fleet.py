"""Test harness: the whole fleet (sim, coordinator, agents) on one in-memory bus, one loop."""

from __future__ import annotations

import asyncio
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

from agents.agent import VehicleAgent
from coordinator.service.coordinator import Coordinator
from fleet.components import agent_service, coordinator_service, sim_service
from fleet.scenario.reader import load_scenario
from fleet.scenario.specs import Scenario
from protocols.bus import MemoryNetwork
from sim_ocean.service.simulator import OceanSimulator

MINI = Path(__file__).parents[1] / "data" / "mini-fleet.toml"


@dataclass
class MemoryFleet:
    scenario: Scenario
    network: MemoryNetwork
    sim: OceanSimulator
    coordinator: Coordinator
    agents: dict[str, VehicleAgent]
    sim_stats: dict = field(default_factory=dict)

    def arrived(self) -> dict[str, float]:
        return {vid: a.arrived_ns / 1e9 for vid, a in self.agents.items() if a.arrived_ns >= 0}


async def run_memory_fleet(scenario: Scenario | None = None,
                           during: Callable[[MemoryFleet], Awaitable[None]] | None = None,
                           vehicles: list[str] | None = None,
                           start_timeout: float = 5.0,
                           planner_delay: float = 0.0,
                           peer_wait: float | None = None) -> MemoryFleet:
    """Run until every live agent has arrived (or the scenario's time limit); ``during`` runs
    beside the mission (to inject faults or messages)."""
    scenario = scenario or load_scenario(MINI)
    net = MemoryNetwork()
    sim = sim_service(scenario, net.bus("sim"))
    sim.settings = replace(sim.settings, start_timeout=start_timeout)
    coordinator = coordinator_service(scenario, net.bus("coordinator"))
    ids = vehicles or [v.id for v in scenario.vehicles]
    agents = {vid: agent_service(scenario, net.bus(vid), vid) for vid in ids}
    if planner_delay:   # the test hook of FLEET_PLANNER_DELAY: every plan takes this much longer
        coordinator.settings = replace(coordinator.settings, planner_delay=planner_delay)
        for agent in agents.values():
            if agent.local is not None:
                agent.local.config = replace(agent.local.config, delay=planner_delay)
    if peer_wait is not None:   # how long a tick waits for a neighbour's report at first
        for agent in agents.values():
            agent.settings = replace(agent.settings, peer_wait=peer_wait)
    fleet = MemoryFleet(scenario, net, sim, coordinator, agents)
    stop = asyncio.Event()
    tasks = [asyncio.ensure_future(a.run(stop)) for a in agents.values()]
    tasks.append(asyncio.ensure_future(coordinator.run(stop)))
    sim_task = asyncio.ensure_future(sim.run(stop))

    async def watch() -> None:
        while not stop.is_set():
            await asyncio.sleep(0.01)
            live = [a for a in agents.values() if not a.bus.closed]
            if live and all(a.arrived_ns >= 0 for a in live):
                stop.set()
    watcher = asyncio.ensure_future(watch())
    side = asyncio.ensure_future(during(fleet)) if during is not None else None
    fleet.sim_stats = await sim_task
    stop.set()
    await asyncio.gather(*tasks, watcher)
    if side is not None:
        await side
    return fleet
