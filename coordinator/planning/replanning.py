"""On-line re-planning with dynamic shell space decomposition and population reuse (thesis
chapter 4, 6.3.2).

The planning cycle (4.2, Figure 4.1): at time t the vehicle follows the *committed section* of
its plan, the part up to t + dt, while the planner solves from the vehicle's predicted position
at t + dt in the latest forecast, with the obstacles known then; the new plan replaces the
*modifiable section* from t + dt on. Each cycle runs a fixed QPSO budget (thesis 4.4.1: 100
particles, 10 iterations; the off-line plan before the mission: 50 iterations).

Two schemes share the dynamic shells of :mod:`coordinator.planning.shells`:

* ``"replan"``, Algorithm 4.1: the previous cycle's population (its personal bests) is passed
  through a filter: every control point still inside its (trimmed) shell is kept, the others
  are regenerated inside the new search region (4-2, 4-3); all paths begin at the new
  predicted position.
* ``"reactive"``, 4.3.1: the population is drawn afresh in the new shells every cycle.

Everything here is pure: frozen dataclasses and arrays in, the plan and the reusable state out,
an explicit generator, no I/O and no clock, so a runtime can call :func:`replan` from an
executor thread every cycle. Paths are scored by the one cost kernel of
:mod:`coordinator.planning.cost` (2-16); times along a path come from the same kernel. The
fleet's rendezvous is re-planned by :mod:`coordinator.planning.fleet_replanning`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from enum import StrEnum

import numpy as np

from coordinator.planning.bspline import path_points
from coordinator.planning.cost import PathCosts, evaluate_paths, fitness
from coordinator.planning.decomposition import (DEFAULT_OPENING_ANGLE, Decomposition,
                                               DecompositionKind)
from coordinator.planning.path import PathProblem, PathSettings, path_objective
from coordinator.planning.qpso import QPSOSettings
from coordinator.planning.shells import (MIN_SHELL_FRACTION, DynamicShells, adaptive_angle,
                                         advance_shells, initial_shells, rebuild_shells)
from sim_ocean.model.obstacles import Obstacles, metres_inside, segment_metres_inside
from sim_ocean.model.picture import first_conflict
from sim_ocean.model.target import MovingTarget
from sim_ocean.model.world import World


class ReplanScheme(StrEnum):
    """How a cycle starts its population: Algorithm 4.1's reuse, or 4.3.1's fresh draw."""

    REPLAN = "replan"
    REACTIVE = "reactive"


SCHEMES = tuple(ReplanScheme)


class ReplanStatus(StrEnum):
    """What a cycle found: a feasible plan; a plan whose best path still crosses something
    (a way out of a keep-out region, or followed at the vehicle's risk and improved next
    cycle); arrived; no path can exist."""

    OK = "ok"
    VIOLATING = "violating"
    ARRIVED = "arrived"
    INFEASIBLE = "infeasible"


STATUSES = tuple(ReplanStatus)


@dataclass(frozen=True)
class ReplanSettings:
    """Per-cycle budget and representation (defaults: thesis 4.4.1, cases 4-3..4-5).

    Attributes
    ----------
    control_points, samples, order, per_shell : int
        The path representation (:class:`~coordinator.planning.path.PathSettings`).
    population, iterations : int
        QPSO's budget per cycle (thesis: 100 particles, 10 iterations).
    initial_iterations : int
        Iterations of the off-line plan (thesis: 50).
    scheme : str
        "replan" (Algorithm 4.1) or "reactive" (4.3.1).
    opening_angle : float
        The shells' half-angle (rad).
    adaptive_angle : bool
        Narrow the half-angle from ``opening_angle`` at the start to ``narrowest_angle`` at
        the target (6.3.2; the thesis's figure: 120 -> 90 -> 60 degrees of full angle).
    narrowest_angle : float
        See ``adaptive_angle`` (rad).
    beta : tuple of float
        QPSO's beta schedule.
    arrival_radius : float
        Within it of the goal the vehicle has arrived (m).
    speed_steps : int
        Speeds tried across the window when a required arrival time is given.
    min_shell_fraction : float
        A trimmed shell thinner than this fraction of a shell width is removed.
    parallel : bool
        Split a swarm of 64-128 paths over both cores.
    """

    control_points: int = 12
    samples: int = 1152
    order: int = 4
    per_shell: int = 1
    population: int = 100
    iterations: int = 10
    initial_iterations: int = 50
    scheme: str = ReplanScheme.REPLAN
    opening_angle: float = DEFAULT_OPENING_ANGLE
    adaptive_angle: bool = False
    narrowest_angle: float = math.pi / 6
    beta: tuple[float, float] = (1.0, 0.5)
    arrival_radius: float = 1.0
    speed_steps: int = 9
    min_shell_fraction: float = MIN_SHELL_FRACTION
    parallel: bool = True     # PathSettings.split_small_swarms

    def __post_init__(self) -> None:
        if self.scheme not in SCHEMES:
            raise ValueError(f"unknown re-planning scheme {self.scheme!r}; "
                             f"valid: {', '.join(SCHEMES)}")
        if self.control_points < 1 or self.control_points % self.per_shell:
            raise ValueError(f"points per shell ({self.per_shell}) must divide control_points "
                             f"({self.control_points})")
        if not 0.0 < self.narrowest_angle <= self.opening_angle <= math.pi:
            raise ValueError("need 0 < narrowest_angle <= opening_angle <= pi")
        if self.speed_steps < 2:
            raise ValueError(f"speed_steps must be >= 2, got {self.speed_steps}")
        QPSOSettings(self.population, self.iterations)          # checks the budget

    def optimiser(self, iterations: int) -> QPSOSettings:
        """QPSO at this population and beta schedule for ``iterations`` iterations."""
        return QPSOSettings(self.population, iterations, self.beta[0], self.beta[1])

    def path_settings(self, control_points: int) -> PathSettings:
        """The SSD path representation with ``control_points`` control points."""
        return PathSettings(control_points, self.samples, self.order, DecompositionKind.SSD,
                            self.per_shell,
                            self.opening_angle, self.parallel)


@dataclass(frozen=True, eq=False)
class ReplanProblem:
    """One cycle's inputs.

    Attributes
    ----------
    world : World
        The forecast: currents with measurements blended in, the obstacles known now,
        predicted by their state (4.3.2.1).
    position : numpy.ndarray
        (d,) the vehicle's predicted position at ``time``.
    time : float
        t + dt (s).
    goal : numpy.ndarray or MovingTarget
        A point, or a target whose predicted position at the expected arrival is used
        (4.3.2.2).
    speed : float
        The full water speed (m/s).
    arrival_time : float or None
        A required arrival (absolute, s) that the vehicle meets by choosing its speed.
    speed_window : tuple of float
        The fractions of full speed it may choose.
    drag_constant : float
        K of (5-9).
    """

    world: World
    position: np.ndarray
    time: float
    goal: np.ndarray | MovingTarget
    speed: float
    arrival_time: float | None = None
    speed_window: tuple[float, float] = (1.0, 1.0)
    drag_constant: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", np.asarray(self.position, dtype=float))
        if not isinstance(self.goal, MovingTarget):
            object.__setattr__(self, "goal", np.asarray(self.goal, dtype=float))
            if self.goal.shape != (self.world.dims,):
                raise ValueError(f"goal must have {self.world.dims} coordinates, got "
                                 f"{self.goal.tolist()}")
        if self.position.shape != (self.world.dims,):
            raise ValueError(f"position must have {self.world.dims} coordinates")
        if not self.speed > 0:
            raise ValueError(f"speed must be positive, got {self.speed}")
        lo, hi = self.speed_window
        if not 0.0 < lo <= hi:
            raise ValueError(f"speed window {self.speed_window} needs 0 < min <= max")


@dataclass(frozen=True, eq=False)
class ReplanState:
    """What one cycle hands the next.

    Attributes
    ----------
    shells : DynamicShells
        This cycle's shells.
    population : numpy.ndarray
        (P, m, d) the personal bests' control points in Cartesian form (robust to the shells
        changing).
    best : numpy.ndarray
        (m, d) the best control points.
    arrival_time : float
        The expected arrival (s), for the target's prediction.
    initial_distance : float
        The distance to the target at the first plan (m), for the adaptive angle.
    cycle : int
        Cycles since the off-line plan.
    """

    shells: DynamicShells
    population: np.ndarray
    best: np.ndarray
    arrival_time: float
    initial_distance: float
    cycle: int = 0


@dataclass(frozen=True, eq=False)
class Replan:
    """A cycle's plan and the state to pass to the next cycle.

    Attributes
    ----------
    status : str
        One of :data:`STATUSES`.
    reason : str or None
        Why the plan is violating or infeasible.
    path : numpy.ndarray
        (N, d) path samples.
    times : numpy.ndarray
        (N,) the absolute times (s) at which the vehicle will be at each.
    speed : float
        Its water speed (m/s).
    arrival_time : float
        The expected arrival (s).
    goal : numpy.ndarray
        (d,) the (predicted) goal.
    fitness, violation : float
        The path's fitness and violation (m).
    history : numpy.ndarray
        QPSO's best fitness per iteration.
    evaluations : int
        Paths evaluated.
    state : ReplanState or None
        For the next cycle.
    required_arrival : float or None
        The problem's required arrival.
    reshelled : bool
        The shells were rebuilt about the vehicle this cycle.
    """

    status: str
    reason: str | None
    path: np.ndarray
    times: np.ndarray
    speed: float
    arrival_time: float
    goal: np.ndarray
    fitness: float
    violation: float
    history: np.ndarray
    evaluations: int
    state: ReplanState | None
    required_arrival: float | None = None
    reshelled: bool = False

    @property
    def feasible(self) -> bool:
        """True for "ok" and "arrived"."""
        return self.status in (ReplanStatus.OK, ReplanStatus.ARRIVED)

    @property
    def travel_time(self) -> float:
        """Expected time from the plan's start to the goal (s)."""
        return float(self.arrival_time - self.times[0])

    @property
    def control_points(self) -> int:
        """Control points of the plan's shells (0 without a state)."""
        return 0 if self.state is None else self.state.shells.control_points


def follow(points: np.ndarray, speed: float, world: World, t0: float) -> tuple[np.ndarray, float]:
    """The times at which a vehicle holding a track reaches each of its points (2-16).

    Parameters
    ----------
    points : numpy.ndarray
        (N, d) the track.
    speed : float
        Water speed (m/s).
    world : World
        Currents, obstacles, terrain and operating area.
    t0 : float
        When the vehicle leaves the first point (s).

    Returns
    -------
    tuple of (numpy.ndarray, float)
        The absolute times (N,) (the cost kernel's clock) and the track's violation (m).
    """
    p = np.asarray(points, dtype=float)
    if len(p) < 2:
        return np.full(len(p), float(t0)), 0.0
    costs = evaluate_paths(p[None], speed, world, t0, record=True)
    assert costs.clock is not None   # recorded
    return t0 + costs.clock[0], float(costs.violation[0])


def target_goal(goal: np.ndarray | MovingTarget, time: float, expected_travel: float,
                dims: int) -> np.ndarray:
    """The point to plan to.

    Parameters
    ----------
    goal : numpy.ndarray or MovingTarget
        A point, or a moving target.
    time : float
        Now (s).
    expected_travel : float
        The expected time to the goal (s).
    dims : int
        Space dimensions d.

    Returns
    -------
    numpy.ndarray
        (d,) the goal, or the target's predicted position (2-12..2-15, constant speed and
        turn rate) at the expected arrival (at the surface in 3D).
    """
    if not isinstance(goal, MovingTarget):
        return np.asarray(goal, dtype=float)
    xy = goal.predict(time + max(expected_travel, 0.0))
    return xy if dims == 2 else np.array([xy[0], xy[1], 0.0])


def timed_point(points: np.ndarray, times: np.ndarray, t: float) -> np.ndarray:
    """The point of a timed polyline at time t.

    Parameters
    ----------
    points : numpy.ndarray
        (N, d) the polyline.
    times : numpy.ndarray
        (N,) when each point is reached (s), non-decreasing.
    t : float
        The time (s), clamped to the first and last.

    Returns
    -------
    numpy.ndarray
        (d,) the point, interpolated linearly between samples.
    """
    return np.array([np.interp(t, times, points[:, k]) for k in range(points.shape[1])])


def position_at(plan: Replan, t: float) -> np.ndarray:
    """Where a plan has the vehicle at a time.

    Parameters
    ----------
    plan : Replan
        The plan.
    t : float
        The absolute time (s), clamped to the plan's start and end.

    Returns
    -------
    numpy.ndarray
        (d,) the position, interpolated between samples (:func:`timed_point`).
    """
    return timed_point(plan.path, plan.times, t)


def committed_section(plan: Replan, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """The committed section of a plan (4.2): from its start up to start + dt.

    It ends on a plan sample (the last one reached by then), so that the section's executed
    time in an unchanged field equals the planned time to the bit; the next cycle plans from
    its last point at its last time.

    Parameters
    ----------
    plan : Replan
        The plan.
    dt : float
        The planning period (s).

    Returns
    -------
    tuple of numpy.ndarray
        The samples (K, d) and their times (K,), K >= 2.
    """
    end = plan.times[0] + dt
    k = int(np.searchsorted(plan.times, end, side="right"))
    k = max(2, min(k, len(plan.times)))
    return plan.path[:k], plan.times[:k]


def _reused_population(previous: ReplanState, shells: DynamicShells, dec: Decomposition,
                       count: int, rng: np.random.Generator) -> tuple[np.ndarray, int]:
    """Algorithm 4.1 step 3: the previous population's control points filtered into the new
    shells; those outside (or in an added shell) regenerated by (4-2, 4-3). Returns the
    particles (P, m k) and how many control points were kept."""
    q = shells.per_shell
    old = previous.shells
    ids = shells.ids
    slot = np.arange(shells.control_points) % q
    prev_slot = (ids - old.first) * q + slot
    known = (ids >= old.first) & (ids < old.first + old.count)
    pop = previous.population
    if len(pop) < count:      # a smaller previous swarm: repeat it (then regenerate below)
        pop = np.concatenate([pop, pop[rng.integers(0, len(pop), count - len(pop))]])
    pop = pop[:count]
    fresh = dec.initial(count, rng).reshape(count, shells.control_points, -1)
    if not known.any():
        return fresh.reshape(count, -1), 0
    points = pop[:, np.where(known, prev_slot, 0)]                     # (P, m, d)
    coords = dec.encode(points)
    coords = coords.reshape(count, shells.control_points, -1)
    inside = np.all((coords >= dec.lower[None]) & (coords <= dec.upper[None]), axis=2)
    keep = inside & known[None, :]
    out = np.where(keep[:, :, None], coords, fresh)
    return out.reshape(count, -1), int(keep.sum())


def _ended(problem: ReplanProblem, goal: np.ndarray, status: str, reason: str | None,
           state: ReplanState | None) -> Replan:
    arrived = status == ReplanStatus.ARRIVED
    path = problem.position[None] if arrived else np.stack([problem.position, goal])
    times = np.full(len(path), float(problem.time))
    arrival = float(problem.time) if arrived else math.nan
    return Replan(status, reason, path, times, problem.speed, arrival, goal,
                  0.0 if arrived else math.inf, 0.0, np.zeros(0), 0, state, problem.arrival_time)


def replan(problem: ReplanProblem, state: ReplanState | None, settings: ReplanSettings,
           rng: np.random.Generator) -> Replan:
    """One planning cycle (4.2): plan from ``problem.position`` at ``problem.time``.

    Never raises for a bad state of the world: a vehicle at the target gives status
    ``"arrived"``, a target or a position inside an obstacle ``"infeasible"`` (with the
    reason).

    Parameters
    ----------
    problem : ReplanProblem
        This cycle's inputs.
    state : ReplanState or None
        None for the off-line plan (``initial_iterations``, shells 3-16/3-17); otherwise the
        shells advance (4-2..4-4, 4.3.2.2) and the population is reused (Algorithm 4.1) or
        drawn afresh (4.3.1) per ``settings.scheme``, for ``settings.iterations``.
    settings : ReplanSettings
        Budget and representation.
    rng : numpy.random.Generator
        The source of every draw.

    Returns
    -------
    Replan
        The plan, its status and the state for the next cycle.
    """
    world = problem.world
    pos = problem.position
    if not np.all(np.isfinite(pos)) or not math.isfinite(problem.time):
        return _ended(problem, pos, ReplanStatus.INFEASIBLE,
                      "the vehicle's position or time is not finite", state)
    expected = (state.arrival_time - problem.time if state is not None and
                math.isfinite(state.arrival_time) else math.nan)
    if not math.isfinite(expected):
        g0 = target_goal(problem.goal, problem.time, 0.0, world.dims)
        expected = float(np.linalg.norm(g0 - pos)) / problem.speed
    goal = target_goal(problem.goal, problem.time, expected, world.dims)
    if not np.all(np.isfinite(goal)):
        return _ended(problem, pos, ReplanStatus.INFEASIBLE, "the goal is not finite", state)
    distance = float(np.linalg.norm(goal - pos))
    if distance <= settings.arrival_radius:
        return _ended(problem, goal, ReplanStatus.ARRIVED, None, state)
    why = world.point_problem(goal, problem.time + expected)
    if why:
        return _ended(problem, goal, ReplanStatus.INFEASIBLE, f"target: {why}", state)
    # The vehicle is where it is: inside an obstacle's keep-out region (one just detected, or
    # one whose uncertainty grew over it) it plans its way out ("violating"); off the area or
    # on land no path can start.
    why = replace(world, obstacles=Obstacles.none()).point_problem(pos, problem.time)
    if why:
        return _ended(problem, goal, ReplanStatus.INFEASIBLE, f"position: {why}", state)

    reshelled = False
    if state is None:
        shells = initial_shells(pos, goal, settings.control_points, settings.per_shell,
                                settings.opening_angle)
        initial_distance = distance
        iterations = settings.initial_iterations
    else:
        initial_distance = state.initial_distance
        angle = (adaptive_angle(distance, initial_distance, settings.opening_angle,
                                settings.narrowest_angle)
                 if settings.adaptive_angle else settings.opening_angle)
        shells = advance_shells(state.shells, pos, goal, angle, settings.min_shell_fraction)
        if shells.count == 0:
            shells = replace(rebuild_shells(state.shells, pos, goal), opening_angle=angle)
            reshelled = True
        iterations = settings.iterations
    dec = shells.decomposition(pos)
    m = shells.control_points
    path_settings = settings.path_settings(m)
    sub = PathProblem(world, pos, goal, problem.speed, problem.time, problem.drag_constant)
    if state is None or reshelled or settings.scheme == ReplanScheme.REACTIVE:
        initial = dec.initial(settings.population, rng)                 # (4-2), (4-3)
    else:
        initial, _ = _reused_population(state, shells, dec, settings.population, rng)
    result = settings.optimiser(iterations).minimise(
        path_objective(sub, dec, path_settings), dec.flat_lower, dec.flat_upper, initial, rng)
    polygon = dec.polygons(result.best[None])[0]
    path = path_points(polygon, settings.order, settings.samples)
    speed = _choose_speed(problem, path, world, settings.speed_steps)
    times, violation = follow(path, speed, world, problem.time)
    travel = float(times[-1] - problem.time)
    f = float(fitness(PathCosts(np.array([travel]), np.array([violation])), sub.length,
                      problem.speed)[0])
    new_state = ReplanState(shells, dec.decode(result.pbest), polygon[1:-1], float(times[-1]),
                            initial_distance, 0 if state is None else state.cycle + 1)
    status, reason = ReplanStatus.OK, None
    if violation > 0:
        status = ReplanStatus.VIOLATING
        reason = (f"{violation:.0f} m of the best path cross obstacles, land, the operating-area "
                  "edge or currents the vehicle cannot stem")
    return Replan(status, reason, path, times, speed, float(times[-1]), goal, f, violation,
                  result.history, result.evaluations, new_state, problem.arrival_time, reshelled)


def _choose_speed(problem: ReplanProblem, path: np.ndarray, world: World, steps: int) -> float:
    """Full speed, or with a required arrival the speed in the window whose arrival on this
    path comes closest to it: as early as possible when late even at the top of the window,
    the bottom of the window when early even there (the vehicle then waits)."""
    lo, hi = problem.speed_window
    top = hi * problem.speed
    if problem.arrival_time is None:
        return top
    speeds = np.linspace(lo, hi, steps) * problem.speed
    times = evaluate_paths(np.repeat(path[None], steps, axis=0), speeds, world,
                           problem.time).time
    want = problem.arrival_time - problem.time
    if times[-1] >= want:
        return float(top)
    if times[0] <= want:
        return float(speeds[0])
    # Travel time falls with speed; interpolate between the bracketing speeds.
    k = int(np.nonzero(times <= want)[0][0])
    t_a, t_b = times[k - 1], times[k]
    w = (t_a - want) / (t_a - t_b) if t_a != t_b else 1.0
    return float(speeds[k - 1] + w * (speeds[k] - speeds[k - 1]))


@dataclass(frozen=True)
class Replanner:
    """The single-vehicle on-line planner as an object, its settings fixed.

    State is passed in and out (``state None`` = the off-line plan). Pure: safe to call from
    an executor.

    Attributes
    ----------
    settings : ReplanSettings
        Budget and representation.
    """

    settings: ReplanSettings = field(default_factory=ReplanSettings)

    def plan(self, problem: ReplanProblem, state: ReplanState | None,
             rng: np.random.Generator) -> Replan:
        """One planning cycle: :func:`replan` with these settings."""
        return replan(problem, state, self.settings, rng)


# -- keeping out of known keep-out regions between plans (issue 15, item 2) ---------------------

class SafeAction(StrEnum):
    """What a vehicle does when it re-checks what it will drive (:func:`check_ahead`)."""

    CONTINUE = "continue"   # clear of every known region
    REPLAN = "replan"       # unsafe later than a re-plan takes: drive on, re-plan at once
    HOLD = "hold"           # unsafe sooner: hold position against the current, re-plan


SAFE_ACTIONS = tuple(SafeAction)


@dataclass(frozen=True)
class SafetySettings:
    """How a vehicle keeps out of the keep-out regions it knows between and during plans.

    The keep-out region of an obstacle is its disc/ball of radius k sigma(t) (2-9..2-11), k the
    obstacles' own ``keep_out_sigmas``; the margins are added to that radius.

    Attributes
    ----------
    plan_margin : float
        Metres added to every known region in the planner's world (:func:`planning_obstacles`),
        so that a new plan passes its own re-check with room for the prediction's errors (the
        true timing differs from the forecast's, obstacles random-walk).
    check_margin : float
        Metres a committed section must keep clear of every known region (:func:`section_safe`,
        :func:`check_ahead`); 0 <= check_margin <= plan_margin.
    latency : float
        Seconds from a re-plan's trigger to its plan: the vehicle drives on (or holds) that long.
    sense_period : float
        Seconds between the vehicle's sensor sweeps and re-checks while it drives.
    """

    plan_margin: float = 5.0
    check_margin: float = 2.0
    latency: float = 4.0
    sense_period: float = 4.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.check_margin <= self.plan_margin < math.inf:
            raise ValueError(f"need 0 <= check_margin ({self.check_margin}) <= plan_margin "
                             f"({self.plan_margin})")
        for name in ("latency", "sense_period"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be > 0, got {value}")


@dataclass(frozen=True, eq=False)
class SectionCheck:
    """The answer of :func:`check_ahead`.

    Attributes
    ----------
    action : str
        One of :data:`SAFE_ACTIONS`.
    entry : float
        When the vehicle would first come within ``check_margin`` of a known region along what
        it will drive (s; inf: never).
    start : numpy.ndarray
        (d,) where the re-plan starts: the point the vehicle reaches at ``start_time`` (REPLAN)
        or the point it holds at (HOLD); the vehicle's position for CONTINUE.
    start_time : float
        When the re-plan's plan arrives, now + latency (s); now for CONTINUE.
    """

    action: str
    entry: float
    start: np.ndarray
    start_time: float


def widened(obstacles: Obstacles, metres: float | np.ndarray) -> Obstacles:
    """The same obstacles with every keep-out radius k sigma(t) larger by ``metres``.

    Parameters
    ----------
    obstacles : Obstacles
        The regions (k is their ``keep_out_sigmas``).
    metres : float or numpy.ndarray
        The margin, m >= 0: one for all, or (K,) one per obstacle.

    Returns
    -------
    Obstacles
        sigma + metres / k, everything else unchanged.
    """
    if len(obstacles) == 0 or not np.any(metres):
        return obstacles
    return replace(obstacles, sigma=obstacles.sigma + np.asarray(metres, float)
                   / obstacles.keep_out_sigmas)


def growth_margins(obstacles: Obstacles, starts: np.ndarray, t0: float, margin: float,
                   slack: float) -> np.ndarray:
    """Per obstacle, how much wider than its keep-out radius a plan made at ``t0`` keeps clear.

    A plan that hugs a region's boundary is unsafe as soon as the vehicle lags its schedule
    (guidance slows near a boundary, keeps apart from others, crabs into the current): the
    region grows by k d_U every second of lag. So the planner avoids each region as it will be
    ``slack`` seconds later than planned, plus ``margin`` metres: ``margin + k d_U slack``. A
    region no wider than a start's clearance allows (a vehicle next to it must be able to plan
    its way away: its start must stay outside), so the margin is at most each start's clearance
    at ``t0`` less 1 m, and 0 for a region a start is inside.

    Parameters
    ----------
    obstacles : Obstacles
        The picture at ``t0``.
    starts : numpy.ndarray
        (V, d) where the vehicles are at ``t0``.
    t0 : float
        The planning time, s.
    margin : float
        Metres added to every radius, >= 0.
    slack : float
        Seconds of growth added to every radius, >= 0.

    Returns
    -------
    numpy.ndarray
        (K,) metres added to each keep-out radius, >= 0.
    """
    if len(obstacles) == 0:
        return np.zeros(0)
    want = margin + obstacles.radius_growth * slack
    starts = np.atleast_2d(np.asarray(starts, dtype=float))
    if not len(starts):
        return want
    room = np.min(obstacles.clearance(starts, t0), axis=0) - 1.0
    return np.clip(np.minimum(want, room), 0.0, None)


def first_unsafe(plans: dict, departures: dict[str, float], world: World,
                 obstacles: Obstacles, t0: float) -> tuple[str, int, int, float] | None:
    """The first vehicle whose path, timed as it would be driven (:func:`follow`, leaving at
    ``t0`` plus its departure delay), enters a keep-out region at the time it would be there
    (the way out of a region it starts in excepted: ``first_conflict(..., leaving=True)``).

    Parameters
    ----------
    plans : dict
        Vehicle id to its plan (``path`` (N, d) and ``speed``).
    departures : dict
        Vehicle id to its departure delay (s); absent: 0.
    world : World
        Currents and terrain the paths are timed in.
    obstacles : Obstacles
        The keep-out regions (a planner's picture, never the truth).
    t0 : float
        When the plan is made (s).

    Returns
    -------
    tuple or None
        (vehicle, point index, obstacle index, time s) of the first conflict, or None.
    """
    if not len(obstacles):
        return None
    for vid, p in plans.items():
        path = np.asarray(p.path, float)
        times = follow(path, p.speed, world, t0 + departures.get(vid, 0.0))[0]
        hit = first_conflict(path, times, obstacles, leaving=True)
        if hit is not None:
            return vid, hit[0], hit[1], float(times[hit[0]])
    return None


def planning_obstacles(known: Obstacles, safety: SafetySettings) -> Obstacles:
    """The regions a planner avoids: the known ones widened by ``plan_margin``."""
    return widened(known, safety.plan_margin)


def entry_time(points: np.ndarray, times: np.ndarray, known: Obstacles, margin: float) -> float:
    """When a timed track first comes within ``margin`` of a known keep-out region.

    Parameters
    ----------
    points : numpy.ndarray
        (N, d) what the vehicle will drive.
    times : numpy.ndarray
        (N,) when it will be at each point (s).
    known : Obstacles
        The regions it knows, predicted by (2-10)'s deterministic part.
    margin : float
        Metres added to every radius.

    Returns
    -------
    float
        The start time of the first segment with metres inside (s; the conservative end of
        that segment's entry), inf when the track stays clear.
    """
    per = segment_metres_inside(points, times, widened(known, margin))
    hit = np.flatnonzero(per > 0)
    return float(times[hit[0]]) if len(hit) else math.inf


def section_safe(points: np.ndarray, times: np.ndarray, known: Obstacles,
                 safety: SafetySettings) -> bool:
    """Whether a vehicle may follow a committed section, given what it knows now.

    A section is safe when it keeps ``check_margin`` clear of every known region. A vehicle
    that already stands within the margin (a region that grew or was detected next to it) may
    follow a section that does not enter a region itself, and one that stands inside a region
    may follow any section (the planner's way out: holding there gains nothing).

    Parameters
    ----------
    points : numpy.ndarray
        (N, d) the section, from the vehicle's position.
    times : numpy.ndarray
        (N,) when the vehicle will be at each point (s).
    known : Obstacles
        What the vehicle knows now.
    safety : SafetySettings
        Margins.

    Returns
    -------
    bool
        True when it may be followed.
    """
    p = np.asarray(points, dtype=float)
    t = np.asarray(times, dtype=float)
    if len(p) < 2 or len(known) == 0:
        return True
    gap = known.clearance(p[:1], t[0])[0]               # from the keep-out edges, m
    if np.any(gap < 0):
        return True
    if np.any(gap < safety.check_margin):
        return metres_inside(p, t, known) == 0.0
    return metres_inside(p, t, widened(known, safety.check_margin)) == 0.0


def check_ahead(points: np.ndarray, times: np.ndarray, known: Obstacles,
                safety: SafetySettings) -> SectionCheck:
    """Re-check what the vehicle will drive until a new plan takes over.

    Parameters
    ----------
    points : numpy.ndarray
        (N, d) the rest of the committed section, from where the vehicle really is.
    times : numpy.ndarray
        (N,) when it will be at each point, from now (``times[0]``), s.
    known : Obstacles
        What the vehicle knows now (its detections, with their growth since last seen).
    safety : SafetySettings
        Margins and the re-plan's latency.

    Returns
    -------
    SectionCheck
        CONTINUE when the rest is safe (:func:`section_safe`); REPLAN from the point reached at
        now + latency when the first unsafe point comes later than that; HOLD where the vehicle
        is otherwise (it holds position against the current until a safe plan arrives).
    """
    p = np.asarray(points, dtype=float)
    t = np.asarray(times, dtype=float)
    now = float(t[0])
    if section_safe(p, t, known, safety):
        return SectionCheck(SafeAction.CONTINUE, math.inf, p[0].copy(), now)
    entry = entry_time(p, t, known, safety.check_margin)
    arrives = now + safety.latency
    if entry > arrives:
        return SectionCheck(SafeAction.REPLAN, entry, timed_point(p, t, arrives), arrives)
    return SectionCheck(SafeAction.HOLD, entry, p[0].copy(), arrives)


def escape_heading(position: np.ndarray, t: float, known: Obstacles, safety: SafetySettings,
                   horizon: float | None = None) -> np.ndarray:
    """Where a holding vehicle turns away to: a region may come to it (it moves, it grows).

    Parameters
    ----------
    position : numpy.ndarray
        (d,) where the vehicle holds.
    t : float
        Now (s).
    known : Obstacles
        What it knows.
    safety : SafetySettings
        ``plan_margin`` is the clearance it keeps; ``horizon`` defaults to ``latency``.
    horizon : float, optional
        How far ahead (s) the regions are predicted.

    Returns
    -------
    numpy.ndarray
        (d,) a unit vector away from every region predicted within ``plan_margin`` of the
        position by t + horizon (weighted by how far within), or zeros: keep holding.
    """
    p = np.asarray(position, dtype=float)
    if len(known) == 0:
        return np.zeros_like(p)
    when = t + (safety.latency if horizon is None else horizon)
    away = p - known.centres(when)[:, :p.size]
    dist = np.linalg.norm(away, axis=1)
    gap = dist - known.keep_out_radius(when)
    threat = gap < safety.plan_margin
    if not threat.any():
        return np.zeros_like(p)
    unit = away[threat] / np.maximum(dist[threat], 1e-9)[:, None]
    push = ((safety.plan_margin - gap[threat])[:, None] * unit).sum(axis=0)
    n = float(np.linalg.norm(push))
    return push / n if n > 0 else unit[0]
