"""The simulated ocean process: owns the sim clock, plays the true world, feeds every vehicle.

Per tick it publishes the clock, each vehicle's navigation sample (``sim/<id>/nav``), now and
then an ADCP-like current profile ahead of each vehicle and the obstacles within its sensor
range, and the moving rendezvous target's state (``ocean/target``) when there is one; then it
waits for the commands (lockstep) or for wall time (warp) and calls the pure
:func:`sim_ocean.model.sea.advance`. The current forecast goes out on ``ocean/currents`` at the
start and on change, and answers queries there.

Lockstep: tick k+1 starts only when every live vehicle has sent its command for tick k and
every live participant (the coordinator) its ack; a participant that dies is no longer waited
for, one that joins is. Warp: ticks follow wall time times ``warp``; the latest command holds.

The simulator alone ends the mission: once every vehicle of the newest plan has reported its
arrival on its own state key (:mod:`sim_ocean.service.mission_end`), it announces
``mission-complete`` on ``fleet/sim/events`` and, unless told to run on (a soak), stops.
"""

from __future__ import annotations

import asyncio
import logging
import time
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from protocols import keys
from protocols.bus import Bus
from protocols.inbox import Inbox, Outbox
from protocols.messages import (Ack, Clock, Command, Envelope, FleetEvent, Message, Plan,
                                VehicleState, encode)
from protocols.units import NS
from sim_ocean.model.measurement import CurrentProfile as Measurement
from sim_ocean.model.sea import Hull, SeaState, advance
from sim_ocean.model.sensors import current_profile, visible_obstacles
from sim_ocean.service.mission_end import MissionTally, with_plan, with_state
from sim_ocean.wire import (forecast_message, nav_sample, obstacle_report, profile_message,
                            target_message)

log = logging.getLogger("sim")


class ForecastKind(StrEnum):
    """The current forecast the simulator gives the fleet: the true field, or its t = 0
    snapshot held constant."""

    TRUTH = "truth"
    INITIAL = "initial"


@dataclass(frozen=True)
class SimSettings:
    dt: float = 5.0
    lockstep: bool = True
    warp: float = 0.0
    time_limit: float = 86400.0
    forecast: ForecastKind = ForecastKind.TRUTH
    adcp_range: float = 300.0
    adcp_bins: int = 10
    adcp_period: float = 60.0
    sensor_range: float = 2000.0
    obstacle_period: float = 60.0
    obstacle_noise: float = 0.0
    participants: tuple[str, ...] = ("coordinator",)   # answer rounds while alive
    required: tuple[str, ...] = ("coordinator",)       # must be alive before tick 0
    wait_for: tuple[str, ...] = ()        # also alive before tick 0 (the recorder, a launcher)
    round_period: float = 10.0            # participants answer the ticks at multiples of this
    start_timeout: float | None = None    # wall s to wait for everyone before tick 0 (None:
                                          # as long as it takes; never start without them)
    answer_timeout: float = 120.0         # wall seconds to wait for a lockstep answer
    resend_after: float = 0.5             # wall seconds before the tick is published again
    stop_on_complete: bool = True         # stop once every vehicle of the newest plan arrived


def _percentiles(values: list[float]) -> dict:
    """p50/p90/p99/max of a tick's publish-to-last-answer time (ms), the lockstep round trip."""
    if not values:
        return {}
    a = np.asarray(values)
    return {"p50": float(np.percentile(a, 50)), "p90": float(np.percentile(a, 90)),
            "p99": float(np.percentile(a, 99)), "max": float(a.max()), "count": int(a.size)}


class OceanSimulator:
    """The shell around :class:`SeaState`; ``run()`` plays until stopped or the time limit."""

    def __init__(self, bus: Bus, sea: SeaState, hulls: dict[str, Hull], settings: SimSettings,
                 rng: np.random.Generator) -> None:
        self.bus = bus
        self.sea = sea
        self.hulls = hulls
        self.settings = settings
        self.rng = rng
        self.inbox = Inbox("sim", log)
        self.out = Outbox(bus, "sim")
        self.commands: dict[str, np.ndarray] = {}
        self.answered: set[str] = set()
        self.alive: set[str] = set()
        self.joined: set[str] = set()
        self.late_ticks = 0
        self.resent_ticks = 0
        self.answer_ms: list[float] = []
        self.stale_answers = 0
        self.unknown_vehicles = 0
        self.missing_at_start: list[str] = []
        self.tally = MissionTally()
        self.state_stamps: dict[str, int] = {}     # each vehicle's latest state report
        self.awaiting_state: dict[str, int] = {}   # a command in, its tick's state not yet
        self._peers: tuple[int, dict[str, int]] = (-1, {})   # (tick, the states named in it)
        self.completed_at: float | None = None   # sim s when the mission was complete
        self.wall_started = 0.0
        self.stopping = asyncio.Event()
        self._progress = asyncio.Event()
        forecast = sea.world.currents if settings.forecast == ForecastKind.TRUTH else \
            sea.world.currents.at_time_index(0)
        self._forecast = forecast_message(forecast, 0.0)
        self._forecast_bytes = encode(self._forecast, "sim", 0, 0)

    # ---- intake ------------------------------------------------------------------------------
    def _from_vehicle(self, key: str, payload: bytes, kind: type[Message]) -> Envelope | None:
        """A message on one of this mission's vehicles' own keys, or None (counted); the inbox
        holds it to the key's vehicle, as its sender and as its subject."""
        if keys.vehicle_of(key) not in self.hulls:
            self.unknown_vehicles += 1
            return None
        return self.inbox.accept(key, payload, kind)

    def _on_command(self, key: str, payload: bytes) -> None:
        env = self._from_vehicle(key, payload, Command)
        if env is None:
            return
        cmd = env.message
        if self.settings.lockstep and cmd.tick != self.sea.tick:
            self.stale_answers += 1
            return
        vid = cmd.vehicle
        self.commands[vid] = np.array(cmd.water_velocity, dtype=float)
        if cmd.state and self.state_stamps.get(vid) != env.stamp_ns:
            self.awaiting_state[vid] = env.stamp_ns   # answered once its state report is in
            return
        self.answered.add(vid)
        self._check_answers()

    def _on_ack(self, key: str, payload: bytes) -> None:
        env = self.inbox.accept(key, payload, Ack)   # a coordinator's, for itself
        if env is None:
            return
        if env.message.tick == self.sea.tick:
            self.answered.add(env.message.participant)
            self._check_answers()
        else:
            self.stale_answers += 1

    def _on_token(self, key: str, alive: bool) -> None:
        name = keys.alive_name(key)
        if name is None:
            return
        if alive:
            if name not in self.alive:
                self.joined.add(name)   # it missed this tick's samples: wait from the next
            self.alive.add(name)
        else:
            self.alive.discard(name)
            self.commands.pop(name, None)  # its computer is gone: the vehicle drifts
        self._check_answers()

    def _on_plan(self, key: str, payload: bytes) -> None:
        env = self.inbox.accept(key, payload, Plan)
        if env is not None:
            self.tally = with_plan(self.tally, env.message)

    def _on_state(self, key: str, payload: bytes) -> None:
        env = self._from_vehicle(key, payload, VehicleState)
        if env is not None:
            vid = env.message.vehicle
            self.tally = with_state(self.tally, env.message)
            self.state_stamps[vid] = env.stamp_ns
            if self.awaiting_state.get(vid) == env.stamp_ns:
                del self.awaiting_state[vid]
                self.answered.add(vid)
                self._check_answers()

    def _complete(self) -> bool:
        """Whether the mission is over: say so once, when every vehicle of the newest plan has
        arrived; True if the simulator is then to stop."""
        if self.completed_at is None and self.tally.complete:
            self.completed_at = self.sea.t
            log.info("mission complete at t = %.0f s: %s met", self.sea.t,
                     ", ".join(self.tally.fleet))
            self.out.send(keys.events("sim"),
                          FleetEvent("mission-complete", "sim", ",".join(self.tally.fleet),
                                     self.sea.t), int(round(self.sea.t * NS)))
        return self.completed_at is not None and self.settings.stop_on_complete

    def _round_tick(self) -> bool:
        """Participants other than vehicles (the coordinator) answer only round ticks."""
        period = int(round(self.settings.round_period * NS))
        return int(round(self.sea.t * NS)) % period == 0

    def _waiting_for(self) -> set[str]:
        expected = {v for v in self.hulls if v in self.alive}
        if self._round_tick():
            expected |= {p for p in self.settings.participants if p in self.alive}
        return expected - self.answered - self.joined

    def _check_answers(self) -> None:
        if not self._waiting_for():
            self._progress.set()

    # ---- output ------------------------------------------------------------------------------
    def _peer_reports(self, stamp: int) -> dict[str, int]:
        """The live vehicles' newest state reports held when the tick was first published (id
        to stamp, all before the tick), named in every navigation sample of the tick: an agent
        keeping apart answers the tick only with those in (companion flag ``peers``). A tick
        published again names the same ones, though the tick's own states may be in by then."""
        if self._peers[0] != self.sea.tick:
            held = {vid: s for vid, s in self.state_stamps.items()
                    if s < stamp and vid in self.alive} if self.settings.lockstep else {}
            self._peers = (self.sea.tick, held)
        return self._peers[1]

    def _publish_tick(self) -> None:
        sea, s = self.sea, self.settings
        stamp = int(round(sea.t * NS))
        self.out.send(keys.CLOCK, Clock(sea.tick, int(round(s.dt * NS)), s.lockstep, s.warp), stamp)
        currents = sea.world.currents
        every_adcp = max(1, int(round(s.adcp_period / s.dt)))
        every_obs = max(1, int(round(s.obstacle_period / s.dt)))
        if sea.target is not None:   # the ship reports its own navigation, every tick
            self.out.send(keys.TARGET, target_message(sea.target), stamp)
        peers = self._peer_reports(stamp)
        for vid, vessel in sea.vessels.items():
            hull = self.hulls[vid]
            obstacles = sea.world.obstacles
            # The navigation sample says whether detections (and the target's report) of this
            # tick went out before it, and which of the others' state reports the simulator
            # held: the agent answers the tick only with them in.
            sensed = bool(sea.tick % every_obs == 0 and len(obstacles) and hull is not None)
            if sensed:
                seen = visible_obstacles(obstacles, vessel.position, sea.t, s.sensor_range)
                self.out.send(keys.detections(vid), obstacle_report(obstacles, seen), stamp)
            self.out.send(keys.nav(vid), nav_sample(vid, sea.tick, vessel, currents, sea.t,
                                                    sensed, sea.target is not None,
                                                    {p: t for p, t in peers.items() if p != vid}),
                          stamp)
            if sea.tick % every_adcp == 0 and s.adcp_bins > 0:
                points, vel = current_profile(currents, vessel.position, vessel.heading, sea.t,
                                              s.adcp_range, s.adcp_bins)
                self.out.send(keys.adcp(vid),
                              profile_message(vid, Measurement(sea.t, points, vel)), stamp)
        if sea.tick % every_obs == 0 and len(sea.world.obstacles):
            self.out.send(keys.OBSTACLES, obstacle_report(sea.world.obstacles), stamp)

    def publish_forecast(self) -> None:
        """Publish the forecast (a new sequence number each time); queries get the latest."""
        self.out.seq += 1
        self._forecast_bytes = encode(self._forecast, "sim", self.out.seq,
                                      int(round(self.sea.t * NS)))
        self.bus.publish(keys.CURRENTS, self._forecast_bytes)

    # ---- the loop ----------------------------------------------------------------------------
    async def _wait_for_everyone(self) -> list[str]:
        """Wait until every vehicle and required participant is alive: a mission never starts
        without its vehicles. Returns who is still missing when ``start_timeout`` (if any)
        ran out, or when asked to stop; empty when everyone is there."""
        started = time.monotonic()
        timeout = self.settings.start_timeout
        everyone = set(self.hulls) | set(self.settings.required) | set(self.settings.wait_for)
        said = started
        while not everyone <= self.alive and not self.stopping.is_set():
            now = time.monotonic()
            if timeout is not None and now - started >= timeout:
                break
            if now - said >= 10.0:
                said = now
                log.info("waiting for %s before tick 0 (%.0f s so far)",
                         ", ".join(sorted(everyone - self.alive)), now - started)
            await asyncio.sleep(0.02)
        return sorted(everyone - self.alive)

    async def run(self, stop: asyncio.Event | None = None) -> dict:
        """Play until ``stop`` is set, the mission is complete or the time limit is reached."""
        if stop is not None:
            self.stopping = stop
        bus, s = self.bus, self.settings
        subs = [bus.subscribe("sim/*/command", self._on_command),
                bus.subscribe("sim/ack/*", self._on_ack),
                bus.subscribe("fleet/*/plan", self._on_plan),
                bus.subscribe("fleet/*/state", self._on_state),
                bus.watch_tokens(f"{keys.ALIVE}/**", self._on_token),
                bus.serve(keys.CURRENTS, lambda: self._forecast_bytes)]
        token = bus.declare_token(keys.alive("sim"))
        try:
            self.missing_at_start = await self._wait_for_everyone()
            if self.missing_at_start and not self.stopping.is_set():
                log.error("not starting the mission: %s not alive after %.0f s",
                          ", ".join(self.missing_at_start), s.start_timeout or 0.0)
                return self.stats()
            self.publish_forecast()
            self.wall_started = time.monotonic()
            while not self.stopping.is_set() and self.sea.t < s.time_limit:
                self.answered = set()
                self.awaiting_state = {}
                self.joined = set()
                self._progress.clear()
                began = time.perf_counter()
                self._publish_tick()
                await self._await_answers()
                if s.lockstep:
                    self.answer_ms.append(1000.0 * (time.perf_counter() - began))
                if self._complete():
                    break
                self.sea = advance(self.sea, self.hulls, self.commands, s.dt, s.obstacle_noise,
                                   self.rng)
            stamp = int(round(self.sea.t * NS))
            self.out.send(keys.CLOCK, Clock(self.sea.tick, int(round(s.dt * NS)), s.lockstep,
                                            s.warp, running=False), stamp)
            await asyncio.sleep(0.05)
        finally:
            token.close()
            for sub in subs:
                sub.close()
        return self.stats()

    async def _await_answers(self) -> None:
        s = self.settings
        if s.lockstep:
            self._check_answers()
            started = time.monotonic()
            while not self.stopping.is_set():
                try:
                    await asyncio.wait_for(self._progress.wait(), s.resend_after)
                except TimeoutError:        # not everyone has answered yet
                    if self.awaiting_state:
                        # A state report that a command said went before it is still not
                        # in after resend_after: lost on a link that kept the command. The
                        # command answers the tick alone (the tally takes the next state).
                        self.answered |= set(self.awaiting_state)
                        self.awaiting_state = {}
                        self._check_answers()
                        continue
                    if time.monotonic() - started >= s.answer_timeout:
                        self.late_ticks += 1
                        log.warning("tick %d: no answer from %s within %.0f s; going on",
                                    self.sea.tick, ", ".join(sorted(self._waiting_for())),
                                    s.answer_timeout)
                        return
                    # An answer may have been lost (a link that dropped, a peer that joined
                    # late): publish the tick again; whoever already answered answers again.
                    self.resent_ticks += 1
                    self._publish_tick()
                else:
                    return
        else:
            due = self.wall_started + (self.sea.tick + 1) * s.dt / s.warp
            await asyncio.sleep(max(0.0, due - time.monotonic()))

    def stats(self) -> dict:
        return {"sim_seconds": self.sea.t, "ticks": self.sea.tick,
                "wall_seconds": time.monotonic() - self.wall_started if self.wall_started else 0.0,
                "late_ticks": self.late_ticks, "resent_ticks": self.resent_ticks,
                "stale_answers": self.stale_answers,
                "answer_ms": _percentiles(self.answer_ms),
                "unknown_vehicles": self.unknown_vehicles, "inbox": self.inbox.stats(),
                "missing_at_start": self.missing_at_start,
                "mission_complete_s": self.completed_at,
                "sent": self.out.sent,
                "vehicles": {vid: {"position": v.position.tolist(), "energy": v.energy}
                             for vid, v in self.sea.vessels.items()}}
