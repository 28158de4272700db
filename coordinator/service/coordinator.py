"""The fleet coordinator process: keeps the fleet view, plans the rendezvous, sends the plans.

It listens to every vehicle's state and liveliness, the current forecast and what the
vehicles' sensors detected (``fleet/<id>/obstacles``). It plans on its fleet obstacle picture
(:mod:`sim_ocean.model.picture`): the charted obstacles and the fused detections, each a track
whose uncertainty grows with the time since it was last seen; it never reads the simulator's
ground truth (``ocean/obstacles``). At each state round (every ``state_period`` of sim time,
when all live members have reported) it checks every committed plan against the picture and
asks :mod:`coordinator.service.fleet_view` whether to plan: at mission start, when the fleet
changed (a vehicle lost or joined, a recovery request), when a plan became unsafe (re-planned
in that same round) and periodically. Planning runs
the pure DSSD planner in an executor thread, never on the event loop: the first plan from
scratch (the same plan ``fleet plan`` makes), every later one from the previous population
(Algorithm 4.1, :func:`coordinator.planning.fleet_replanning.replan_rendezvous`); the plans go
out on ``fleet/<id>/plan`` with this coordinator's epoch and an increasing sequence, and each
vehicle answers with a receipt on ``fleet/<id>/receipt``.

In lockstep the coordinator is a participant: it acknowledges a round tick only once it has
decided, published any plan, and every live vehicle of that plan has sent its receipt, so the
simulated fleet does not move while it thinks or while a plan is on its way, and a seeded run
is reproducible however loaded the machine is. Once any vehicle has arrived the rendezvous
point is fixed: the others are re-planned to it. Each vehicle keeps the slot about the point its
first plan gave it (:mod:`coordinator.planning.slots`) through every re-plan, so no two swap
places on the way in; a vehicle new to the plans gets a free one.

With a moving rendezvous target (a ship on ``ocean/target``, 2-12..2-15) the point is where the
target is predicted to be at the fleet's meeting time (:mod:`coordinator.planning.intercept`):
every plan solves for the point and the meeting time together, and a state round at which the
target's latest report moves that prediction more than ``target_tolerance`` from the planned
point re-plans (also after arrivals: the point follows the target).
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from coordinator.planning.path import PathSettings
from coordinator.planning.population import OptimiserSettings
from coordinator.planning.fleet_replanning import FleetReplanState, replan_rendezvous
from coordinator.planning.intercept import Intercept, replan_to_target, target_point
from coordinator.planning.rendezvous import (FleetVehicle, RendezvousPlan, RendezvousProblem,
                                             RendezvousScheme, RendezvousTerms)
from coordinator.planning.replanning import first_unsafe, follow, growth_margins, widened
from coordinator.service.fleet_view import (FleetView, deferred, plan_reason, planned,
                                            round_complete, unsettled, with_change,
                                            with_failure, with_hazards, with_knowledge,
                                            with_liveliness, with_published, with_settled,
                                            with_state)
from protocols import keys
from protocols.bus import Bus
from protocols.executor import DaemonExecutor
from protocols.inbox import Inbox, Outbox
from protocols.messages import (Ack, Clock, CurrentForecast, Envelope, FleetEvent, Message,
                                MessageRejected, ObstacleReport, Plan, PlanReceipt, TargetState,
                                VehicleState, decode)
from protocols.units import NS
from sim_ocean.model.grid import CurrentGrid
from sim_ocean.model.obstacles import Obstacles
from sim_ocean.model.picture import charted_picture, first_conflict, fuse, obstacles_at
from sim_ocean.model.target import MovingTarget
from sim_ocean.model.world import World
from sim_ocean.wire import current_grid, obstacles_of, plan_message, target_of, to_3d



@dataclass(frozen=True)
class CoordinatorSettings:
    vehicles: tuple[FleetVehicle, ...]
    rendezvous: RendezvousTerms
    path: PathSettings
    first_plan: OptimiserSettings
    replan: OptimiserSettings
    replan_period: float = 1800.0       # s of sim time; 0 = only on fleet changes
    state_period: float = 10.0          # s of sim time between state rounds
    name: str = "coordinator"
    epoch: int = 1
    round_timeout: float = 60.0         # wall s without a live member's state: it has failed
    resend_after: float = 0.5           # wall s before a plan with no receipt is sent again
    receipt_timeout: float = 10.0       # wall s of resending before a vehicle counts as deaf
    planner_delay: float = 0.0          # wall s added to every plan (a test hook: a slow planner)
    standby: bool = False               # follow until no other coordinator is alive
    target: MovingTarget | None = None  # a moving rendezvous target, as declared at t = 0
    target_tolerance: float = 50.0      # m the predicted meeting point may move before re-plan
    plan_margin: float = 100.0          # m wider than every keep-out radius a plan keeps clear
    plan_slack: float = 300.0           # s of each region's growth a plan keeps clear of too
    backoff_base: float = 60.0          # s: failed re-plans in a row wait 60, 120, 240, ... s
    backoff_cap: float = 960.0          # s: the longest wait


class Coordinator:
    """The coordinator on a bus; ``run(stop)`` serves until ``stop`` is set."""

    def __init__(self, bus: Bus, settings: CoordinatorSettings, chart: World,
                 planner_rng: Callable[[int], np.random.Generator]) -> None:
        self.bus = bus
        self.settings = settings
        self.chart = chart
        self.planner_rng = planner_rng
        self.log = logging.getLogger(settings.name)
        self.inbox = Inbox(settings.name, self.log)
        self.out = Outbox(bus, settings.name)
        self.specs = {v.id: v for v in settings.vehicles}
        self.view = FleetView.expecting(tuple(self.specs))
        self.currents: CurrentGrid | None = None
        self.picture = charted_picture(chart.obstacles)   # the chart; never the truth
        self.report_stamps: dict[str, int] = {}   # each vehicle's latest obstacle report in
        self._reports: list[tuple[int, int, str, Obstacles]] = []   # not yet in the picture
        self._order = {vid: k for k, vid in enumerate(self.specs)}
        self.committed: dict[str, tuple[str, np.ndarray, np.ndarray]] = {}   # id, path, times
        self.clock: Clock | None = None
        self.clock_stamp = 0
        self.round_stamp: int | None = None
        self.round_started = 0.0
        self.pending_ack: int | None = None
        self.planning = False
        self.plans_made = 0
        self.plan_seq = 0
        self.point: np.ndarray | None = None
        self.slot_offsets: dict[str, np.ndarray] = {}   # each vehicle's slot from the point
        self.last_plan: RendezvousPlan | None = None
        self.population: FleetReplanState | None = None
        self.leader = not settings.standby
        self.others: set[str] = set()          # other coordinators alive
        self.events_key = keys.events(settings.name)
        self.history: list[dict] = []
        self.target: MovingTarget | None = settings.target   # as last reported
        self.target_stamp = -1                               # the stamp of that report
        self.meet_time: float | None = None      # the current plan's meeting time (sim s)
        self.target_gap = 0.0                    # its distance from the target then, m
        self.target_replans = 0
        self.round_timeouts = 0
        self.unreceipted: dict[str, Plan] = {}   # plans sent and not yet taken in
        self.plans_sent_wall = 0.0           # when the plans were last sent (resent)
        self.plans_published_wall = 0.0      # when they were first sent
        self.plans_resent = 0
        self.receipts_missing = 0
        self.replan_failures = 0             # re-plans that found no safe plan, or did not hold
        self.plans_rejected_unsafe = 0       # plans the safety check kept from going out
        self.replans_deferred = 0            # rounds a hazard re-plan waited (back-off)
        self._deferred_until = -1            # the back-off already logged
        self.pool = DaemonExecutor(1, thread_name_prefix="planner")   # abandoned at stop
        self._tasks: set[asyncio.Task] = set()

    # ---- intake ------------------------------------------------------------------------------
    def _from_vehicle(self, key: str, payload: bytes,
                      expect: type[Message]) -> tuple[str, Envelope] | None:
        """What a vehicle of this mission put on its own key ``fleet/<id>/...`` (the inbox
        refuses a message about another vehicle there); None, counted, otherwise."""
        vid = keys.vehicle_of(key)
        if vid not in self.specs:
            self.inbox.reject("unknown-vehicle", key, f"no vehicle {vid!r} in this mission")
            return None
        env = self.inbox.accept(key, payload, expect, sender=vid)
        return None if env is None else (vid, env)

    @property
    def unknown_vehicles(self) -> int:
        """Messages on the keys of a vehicle that is not in this mission."""
        return self.inbox.rejected.get("unknown-vehicle", 0)

    def _on_state(self, key: str, payload: bytes) -> None:
        got = self._from_vehicle(key, payload, VehicleState)
        if got is not None:
            self.view = with_state(self.view, got[1].message, got[1].stamp_ns)
            self._maybe_round()

    def _on_receipt(self, key: str, payload: bytes) -> None:
        got = self._from_vehicle(key, payload, PlanReceipt)
        if got is None:
            return
        vid, receipt = got[0], got[1].message
        sent = self.unreceipted.get(vid)
        if sent is not None and (sent.plan_id, sent.sequence) == (receipt.plan_id,
                                                                  receipt.sequence):
            del self.unreceipted[vid]
            self._release_ack()

    def _on_token(self, key: str, alive: bool) -> None:
        name = keys.alive_name(key)
        if name and name.startswith("coordinator") and name != self.settings.name:
            (self.others.add if alive else self.others.discard)(name)
            if not self.leader and not self.others:
                self._take_lead(name)
            return
        if name in self.specs:
            before = self.view.members[name].alive
            self.view = with_liveliness(self.view, name, alive)
            if before != alive and self.view.planned_at_ns >= 0:
                event = "vehicle-joined" if alive else "vehicle-lost"
                self.log.warning("%s %s at t = %.0f s", name, "joined" if alive else "lost",
                                 self.clock_stamp / NS)
                self.out.send(self.events_key, FleetEvent(event, name), self.clock_stamp)
            self._release_ack()
            self._maybe_round()

    def _take_lead(self, lost: str) -> None:
        """No other coordinator is alive: lead from now on, with this coordinator's (higher)
        epoch, so that the vehicles take its plans over any older leader's."""
        self.leader = True
        self.log.warning("%s is gone: taking the lead (epoch %d)", lost, self.settings.epoch)
        self.out.send(self.events_key, FleetEvent("leader", self.settings.name,
                                              f"after {lost}", float(self.settings.epoch)),
                      self.clock_stamp)
        self.view = with_change(self.view, f"{self.settings.name} took the lead")

    def _on_forecast(self, key: str, payload: bytes) -> None:
        env = self.inbox.accept(key, payload, CurrentForecast)
        if env is not None:
            self._take_forecast(env.message)

    def _take_forecast(self, msg: CurrentForecast) -> None:
        try:
            self.currents = current_grid(msg)
        except ValueError as exc:
            self.inbox.reject("invalid", keys.CURRENTS, f"forecast: {exc}")

    def _on_obstacles(self, key: str, payload: bytes) -> None:
        """A vehicle's detections, for the fleet obstacle picture (:meth:`_fuse_reports`)."""
        got = self._from_vehicle(key, payload, ObstacleReport)
        if got is None:
            return
        vid, env = got
        if env.stamp_ns == self.report_stamps.get(vid):
            return   # the tick's report again (the tick was re-published): fused once
        try:
            seen = obstacles_of(env.message, env.stamp_ns / NS)
        except ValueError as exc:
            self.inbox.reject("invalid", key, f"obstacles: {exc}")
            return
        self._reports.append((env.stamp_ns, self._order[vid], vid, seen))
        self.report_stamps[vid] = env.stamp_ns
        self._maybe_round()

    def _fuse_reports(self) -> None:
        """Fuse the detections received since the last round into the picture, in the order of
        their stamps and then of the mission's vehicles, not of their arrival: which vehicle's
        report of a tick comes first is a race between processes, and the picture (its track
        names, the order the planner gets the obstacles in) must not depend on it. A round waits
        for every report its states announce (:meth:`_reports_outstanding`), so it holds every
        report up to its tick."""
        known = set(self.picture.ids)
        for _, _, vid, seen in sorted(self._reports, key=lambda r: r[:2]):
            self.picture = fuse(self.picture, seen, vid)
        self._reports.clear()
        if not known.issuperset(self.picture.ids):   # a new obstacle: the back-off restarts
            self.view = with_knowledge(self.view)

    def _on_target(self, key: str, payload: bytes) -> None:
        env = self.inbox.accept(key, payload, TargetState, sender="sim")
        if env is not None and self.settings.target is not None \
                and env.stamp_ns >= self.target_stamp:   # a late older report changes nothing
            self.target = target_of(env.message, env.stamp_ns / NS)
            self.target_stamp = env.stamp_ns
            self._maybe_round()

    def _watch_target(self) -> None:
        """Owe a re-plan when the target's latest report puts it, at the planned meeting time,
        more than the tolerance (or twice the plan's own gap) from the planned point."""
        if self.target is None or self.point is None or self.meet_time is None:
            return
        dims = self.chart.dims
        moved = float(np.linalg.norm(target_point(self.target, self.meet_time, dims)
                                     - self.point[:dims]))
        if moved > max(self.settings.target_tolerance, 2.0 * self.target_gap):
            self.target_replans += 1
            self.view = with_change(self.view, f"the target's predicted meeting point moved "
                                               f"{moved:.0f} m")

    def _on_event(self, key: str, payload: bytes) -> None:
        env = self.inbox.accept(key, payload, FleetEvent)
        if env is not None and env.message.event == "recovery-request" \
                and env.message.subject in self.specs:
            self.view = with_change(self.view, f"{env.message.subject} asks for recovery")

    def _on_clock(self, key: str, payload: bytes) -> None:
        env = self.inbox.accept(key, payload, Clock, sender="sim")
        if env is None:
            return
        if self.clock is not None and env.stamp_ns < self.clock_stamp:
            self.inbox.reject("clock-backwards", key, f"t = {env.stamp_ns / NS:.3f} s after "
                              f"{self.clock_stamp / NS:.3f} s")
            return
        self.clock = env.message
        self.clock_stamp = env.stamp_ns
        period = int(round(self.settings.state_period * NS))
        if env.stamp_ns % period == 0 and env.message.running:
            self.round_stamp = env.stamp_ns
            self.round_started = time.monotonic()
            if env.message.lockstep:
                self.pending_ack = env.message.tick
            self._maybe_round()

    # ---- rounds and planning -----------------------------------------------------------------
    def _ack(self, tick: int) -> None:
        self.out.send(keys.ack(self.settings.name), Ack(self.settings.name, tick), self.clock_stamp)

    def _awaiting_receipts(self) -> list[str]:
        """Live vehicles that have not yet taken in the plan sent to them."""
        return [v for v in self.unreceipted if self.view.members[v].alive]

    def _release_ack(self) -> None:
        """Answer the held lockstep tick once its round is decided (or no vehicle is left
        alive to decide it for), the plan made and every live vehicle of it has its receipt
        in: until then no sim time passes."""
        decided = self.round_stamp is None or not self.view.alive()
        if self.pending_ack is not None and decided and not self.planning \
                and not self._awaiting_receipts():
            tick, self.pending_ack = self.pending_ack, None
            self._ack(tick)

    def _maybe_round(self) -> None:
        stamp = self.round_stamp
        if stamp is None or self.planning:
            return
        if not round_complete(self.view, stamp) or self._reports_outstanding():
            return
        self.round_stamp = None
        self._decide(stamp)

    def _reports_outstanding(self) -> bool:
        """A live vehicle's state says an obstacle report of its tick went out before it, and
        that report is not in yet; or the mission has a moving target and its report of the
        round's tick (which the simulator sends before the tick's samples) is not in: the
        round waits for them (whatever order they arrive in), so the round sees what the
        vehicles saw and where the ship was."""
        if self.settings.target is not None and self.round_stamp is not None \
                and self.target_stamp < self.round_stamp:
            return True
        return any(m.alive and m.state is not None and m.state.obstacles_reported
                   and self.report_stamps.get(v) != m.stamp_ns
                   for v, m in self.view.members.items())

    def _resend_unreceipted(self) -> None:
        """A plan whose receipt is late is sent again (a lossy link may have dropped it). A
        live vehicle that takes in none for ``receipt_timeout`` is deaf to this coordinator
        (its inbox refuses the plans): it is no longer waited for, and that is logged."""
        late = self._awaiting_receipts()
        now = time.monotonic()
        if late and now - self.plans_published_wall > self.settings.receipt_timeout:
            self.log.error("no receipt from %s for %.0f s: going on without it",
                           ", ".join(late), now - self.plans_published_wall)
            self.receipts_missing += len(late)
            for vid in late:
                del self.unreceipted[vid]
            self._release_ack()
            return
        if late and now - self.plans_sent_wall > self.settings.resend_after:
            for vid in late:
                self.out.send(keys.plan(vid), self.unreceipted[vid],
                              self.unreceipted[vid].valid_from_ns)
                self.plans_resent += 1
            self.plans_sent_wall = time.monotonic()

    async def _round_watchdog(self) -> None:
        while True:
            await asyncio.sleep(0.5)
            self._resend_unreceipted()
            if self.round_stamp is not None and not self.planning and \
                    time.monotonic() - self.round_started > self.settings.round_timeout:
                late = [v for v, m in self.view.members.items()
                        if m.alive and m.stamp_ns < self.round_stamp]
                self.round_timeouts += 1
                self.log.warning("state round t = %.0f s incomplete (%s); going on",
                                 self.round_stamp / NS, ", ".join(late))
                stamp, self.round_stamp = self.round_stamp, None
                self._decide(stamp)

    def _decide(self, stamp: int) -> None:
        self._fuse_reports()
        if not self.leader:            # a standby follows the fleet but never plans
            self._release_ack()
            return
        self.view = with_settled(self.view, stamp)
        fresh = unsettled(self.view, stamp)
        owed = len(self.view.changes)
        self.view = with_hazards(self.view, self._hazards(stamp))
        if fresh and len(self.view.changes) > owed:   # the last plan did not hold: a failure
            self._failed(stamp, self.view.changes[-1])
        if not self.view.changes:
            self._watch_target()
        why = plan_reason(self.view, stamp, int(round(self.settings.replan_period * NS)))
        if why is None and deferred(self.view, stamp):
            self.replans_deferred += 1
            if self._deferred_until != self.view.retry_at_ns:
                self._deferred_until = self.view.retry_at_ns
                self.log.warning("re-plan backs off until t = %.0f s after %d failed re-plans "
                                 "in a row: %s", self.view.retry_at_ns / NS, self.view.failures,
                                 "; ".join(self.view.changes))
        if why is None or self.currents is None:
            self._release_ack()
            return
        members = sorted(self.view.travelling())
        problem = self._problem(members, stamp)
        if problem is None:
            self.view = planned(self.view, members, stamp)
            self._release_ack()
            return
        self.planning = True
        optimiser = self.settings.first_plan if self.plans_made == 0 else self.settings.replan
        rng = self.planner_rng(self.plans_made)
        self.log.info("planning at t = %.0f s for %s: %s", stamp / NS, ", ".join(members), why)
        attempts = [p for p in (self._widened(problem), problem) if p is not None]
        task = asyncio.ensure_future(self._plan(attempts, optimiser, rng, members, stamp, why,
                                                len(self.view.changes)))
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)

    def _failed(self, stamp: int, why: str, retry: bool = False) -> None:
        """A re-plan failed (no safe plan, or its plan did not hold): back off; with
        ``retry`` (no plan went out) the re-plan is owed again once the back-off has run."""
        self.replan_failures += 1
        self.view = with_failure(self.view, stamp, int(round(self.settings.backoff_base * NS)),
                                 int(round(self.settings.backoff_cap * NS)),
                                 f"retry after: {why}"[:200] if retry else None)
        self.log.warning("re-plan failure %d in a row at t = %.0f s (%s): next hazard re-plan "
                         "not before t = %.0f s", self.view.failures, stamp / NS, why,
                         self.view.retry_at_ns / NS)

    def _hazards(self, stamp: int) -> dict[str, str]:
        """Every travelling vehicle's committed plan that enters a keep-out region of the
        picture on what is still ahead of the vehicle, timed from now at the plan's pace: key
        (vehicle, plan, track) -> why."""
        if not len(self.picture) or not self.committed:
            return {}
        t = stamp / NS
        obstacles = obstacles_at(self.picture, t)
        found = {}
        for vid in self.view.travelling():
            if vid not in self.committed:
                continue
            plan_id, path, times = self.committed[vid]
            here = np.asarray(self.view.members[vid].state.position, float)[:path.shape[1]]
            j = int(np.argmin(np.linalg.norm(path - here, axis=1)))
            ahead = np.vstack([here[None], path[j + 1:]])
            when = t + np.concatenate([[0.0], times[j + 1:] - times[j]])
            hit = first_conflict(ahead, np.maximum(when, t), obstacles, leaving=True)
            if hit is not None:
                track = self.picture.tracks[hit[1]].track_id
                found[f"{vid}|{plan_id}|{track}"] = (f"{vid}'s plan enters the keep-out region "
                                                     f"of {track}")
        return found

    def _widened(self, problem: RendezvousProblem) -> RendezvousProblem | None:
        """``problem`` with every keep-out region wider by the planning margin and
        ``plan_slack`` seconds of its growth
        (:func:`coordinator.planning.replanning.growth_margins`), so that the plan still holds
        when a vehicle lags it; None when that widens nothing."""
        obstacles = problem.world.obstacles
        if not len(obstacles):
            return None
        starts = np.array([v.start for v in problem.vehicles])
        margins = growth_margins(obstacles, starts, problem.t0, self.settings.plan_margin,
                                 self.settings.plan_slack)
        if not np.any(margins > 0):
            return None
        return replace(problem, world=replace(problem.world,
                                              obstacles=widened(obstacles, margins)))

    def _problem(self, members: list[str], stamp: int) -> RendezvousProblem | None:
        terms = self.settings.rendezvous
        world = replace(self.chart, currents=self.currents,
                        obstacles=obstacles_at(self.picture, stamp / NS))
        vehicles = []
        for vid in members:
            spec = self.specs[vid]
            pos = np.asarray(self.view.members[vid].state.position, float)[:world.dims]
            vehicles.append(replace(spec, start=pos,
                                    departure_window=self._departure_window(vid, stamp)))
        if not vehicles:
            return None
        if self.target is None and self.point is not None and (self.view.arrived()
                                                               or len(vehicles) < 2):
            terms = replace(terms, scheme=RendezvousScheme.FIXED,
                            point=tuple(self.point[:world.dims]))
        elif len(vehicles) < 2 and terms.scheme != RendezvousScheme.FIXED:
            return None
        return RendezvousProblem(world=world, vehicles=tuple(vehicles), terms=terms, t0=stamp / NS,
                                 held_slots=dict(self.slot_offsets))

    def _departure_window(self, vid: str, stamp: int) -> tuple[float, float]:
        """What is left of ``vid``'s departure window (6.3.3) at ``stamp``, as delays after it.

        The scenario's window is in seconds after the mission start (t = 0). A vehicle that has
        set off (its state is no longer ``holding`` or ``waiting-plan``, or the departure of
        the plan it was sent has passed) has none left: (0, 0); one still waiting may be given
        any departure in the rest of its window, so a re-plan keeps the window too."""
        lo, hi = self.specs[vid].departure_window
        t = stamp / NS
        state = self.view.members[vid].state
        sent = float(self.committed[vid][2][0]) if vid in self.committed else None
        if (state is not None and state.mode not in ("holding", "waiting-plan")) or \
                (sent is not None and sent <= t + 1e-9) or hi <= t:
            return 0.0, 0.0
        return max(0.0, lo - t), hi - t

    async def _plan(self, attempts: list[RendezvousProblem], optimiser: OptimiserSettings,
                    rng: np.random.Generator, members: list[str], stamp: int, why: str,
                    consumed: int) -> None:
        """Plan each of ``attempts`` in turn (the picture widened by the planning margin, then
        as it is) until one gives a plan that is feasible and safe (:meth:`_unsafe`); publish
        it, or record the last failure and back off. A plan known to enter a keep-out region
        is never sent."""
        loop = asyncio.get_running_loop()
        started = time.perf_counter()
        try:
            if self.settings.planner_delay > 0:
                await asyncio.sleep(self.settings.planner_delay)
            last: tuple[RendezvousProblem, RendezvousPlan] | None = None
            for k, problem in enumerate(attempts):
                how: Intercept | None = None
                if self.target is not None:
                    replanned, how = await loop.run_in_executor(
                        self.pool, replan_to_target, problem, self.target, self.population,
                        self.settings.path, optimiser, self.settings.replan, rng,
                        self.settings.target_tolerance, self.meet_time)
                else:
                    replanned = await loop.run_in_executor(
                        self.pool, replan_rendezvous, problem, self.population,
                        self.settings.path, optimiser, rng)
                result = replanned.plan
                unsafe = await loop.run_in_executor(   # timing every path: off the loop
                    self.pool, self._unsafe, result, attempts[-1], stamp) \
                    if result.feasible else None
                if result.feasible and unsafe is None:
                    self.population = replanned.state
                    record = {"attempt": k + 1, "attempts": len(attempts),
                              "widened": problem is not attempts[-1]}
                    self._publish(problem, result, members, stamp, why,
                                  time.perf_counter() - started, how, record)
                    return
                if unsafe is not None:
                    self.plans_rejected_unsafe += 1
                    vid, reason = unsafe
                    self.log.warning("plan at t = %.0f s (attempt %d of %d) not sent: %s",
                                     stamp / NS, k + 1, len(attempts), reason)
                    plans = dict(result.plans)
                    plans[vid] = replace(plans[vid], feasible=False, reason=reason)
                    result = replace(result, plans=plans)
                last = (problem, result)
            assert last is not None
            self._publish(last[0], last[1], members, stamp, why, time.perf_counter() - started,
                          None, {"attempt": len(attempts), "attempts": len(attempts),
                                 "widened": False})
        except Exception as exc:  # a planner failure must not stop the coordinator
            self.log.exception("planning failed: %s", exc)
            self._failed(stamp, f"planning failed: {exc}", retry=True)
        finally:
            self.planning = False
            self.view = planned(self.view, members, stamp, consumed)
            self._release_ack()
            self._maybe_round()

    def _unsafe(self, result: RendezvousPlan, problem: RendezvousProblem,
                stamp: int) -> tuple[str, str] | None:
        """(vehicle, why) ``result`` must not go out, or None: a vehicle's path, timed as it
        would be driven, enters a keep-out region of the picture at the time the vehicle
        would be there (:func:`coordinator.planning.replanning.first_unsafe`). Pure but for
        reading the picture once: :meth:`_plan` runs it on the planner's thread."""
        picture = self.picture   # one picture throughout: the loop may replace it meanwhile
        t0 = stamp / NS
        hit = first_unsafe(result.plans, result.departures or {}, problem.world,
                           obstacles_at(picture, t0), t0)
        if hit is None:
            return None
        vid, _, k, when = hit
        return vid, (f"{vid}'s plan enters the keep-out region of {picture.tracks[k].track_id} "
                     f"at t = {when:.0f} s, when the vehicle would be there")

    def _publish(self, problem: RendezvousProblem, result: RendezvousPlan, members: list[str],
                 stamp: int, why: str, seconds: float, how: Intercept | None = None,
                 extra: dict | None = None) -> None:
        self.plans_made += 1
        t0 = stamp / NS
        record = {"t": t0, "reason": why, "members": members, "feasible": result.feasible,
                  "planner_seconds": seconds, "fitness": result.fitness, **(extra or {})}
        if how is not None:
            record["target"] = {"aimed_at_s": how.aimed_at, "meet_s": how.meet_time,
                                "gap_m": how.gap, "rounds": how.rounds}
        if not result.feasible:
            reason = next((p.reason for p in result.plans.values() if not p.feasible), "")
            self.log.error("no feasible rendezvous at t = %.0f s: %s", t0, reason)
            record["reason_infeasible"] = reason
            self.history.append(record)
            self.out.send(self.events_key, FleetEvent("replanned", self.settings.name,
                                                  f"infeasible: {reason}"[:200]), stamp)
            self._failed(stamp, f"no feasible rendezvous: {reason}", retry=True)
            return
        world = problem.world
        departures = result.departures or {}
        schedules = {vid: follow(p.path, p.speed, world, t0 + departures.get(vid, 0.0))[0]
                     for vid, p in result.plans.items()}
        meet = max(float(s[-1]) for s in schedules.values())
        self.point = to_3d(result.point[None])[0]
        self.meet_time = meet
        if how is not None and self.target is not None:
            self.target_gap = float(np.linalg.norm(target_point(self.target, meet, world.dims)
                                                   - result.point))
        self.last_plan = result
        for vid, slot in (result.slots or {}).items():
            self.slot_offsets[vid] = np.asarray(slot, float) - np.asarray(result.point, float)
        plan_id = f"{self.settings.name}-{self.settings.epoch}-{self.plans_made}"
        fleet = tuple(sorted(result.plans))
        for vid, p in result.plans.items():
            self.plan_seq += 1
            msg = plan_message(vid, plan_id, self.settings.epoch, self.plan_seq, stamp, p.path,
                               schedules[vid], p.speed, self.point, meet, fleet)
            self.out.send(keys.plan(vid), msg, stamp)
            self.unreceipted[vid] = msg
            self.committed[vid] = (plan_id, np.asarray(p.path, float), schedules[vid])
        self.plans_sent_wall = self.plans_published_wall = time.monotonic()
        self.view = with_published(self.view, stamp, int(round(self.settings.backoff_base * NS)))
        record.update({"M": result.M, "S": result.S, "E": result.E,
                       "rendezvous_point": self.point.tolist(), "rendezvous_time_s": meet,
                       "slots": {vid: to_3d((result.point + offset)[None])[0].tolist()
                                 for vid, offset in self.slot_offsets.items()},
                       "arrivals_s": {vid: float(s[-1]) for vid, s in schedules.items()},
                       "departures_s": {vid: float(s[0]) for vid, s in schedules.items()},
                       "speeds": {vid: float(p.speed) for vid, p in result.plans.items()}})
        self.history.append(record)
        self.log.info("plan %s: meet at %s at t = %.0f s (M %.0f s, S %.1f s, %.2f s to plan)",
                      plan_id, np.round(self.point, 0).tolist(), meet, result.M, result.S, seconds)
        self.out.send(self.events_key, FleetEvent("replanned", self.settings.name, why[:200], meet),
                      stamp)

    # ---- lifecycle ---------------------------------------------------------------------------
    async def _fetch_forecast(self, stop: asyncio.Event) -> None:
        while self.currents is None and not stop.is_set():
            for payload in await self.bus.fetch(keys.CURRENTS, timeout=1.0):
                try:
                    self._take_forecast(decode(payload, CurrentForecast).message)
                except MessageRejected as exc:
                    self.inbox.reject("invalid", keys.CURRENTS, exc.reason)
            if self.currents is None:
                await asyncio.sleep(0.2)

    async def run(self, stop: asyncio.Event) -> dict:
        bus = self.bus
        subs = [bus.subscribe("fleet/*/state", self._on_state),
                bus.subscribe("fleet/*/receipt", self._on_receipt),
                bus.subscribe(keys.CURRENTS, self._on_forecast),
                bus.subscribe(keys.VEHICLE_OBSTACLES, self._on_obstacles),
                bus.subscribe(keys.TARGET, self._on_target),
                bus.subscribe(keys.EVENTS, self._on_event),
                bus.subscribe(keys.CLOCK, self._on_clock),
                bus.watch_tokens(f"{keys.ALIVE}/**", self._on_token)]
        token = None
        watchdog = asyncio.ensure_future(self._round_watchdog())
        try:
            await self._fetch_forecast(stop)
            token = bus.declare_token(keys.alive(self.settings.name))
            await stop.wait()
        finally:
            watchdog.cancel()
            if token is not None:
                token.close()
            for sub in subs:
                sub.close()
            self.pool.shutdown(wait=False, cancel_futures=True)
        return self.stats()

    @property
    def hazards_found(self) -> int:
        """Unsafe committed plans found (vehicle, plan, obstacle track), each counted once."""
        return len(self.view.flagged)

    def stats(self) -> dict:
        self._fuse_reports()
        return {"plans_made": self.plans_made, "plans": self.history,
                "unknown_vehicles": self.unknown_vehicles, "round_timeouts": self.round_timeouts,
                "plans_resent": self.plans_resent, "receipts_missing": self.receipts_missing,
                "target_replans": self.target_replans,
                "replan_failures": self.replan_failures,
                "plans_rejected_unsafe": self.plans_rejected_unsafe,
                "replans_deferred": self.replans_deferred,
                "obstacle_tracks": list(self.picture.ids), "hazards_found": self.hazards_found,
                "inbox": self.inbox.stats(), "sent": self.out.sent}
