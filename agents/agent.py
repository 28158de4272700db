"""A vehicle's agent process: follows its plan, reports its state, obeys the lost-link policy.

The shell around :mod:`agents.guidance` and :mod:`agents.plan_book`. Inputs: the vehicle's own
navigation samples (``sim/<id>/nav``; on a real vehicle, its navigation filter), its plans
(``fleet/<id>/plan``, from a coordinator only) and the coordinators' liveliness. Outputs: a
command per navigation sample (``sim/<id>/command``, answering the lockstep tick), its fleet
state at a fixed rate (``fleet/<id>/state``), events (arrival), and MAVLink telemetry through
an optional sink. Every handler runs on the event loop and only does arithmetic; nothing here
blocks.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from agents.guidance import GuidanceSettings, Steer, Track, keep_station, steer
from agents.lost_link import LostLinkPolicy
from agents.plan_book import PlanBook, due, offer
from protocols import keys
from protocols.bus import Bus
from protocols.inbox import Inbox, Outbox
from agents.local_planner import LocalPlanner
from protocols.messages import (Command, CurrentForecast, CurrentProfile, FleetEvent, NavSample,
                                MessageRejected, ObstacleReport, Plan, VehicleState, decode)
from protocols.units import NS

POLICIES = tuple(LostLinkPolicy)


@dataclass(frozen=True)
class AgentSettings:
    vehicle: str
    kind: str
    full_speed: float
    guidance: GuidanceSettings = field(default_factory=GuidanceSettings)
    state_period: float = 10.0          # s of sim time between fleet state reports
    lost_link: str = "continue"         # what to do when no coordinator is alive
    lost_link_after: float = 120.0      # s of sim time without a coordinator before acting
    surface_speed: float = 0.5          # m/s climb rate of an AUV surfacing
    recovery_at: float | None = None    # s: on its own survey until then, then asks for recovery

    def __post_init__(self) -> None:
        if self.lost_link not in POLICIES:
            raise ValueError(f"lost-link policy {self.lost_link!r}: expected {', '.join(POLICIES)}")


def track_of(plan: Plan) -> Track:
    """The plan as a track whose clock ends at the fleet's rendezvous time.

    A vehicle that the plan brings in early (its own arrival before the meeting time, the
    plan's waiting S) stretches its schedule to arrive with the last, and starts from the
    water speed that stretch needs; the guidance's schedule keeping does the rest. Waiting on
    the way costs less than waiting at the point: energy goes as V^3 (5-9).
    """
    times = plan.times_ns / NS
    t0, own, meet = float(times[0]), float(times[-1]), plan.rendezvous_time_ns / NS
    speed = plan.speed_mps
    if own > t0 and meet > own:
        ratio = (own - t0) / (meet - t0)
        times = t0 + (times - t0) / ratio
        speed = plan.speed_mps * ratio
    return Track(plan.path, times, speed, plan.rendezvous_point, meet)


class VehicleAgent:
    """One vehicle's agent on a bus; ``run(stop)`` serves until ``stop`` is set."""

    def __init__(self, bus: Bus, settings: AgentSettings,
                 telemetry: Callable[["VehicleAgent", NavSample, int], None] | None = None,
                 local: LocalPlanner | None = None) -> None:
        self.bus = bus
        self.settings = settings
        self.vid = settings.vehicle
        self.log = logging.getLogger(f"agent.{self.vid}")
        self.inbox = Inbox(self.vid, self.log)
        self.out = Outbox(bus, self.vid)
        self.book = PlanBook(self.vid)
        self.track: Track | None = None
        self.hint = 0
        self.mode = "waiting-plan" if settings.recovery_at is None else "surveying"
        self.arrived_ns = -1
        self.last_steer: Steer | None = None
        self.coordinators: set[str] = set()
        self.coordinator_lost_at: float | None = 0.0
        self.last_state_t = -np.inf
        self.last_nav: NavSample | None = None
        self.hold_point: np.ndarray | None = None
        self._t = 0.0
        self._stamp = 0
        self.plans_applied = 0
        self.plans_refused = 0
        self.lost_link_events = 0
        self.telemetry = telemetry
        self.local = local
        self._planning = False

    # ---- intake ------------------------------------------------------------------------------
    def _on_plan(self, key: str, payload: bytes) -> None:
        env = self.inbox.accept(key, payload, Plan)
        if env is None:
            return
        if not env.sender.startswith("coordinator"):
            self.inbox.reject("unauthorised", key, f"plan from {env.sender!r}, not a coordinator")
            return
        self.book, why = offer(self.book, env.message)
        if why is not None:
            self.plans_refused += 1
            self.inbox.reject("plan-refused", key, why)

    def _on_token(self, key: str, alive: bool) -> None:
        name = keys.alive_name(key)
        if name is None or not name.startswith("coordinator"):
            return
        if alive:
            self.coordinators.add(name)
        else:
            self.coordinators.discard(name)
        if self.coordinators:
            self.coordinator_lost_at = None
        elif self.coordinator_lost_at is None:
            self.coordinator_lost_at = self._t

    def _on_nav(self, key: str, payload: bytes) -> None:
        env = self.inbox.accept(key, payload, NavSample, sender="sim")
        if env is None:
            return
        nav = env.message
        if nav.vehicle != self.vid:
            self.inbox.reject("wrong-vehicle", key, f"navigation of {nav.vehicle}")
            return
        if self.last_nav is not None and env.stamp_ns < self._stamp:
            self.inbox.reject("clock-backwards", key,
                              f"t = {env.stamp_ns / NS:.3f} s after {self._stamp / NS:.3f} s")
            return
        self.last_nav = nav
        self._stamp = env.stamp_ns
        self._t = env.stamp_ns / NS
        if (self.local is not None and self.track is not None and self.mode == "following"
                and not self._planning and self.book.pending is None and self.local.due(self._t)):
            self._planning = True
            asyncio.ensure_future(self._replan_then_answer(nav, env.stamp_ns))
            return
        self._answer(nav, env.stamp_ns)

    async def _replan_then_answer(self, nav: NavSample, stamp_ns: int) -> None:
        """A local cycle off the loop; in lockstep the simulator waits for this answer."""
        t = stamp_ns / NS
        try:
            problem = self.local.problem(self.track, nav.position, t)
            result = await asyncio.get_running_loop().run_in_executor(None, self.local.plan,
                                                                      problem)
            track = self.local.adopt(result, problem, self.track, self.hint)
            if track is not None and self.book.pending is None:
                self.track, self.hint = track, 0
        except Exception as exc:  # a planner failure must not stop the vehicle
            self.log.exception("local re-planning failed: %s", exc)
        finally:
            self._planning = False
        self._answer(nav, stamp_ns)

    def _answer(self, nav: NavSample, stamp_ns: int) -> None:
        was = self.mode
        command = self.decide(nav, self._t)
        self.out.send(keys.command(self.vid), Command(self.vid, nav.tick, command), stamp_ns)
        period_ns = int(round(self.settings.state_period * NS))
        if (stamp_ns % period_ns == 0 or self.mode != was
                or self._t - self.last_state_t >= self.settings.state_period - 1e-9):
            self.last_state_t = self._t
            self.publish_state(nav, stamp_ns)
        if self.telemetry is not None:
            self.telemetry(self, nav, stamp_ns)

    def _on_forecast(self, key: str, payload: bytes) -> None:
        env = self.inbox.accept(key, payload, CurrentForecast, sender="sim")
        if env is not None:
            self.local.take_forecast(env.message)

    def _on_adcp(self, key: str, payload: bytes) -> None:
        env = self.inbox.accept(key, payload, CurrentProfile, sender="sim")
        if env is not None and env.message.vehicle == self.vid:
            self.local.take_profile(env.message, env.stamp_ns / NS)

    def _on_detections(self, key: str, payload: bytes) -> None:
        env = self.inbox.accept(key, payload, ObstacleReport, sender="sim")
        if env is not None:
            self.local.take_detections(env.message, env.stamp_ns / NS)

    # ---- decisions ---------------------------------------------------------------------------
    def _lost_link(self, t: float) -> bool:
        return (self.coordinator_lost_at is not None and self.track is not None
                and t - self.coordinator_lost_at >= self.settings.lost_link_after)

    def decide(self, nav: NavSample, t: float) -> np.ndarray:
        """The water velocity to command at time t (s) from navigation sample ``nav``."""
        s = self.settings
        self.book, applied = due(self.book, int(round(t * NS)))
        if applied:
            self.track = track_of(self.book.current)
            self.hint = 0
            self.plans_applied += 1
            if self.local is not None:
                self.local.reset()
                self.local.last_t = t
            if self.mode != "arrived":
                self.mode = "following"
        position = np.asarray(nav.position, float)
        current = np.asarray(nav.current, float)
        if self.mode in ("surveying", "surfacing"):
            return self._survey(position, current, t)
        if self.track is None:
            self.mode = "waiting-plan"
            return self._hold(position, current)
        if self.mode == "arrived":
            return keep_station(self.track.rendezvous_point, position, current, s.full_speed,
                                s.guidance.station_gain)
        if self._lost_link(t) and s.lost_link != "continue":
            if self.mode != "lost-link":
                self.lost_link_events += 1
                self.log.warning("no coordinator for %.0f s: %s", t - self.coordinator_lost_at,
                                 s.lost_link)
                self.hold_point = position.copy()
            self.mode = "lost-link"
            cmd = self._hold(position, current)
            if s.lost_link == "surface" and s.kind == "auv":
                cmd[2] = s.surface_speed if position[2] < -0.5 else 0.0
            return cmd
        if self.mode == "lost-link":
            self.mode = "following"
            self.hold_point = None
        result = steer(self.track, position, t, current, s.full_speed, self.hint, s.guidance)
        self.hint = result.segment
        self.last_steer = result
        if result.arrived:
            self.mode = "arrived"
            self.arrived_ns = int(round(t * NS))
            self.log.info("arrived at t = %.0f s", t)
            self.out.send(keys.EVENTS, FleetEvent("arrived", self.vid, "", t), self.arrived_ns)
        return result.water_velocity

    def _survey(self, position: np.ndarray, current: np.ndarray, t: float) -> np.ndarray:
        """On its own mission (kept on station here) until ``recovery_at``; then surface
        (an AUV climbs to z = 0) and ask the coordinator for recovery (Case 5.6.2-1)."""
        cmd = self._hold(position, current)
        if t < self.settings.recovery_at:
            return cmd
        if self.settings.kind == "auv" and position[2] < -0.5:
            self.mode = "surfacing"
            cmd[2] = self.settings.surface_speed
            return cmd
        self.mode = "waiting-plan"
        self.hold_point = None
        self.log.info("surfaced at t = %.0f s: asking for recovery", t)
        self.out.send(keys.EVENTS, FleetEvent("recovery-request", self.vid, "surfaced", t),
                      int(round(t * NS)))
        return cmd

    def _hold(self, position: np.ndarray, current: np.ndarray) -> np.ndarray:
        if self.hold_point is None:
            self.hold_point = position.copy()
        return keep_station(self.hold_point, position, current, self.settings.full_speed,
                            self.settings.guidance.station_gain)

    def state_message(self, nav: NavSample) -> VehicleState:
        epoch, seq = (self.book.current.epoch, self.book.current.sequence) \
            if self.book.current is not None else (0, 0)
        return VehicleState(self.vid, self.settings.kind, nav.position, nav.velocity, nav.heading,
                            nav.speed_water, nav.energy, self.mode, epoch, seq, self.arrived_ns)

    def publish_state(self, nav: NavSample, stamp_ns: int) -> None:
        self.out.send(keys.state(self.vid), self.state_message(nav), stamp_ns)

    # ---- lifecycle ---------------------------------------------------------------------------
    async def run(self, stop: asyncio.Event) -> dict:
        bus = self.bus
        subs = [bus.subscribe(keys.plan(self.vid), self._on_plan),
                bus.subscribe(keys.nav(self.vid), self._on_nav),
                bus.watch_tokens(f"{keys.ALIVE}/coordinator$*", self._on_token)]
        if self.local is not None:
            subs += [bus.subscribe(keys.CURRENTS, self._on_forecast),
                     bus.subscribe(keys.adcp(self.vid), self._on_adcp),
                     bus.subscribe(keys.detections(self.vid), self._on_detections)]
        token = bus.declare_token(keys.alive(self.vid))
        try:
            if self.local is not None:   # a query's answer may repeat a published sequence
                for payload in await bus.fetch(keys.CURRENTS, timeout=2.0):
                    try:
                        self.local.take_forecast(decode(payload, CurrentForecast).message)
                    except MessageRejected as exc:
                        self.inbox.reject("invalid", keys.CURRENTS, exc.reason)
            await stop.wait()
        finally:
            token.close()
            for sub in subs:
                sub.close()
        return self.stats()

    def stats(self) -> dict:
        return {"vehicle": self.vid, "mode": self.mode, "arrived_s": self.arrived_ns / NS
                if self.arrived_ns >= 0 else None, "plans_applied": self.plans_applied,
                "local_planning": self.local.stats() if self.local is not None else None,
                "plans_refused": self.plans_refused, "lost_link_events": self.lost_link_events,
                "inbox": self.inbox.stats(), "sent": self.out.sent}
