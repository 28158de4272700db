"""A vehicle's agent process: follows its plan, reports its state, obeys the lost-link policy.

The shell around the pure mode machine :mod:`agents.mission`. Inputs: the vehicle's own
navigation samples (``sim/<id>/nav``; on a real vehicle, its navigation filter), its obstacle
sensor (``sim/<id>/detections``), its plans (``fleet/<id>/plan``, from a coordinator only) and
the coordinators' liveliness. Outputs: a command per navigation sample (``sim/<id>/command``,
answering the lockstep tick), its fleet state at a fixed rate (``fleet/<id>/state``), what its
sensor detected (``fleet/<id>/obstacles``, for the coordinator's obstacle picture), events
(arrival, recovery request), and MAVLink telemetry through an optional sink. When the
rendezvous is a moving target it also listens to the target's reports (``ocean/target``): the
tick tells the mode machine where the target is.

The agent remembers every obstacle it knows of (:mod:`sim_ocean.model.picture`: the charted
ones from the start, then its own detections, each a track whose uncertainty grows with the
time since it was last seen), and guidance keeps clear of them. When the active track enters
one, the agent's local planner (if it has one) re-plans at the next tick instead of waiting for
its period. Every handler runs on the event loop, decodes, asks
:func:`agents.mission.decide` (or a smaller transition) and publishes what it answers; nothing
here blocks.
"""

from __future__ import annotations

import asyncio
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from agents.guidance import GuidanceSettings, Steer, Track
from agents.local_planner import LocalPlanner
from agents.lost_link import LostLinkPolicy
from agents.mission import (Action, Arrived, Escaping, HoldingShort, LinkLost, PlanApplied,
                            RecoveryRequested, ReportState, SendCommand, Tick, VehicleMode,
                            adopt_local, decide, initial_state, link_changed, offer_plan)
from agents.plan_book import PlanBook
from agents.separation import Contacts, Neighbour
from coordinator.planning.intercept import target_point
from protocols import keys
from protocols.bus import Bus
from protocols.inbox import Inbox, Outbox
from protocols.messages import (Command, CurrentForecast, CurrentProfile, Envelope, FleetEvent,
                                NavSample,
                                MessageRejected, ObstacleReport, Plan, PlanReceipt, TargetState,
                                VehicleState, decode)
from protocols.units import NS
from sim_ocean.model.obstacles import Obstacles
from sim_ocean.model.picture import ObstaclePicture, fuse, obstacles_at
from sim_ocean.model.target import MovingTarget
from sim_ocean.wire import obstacles_of, target_of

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
    target: bool = False                # the rendezvous is a moving target (ocean/target)
    peer_wait: float = 10.0             # wall s a tick waits for the peer reports it names
    peer_wait_lossy: float = 0.5        # wall s, for a peer that has lost a report before

    def __post_init__(self) -> None:
        if self.lost_link not in POLICIES:
            raise ValueError(f"lost-link policy {self.lost_link!r}: expected {', '.join(POLICIES)}")


class VehicleAgent:
    """One vehicle's agent on a bus; ``run(stop)`` serves until ``stop`` is set.

    It decodes what arrives, hands it to the pure mode machine (:mod:`agents.mission`) and
    carries out the actions it answers with: the command, the events, the state reports.
    """

    def __init__(self, bus: Bus, settings: AgentSettings,
                 telemetry: Callable[[VehicleAgent, NavSample, int], None] | None = None,
                 local: LocalPlanner | None = None,
                 memory: ObstaclePicture | None = None) -> None:
        self.bus = bus
        self.settings = settings
        self.vid = settings.vehicle
        self.log = logging.getLogger(f"agent.{self.vid}")
        self.inbox = Inbox(self.vid, self.log)
        self.out = Outbox(bus, self.vid)
        self.state = initial_state(settings)
        self.coordinators: set[str] = set()
        self.last_nav: NavSample | None = None
        self._nav_env: Envelope | None = None     # the sample of the tick being answered
        self._t = 0.0
        self._stamp = 0
        self.plans_refused = 0
        self.repeated_ticks = 0                   # ticks the simulator published again
        self._answer_stamp = -1                   # the tick the agent last answered
        self._answer_sent: list[tuple[str, Command | VehicleState]] = []
        self._profile_stamp = -1
        self.telemetry = telemetry
        self.local = local
        self._planning = False
        self._replanning: asyncio.Future | None = None
        self._target: MovingTarget | None = None   # as its latest report gives it
        self.memory = memory if memory is not None else ObstaclePicture()
        self._detections_stamp = -1
        self._reported_stamp = -1                  # the latest obstacle report sent
        self._report_sent: ObstacleReport | None = None   # and what it said
        self._target_stamp = -1                    # the latest target report taken
        self._parked_nav: Envelope | None = None   # a sample waiting for its tick's companions
        self._peers_until: tuple[int, float, float] = (-1, 0.0, 0.0)   # (tick stamp, loop s
                                 # it waits for its peers' reports until (nan: no more), wait s)
        self.peers_waited = 0                     # ticks parked for the peers' reports
        self.peers_given_up = 0                   # ticks answered without them (peer_wait)
        self._unheard: set[str] = set()           # peers given up on, until they report again
        self._lost_plans: frozenset[tuple[str, tuple[int, int]]] = frozenset()  # plans given up
        self._lossy: set[str] = set()             # peers given up on at least once
        self.detections_reported = 0
        self._replanned_for: tuple[str | None, Track | None] = (None, None)   # (hazard, track)
                                                  # the last local re-plan answered
        self.contacts = Contacts(self.vid)   # the other vehicles' reports, for keeping apart

    # ---- what the mode machine holds, as the tests, telemetry and stats read it -------------
    @property
    def mode(self) -> VehicleMode:
        return self.state.mode

    @property
    def book(self) -> PlanBook:
        return self.state.book

    @property
    def track(self) -> Track | None:
        return self.state.track

    @property
    def last_steer(self) -> Steer | None:
        return self.state.last_steer

    @property
    def arrived_ns(self) -> int:
        return self.state.arrived_ns

    @property
    def plans_applied(self) -> int:
        return self.state.plans_applied

    @property
    def lost_link_events(self) -> int:
        return self.state.lost_link_events

    # ---- intake ------------------------------------------------------------------------------
    def _on_plan(self, key: str, payload: bytes) -> None:
        env = self.inbox.accept(key, payload, Plan)   # only a coordinator may put a plan
        if env is None:
            return
        plan = env.message
        mark = (plan.plan_id, plan.epoch, plan.sequence)
        if any(held is not None and (held.plan_id, held.epoch, held.sequence) == mark
               for held in (self.book.pending, self.book.current)):
            self._receipt(plan, True)   # the coordinator sent it again: it had no receipt yet
            return
        self.state, why = offer_plan(self.state, plan)
        if why is not None:
            self.plans_refused += 1
            self.inbox.reject("plan-refused", key, why)
        self._receipt(plan, why is None)

    def _receipt(self, plan: Plan, accepted: bool) -> None:
        """Tell the coordinator the plan is in: it holds the lockstep until every vehicle of a
        new plan has taken it in, so no sim time passes while a plan is on its way."""
        self.out.send(keys.receipt(self.vid),
                      PlanReceipt(self.vid, plan.plan_id, plan.sequence, accepted), self._stamp)

    def _on_token(self, key: str, alive: bool) -> None:
        name = keys.alive_name(key)
        if name is None or not name.startswith("coordinator"):
            return
        if alive:
            self.coordinators.add(name)
        else:
            self.coordinators.discard(name)
        self.state = link_changed(self.state, bool(self.coordinators), self._t)

    def _on_forecast(self, key: str, payload: bytes) -> None:
        env = self.inbox.accept(key, payload, CurrentForecast, sender="sim")
        if env is not None:
            self.local.take_forecast(env.message)

    def _on_adcp(self, key: str, payload: bytes) -> None:
        env = self.inbox.accept(key, payload, CurrentProfile, sender="sim")   # of this vehicle
        if env is None:
            return
        if env.stamp_ns <= self._profile_stamp:   # a re-published tick: blend each profile once
            return
        self._profile_stamp = env.stamp_ns
        self.local.take_profile(env.message, env.stamp_ns / NS)

    def _on_detections(self, key: str, payload: bytes) -> None:
        """Fuse what the sensor saw into the memory and report it to the fleet (once per
        tick: a re-published tick is not fused again)."""
        env = self.inbox.accept(key, payload, ObstacleReport, sender="sim")
        if env is None or env.stamp_ns <= self._detections_stamp:
            return
        try:
            seen = obstacles_of(env.message, env.stamp_ns / NS)
        except ValueError as exc:   # the memory stays as it was
            self.inbox.reject("invalid", key, f"detections: {exc}")
            return
        self._detections_stamp = env.stamp_ns
        self.memory = fuse(self.memory, seen, self.vid)
        if len(seen):
            self.out.send(keys.vehicle_obstacles(self.vid), env.message, env.stamp_ns)
            self.detections_reported += 1
            self._reported_stamp = env.stamp_ns
            self._report_sent = env.message
        self._release_nav()

    def _on_target(self, key: str, payload: bytes) -> None:
        env = self.inbox.accept(key, payload, TargetState, sender="sim")
        if env is not None and (self._target is None or env.stamp_ns / NS >= self._target.t0):
            self._target = target_of(env.message, env.stamp_ns / NS)
            self._target_stamp = env.stamp_ns
            self._release_nav()

    def _companions_missing(self, env: Envelope) -> bool:
        """A navigation sample's flags say a report of its tick went out before it (the
        detections, the moving target's) that is not in yet, or name the other vehicles'
        reports (and the plans they name) that the simulator held (keeping apart only)."""
        nav = env.message
        return bool((nav.detections and env.stamp_ns != self._detections_stamp)
                    or (nav.target and self.settings.target
                        and env.stamp_ns != self._target_stamp)
                    or self._peers_missing(env))

    @staticmethod
    def _named_peers(env: Envelope) -> dict[str, int]:
        """The peer reports a navigation sample names: vehicle id to the report's stamp."""
        nav = env.message
        if not isinstance(nav, NavSample):
            return {}
        return {p: int(s) for p, s in zip(nav.peers, nav.peer_stamps, strict=True)}

    def _peers_missing(self, env: Envelope) -> bool:
        """The peer reports a tick names are not all in, and the tick has waited for them
        less than ``peer_wait`` wall seconds (from its first arrival, when a timer is set to
        check again). After that the tick is answered without them, and those peers are not
        waited for again until a report of theirs comes in: a report lost on a link the
        navigation sample kept (a partition), or from a peer that died after sending it,
        costs one wait, and does not stall the fleet. A plan a report names that never came
        (plans are sent once: lost on a lossy link) is given up on for good after one wait; the
        neighbour's slot is then that of its newest plan heard."""
        named = self._named_peers(env)
        if not self.settings.guidance.apart.active or not named:
            return False
        missing = [p for p in self.contacts.missing(named, self._lost_plans)
                   if p not in self._unheard]
        if not missing:
            return False
        loop = asyncio.get_running_loop()
        if self._peers_until[0] != env.stamp_ns:
            # A link that has lost a report once (a lossy link, not a late one) costs a short
            # wait from then on: the run is no longer reproducible there, and need not crawl.
            wait = self.settings.peer_wait_lossy if set(missing) <= self._lossy \
                else self.settings.peer_wait
            self._peers_until = (env.stamp_ns, loop.time() + wait, wait)
            self.peers_waited += 1
            loop.call_at(self._peers_until[1], self._release_nav)
        elif math.isnan(self._peers_until[1]):   # given up on already
            return False
        elif loop.time() >= self._peers_until[1] - 1e-3:   # the timer may run a hair early
            wait = self._peers_until[2]
            self.peers_given_up += 1
            self._peers_until = (env.stamp_ns, math.nan, wait)
            self._unheard |= set(self.contacts.reports_missing(named)) & set(missing)
            self._lost_plans |= frozenset(self.contacts.plans_missing(named))
            self._lossy |= set(missing)
            self.log.warning("t = %.0f s: answering without the reports of %s (%g s waited)",
                             env.stamp_ns / NS, ", ".join(missing), wait)
            return False
        return True

    def _release_nav(self) -> None:
        """Answer the parked navigation sample once its tick's companions are in."""
        parked = self._parked_nav
        if parked is not None and not self._companions_missing(parked):
            self._parked_nav = None
            self._take_nav(parked)

    def _target_at(self, t: float) -> np.ndarray | None:
        """Where the target is at t: its latest report predicted on (the coordinator's
        prediction, :func:`coordinator.planning.intercept.target_point`), (3,) m."""
        return None if self._target is None else target_point(self._target, t, 3)

    def _target_velocity_at(self, t: float) -> np.ndarray | None:
        """The target's velocity at t as its latest report predicts it, (3,) m/s."""
        return None if self._target is None else np.array([*self._target.velocity(t), 0.0])

    def _neighbours(self, stamp_ns: int) -> tuple[Neighbour, ...]:
        """The other vehicles as heard before the tick at ``stamp_ns`` (the reports its
        navigation sample names), their slots riding with the moving target when there is
        one."""
        named = self._named_peers(self._nav_env) if self._nav_env is not None and \
            self._nav_env.stamp_ns == stamp_ns else None
        return self.contacts.before(stamp_ns, self._target_at(stamp_ns / NS), named)

    def _on_peer_state(self, key: str, payload: bytes) -> None:
        vid = keys.vehicle_of(key)
        if vid is None or vid == self.vid:
            return
        env = self.inbox.accept(key, payload, VehicleState)   # the key's vehicle, about itself
        if env is not None:
            self.contacts.take(env.message, env.stamp_ns)
            self._unheard.discard(vid)   # heard again: its reports are waited for again
            self._release_nav()

    def _on_peer_plan(self, key: str, payload: bytes) -> None:
        vid = keys.vehicle_of(key)
        if vid is None or vid == self.vid:   # its own plans come through _on_plan
            return
        env = self.inbox.accept(key, payload, Plan)   # a coordinator's, for the key's vehicle
        if env is not None:
            self.contacts.take_plan(env.message)
            self._release_nav()

    def _on_nav(self, key: str, payload: bytes) -> None:
        env = self.inbox.accept(key, payload, NavSample, sender="sim")
        if env is None:
            return
        if self._companions_missing(env):
            self._parked_nav = env   # its tick's reports are still on their way
            return
        self._parked_nav = None      # one of an older tick is answered no more
        self._take_nav(env)

    def _take_nav(self, env: Envelope) -> None:
        """Answer a navigation sample whose tick's companion reports (if any) are in."""
        nav = env.message   # of this vehicle: the inbox refuses another's on its key
        if self.last_nav is not None and env.stamp_ns < self._stamp:
            self.inbox.reject("clock-backwards", keys.nav(self.vid),
                              f"t = {env.stamp_ns / NS:.3f} s after {self._stamp / NS:.3f} s")
            return
        if self.last_nav is not None and env.stamp_ns == self._stamp:
            self._repeat_answer()   # the simulator published this tick again
            return
        self.last_nav = nav
        self._nav_env = env
        self._stamp = env.stamp_ns
        self._t = env.stamp_ns / NS
        if (self.local is not None and self.track is not None
                and self.mode == VehicleMode.FOLLOWING and not self._planning
                and self.book.pending is None
                and (self.local.due(self._t) or self._hazard_unanswered())):
            self._planning = True
            self._replanning = asyncio.ensure_future(self._replan_then_answer(nav, env.stamp_ns))
            return
        self._answer(nav, env.stamp_ns)

    def _hazard_unanswered(self) -> bool:
        """The active track enters a known keep-out region and no local re-plan has answered
        that yet: re-plan now rather than at the period."""
        hazard = self.state.hazard
        done, on = self._replanned_for
        return (hazard is not None and self.local is not None and self.local.forecast is not None
                and (hazard != done or self.track is not on))

    def _obstacles_now(self) -> Obstacles | None:
        """The memory as the planners and guidance take it, at the agent's now."""
        return obstacles_at(self.memory, self._t) if len(self.memory) else None

    def _repeat_answer(self) -> None:
        """The simulator publishes a tick again when an answer is late or lost. The answer to a
        tick is decided once: while a local re-plan for it runs, the answer follows the plan;
        once sent, the same answer (command and state report) goes again. Deciding anew would
        let wall time change it."""
        self.repeated_ticks += 1
        if self._planning or self._answer_stamp != self._stamp:
            return
        if self._reported_stamp == self._stamp and self._report_sent is not None:
            # the tick's obstacle report goes again too: the state says it went first
            self.out.send(keys.vehicle_obstacles(self.vid), self._report_sent, self._stamp)
        for key, message in self._answer_sent:   # the command, and the state report if due
            self.out.send(key, message, self._stamp)

    async def _replan_then_answer(self, nav: NavSample, stamp_ns: int) -> None:
        """A local cycle off the loop; in lockstep the simulator waits for this answer."""
        t = stamp_ns / NS
        unsafe = self.state.hazard
        self._replanned_for = (unsafe, self.track)
        try:
            self.local.obstacles = obstacles_at(self.memory, t)
            problem = self.local.problem(self.track, nav.position, t)
            if self.local.config.delay > 0:
                await asyncio.sleep(self.local.config.delay)
            result = await asyncio.get_running_loop().run_in_executor(None, self.local.plan,
                                                                      problem)
            track = self.local.adopt(result, problem, self.track, self.state.hint,
                                     unsafe=unsafe is not None)
            if track is not None and not self.local.respects_others(
                    track, self.track, self._neighbours(stamp_ns), t,
                    self.settings.guidance.apart):
                track = None
            self.state = adopt_local(self.state, track)
        except Exception as exc:  # a planner failure must not stop the vehicle
            self.log.exception("local re-planning failed: %s", exc)
        finally:
            self._planning = False
        self._answer(nav, stamp_ns)

    def _answer(self, nav: NavSample, stamp_ns: int) -> None:
        self._answer_stamp, self._answer_sent = stamp_ns, []
        self.state, actions = decide(self.settings, self.state,
                                     Tick(self._t, stamp_ns, nav.position, nav.current,
                                          self._target_at(self._t), self._obstacles_now(),
                                          self._neighbours(stamp_ns),
                                          self._target_velocity_at(self._t)))
        for action in actions:
            self._carry_out(action, nav, stamp_ns)
        if self.telemetry is not None:
            self.telemetry(self, nav, stamp_ns)

    def _carry_out(self, action: Action, nav: NavSample, stamp_ns: int) -> None:
        match action:
            case SendCommand(water_velocity=velocity):
                state_sent = any(k == keys.state(self.vid) for k, _ in self._answer_sent)
                command = Command(self.vid, nav.tick, velocity, state_sent)
                self._answer_sent.append((keys.command(self.vid), command))
                self.out.send(keys.command(self.vid), command, stamp_ns)
            case ReportState():
                state = self.state_message(nav, self._reported_stamp == stamp_ns)
                self._answer_sent.append((keys.state(self.vid), state))
                self.out.send(keys.state(self.vid), state, stamp_ns)
            case PlanApplied(t=t):
                if self.local is not None:
                    self.local.reset()
                    self.local.last_t = t
            case LinkLost(silent_for=silent_for, policy=policy):
                self.log.warning("no coordinator for %.0f s: %s", silent_for, policy)
            case HoldingShort(t=t, why=why):
                self.log.warning("holding short at t = %.0f s: %s", t, why)
            case Escaping(t=t, why=why):
                self.log.warning("escaping at t = %.0f s: %s", t, why)
            case Arrived(t=t, stamp_ns=stamp):
                self.log.info("arrived at t = %.0f s", t)
                self.out.send(keys.events(self.vid), FleetEvent("arrived", self.vid, "", t), stamp)
            case RecoveryRequested(t=t, stamp_ns=stamp):
                self.log.info("surfaced at t = %.0f s: asking for recovery", t)
                self.out.send(keys.events(self.vid),
                              FleetEvent("recovery-request", self.vid, "surfaced", t), stamp)

    def state_message(self, nav: NavSample, obstacles_reported: bool = False) -> VehicleState:
        epoch, seq = (self.book.current.epoch, self.book.current.sequence) \
            if self.book.current is not None else (0, 0)
        return VehicleState(self.vid, self.settings.kind, nav.position, nav.velocity, nav.heading,
                            nav.speed_water, nav.energy, self.mode.value, epoch, seq,
                            self.arrived_ns, obstacles_reported)

    # ---- lifecycle ---------------------------------------------------------------------------
    async def run(self, stop: asyncio.Event) -> dict:
        bus = self.bus
        subs = [bus.subscribe(keys.plan(self.vid), self._on_plan),
                bus.subscribe(keys.nav(self.vid), self._on_nav),
                bus.subscribe(keys.detections(self.vid), self._on_detections),
                bus.watch_tokens(f"{keys.ALIVE}/coordinator$*", self._on_token)]
        if self.settings.target:
            subs.append(bus.subscribe(keys.TARGET, self._on_target))
        if self.settings.guidance.apart.active:
            subs += [bus.subscribe(keys.state("*"), self._on_peer_state),
                     bus.subscribe(keys.plan("*"), self._on_peer_plan)]
        if self.local is not None:
            subs += [bus.subscribe(keys.CURRENTS, self._on_forecast),
                     bus.subscribe(keys.adcp(self.vid), self._on_adcp)]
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
        return {"vehicle": self.vid, "mode": self.mode.value, "arrived_s": self.arrived_ns / NS
                if self.arrived_ns >= 0 else None, "plans_applied": self.plans_applied,
                "local_planning": self.local.stats() if self.local is not None else None,
                "plans_refused": self.plans_refused, "lost_link_events": self.lost_link_events,
                "obstacles_known": len(self.memory), "detections_reported":
                self.detections_reported, "safe_actions": self.state.safe_actions,
                "escapes": self.state.escapes,
                "repeated_ticks": self.repeated_ticks,
                "peers_waited": self.peers_waited, "peers_given_up": self.peers_given_up,
                "inbox": self.inbox.stats(), "sent": self.out.sent}
