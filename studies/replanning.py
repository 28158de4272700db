"""Chapter 4 reproduction: on-line re-planning against the reactive baseline (cases 4-1..4-5,
the Monte Carlo studies of 4.5 at reduced run counts, the adaptive opening angle of 6.3.2).

A *mission* (:func:`run_mission`) plays the planning cycle of 4.2 in a continuously changing
true ocean: the off-line plan (50 iterations), then every refresh period dt the vehicle follows
the committed section while the planner, given the field at that time held constant with an
H-ADCP profile ahead of the vehicle blended in, the obstacles its sensor sees and the target's
measured state, re-plans from the section's end (10 iterations). Two clocks are kept, as in
Figures 4.6-4.10: the travel time the planner expects ("-S": the planned durations of the
sections) and the time actually taken following the same sections through the true field
("-R"). Both schemes see the same truth (same seeds), so their difference is the planner's.

Keeping out (issue 15): the vehicle's sensor sweeps every ``sense_period`` from where it really
is (along the track at the true clock), it remembers what it detected (its uncertainty growing
since last seen), re-checks what it will drive until the next plan and, when that became
unsafe, re-plans at once or holds position against the current until a safe plan arrives
(:class:`~coordinator.planning.replanning.SafetySettings`); every plan it adopts is checked
first. The measure is the metres driven inside TRUE keep-out regions
(:func:`~sim_ocean.model.obstacles.metres_inside`), and the verdicts count a collision or a
non-arrival as a failure and use paired tests (:mod:`studies.significance`).

Run alone: ``python -m studies.replanning --out docs/replanning-reproduction.md`` (``--json
FILE`` for every mission's figures, ``--no-guard`` for the thesis's cycle, ``--jobs N``);
:func:`replanning_report` returns the markdown section.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace
from itertools import pairwise
from pathlib import Path

import numpy as np

from coordinator.planning.replanning import (Replan, ReplanProblem, ReplanSettings,
                                             ReplanState, ReplanStatus, SafeAction, SafetySettings,
                                             check_ahead, committed_section,
                                             escape_heading, follow,
                                             planning_obstacles, replan, section_safe,
                                             timed_point)
from fleet.errors import FleetInputError
from fleet.outputs import output_file
from fleet.random_streams import Stream, stream
from fleet.scenario.reader import load_scenario
from fleet.scenario.specs import Scenario
from fleet.scenario.studies import ReplanningSpec, load_replanning
from fleet.scenario.world import build_world
from sim_ocean.model.measurement import BlendSettings, Forecast, assimilate, hadcp_profile, snapshot
from sim_ocean.model.obstacles import Obstacles, metres_inside, propagate
from sim_ocean.model.picture import ObstaclePicture, ObstacleTrack, obstacles_at
from sim_ocean.model.sensors import visible_obstacles
from sim_ocean.model.target import MovingTarget
from sim_ocean.model.target import step as step_target
from sim_ocean.model.world import World
from studies.significance import PairedComparison, compare

CASES = ("4-1", "4-2", "4-3", "4-4", "4-5")
SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios" / "thesis"
# Random streams of a mission (beside the scenario's ocean/terrain/planner streams).


@dataclass(frozen=True, eq=False)
class Mission:
    """One mission's outcome: simulated ("-S") and executed ("-R") travel times (s), whether
    the vehicle got there, metres of the executed track in violation (true obstacles, land),
    cycles, miss distance to the true target, rejected measurements, the best fitness per
    iteration (expected total time: elapsed + the plan's remaining), and every cycle's plan.

    Issue 15 adds: ``inside``, the metres driven inside TRUE keep-out regions
    (:func:`~sim_ocean.model.obstacles.metres_inside`, the truth of each sensing step);
    ``urgent``, the re-plans a re-check triggered (a detection or growth that made the
    committed section unsafe); ``holds`` and ``held``, how often and how long (s) the vehicle
    held position against the current waiting for a safe plan; ``response``, the longest time
    (s) from an unsafe re-check to following a safe plan; ``escapes``, the seconds of holding
    spent turning away from a region that came to the vehicle."""

    scheme: str
    adaptive: bool
    simulated: float
    executed: float
    arrived: bool
    violation: float
    cycles: int
    miss: float
    rejected: int
    history: np.ndarray
    plans: tuple[Replan, ...]
    track: np.ndarray
    inside: float = 0.0
    urgent: int = 0
    holds: int = 0
    held: float = 0.0
    response: float = 0.0
    escapes: int = 0

    @property
    def collided(self) -> bool:
        """Drove any distance inside a true keep-out region."""
        return self.inside > 0.0

    @property
    def succeeded(self) -> bool:
        """Arrived without driving into a true keep-out region (the verdicts' success)."""
        return self.arrived and not self.collided


class _Memory:
    """What the vehicle knows of the obstacles (4.4.5): every obstacle it has detected, with
    the state measured when it was last in range, predicted since by (2-10)'s deterministic
    part (the centre moves on at its measured velocity, the uncertainty keeps growing): the
    tracks of an obstacle picture (:mod:`sim_ocean.model.picture`), one per true obstacle (the
    study knows which it saw, so it needs no association), with the truth's keep-out factor."""

    def __init__(self, sensor_range: float | None, keep_out_sigmas: float) -> None:
        self.range = sensor_range
        self.keep_out_sigmas = keep_out_sigmas
        self.tracks: dict[int, ObstacleTrack] = {}     # by the true obstacle's index

    def sense(self, truth: Obstacles, position: np.ndarray, t: float) -> None:
        """A sensor sweep at true time ``t`` (the truth's ``t0``) from where the vehicle is:
        obstacles whose keep-out edge is within range
        (:func:`~sim_ocean.model.sensors.visible_obstacles`) are measured (their true
        state)."""
        if len(truth) == 0:
            return
        hit = (range(len(truth)) if self.range is None
               else visible_obstacles(truth, position, truth.t0, self.range))
        for i in hit:
            self.tracks[int(i)] = ObstacleTrack(f"obstacle{i}", truth.position[i],
                                                truth.velocity[i], float(truth.sigma[i]),
                                                float(truth.sigma_growth[i]), t)

    def known(self, t: float) -> Obstacles:
        """The remembered obstacles, predicted to time ``t``
        (:func:`~sim_ocean.model.picture.obstacles_at`)."""
        tracks = tuple(self.tracks[i] for i in sorted(self.tracks))
        return obstacles_at(ObstaclePicture(tracks, self.keep_out_sigmas), t)


def _target(spec: ReplanningSpec) -> MovingTarget | None:
    t = spec.target
    if t is None:
        return None
    return MovingTarget(t.position, t.speed, t.heading, t.turn_rate, t.speed_noise, t.heading_noise)


def _piece(points: np.ndarray, times: np.ndarray, ta: float, tb: float
           ) -> tuple[np.ndarray, np.ndarray]:
    """The part of a timed track driven between ta and tb."""
    inner = (times > ta) & (times < tb)
    return (np.vstack([timed_point(points, times, ta), points[inner],
                       timed_point(points, times, tb)]),
            np.concatenate([[ta], times[inner], [tb]]))


def _remaining(points: np.ndarray, executed: np.ndarray, planned: np.ndarray, t: float
               ) -> tuple[np.ndarray, np.ndarray]:
    """What the vehicle will still drive of a section from true time t: from where it really
    is (the executed clock), at the times it predicts (the planned clock, from t)."""
    ahead = executed > t
    here = np.interp(t, executed, planned)
    return (np.vstack([timed_point(points, executed, t), points[ahead]]),
            t + np.concatenate([[here], planned[ahead]]) - here)


DEFAULT_SAFETY = SafetySettings()


class _Play:
    """One mission being played (:func:`run_mission`): the truth, what the vehicle knows, its
    plan and the two clocks."""

    def __init__(self, scenario: Scenario, spec: ReplanningSpec, scheme: str,
                 adaptive: bool | None, truth: World, run: int,
                 safety: SafetySettings | None) -> None:
        self.spec, self.truth = spec, truth
        self.guard = safety is not None
        self.safety = safety if safety is not None else DEFAULT_SAFETY
        v = scenario.vehicles[0]
        self.speed = v.speed
        self.start = np.asarray(v.start, dtype=float)
        self.goal_point = np.asarray(scenario.rendezvous.point, dtype=float)
        self.target = _target(spec)
        p = scenario.planner
        self.settings = ReplanSettings(
            control_points=p.path.control_points, samples=p.path.samples, order=p.path.order,
            per_shell=p.path.per_shell, population=p.budget.population,
            iterations=spec.cycle_iterations, initial_iterations=spec.initial_iterations,
            scheme=scheme, opening_angle=p.path.opening_angle,
            adaptive_angle=spec.adaptive_angle if adaptive is None else adaptive,
            narrowest_angle=min(spec.narrowest_angle, p.path.opening_angle), beta=p.budget.beta)
        self.world_rng = stream(scenario.seed, Stream.MISSION, run, 0)
        self.sensor_rng = stream(scenario.seed, Stream.MISSION, run, 1)
        self.planner_rng = stream(scenario.seed, Stream.MISSION, run, 2)
        self.obstacles = replace(truth.obstacles, t0=0.0)
        self.memory = _Memory(spec.sensor_range, self.obstacles.keep_out_sigmas)
        self.forecast = Forecast(snapshot(truth.currents, 0.0))
        self.track: list[np.ndarray] = [self.start[None]]
        self.plans: list[Replan] = []
        self.history: list[np.ndarray] = []
        self.inside = self.held = self.violation = 0.0
        self.sim_clock = self.now = self.response = 0.0
        self.holds = self.cycles = self.urgent = self.escapes = 0
        self.position = self.start
        self.waiting: float | None = None     # when the way ahead was found unsafe

    # -- the truth ------------------------------------------------------------------------------

    def advance(self, step: float, points: np.ndarray, times: np.ndarray) -> None:
        """The truth moves on by ``step`` s while the vehicle drives ``points`` at ``times``:
        the metres inside true keep-out regions are counted with the truth of the step (exact:
        within one step the truth moves linearly), then the truth's obstacles random-walk
        (X of (2-10), given per refresh period dt, so sqrt(step / dt) of it per step) and the
        target moves (2-12..2-15)."""
        if len(self.obstacles):
            self.inside += metres_inside(points, times, self.obstacles)
            noise = self.spec.obstacle_velocity_noise * math.sqrt(step /
                                                                  self.spec.refresh_period)
            self.obstacles = propagate(self.obstacles, step, noise, self.world_rng)
        if self.target is not None:
            self.target = step_target(self.target, step, self.world_rng)

    def drive(self, points: np.ndarray, times: np.ndarray, until: float) -> None:
        """Drive a timed track from now to ``until`` (true times), sensing every
        ``sense_period`` from where the vehicle really is."""
        while self.now < until - 1e-9:
            nxt = min(self.now + self.safety.sense_period, until)
            piece = _piece(points, times, self.now, nxt)
            self.advance(nxt - self.now, *piece)
            self.track.append(piece[0][1:])
            self.now = nxt
            self.position = timed_point(points, times, nxt)
            self.memory.sense(self.obstacles, self.position, nxt)

    def hold(self, duration: float) -> None:
        """Hold position against the true current for ``duration`` s (1 s steps): the vehicle
        stems the current at up to full speed and drifts with what it cannot stem; where a
        known region would come within ``plan_margin`` of it (it moves, it grows), it turns
        away from it at full speed instead (:func:`escape_heading`)."""
        pts, ts = [self.position], [self.now]
        steps = max(1, math.ceil(duration - 1e-9))
        known = self.memory.known(self.now)
        for _ in range(steps):
            c = self.truth.currents.sample(pts[-1][None], ts[-1])[0, :self.position.size]
            away = escape_heading(pts[-1], ts[-1], known, self.safety) if self.guard else 0.0
            if np.any(away):
                ground = c + self.speed * away
                self.escapes += 1
            else:
                over = max(float(np.linalg.norm(c)) - self.speed, 0.0)
                ground = c * (over / float(np.linalg.norm(c))) if over > 0 else np.zeros_like(c)
            pts.append(pts[-1] + duration / steps * ground)
            ts.append(ts[-1] + duration / steps)
        self.drive(np.array(pts), np.array(ts), self.now + duration)
        self.sim_clock += duration
        self.held += duration
        self.holds += 1

    # -- the planner ----------------------------------------------------------------------------

    def problem(self, position: np.ndarray, look_from: np.ndarray, heading: np.ndarray,
                t_plan: float, t_known: float) -> ReplanProblem:
        """A cycle's inputs: the H-ADCP measured at ``look_from`` along ``heading`` (what the
        vehicle drives) at true time ``t_known``, the obstacles and target known then; the
        plan starts at ``position`` at ``t_plan``."""
        truth = self.truth
        fc = replace(self.forecast, currents=snapshot(truth.currents, t_known))
        if not np.any(heading):
            heading = self.goal(t_known) - look_from
        profile = hadcp_profile(truth.currents, look_from, heading, t_known,
                                self.spec.hadcp_range, self.spec.hadcp_bins,
                                self.sensor_rng if self.spec.measurement_noise else None)
        profile = replace(profile, time=0.0)          # the forecast is static: blend at its t
        self.forecast = assimilate(fc, profile, BlendSettings())
        known = self.memory.known(t_known)
        if self.guard:
            known = planning_obstacles(known, self.safety)
        goal = self.goal_point if self.target is None else self.target
        world = World(self.forecast.currents, known, truth.terrain, truth.lower, truth.upper,
                      truth.terrain_clearance)
        return ReplanProblem(world, position, t_plan, goal, self.speed)

    def goal(self, t: float) -> np.ndarray:
        if self.target is None:
            return self.goal_point
        return np.asarray(self.target.predict(t))[:self.start.size]

    def replan(self, problem: ReplanProblem, state: ReplanState | None) -> Replan:
        plan = replan(problem, state, self.settings, self.planner_rng)
        self.plans.append(plan)
        self.history.append(self.sim_clock + plan.history)
        return plan

    # -- the mission ----------------------------------------------------------------------------

    def play(self) -> bool:
        """Plan off-line, then drive, re-check and re-plan until the goal (True), or until
        ``max_cycles`` cycles or their time (``max_cycles`` dt, holds included) have passed
        (False)."""
        self.memory.sense(self.obstacles, self.start, 0.0)
        plan = self.replan(self.problem(self.start, self.start, np.zeros_like(self.start),
                                        0.0, 0.0), None)
        give_up = self.spec.max_cycles * self.spec.refresh_period     # the cycles' time
        while self.cycles < self.spec.max_cycles and self.now < give_up:
            if plan.status == ReplanStatus.ARRIVED:
                return True
            if plan.status == ReplanStatus.INFEASIBLE and not self.guard:
                return False
            final = plan.travel_time <= self.spec.refresh_period * (1 + 1e-9)
            section, times = ((plan.path, plan.times) if final
                              else committed_section(plan, self.spec.refresh_period))
            planned = times - times[0] + self.now           # the plan's clock, from now
            if self.guard and (plan.status == ReplanStatus.INFEASIBLE or not section_safe(
                    section, planned, self.memory.known(self.now), self.safety)):
                # no safe plan: hold position against the current until one arrives
                self.waiting = self.now if self.waiting is None else self.waiting
                self.hold(self.safety.latency)
                plan = self.urgent_plan(plan, self.position, np.zeros_like(self.position),
                                        self.now - self.safety.latency)
                continue
            if self.waiting is not None:
                self.response = max(self.response, self.now - self.waiting)
                self.waiting = None
            done, plan = self.follow_section(plan, section, planned, final)
            if done:
                return True
        return False

    def urgent_plan(self, plan: Replan, look: np.ndarray, heading: np.ndarray,
                    t_known: float) -> Replan:
        """A re-plan out of cycle, from where the vehicle is now, with what it knew at
        ``t_known`` (the plan was computed since). The first goes on from the plan's state (its
        shells and population, per the scheme); when the vehicle is still waiting for a safe
        plan after that, the planner starts afresh about the vehicle (new shells from its
        position with every control point, the off-line budget): the trimmed shells of a
        mission's end may leave no room to go round a region found on the way."""
        self.urgent += 1
        fresh = self.waiting is not None and self.now - self.waiting > self.safety.latency + 1e-9
        return self.replan(self.problem(self.position, look, heading, self.now, t_known),
                           None if fresh else plan.state)

    def follow_section(self, plan: Replan, section: np.ndarray, planned: np.ndarray,
                       final: bool) -> tuple[bool, Replan]:
        """Drive a committed section (the whole rest of the plan when ``final``), re-checking
        what lies ahead after every sensor sweep; returns (arrived, the next plan)."""
        truth = self.truth
        executed = World(truth.currents, self.obstacles, truth.terrain, truth.lower,
                         truth.upper, truth.terrain_clearance)
        t_start = knew = self.now
        exec_times, _ = follow(section, plan.speed, executed, t_start)
        t_end = float(exec_times[-1])
        check = None
        while self.now < t_end - 1e-9:
            self.drive(section, exec_times, min(self.now + self.safety.sense_period, t_end))
            if self.guard and self.now < t_end - 1e-9:
                ahead, ahead_t = _remaining(section, exec_times, planned, self.now)
                check = check_ahead(ahead, ahead_t, self.memory.known(self.now), self.safety)
                if check.action != SafeAction.CONTINUE:
                    break
                check = None
        if check is None:                                   # driven to the section's end
            self.sim_clock += float(planned[-1] - planned[0])
            self.violation += follow(section, plan.speed, executed, t_start)[1]
            self.position = section[-1]
            if final:
                return True, plan
            # While the vehicle followed the section, the planner re-planned from its end with
            # what was known when the section began (4.2); the plan is re-checked on arrival.
            self.cycles += 1
            return False, self.replan(self.problem(section[-1], section[0],
                                                   section[-1] - section[0],
                                                   float(planned[-1]), knew), plan.state)
        # What lies ahead became unsafe (a detection, a region grown): re-plan at once.
        self.waiting = self.now
        driven, _ = _piece(section, exec_times, t_start, self.now)
        self.violation += follow(driven, plan.speed, executed, t_start)[1]
        trigger, look, heading = self.now, self.position, ahead[-1] - ahead[0]
        before = float(np.interp(self.now, exec_times, planned))
        if check.action == SafeAction.REPLAN:               # drive on while it is computed
            self.drive(section, exec_times, min(check.start_time, t_end))
            self.sim_clock += float(np.interp(self.now, exec_times, planned)) - planned[0]
            if self.now < check.start_time - 1e-9:          # the section ended first
                self.hold(check.start_time - self.now)
        else:                                               # hold until the plan arrives
            self.sim_clock += before - planned[0]
            self.hold(self.safety.latency)
        return False, self.urgent_plan(plan, look, heading, trigger)


def run_mission(scenario: Scenario, spec: ReplanningSpec, scheme: str = "replan",
                adaptive: bool | None = None, truth: World | None = None,
                run: int = 0, safety: SafetySettings | None = DEFAULT_SAFETY) -> Mission:
    """Play one mission (module docstring). ``truth`` is the scenario's world (time-varying
    currents, obstacles at t = 0, terrain) unless given; ``run`` picks the mission's random
    streams (the truth's obstacle and target walks, the H-ADCP errors; the planner's).

    With ``safety`` (the default) the vehicle senses every ``sense_period`` from where it
    really is, re-checks what it will drive until the next plan (:func:`check_ahead`), re-plans
    at once when that became unsafe and holds position against the current until a safe plan
    arrives (:func:`section_safe`); its planner avoids the known regions widened by
    ``plan_margin``. ``safety=None`` is the thesis's cycle with the same sensing: the committed
    section is followed whatever the vehicle detects on it."""
    play = _Play(scenario, spec, scheme, adaptive,
                 truth if truth is not None else build_world(scenario), run, safety)
    arrived = play.play()
    end = np.concatenate(play.track)[-1]
    miss = 0.0
    if play.target is not None:
        miss = float(np.linalg.norm(play.target.predict(play.target.t0) - end[:2]))
    return Mission(scheme, play.settings.adaptive_angle, play.sim_clock, play.now, arrived,
                   play.violation, play.cycles, miss, play.forecast.rejected,
                   np.concatenate(play.history), tuple(play.plans), np.concatenate(play.track),
                   play.inside, play.urgent, play.holds, play.held, play.response, play.escapes)


def load_case(case: str) -> tuple[Scenario, ReplanningSpec]:
    path = SCENARIOS / f"case-{case}.toml"
    scenario = load_scenario(path)
    spec = load_replanning(path)
    assert spec is not None, f"{path} has no [replanning] table"
    return scenario, spec


def _fmt(x: float) -> str:
    return f"{x:,.1f}" if math.isfinite(x) else "n/a"


def _margin(a: float, b: float) -> str:
    """How much shorter a is than b, in s and %."""
    return f"{b - a:+.1f} s ({(b - a) / b * 100:+.1f} %)"


# -- running many missions (in this process, or over --jobs worker processes) -------------------

#: The labels of a case's rows: (label, scheme, adaptive angle).
CASE_LABELS = (("replan", "replan", False), ("reactive", "reactive", False),
               ("adaptive", "replan", True), ("reactive-adaptive", "reactive", True))

_CASE_TRUTH: dict = {}


def _task(task: tuple) -> Mission:
    """One mission of the report, named by (case or (study index, value), scheme, adaptive,
    run, guard), rebuilt from the scenario files so that a worker process needs nothing else;
    the plans, track and history are dropped (the report does not use them)."""
    where, scheme, adaptive, run, guard = task
    safety = DEFAULT_SAFETY if guard else None
    if isinstance(where, str):
        if where not in _CASE_TRUTH:
            _CASE_TRUTH.clear()
            scenario, spec = load_case(where)
            _CASE_TRUTH[where] = (scenario, spec, build_world(scenario))
        scenario, spec, truth = _CASE_TRUTH[where]
    else:
        index, value = where
        study = STUDIES[index]
        base, spec = load_case(study.case)
        scenario, spec = study.apply(base, spec, value, run)
        truth = _truth(scenario)
    m = run_mission(scenario, spec, scheme, adaptive, truth, run, safety)
    return replace(m, plans=(), track=m.track[-1:], history=np.zeros(0))


def _run(tasks: list[tuple], jobs: int) -> Iterator[Mission]:
    """The missions of ``tasks`` in order, as they finish, over ``jobs`` processes (1: this
    one)."""
    if jobs <= 1:
        yield from map(_task, tasks)
        return
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor
    # spawned, not forked: the numba kernels' OpenMP runtime does not survive a fork
    with ProcessPoolExecutor(max_workers=jobs,
                             mp_context=multiprocessing.get_context("spawn")) as pool:
        yield from pool.map(_task, tasks, chunksize=max(1, len(tasks) // (8 * jobs)))


def case_rows(runs: int = 3, say: Callable[[str], None] = print, jobs: int = 1,
              guard: bool = True) -> list[dict]:
    """Cases 4-1..4-5: each scheme (and the adaptive angle) over ``runs`` seeds of the
    planner and sensor streams, one truth per case."""
    tasks = [(case, scheme, adaptive, r, guard) for case in CASES
             for _, scheme, adaptive in CASE_LABELS for r in range(runs)]
    missions = _run(tasks, jobs)
    rows = []
    for case in CASES:
        row: dict = {"case": case}
        for label, _, _ in CASE_LABELS:
            row[label] = [next(missions) for _ in range(runs)]
        say(f"case {case}: replan R {np.mean([m.executed for m in row['replan']]):.1f} s, "
            f"reactive R {np.mean([m.executed for m in row['reactive']]):.1f} s, inside "
            f"{sum(m.inside for m in row['replan']):.1f} / "
            f"{sum(m.inside for m in row['reactive']):.1f} m")
        rows.append(row)
    return rows


def _mean(ms: list[Mission], key: str) -> float:
    return float(np.mean([getattr(m, key) for m in ms])) if ms else math.nan


def _paired(a: list[Mission], b: list[Mission]) -> tuple[list[Mission], list[Mission]]:
    """The runs in which both missions reached the goal (the means compare like with like)."""
    keep = [(x, y) for x, y in zip(a, b, strict=False) if x.arrived and y.arrived]
    return [x for x, _ in keep], [y for _, y in keep]


def paired_test(a: list[Mission], b: list[Mission]) -> PairedComparison:
    """:func:`studies.significance.compare` of two methods' missions on the same instances:
    a failure is a mission that did not arrive or drove into a true keep-out region; times
    are the executed (-R) ones."""
    return compare(np.array([m.executed for m in a]), np.array([m.executed for m in b]),
                   np.array([m.succeeded for m in a]), np.array([m.succeeded for m in b]))


def _p(x: float) -> str:
    return "n/a" if not math.isfinite(x) else (f"{x:.2g}" if x < 0.001 else f"{x:.3f}")


def _safety_cells(a: list[Mission], b: list[Mission]) -> str:
    """Inside keep-out (total and worst), failures, re-plans out of cycle, time held, and the
    paired test, PRP / RPP."""
    c = paired_test(a, b)
    return (f"{sum(m.inside for m in a):.1f} / {sum(m.inside for m in b):.1f} | "
            f"{max((m.inside for m in a), default=0):.1f} / "
            f"{max((m.inside for m in b), default=0):.1f} | "
            f"{c.failures_a} / {c.failures_b} | "
            f"{sum(m.urgent for m in a)} / {sum(m.urgent for m in b)} | "
            f"{_mean(a, 'held'):.0f} / {_mean(b, 'held'):.0f} | "
            f"{c.both_succeeded} | {_fmt(c.median_difference)} | {_p(c.wilcoxon_p)} | "
            f"{_p(c.mcnemar_p)} | {c.verdict}")


_SAFETY_HEAD = ("inside keep-out m PRP / RPP (total) | worst mission m | failures PRP / RPP | "
                "re-plans out of cycle | held s (mean) | pairs both succeeded | median R "
                "PRP - RPP s | Wilcoxon p | McNemar p | paired verdict (PRP vs RPP)")


def _case_table(rows: list[dict]) -> list[str]:
    out = ["| case | PRP-S | PRP-R | RPP-S | RPP-R | re-plan better by (R) | wins (R) | "
           "collision m PRP / RPP | PRP adaptive R | adaptive better by (R) | RPP adaptive R | "
           "adaptive better by (R) | thesis PRP-R / RPP-R |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    thesis = {"4-1": "320 / 330", "4-2": "lower (no figure)", "4-3": "263 / 292",
              "4-4": "325 / 376", "4-5": "58 s (17 %) lower"}
    for row in rows:
        rp, rc = _paired(row["replan"], row["reactive"])
        ad, fx = _paired(row["adaptive"], row["replan"])
        rad, rfx = _paired(row["reactive-adaptive"], row["reactive"])
        wins = sum(a.executed < b.executed for a, b in zip(rp, rc, strict=False))
        n = len(row["replan"])
        out.append(f"| {row['case']} | {_fmt(_mean(rp, 'simulated'))} | "
                   f"{_fmt(_mean(rp, 'executed'))} "
                   f"| {_fmt(_mean(rc, 'simulated'))} | {_fmt(_mean(rc, 'executed'))} | "
                   f"{_margin(_mean(rp, 'executed'), _mean(rc, 'executed'))} | {wins}/{len(rp)}"
                   f"{'' if len(rp) == n else f' ({n - len(rp)} not arrived)'} | "
                   f"{_mean(row['replan'], 'violation'):.0f} / "
                   f"{_mean(row['reactive'], 'violation'):.0f} | "
                   f"{_fmt(_mean(ad, 'executed'))} | "
                   f"{_margin(_mean(ad, 'executed'), _mean(fx, 'executed'))} | "
                   f"{_fmt(_mean(rad, 'executed'))} | "
                   f"{_margin(_mean(rad, 'executed'), _mean(rfx, 'executed'))} | "
                   f"{thesis[row['case']]} |")
    out += ["", "Keep-out and the paired test per case (PRP = re-planning, RPP = reactive, both "
            "at the fixed angle; `--json` has every label's missions):", "",
            f"| case | {_SAFETY_HEAD} |", "|---|" + "---|" * 10]
    for row in rows:
        out.append(f"| {row['case']} | {_safety_cells(row['replan'], row['reactive'])} |")
    return out


@dataclass(frozen=True)
class Study:
    """One Monte Carlo study of 4.5: a name, the values swept and how a value changes the case."""

    name: str
    case: str
    values: tuple
    label: str
    apply: Callable[[Scenario, ReplanningSpec, object, int], tuple[Scenario, ReplanningSpec]]


def _random_obstacles(scenario: Scenario, count: int, run: int) -> Obstacles:
    """``count`` obstacles placed at random between start and goal (4.5.1), away from both."""
    rng = stream(scenario.seed, Stream.MISSION, 1000 + run, count)
    pos = rng.uniform(80.0, 440.0, size=(count, 2))
    vel = rng.uniform(-0.05, 0.05, size=(count, 2))
    sigma = rng.uniform(8.0, 15.0, size=count)
    growth = rng.uniform(0.005, 0.035, size=count)
    return Obstacles(pos, vel, sigma, growth, keep_out_sigmas=scenario.planner.keep_out_sigmas)


def _with_obstacles(s, spec, count, run):
    return (replace(s, seed=s.seed + 100 * run, obstacles=_random_obstacles(s, int(count), run)),
            spec)


def _with_target_noise(s, spec, noise, run):
    t = replace(spec.target, speed_noise=float(noise), heading_noise=float(noise))
    return replace(s, seed=s.seed + 100 * run), replace(spec, target=t)


def _with_drift(s, spec, rate, run):
    vo = s.ocean.vortices
    drift = replace(vo.drift, centre=float(rate), circulation=0.004 * float(rate),
                    core_radius=0.1 * float(rate))
    ocean = replace(s.ocean, vortices=replace(vo, drift=drift))
    return replace(s, seed=s.seed + 100 * run, ocean=ocean), spec


def _with_refresh(s, spec, period, run):
    return replace(s, seed=s.seed + 100 * run), replace(spec, refresh_period=float(period))


STUDIES = (
    Study("4.5.1 number of obstacles", "4-1", (1, 4, 7, 10), "obstacles", _with_obstacles),
    Study("4.5.2 moving target (speed and heading noise)", "4-3", (0.005, 0.02, 0.035, 0.05),
          "noise", _with_target_noise),
    Study("4.5.3 rate of change of the currents", "4-1", (0.1, 0.4, 0.7, 1.0),
          "centre drift m/s", _with_drift),
    Study("4.5.4 refresh period", "4-1", (128.0, 64.0, 32.0, 16.0), "dt s", _with_refresh),
)


_CURRENTS: dict = {}


def _truth(scenario: Scenario) -> World:
    """The scenario's world; the currents (the costly part) are kept for the last ocean, so
    that runs differing only in obstacles, target or refresh period share them."""
    key = (scenario.seed, scenario.ocean)
    if key not in _CURRENTS:
        _CURRENTS.clear()
        _CURRENTS[key] = build_world(replace(scenario, obstacles=Obstacles.none()))
    world = _CURRENTS[key]
    return replace(world, obstacles=scenario.obstacles)


def monte_carlo(runs: int = 6, say: Callable[[str], None] = print, obstacle_runs: int | None = None,
                jobs: int = 1, guard: bool = True) -> list[dict]:
    """Every study of :data:`STUDIES` at ``runs`` runs per value (4.5.1, the study with
    obstacles, at ``obstacle_runs``, default ``runs``), both schemes on each truth."""
    out = []
    for index, study in enumerate(STUDIES):
        n = obstacle_runs if index == 0 and obstacle_runs is not None else runs
        tasks = [((index, value), scheme, False, r, guard) for r in range(n)
                 for value in study.values for scheme in ("replan", "reactive")]
        missions = _run(tasks, jobs)
        cells: dict = {value: ([], []) for value in study.values}
        for _ in range(n):
            for value in study.values:
                cells[value][0].append(next(missions))
                cells[value][1].append(next(missions))
        for value, (rp, rc) in cells.items():
            out.append({"study": study.name, "label": study.label, "value": value,
                        "replan": rp, "reactive": rc})
            say(f"{study.name} {study.label}={value}: replan R {_mean(rp, 'executed'):.1f}, "
                f"reactive R {_mean(rc, 'executed'):.1f}, inside "
                f"{sum(m.inside for m in rp):.1f} / {sum(m.inside for m in rc):.1f} m")
    return out


def _mc_table(rows: list[dict]) -> list[str]:
    out = []
    study = None
    for row in rows:
        if row["study"] != study:
            study = row["study"]
            out += ["", f"**{study}**", "",
                    f"| {row['label']} | PRP-S | PRP-R | RPP-S | RPP-R | R: re-plan better by | "
                    "R wins | sd PRP-R / RPP-R | collision m PRP / RPP | not arrived PRP / RPP | "
                    f"runs | {_SAFETY_HEAD} |",
                    "|---|---|---|---|---|---|---|---|---|---|---|" + "---|" * 10]
        rp, rc = _paired(row["replan"], row["reactive"])
        wins = sum(a.executed < b.executed for a, b in zip(rp, rc, strict=False))
        sd = f"{np.std([m.executed for m in rp]):.1f} / {np.std([m.executed for m in rc]):.1f}"
        lost = (f"{sum(not m.arrived for m in row['replan'])} / "
                f"{sum(not m.arrived for m in row['reactive'])}")
        out.append(f"| {row['value']} | {_fmt(_mean(rp, 'simulated'))} | "
                   f"{_fmt(_mean(rp, 'executed'))} "
                   f"| {_fmt(_mean(rc, 'simulated'))} | {_fmt(_mean(rc, 'executed'))} | "
                   f"{_margin(_mean(rp, 'executed'), _mean(rc, 'executed'))} | {wins}/{len(rp)} | "
                   f"{sd} | {_mean(row['replan'], 'violation'):.0f} / "
                   f"{_mean(row['reactive'], 'violation'):.0f} | {lost} | "
                   f"{len(row['replan'])} | {_safety_cells(row['replan'], row['reactive'])} |")
    return out


_CLAIM = {"better": "confirmed", "worse": "refuted", "mixed": "mixed",
          "no significant difference": "not significant"}


def _pooled(case_rows_: list[dict], mc_rows: list[dict], a: str = "replan",
            b: str = "reactive", mc: bool = True) -> PairedComparison:
    """The paired test over every case run and (``mc``) every Monte Carlo mission."""
    xs = [m for r in case_rows_ for m in r[a]] + ([m for r in mc_rows for m in r[a]] if mc else [])
    ys = [m for r in case_rows_ for m in r[b]] + ([m for r in mc_rows for m in r[b]] if mc else [])
    return paired_test(xs, ys)


def _keep_out_line(case_rows_: list[dict], mc_rows: list[dict]) -> str:
    def total(rows: list[dict], labels: tuple[str, ...]) -> tuple[float, int, int]:
        ms = [m for r in rows for lab in labels for m in r.get(lab, [])]
        return sum(m.inside for m in ms), sum(m.collided for m in ms), len(ms)

    c = total(case_rows_, tuple(lab for lab, _, _ in CASE_LABELS))
    o = total([r for r in mc_rows if r["study"].startswith("4.5.1")], ("replan", "reactive"))
    a = total(mc_rows, ("replan", "reactive"))
    return (f"- **Metres driven inside true keep-out regions (goal 0):** cases 4-1..4-5 "
            f"{c[0]:.1f} m ({c[1]} of {c[2]} missions, every label); 4.5.1's random "
            f"obstacles {o[0]:.1f} m ({o[1]} of {o[2]} missions, both schemes); every Monte "
            f"Carlo mission {a[0]:.1f} m ({a[1]} of {a[2]}).")


def _verdict(case_rows_: list[dict], mc_rows: list[dict]) -> list[str]:
    paired_cases = [_paired(r["replan"], r["reactive"]) for r in case_rows_]
    cases_won = sum(_mean(a, "executed") < _mean(b, "executed") for a, b in paired_cases)
    pairs = [(a.executed, b.executed) for row in mc_rows
             for a, b in zip(*_paired(row["replan"], row["reactive"]), strict=False)]
    wins = sum(a < b for a, b in pairs)
    margin = np.mean([(b - a) / b for a, b in pairs]) * 100 if pairs else float("nan")
    adaptive = [tuple(_mean(x, "executed") for x in _paired(r["adaptive"], r["replan"]))
                for r in case_rows_]
    ad_wins = sum(a < f for a, f in adaptive)
    reactive = [tuple(_mean(x, "executed") for x in _paired(r["reactive-adaptive"], r["reactive"]))
                for r in case_rows_]
    rad_wins = sum(a < f for a, f in reactive)
    pooled = _pooled(case_rows_, mc_rows)
    claim = _CLAIM[pooled.verdict]
    ad = _pooled(case_rows_, mc_rows, "adaptive", "replan", mc=False)
    rad = _pooled(case_rows_, mc_rows, "reactive-adaptive", "reactive", mc=False)
    return [f"- **Re-planning beats reactive at equal compute: {claim}** (paired over "
            f"{pooled.pairs} missions, the cases' runs and every Monte Carlo mission: failures "
            f"(not arrived, or any metres inside a true keep-out region) {pooled.failures_a} "
            f"PRP / {pooled.failures_b} RPP, exact McNemar p = {_p(pooled.mcnemar_p)}; executed "
            f"time on the {pooled.both_succeeded} missions both completed, median PRP - RPP "
            f"{_fmt(pooled.median_difference)} s, Wilcoxon signed-rank p = "
            f"{_p(pooled.wilcoxon_p)}). Means: re-planning's mean executed time is lower in "
            f"{cases_won} of {len(case_rows_)} cases; Monte Carlo: lower in {wins} of "
            f"{len(pairs)} paired missions, by {margin:+.1f} % on average.",
            _keep_out_line(case_rows_, mc_rows),
            f"- **Adaptive opening angle (6.3.2, pi/3 narrowing to pi/6) against the fixed pi/3:** "
            f"with re-planning lower executed time in {ad_wins} of {len(adaptive)} cases (mean "
            f"{np.mean([(f - a) / f for a, f in adaptive]) * 100:+.2f} %; paired over the "
            f"cases' runs: {ad.verdict}, Wilcoxon p = {_p(ad.wilcoxon_p)}); with the reactive "
            f"planner, whose fresh swarm the narrower region should help most, in {rad_wins} of "
            f"{len(reactive)} (mean {np.mean([(f - a) / f for a, f in reactive]) * 100:+.2f} %; "
            f"paired: {rad.verdict}, Wilcoxon p = {_p(rad.wilcoxon_p)})."]


def _claims(mc_rows: list[dict]) -> list[str]:
    """The thesis's statements about each study of 4.5, checked on our numbers (a method is
    "better" on a row when the paired test says so: :func:`paired_test`)."""
    by: dict = {}
    for row in mc_rows:
        rp, rc = _paired(row["replan"], row["reactive"])
        by.setdefault(row["study"][:5], []).append(
            (row["value"], _mean(rp, "executed"), _mean(rc, "executed"), _mean(rp, "simulated"),
             sum(m.inside for m in row["replan"]), sum(m.inside for m in row["reactive"]),
             paired_test(row["replan"], row["reactive"])))

    def yes(ok: bool) -> str:
        return "holds" if ok else "does not hold"

    def tests(rows: list) -> str:
        return ", ".join(f"{r[6].verdict} (Wilcoxon p {_p(r[6].wilcoxon_p)})" for r in rows)

    out = []
    rows = by.get("4.5.1", [])
    if rows:
        better = all(r[6].verdict == "better" for r in rows)
        out.append(f"- 4.5.1, re-planning better than reactive for every obstacle count: "
                   f"{yes(better)} (paired: {tests(rows)}; mean margins "
                   f"{', '.join(f'{(r[2] - r[1]) / r[2] * 100:+.1f} %' for r in rows)}). "
                   f"Metres inside true keep-out regions over the study: "
                   f"{sum(r[4] for r in rows):.1f} m PRP, {sum(r[5] for r in rows):.1f} m RPP; "
                   f"failures {sum(r[6].failures_a for r in rows)} / "
                   f"{sum(r[6].failures_b for r in rows)}.")
    rows = by.get("4.5.2", [])
    if rows:
        out.append(f"- 4.5.2, re-planning better for every target noise level: "
                   f"{yes(all(r[6].verdict == 'better' for r in rows))} ({tests(rows)}).")
    rows = by.get("4.5.3", [])
    if rows:
        gap_lo, gap_hi = rows[0][1] - rows[0][3], rows[-1][1] - rows[-1][3]
        m_lo = (rows[0][2] - rows[0][1]) / rows[0][2] * 100
        m_hi = (rows[-1][2] - rows[-1][1]) / rows[-1][2] * 100
        out.append(f"- 4.5.3, executed exceeds simulated more as the currents change faster: "
                   f"{yes(gap_hi > gap_lo)} (PRP R - S {gap_lo:+.1f} s at {rows[0][0]}, "
                   f"{gap_hi:+.1f} s at {rows[-1][0]}); re-planning's advantage shrinks as the "
                   f"rate grows: {yes(m_hi < m_lo)} ({m_lo:+.1f} % -> {m_hi:+.1f} %; paired "
                   f"per rate: {tests(rows)}).")
    rows = by.get("4.5.4", [])
    if rows:
        prp = [r[1] for r in rows]
        rpp = [r[2] for r in rows]
        out.append(f"- 4.5.4, re-planning's executed time falls as the refresh period halves: "
                   f"{yes(all(b <= a + 0.5 for a, b in pairwise(prp)))} "
                   f"({' -> '.join(f'{x:.1f}' for x in prp)} s); the reactive planner's falls "
                   f"too: {'yes' if all(b <= a + 0.5 for a, b in pairwise(rpp)) else 'no'} "
                   f"({' -> '.join(f'{x:.1f}' for x in rpp)} s; each refresh restarts it from "
                   "scratch at the same 10 iterations). Paired per period: "
                   f"{tests(rows)}.")
    return out


def _mission_json(m: Mission) -> dict:
    return {"executed": m.executed, "simulated": m.simulated, "arrived": m.arrived,
            "violation": m.violation, "inside": m.inside, "succeeded": m.succeeded,
            "cycles": m.cycles, "urgent": m.urgent, "holds": m.holds, "held": m.held,
            "response": m.response, "escapes": m.escapes, "miss": m.miss}


def report_json(cases: list[dict], mc: list[dict]) -> dict:
    """Every mission's figures, the keep-out totals and the paired tests (``--json``)."""
    labels = tuple(lab for lab, _, _ in CASE_LABELS)
    return {
        "cases": [{"case": r["case"], **{lab: [_mission_json(m) for m in r[lab]]
                                         for lab in labels},
                   "paired": paired_test(r["replan"], r["reactive"]).as_dict()} for r in cases],
        "monte_carlo": [{"study": r["study"], "label": r["label"], "value": r["value"],
                         "replan": [_mission_json(m) for m in r["replan"]],
                         "reactive": [_mission_json(m) for m in r["reactive"]],
                         "paired": paired_test(r["replan"], r["reactive"]).as_dict()}
                        for r in mc],
        "keep_out": {
            "cases_inside_m": sum(m.inside for r in cases for lab in labels for m in r[lab]),
            "cases_missions": sum(len(r[lab]) for r in cases for lab in labels),
            "obstacles_study_inside_m": sum(m.inside for r in mc if r["study"].startswith("4.5.1")
                                            for s in ("replan", "reactive") for m in r[s]),
            "obstacles_study_missions": sum(len(r[s]) for r in mc
                                            if r["study"].startswith("4.5.1")
                                            for s in ("replan", "reactive")),
            "monte_carlo_inside_m": sum(m.inside for r in mc for s in ("replan", "reactive")
                                        for m in r[s]),
            "monte_carlo_missions": sum(len(r[s]) for r in mc for s in ("replan", "reactive"))},
        "verdict": _pooled(cases, mc).as_dict(),
    }


def replanning_report(say: Callable[[str], None] = print, case_runs: int = 5,
                      mc_runs: int = 6, obstacle_runs: int | None = 25, jobs: int = 1,
                      guard: bool = True, data: dict | None = None,
                      command: str = "python -m studies.replanning") -> str:
    """The chapter-4 section of the reproduction report (markdown); ``data`` (a dict) receives
    :func:`report_json`'s figures; ``command`` is how it was generated."""
    t0, c0 = time.perf_counter(), time.process_time()
    cases = case_rows(case_runs, say, jobs, guard)
    mc = monte_carlo(mc_runs, say, obstacle_runs, jobs, guard)
    seconds, cpu = time.perf_counter() - t0, time.process_time() - c0
    if data is not None:
        data.update(report_json(cases, mc))
    n1 = obstacle_runs if obstacle_runs is not None else mc_runs
    s = DEFAULT_SAFETY
    safety = (f"Between plans the vehicle senses every {s.sense_period:g} s from where it "
              "really is, re-checks what it will drive until the next plan against what it "
              "knows (its detections, their uncertainty grown since last seen), re-plans at "
              f"once when that became unsafe (the plan arrives {s.latency:g} s later, well "
              "within one cycle) and holds position against the current until a safe plan "
              f"arrives; its planner keeps {s.plan_margin:g} m off every known keep-out "
              f"region, a committed section must keep {s.check_margin:g} m off "
              "(docs/replanning.md, 'Keeping out'). " if guard else
              "Run with `--no-guard`: the thesis's cycle, committed sections followed "
              "whatever the vehicle detects on them. ")
    lines = ["## Chapter 4: on-line re-planning (cases 4-1..4-5, Monte Carlo of 4.5)", "",
             f"Generated by `{command}` in {seconds:.0f} s ({cpu:.0f} CPU s in this process, "
             f"{jobs} job(s), on a shared 2-core machine). "
             "Missions as in 4.4.1: QPSO 100 particles, 50 iterations off-line, "
             "10 per cycle, dt = 64 s, V = 3 m/s from (1, 1) to (500, 500) m in a field re-drawn "
             "every 4 s (scenarios/thesis/case-4-*.toml). PRP = path re-planning with population "
             "reuse (Algorithm 4.1), RPP = reactive path planning (4.3.1), both on the dynamic "
             "shells at the same iteration budget; -S = the travel time the planner expects, "
             "-R = the time taken following the committed sections through the true, "
             "continuously changing field (holds included). Times in seconds, means over the "
             "runs. " + safety + "A mission *fails* when it does not arrive or drives any "
             "distance inside a true keep-out region (metres_inside, the truth at every "
             "sensing step); verdicts come from paired tests on the same instances (exact "
             "McNemar on failures, Wilcoxon signed-rank on the executed times of missions both "
             "completed, alpha = 0.05; studies/significance.py), not from means.", "",
             "### Verdict", ""] + _verdict(cases, mc) + _claims(mc) + [
             "", f"### Cases 4-1..4-5 ({case_runs} runs each: planner and sensor seeds; one truth "
             "per case)", ""] + _case_table(cases) + [
             "", f"### Monte Carlo (4.5), {mc_runs} runs per value, 4.5.1 {n1} (the thesis: 100 "
             "or 1000)",
             "", "4.5.1 places the obstacles at random per run (sigma 8-15 m, moving, growing); "
             "4.5.2 sweeps the target's speed and heading noise; 4.5.3 sweeps the vortex-centre "
             "random walk (m/s; strength 0.4 % and radius 10 % of it per second); 4.5.4 the "
             "refresh period. Every run draws a new ocean (seed), the same for both schemes."] \
        + _mc_table(mc)
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m studies.replanning",
                                     description="Chapter 4 re-planning reproduction")
    parser.add_argument("--out", default="docs/replanning-reproduction.md")
    parser.add_argument("--json", default=None,
                        help="also write every mission's figures and the paired tests here")
    parser.add_argument("--case-runs", type=int, default=5)
    parser.add_argument("--mc-runs", type=int, default=6)
    parser.add_argument("--obstacle-runs", type=int, default=25,
                        help="runs per obstacle count of 4.5.1 (4 counts: 100 missions)")
    parser.add_argument("--jobs", type=int, default=1, help="worker processes")
    parser.add_argument("--no-guard", action="store_true",
                        help="the thesis's cycle: no re-check of the committed section")
    args = parser.parse_args(argv)
    for name in ("case_runs", "mc_runs", "obstacle_runs", "jobs"):
        if getattr(args, name) < 1:
            print(f"error: --{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}",
                  file=sys.stderr)
            return 2
    try:     # before the missions (minutes to hours): a path that cannot be written is refused
        for flag, path in (("--out", args.out), ("--json", args.json)):
            if path is not None:
                output_file(path, flag)
    except FleetInputError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    data: dict = {}
    command = " ".join(["python -m studies.replanning", f"--out {args.out}"]
                       + ([f"--json {args.json}"] if args.json else [])
                       + (["--no-guard"] if args.no_guard else [])
                       + [f"--{name.replace('_', '-')} {getattr(args, name)}"
                          for name, default in (("case_runs", 5), ("mc_runs", 6),
                                                ("obstacle_runs", 25), ("jobs", 1))
                          if getattr(args, name) != default])
    text = replanning_report(lambda s: print(s, file=sys.stderr, flush=True), args.case_runs,
                             args.mc_runs, args.obstacle_runs, args.jobs, not args.no_guard,
                             data, command)
    Path(args.out).write_text("# Re-planning reproduction (thesis chapter 4)\n\n" + text,
                              encoding="utf-8")
    print(f"wrote {args.out}", file=sys.stderr)
    if args.json:
        Path(args.json).write_text(json.dumps(data, indent=1, allow_nan=False) + "\n",
                                   encoding="utf-8")
        print(f"wrote {args.json}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
