"""A vehicle's modes and how they change: the agent's pure decision core.

The modes (the ``mode`` of ``fleet/<id>/state``):

- ``surveying``: on its own mission (kept on station here) until ``recovery_at``; then an AUV
  is ``surfacing`` (climbs to z = 0 at ``surface_speed``) and, at the surface, asks the
  coordinator for recovery (Case 5.6.2-1) and is ``waiting-plan``;
- ``waiting-plan``: no plan yet; it keeps station where it is;
- ``holding``: it has its plan but the plan's departure (its first time, chosen by the planner
  in the vehicle's ``departure_window``, 6.3.3) is still ahead: it keeps station at the plan's
  first point, against the current, and sets off (``following``) on the first tick at or after
  the departure;
- ``following``: on its plan's track, on schedule (:func:`agents.guidance.steer`);
- ``lost-link``: no coordinator alive for ``lost_link_after`` seconds, under the policy
  ``hold`` (keep station where the link was lost) or ``surface`` (the same, and an AUV climbs);
  under ``continue`` it keeps following. A newer plan, or a coordinator back, ends it;
- ``arrived``: within the acceptance radius of its slot about the rendezvous point; it keeps
  station there.
  When the rendezvous is a moving target (a ship, 2-12..2-15; the tick carries where it is
  and its velocity), the slot moves with the ship: the ship's position plus the slot's offset
  from the plan's point (the ring is north-up, docs/rendezvous.md). The vehicle has arrived
  when it is within the acceptance radius of its moving slot; near the end of its track it
  aims at where the slot is now, and once arrived it keeps station on the moving slot.

In every mode the command is then kept apart from the other vehicles' reported tracks
(:func:`agents.separation.keep_apart`, from the :class:`Tick`'s ``neighbours``), and from the
moving target, which never gives way.

While following, guidance keeps clear of the keep-out regions the vehicle knows of (the Tick's
``obstacles``, its own memory: charted and detected, never the truth). When the track ahead
enters one (a detection, or an uncertainty grown over it: ``hazard``), the shell re-plans
locally at once (:class:`agents.agent.VehicleAgent`) and the coordinator re-plans the fleet;
until a safe track arrives, the safe action is to *hold short*: once the crossing is within
``guard_distance`` metres along the track and deeper than guidance's keep-out band, the vehicle
keeps station where it is, backing away when the region grows or drifts towards it
(:func:`agents.guidance.standoff`); mode stays ``following``. Holding is not safe from a region
that grows or drifts onto the vehicle: in every mode but following a clear track (where
guidance turns along a boundary and drives straight out of a region it is in), a vehicle that
is inside a known region, or that one will come within ``escape_gap`` of by
``keep_out_horizon`` seconds, *escapes*: it drives at full speed the shortest way out
(:func:`agents.guidance.escape`) and then holds where it got out.

:func:`decide` takes one navigation sample (a :class:`Tick`) and answers the new
:class:`AgentState` and the :data:`Action` list the shell (:class:`agents.agent.VehicleAgent`)
carries out in order: events to publish, the water velocity to command, a state report due.
The smaller transitions (a plan offered, a coordinator's liveliness, a track from the agent's
own re-planning) are pure functions too. Nothing here touches the bus, the clock or a logger.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from enum import StrEnum
from typing import Protocol

import numpy as np

from agents.guidance import (GuidanceSettings, Steer, Track, escape, keep_station, standoff,
                             steer, track_hazard)
from agents.plan_book import PlanBook, due, offer
from agents.separation import Neighbour, keep_apart
from protocols.messages import Plan
from protocols.units import NS
from sim_ocean.model.kinematics import water_heading
from sim_ocean.model.obstacles import Obstacles


class VehicleMode(StrEnum):
    """The agent's mode, spelled as on the wire (``VehicleState.mode``)."""

    SURVEYING = "surveying"
    SURFACING = "surfacing"
    WAITING_PLAN = "waiting-plan"
    FOLLOWING = "following"
    LOST_LINK = "lost-link"
    ARRIVED = "arrived"
    HOLDING = "holding"


class MissionSettings(Protocol):
    """What the mode machine reads of the agent's settings (:class:`agents.agent.AgentSettings`)."""

    @property
    def vehicle(self) -> str: ...
    @property
    def kind(self) -> str: ...
    @property
    def full_speed(self) -> float: ...
    @property
    def guidance(self) -> GuidanceSettings: ...
    @property
    def state_period(self) -> float: ...
    @property
    def lost_link(self) -> str: ...
    @property
    def lost_link_after(self) -> float: ...
    @property
    def surface_speed(self) -> float: ...
    @property
    def recovery_at(self) -> float | None: ...


@dataclass(frozen=True, eq=False)
class AgentState:
    """Everything the mode machine remembers between ticks.

    ``book`` holds the plans (current and pending), ``track`` the one followed (from the
    current plan or the agent's own re-planning) with ``hint``, the segment guidance searches
    from; ``hold_point`` is where station is kept (set when holding starts); ``arrived_ns`` the
    arrival stamp (-1 before); ``link_lost_at`` the sim time (s) since which no coordinator has
    been alive (None while one is; 0 at the start, before any was seen); ``last_state_t`` the
    time of the last state report; the counters count plans applied and lost-link spells.
    ``hazard`` says where the active track enters a known keep-out region (None while it is
    clear), ``safe_actions`` how many spells of holding short of it began; while ``following``,
    a ``hold_point`` is where the vehicle holds short (:attr:`guarding`).
    """

    mode: VehicleMode
    book: PlanBook
    track: Track | None = None
    hint: int = 0
    hold_point: np.ndarray | None = None
    arrived_ns: int = -1
    link_lost_at: float | None = 0.0
    last_steer: Steer | None = None
    last_state_t: float = -np.inf
    plans_applied: int = 0
    lost_link_events: int = 0
    hazard: str | None = None
    safe_actions: int = 0
    escapes: int = 0                    # spells of escaping a region that came to the vehicle
    escaping: bool = False

    @property
    def guarding(self) -> bool:
        """Whether the vehicle is holding short of a keep-out region its track enters."""
        return self.mode == VehicleMode.FOLLOWING and self.hold_point is not None


@dataclass(frozen=True, eq=False)
class Tick:
    """One navigation sample as the mode machine sees it: sim time t (s), the sample's stamp
    (ns), the vehicle's position (3,) and the current at the vehicle (3,), m/s; where a
    moving rendezvous target is at t (3,), m (None: the rendezvous is a fixed point);
    ``obstacles`` the vehicle's obstacle memory at t (None: it knows of none); the other
    vehicles' last state reports from before this tick (``neighbours``); and the moving
    target's velocity at t (3,), m/s (``target_velocity``)."""

    t: float
    stamp_ns: int
    position: np.ndarray
    current: np.ndarray
    target: np.ndarray | None = None
    obstacles: Obstacles | None = None
    neighbours: tuple[Neighbour, ...] = ()
    target_velocity: np.ndarray | None = None


TARGET_CONTACT = "target"   # the moving target as a contact of the keeping-apart rule


def moving_slot(track: Track, target: np.ndarray | None) -> np.ndarray | None:
    """Where the vehicle's slot is when the rendezvous is a moving target now at ``target``
    (3,): the target's position plus the slot's offset from the plan's point; None for a
    fixed rendezvous."""
    return None if target is None else np.asarray(target, float) + track.slot_offset


# ---- actions, carried out by the shell in the order given ------------------------------------
@dataclass(frozen=True)
class PlanApplied:
    """A coordinator's plan came into force at time t (s): the local re-planning starts afresh."""

    t: float


@dataclass(frozen=True)
class LinkLost:
    """A lost-link spell begins: no coordinator for ``silent_for`` seconds, acting on ``policy``."""

    silent_for: float
    policy: str


@dataclass(frozen=True)
class Arrived:
    """Publish the arrival event (time t, s; stamp, ns)."""

    t: float
    stamp_ns: int


@dataclass(frozen=True)
class RecoveryRequested:
    """Publish the recovery request of a surfaced vehicle (time t, s; stamp, ns)."""

    t: float
    stamp_ns: int


@dataclass(frozen=True, eq=False)
class SendCommand:
    """Answer the tick with this water velocity (3,), m/s."""

    water_velocity: np.ndarray


@dataclass(frozen=True)
class ReportState:
    """A fleet state report is due (built from the new state and the navigation sample)."""


@dataclass(frozen=True)
class HoldingShort:
    """A safe-action spell begins at time t (s): the track enters a known keep-out region
    ``distance`` metres ahead (``why``) and no safe track has come."""

    t: float
    distance: float
    why: str


@dataclass(frozen=True)
class Escaping:
    """An escape begins at time t (s): a known region has the vehicle or comes to it
    (``why``); it drives out the shortest way."""

    t: float
    why: str


Action = (PlanApplied | LinkLost | Arrived | RecoveryRequested | SendCommand | ReportState
          | HoldingShort | Escaping)


@dataclass(frozen=True, eq=False)
class _Step:
    """One tick's working result: the state so far, the command and the events before it."""

    state: AgentState
    command: np.ndarray
    events: tuple[Action, ...] = field(default=())


# ---- the smaller transitions -----------------------------------------------------------------
def initial_state(settings: MissionSettings) -> AgentState:
    """The state at start: surveying when a recovery time is set, else waiting for a plan."""
    mode = VehicleMode.WAITING_PLAN if settings.recovery_at is None else VehicleMode.SURVEYING
    return AgentState(mode, PlanBook(settings.vehicle))


def offer_plan(state: AgentState, plan: Plan) -> tuple[AgentState, str | None]:
    """The state after a coordinator's ``plan`` is offered, and why it was refused (None when
    taken as pending; it comes into force at its ``valid_from`` in :func:`decide`)."""
    book, why = offer(state.book, plan)
    return replace(state, book=book), why


def link_changed(state: AgentState, alive: bool, t: float) -> AgentState:
    """The state after the set of live coordinators changed at time t (s): ``alive`` when at
    least one is; the lost-link clock starts when the last one goes."""
    if alive:
        return replace(state, link_lost_at=None)
    if state.link_lost_at is None:
        return replace(state, link_lost_at=t)
    return state


def adopt_local(state: AgentState, track: Track | None) -> AgentState:
    """Follow ``track`` from the agent's own re-planning, unless there is none or a
    coordinator's plan is pending (the coordinator's word comes first)."""
    if track is None or state.book.pending is not None:
        return state
    return replace(state, track=track, hint=0)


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


# ---- one tick --------------------------------------------------------------------------------
def decide(settings: MissionSettings, state: AgentState,
           tick: Tick) -> tuple[AgentState, tuple[Action, ...]]:
    """The state after navigation sample ``tick`` and the actions it calls for.

    Parameters
    ----------
    settings : MissionSettings
        The agent's settings (speed, guidance, lost-link policy, recovery time, ...).
    state : AgentState
        The state before the tick; not modified.
    tick : Tick
        The navigation sample: time, stamp, position and current.

    Returns
    -------
    state : AgentState
        The state after the tick.
    actions : tuple of Action
        In order: a plan applied, a lost-link spell begun, an arrival or recovery request
        (each when it happens), a state report (every ``state_period`` seconds and on every
        change of mode), and last the command answering the tick (always): the simulator has
        the tick's state report, an arrival included, by the time it counts the tick answered.
    """
    was = state.mode
    state, applied = _promote(state, tick.t)
    position = np.asarray(tick.position, float)
    current = np.asarray(tick.current, float)
    step = _by_mode(settings, state, position, current, tick.t, tick.target, tick.obstacles,
                    tick.target_velocity)
    step = _escape(settings, step, position, current, tick.t, tick.obstacles)
    step = _apart(settings, step, tick, position, current)
    actions = applied + step.events
    state = step.state
    if _report_due(settings, state, was, tick):
        state = replace(state, last_state_t=tick.t)
        actions += (ReportState(),)
    return state, actions + (SendCommand(step.command),)


def _escape(settings: MissionSettings, step: _Step, position: np.ndarray, current: np.ndarray,
            t: float, obstacles: Obstacles | None) -> _Step:
    """The step, or, when a known region has the vehicle or grows or drifts onto it and the
    vehicle is not following a clear track, the escape: full speed the shortest way out
    (:func:`agents.guidance.escape`), the hold point moved to where the vehicle is (it holds
    where it got out, not back in the region's way)."""
    state = step.state
    on_clear_track = state.mode == VehicleMode.FOLLOWING and not state.guarding
    way = None if on_clear_track else escape(position, t, obstacles, settings.full_speed,
                                             settings.guidance)
    if way is None:
        if not state.escaping:
            return step
        if state.hold_point is None or on_clear_track:
            return replace(step, state=replace(state, escaping=False))
        # Out: hold where it got out, not where it held before the region came.
        return _Step(replace(state, escaping=False, hold_point=position.copy()),
                     keep_station(position, position, current, settings.full_speed,
                                  settings.guidance.station_gain), step.events)
    events = step.events
    if not state.escaping:
        state = replace(state, escapes=state.escapes + 1)
        events += (Escaping(t, f"a known region comes to the vehicle in mode {state.mode}"),)
    hold = position.copy() if state.hold_point is not None else None
    state = replace(state, escaping=True, hold_point=hold)
    wx, wy, wz = water_heading(way[0], way[1], way[2], current[0], current[1], current[2],
                               settings.full_speed)
    return _Step(state, np.array([wx, wy, wz]), events)


def _apart(settings: MissionSettings, step: _Step, tick: Tick, position: np.ndarray,
           current: np.ndarray) -> _Step:
    """The step with its command kept apart from the neighbours and from a moving target
    (:mod:`agents.separation`). A vehicle bound for, or keeping station on, a slot that moves
    with the target predicts in the target's frame."""
    rule = settings.guidance.apart
    contacts = tick.neighbours
    if tick.target is not None and tick.target_velocity is not None:
        contacts += (Neighbour(TARGET_CONTACT, tick.t, np.asarray(tick.target, float),
                               np.asarray(tick.target_velocity, float), priority=True),)
    if not rule.active or not contacts:
        return step
    state = step.state
    on_track = state.mode in (VehicleMode.FOLLOWING, VehicleMode.ARRIVED) and state.track
    goal, frame = state.hold_point, None
    if on_track:
        assert state.track is not None
        goal = moving_slot(state.track, tick.target)
        frame = None if goal is None else tick.target_velocity
        if goal is None:
            goal = state.track.slot
    apart = keep_apart(settings.vehicle, state.mode != VehicleMode.FOLLOWING, position, current,
                       step.command, settings.full_speed, contacts, tick.t, rule, goal, frame)
    return replace(step, command=apart.water_velocity) if apart.adjusted else step


def _promote(state: AgentState, t: float) -> tuple[AgentState, tuple[Action, ...]]:
    """Bring the pending plan into force once the clock reaches its valid-from time."""
    book, applied = due(state.book, round(t * NS))
    if not applied or book.current is None:
        return replace(state, book=book), ()
    mode = state.mode if state.mode == VehicleMode.ARRIVED else VehicleMode.FOLLOWING
    hold = state.hold_point if state.mode == mode else None   # another mode's is done with
    return replace(state, book=book, track=track_of(book.current), hint=0, mode=mode,
                   hold_point=hold, plans_applied=state.plans_applied + 1), (PlanApplied(t),)


def _by_mode(settings: MissionSettings, state: AgentState, position: np.ndarray,
             current: np.ndarray, t: float, target: np.ndarray | None = None,
             obstacles: Obstacles | None = None,
             target_velocity: np.ndarray | None = None) -> _Step:
    if state.mode in (VehicleMode.SURVEYING, VehicleMode.SURFACING):
        return _survey(settings, state, position, current, t)
    if state.track is None:
        return _hold(settings, replace(state, mode=VehicleMode.WAITING_PLAN), position, current)
    if state.mode == VehicleMode.ARRIVED:
        slot = moving_slot(state.track, target)
        return _Step(state, keep_station(state.track.slot if slot is None else slot, position,
                                         current, settings.full_speed,
                                         settings.guidance.station_gain,
                                         None if slot is None else target_velocity))
    if _link_lost(settings, state, t) and settings.lost_link != "continue":
        return _lost_link(settings, state, position, current, t)
    if t < float(state.track.times[0]) - 1e-9:
        return _await_departure(settings, state, position, current)
    if state.mode in (VehicleMode.LOST_LINK, VehicleMode.HOLDING):
        state = replace(state, mode=VehicleMode.FOLLOWING, hold_point=None)
    return _follow(settings, state, position, current, t, target, obstacles, target_velocity)


def _await_departure(settings: MissionSettings, state: AgentState, position: np.ndarray,
                     current: np.ndarray) -> _Step:
    """Before the plan's departure (6.3.3): keep station at its first point, the start."""
    assert state.track is not None
    point = state.track.points[0]
    return _Step(replace(state, mode=VehicleMode.HOLDING, hold_point=point),
                 keep_station(point, position, current, settings.full_speed,
                              settings.guidance.station_gain))


def _hold(settings: MissionSettings, state: AgentState, position: np.ndarray,
          current: np.ndarray) -> _Step:
    """Keep station at the hold point, which is where the vehicle is when holding starts."""
    point = state.hold_point
    if point is None:
        point = position.copy()
        state = replace(state, hold_point=point)
    return _Step(state, keep_station(point, position, current, settings.full_speed,
                                     settings.guidance.station_gain))


def _climbing(command: np.ndarray, rate: float) -> np.ndarray:
    climb = command.copy()
    climb[2] = rate
    return climb


def _survey(settings: MissionSettings, state: AgentState, position: np.ndarray,
            current: np.ndarray, t: float) -> _Step:
    """On its own mission (kept on station here) until ``recovery_at``; then surface (an AUV
    climbs to z = 0) and ask the coordinator for recovery (Case 5.6.2-1)."""
    held = _hold(settings, state, position, current)
    if settings.recovery_at is None or t < settings.recovery_at:
        return held
    if settings.kind == "auv" and position[2] < -0.5:
        return _Step(replace(held.state, mode=VehicleMode.SURFACING),
                     _climbing(held.command, settings.surface_speed))
    return _Step(replace(held.state, mode=VehicleMode.WAITING_PLAN, hold_point=None),
                 held.command, (RecoveryRequested(t, round(t * NS)),))


def _link_lost(settings: MissionSettings, state: AgentState, t: float) -> bool:
    return (state.link_lost_at is not None and state.track is not None
            and t - state.link_lost_at >= settings.lost_link_after)


def _lost_link(settings: MissionSettings, state: AgentState, position: np.ndarray,
               current: np.ndarray, t: float) -> _Step:
    """Hold where the link was lost; under ``surface`` an AUV climbs to z = 0 as well."""
    events: tuple[Action, ...] = ()
    if state.mode != VehicleMode.LOST_LINK:
        assert state.link_lost_at is not None
        events = (LinkLost(t - state.link_lost_at, settings.lost_link),)
        state = replace(state, hold_point=position.copy(),
                        lost_link_events=state.lost_link_events + 1)
    held = _hold(settings, replace(state, mode=VehicleMode.LOST_LINK), position, current)
    command = held.command
    if settings.lost_link == "surface" and settings.kind == "auv":
        command = _climbing(command, settings.surface_speed if position[2] < -0.5 else 0.0)
    return _Step(held.state, command, events)


def _follow(settings: MissionSettings, state: AgentState, position: np.ndarray,
            current: np.ndarray, t: float, target: np.ndarray | None = None,
            obstacles: Obstacles | None = None,
            target_velocity: np.ndarray | None = None) -> _Step:
    """Steer along the track on schedule, clear of the known keep-out regions; hold short
    where the track enters one (the safe action); arrived within the acceptance radius of the
    slot (with a moving target, of the slot where it is now: near the track's end the vehicle
    aims at it)."""
    assert state.track is not None
    g = settings.guidance
    slot = moving_slot(state.track, target)
    result = steer(state.track, position, t, current, settings.full_speed, state.hint, g,
                   obstacles, slot, None if slot is None else target_velocity)
    state = replace(state, hint=result.segment, last_steer=result)
    hazard = None if result.arrived else track_hazard(state.track, position, t, state.hint,
                                                      obstacles)
    why = None if hazard is None else f"track enters keep-out region {hazard.obstacle}"
    if (hazard is not None and hazard.distance <= g.guard_distance
            and hazard.depth > g.keep_out_band):
        events: tuple[Action, ...] = ()
        if not state.guarding:
            state = replace(state, hold_point=position.copy(),
                            safe_actions=state.safe_actions + 1)
            events = (HoldingShort(t, hazard.distance, f"{why} {hazard.distance:.0f} m ahead, "
                                   f"{hazard.depth:.0f} m deep"),)
        assert state.hold_point is not None
        point = standoff(state.hold_point, t, obstacles, g)
        return _Step(replace(state, hazard=why),
                     keep_station(point, position, current, settings.full_speed,
                                  g.station_gain), events)
    if state.guarding:
        state = replace(state, hold_point=None)
    state = replace(state, hazard=why)
    met = result.arrived if slot is None else float(np.linalg.norm(
        slot[:2] - position[:2])) <= settings.guidance.acceptance_radius
    if not met:
        return _Step(state, result.water_velocity)
    stamp = round(t * NS)
    return _Step(replace(state, mode=VehicleMode.ARRIVED, arrived_ns=stamp),
                 result.water_velocity, (Arrived(t, stamp),))


def _report_due(settings: MissionSettings, state: AgentState, was: VehicleMode,
                tick: Tick) -> bool:
    """A state report every ``state_period`` seconds of sim time and on every change of mode."""
    period_ns = round(settings.state_period * NS)
    return (tick.stamp_ns % period_ns == 0 or state.mode != was
            or tick.t - state.last_state_t >= settings.state_period - 1e-9)
