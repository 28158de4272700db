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
:mod:`coordinator.planning.cost` (2-16); times along a path come from the same kernel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from coordinator.planning.bspline import path_points
from coordinator.planning.cost import PathCosts, evaluate_paths, fitness
from coordinator.planning.decomposition import DEFAULT_OPENING_ANGLE, Decomposition
from coordinator.planning.path import PathProblem, PathSettings, path_objective
from coordinator.planning.population import OptimiserSettings
from coordinator.planning.qpso import QPSOSettings
from coordinator.planning.rendezvous import (DSSDEncoding, RendezvousPlan, RendezvousProblem,
                                             encode, plan_rendezvous)
from coordinator.planning.shells import (MIN_SHELL_FRACTION, DynamicShells, adaptive_angle,
                                         advance_shells, initial_shells, rebuild_shells)
from sim_ocean.model.obstacles import Obstacles
from sim_ocean.model.target import MovingTarget
from sim_ocean.model.world import World

SCHEMES = ("replan", "reactive")
#: Result statuses: a feasible plan; a plan whose best path still crosses something (followed
#: at the vehicle's risk, improved next cycle); arrived; no path can exist.
STATUSES = ("ok", "violating", "arrived", "infeasible")


@dataclass(frozen=True)
class ReplanSettings:
    """Per-cycle budget and representation (defaults: thesis 4.4.1, cases 4-3..4-5).

    ``adaptive_angle`` narrows the opening half-angle from ``opening_angle`` at the start to
    ``narrowest_angle`` at the target (6.3.2; the thesis's figure: 120 -> 90 -> 60 degrees of
    full angle). ``speed_steps`` speeds across the window are tried when a required arrival
    time is given.
    """

    control_points: int = 12
    samples: int = 1152
    order: int = 4
    per_shell: int = 1
    population: int = 100
    iterations: int = 10
    initial_iterations: int = 50
    scheme: str = "replan"
    opening_angle: float = DEFAULT_OPENING_ANGLE
    adaptive_angle: bool = False
    narrowest_angle: float = math.pi / 6
    beta: tuple[float, float] = (1.0, 0.5)
    arrival_radius: float = 1.0
    speed_steps: int = 9
    min_shell_fraction: float = MIN_SHELL_FRACTION
    parallel: bool = True     # a swarm of 64-128 split over both cores (PathSettings.split_small_swarms)

    def __post_init__(self) -> None:
        if self.scheme not in SCHEMES:
            raise ValueError(f"unknown re-planning scheme {self.scheme!r}; valid: {', '.join(SCHEMES)}")
        if self.control_points < 1 or self.control_points % self.per_shell:
            raise ValueError(f"points per shell ({self.per_shell}) must divide control_points "
                             f"({self.control_points})")
        if not 0.0 < self.narrowest_angle <= self.opening_angle <= math.pi:
            raise ValueError("need 0 < narrowest_angle <= opening_angle <= pi")
        if self.speed_steps < 2:
            raise ValueError(f"speed_steps must be >= 2, got {self.speed_steps}")
        QPSOSettings(self.population, self.iterations)          # checks the budget

    def optimiser(self, iterations: int) -> QPSOSettings:
        return QPSOSettings(self.population, iterations, self.beta[0], self.beta[1])

    def path_settings(self, control_points: int) -> PathSettings:
        return PathSettings(control_points, self.samples, self.order, "ssd", self.per_shell,
                            self.opening_angle, self.parallel)


@dataclass(frozen=True, eq=False)
class ReplanProblem:
    """One cycle's inputs: the forecast ``world`` (currents with measurements blended in, the
    obstacles known now, predicted by their state (4.3.2.1)), the vehicle's predicted
    ``position`` at ``time`` (= t + dt), the goal (a point, or a :class:`MovingTarget` whose
    predicted position at the expected arrival is used, 4.3.2.2), the full water ``speed``,
    and optionally a required ``arrival_time`` (absolute, s) that the vehicle meets by choosing
    its speed within ``speed_window`` (fractions of full speed)."""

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
    """What one cycle hands the next: the shells, the population's control points (P, m, d)
    in Cartesian form (its personal bests; robust to the shells changing), the best control
    points, the expected arrival (for the target's prediction) and the distance to the
    target at the first plan (for the adaptive angle)."""

    shells: DynamicShells
    population: np.ndarray
    best: np.ndarray
    arrival_time: float
    initial_distance: float
    cycle: int = 0


@dataclass(frozen=True, eq=False)
class Replan:
    """A cycle's plan: path samples (N, d) and the absolute times (N,) at which the vehicle
    will be at each, its water speed, the expected arrival time, the (predicted) goal, the
    status (:data:`STATUSES`) and the state to pass to the next cycle."""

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
        return self.status in ("ok", "arrived")

    @property
    def travel_time(self) -> float:
        """Expected time from the plan's start to the goal (s)."""
        return float(self.arrival_time - self.times[0])

    @property
    def control_points(self) -> int:
        return 0 if self.state is None else self.state.shells.control_points


def follow(points: np.ndarray, speed: float, world: World, t0: float) -> tuple[np.ndarray, float]:
    """Absolute times (N,) at which a vehicle holding the track through ``points`` at water
    speed ``speed`` reaches each, leaving at t0 (the cost kernel's clock, 2-16), and the
    track's violation (m)."""
    p = np.asarray(points, dtype=float)
    if len(p) < 2:
        return np.full(len(p), float(t0)), 0.0
    costs = evaluate_paths(p[None], speed, world, t0, record=True)
    return t0 + costs.clock[0], float(costs.violation[0])


def target_goal(goal: np.ndarray | MovingTarget, time: float, expected_travel: float,
                dims: int) -> np.ndarray:
    """The point to plan to: the goal, or the target's predicted position (2-12..2-15,
    constant speed and turn rate) at the expected arrival (at the surface in 3D)."""
    if not isinstance(goal, MovingTarget):
        return np.asarray(goal, dtype=float)
    xy = goal.predict(time + max(expected_travel, 0.0))
    return xy if dims == 2 else np.array([xy[0], xy[1], 0.0])


def position_at(plan: Replan, t: float) -> np.ndarray:
    """Where the plan has the vehicle at time t (clamped to the plan's start and end)."""
    return np.array([np.interp(t, plan.times, plan.path[:, k]) for k in range(plan.path.shape[1])])


def committed_section(plan: Replan, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """The committed section (4.2): the plan's samples (K, d) and times (K,) from its start up
    to start + dt. It ends on a plan sample (the last one reached by then), so that the
    section's executed time in an unchanged field equals the planned time to the bit; the next
    cycle plans from its last point at its last time."""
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
    path = np.stack([problem.position, goal]) if status != "arrived" else problem.position[None]
    times = np.full(len(path), float(problem.time))
    arrival = float(problem.time) if status == "arrived" else math.nan
    return Replan(status, reason, path, times, problem.speed, arrival, goal,
                  0.0 if status == "arrived" else math.inf, 0.0, np.zeros(0), 0, state,
                  problem.arrival_time)


def replan(problem: ReplanProblem, state: ReplanState | None, settings: ReplanSettings,
           rng: np.random.Generator) -> Replan:
    """One planning cycle (4.2): plan from ``problem.position`` at ``problem.time``.

    ``state`` None is the off-line plan (``initial_iterations``, shells 3-16/3-17); otherwise
    the shells advance (4-2..4-4, 4.3.2.2) and the population is reused (Algorithm 4.1) or
    drawn afresh (4.3.1) per ``settings.scheme``, for ``settings.iterations``. Never raises
    for a bad state of the world: a vehicle at the target gives status ``"arrived"``, a
    target or a position inside an obstacle ``"infeasible"`` (with the reason).
    """
    world = problem.world
    pos = problem.position
    if not np.all(np.isfinite(pos)) or not math.isfinite(problem.time):
        return _ended(problem, pos, "infeasible", "the vehicle's position or time is not finite",
                      state)
    expected = (state.arrival_time - problem.time if state is not None and
                math.isfinite(state.arrival_time) else math.nan)
    if not math.isfinite(expected):
        g0 = target_goal(problem.goal, problem.time, 0.0, world.dims)
        expected = float(np.linalg.norm(g0 - pos)) / problem.speed
    goal = target_goal(problem.goal, problem.time, expected, world.dims)
    if not np.all(np.isfinite(goal)):
        return _ended(problem, pos, "infeasible", "the goal is not finite", state)
    distance = float(np.linalg.norm(goal - pos))
    if distance <= settings.arrival_radius:
        return _ended(problem, goal, "arrived", None, state)
    why = world.point_problem(goal, problem.time + expected)
    if why:
        return _ended(problem, goal, "infeasible", f"target: {why}", state)
    # The vehicle is where it is: inside an obstacle's keep-out region (one just detected, or
    # one whose uncertainty grew over it) it plans its way out ("violating"); off the area or
    # on land no path can start.
    why = replace(world, obstacles=Obstacles.none()).point_problem(pos, problem.time)
    if why:
        return _ended(problem, goal, "infeasible", f"position: {why}", state)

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
    if state is None or reshelled or settings.scheme == "reactive":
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
    status, reason = "ok", None
    if violation > 0:
        status = "violating"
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
    """The single-vehicle on-line planner as an object: ``settings`` fixed, state passed in
    and out (``state None`` = the off-line plan). Pure: safe to call from an executor."""

    settings: ReplanSettings = field(default_factory=ReplanSettings)

    def plan(self, problem: ReplanProblem, state: ReplanState | None,
             rng: np.random.Generator) -> Replan:
        return replan(problem, state, self.settings, rng)


# -- the fleet: re-planning the rendezvous every cycle (issue 5 item 6) --------------------------

@dataclass(frozen=True, eq=False)
class FleetReplanState:
    """The previous cycle's DSSD population in world coordinates: per particle, every
    vehicle's control points (P, n, m, d), the rendezvous point (P, d), speed fractions and
    departures (P, n), and the vehicle ids in particle order."""

    ids: tuple[str, ...]
    control_points: np.ndarray
    points: np.ndarray
    speeds: np.ndarray
    departures: np.ndarray
    cycle: int = 0


@dataclass(frozen=True, eq=False)
class FleetReplan:
    """The fleet's re-planned rendezvous, the state for the next cycle, and how many control
    points of the previous population were kept."""

    plan: RendezvousPlan
    state: FleetReplanState
    kept: int
    total: int


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2 * np.pi) - np.pi


def _fleet_state(enc: DSSDEncoding, particles: np.ndarray, cycle: int) -> FleetReplanState:
    goals = enc.points(particles)
    polygons = enc.polygons(particles, goals)
    return FleetReplanState(tuple(v.id for v in enc.problem.vehicles), polygons[:, :, 1:-1].copy(),
                            goals, enc.speed_fractions(particles).copy(),
                            enc.departures(particles).copy(), cycle)


def _reused_fleet(enc: DSSDEncoding, previous: FleetReplanState, count: int,
                  rng: np.random.Generator) -> tuple[np.ndarray, int, int]:
    """The previous fleet population re-expressed about every vehicle's new position and the
    particle's point (5.5's relative shells), filtered into the new bounds (Algorithm 4.1):
    kept where inside, regenerated (4-2, 4-3) where not or where the vehicle is new."""
    problem = enc.problem
    d = problem.dims
    fresh = enc.initial(count, rng)
    lower, upper = enc.lower, enc.upper
    take = np.arange(count) % len(previous.points)
    out = fresh.copy()
    n_ctrl = enc.n_vehicles * enc.shell_lower.size
    n_point = enc.point_lower.size
    # The rendezvous point: the previous absolute point in the new parametrisation.
    pts = previous.points[take]
    if n_point:
        if problem.terms.scheme == "optimized-full-scale":
            q = pts[:, :n_point]
        else:
            rel = pts - enc.centre
            rho = np.linalg.norm(rel, axis=1)
            theta = np.arctan2(rel[:, 1], rel[:, 0]) % (2 * np.pi)
            cols = [rho, theta]
            if n_point == 3:
                cols.append(np.arccos(np.clip(np.divide(rel[:, 2], rho, out=np.zeros_like(rho),
                                                        where=rho > 0), -1, 1)))
            q = np.stack(cols, axis=1)
        sl = slice(n_ctrl, n_ctrl + n_point)
        ok = np.all((q >= lower[sl]) & (q <= upper[sl]), axis=1)
        out[:, sl] = np.where(ok[:, None], q, fresh[:, sl])
    goals = enc.points(out)
    m, k = enc.shell_lower.shape
    kept = 0
    index = {vid: i for i, vid in enumerate(previous.ids)}
    for i, vehicle in enumerate(problem.vehicles):
        j = index.get(vehicle.id)
        if j is None:
            continue
        c = previous.control_points[take, j]                          # (P, m, d)
        delta = goals - vehicle.start
        dist = np.maximum(np.linalg.norm(delta, axis=1), 1e-9)
        heading = np.arctan2(delta[:, 1], delta[:, 0])
        rel = c - vehicle.start
        s = np.linalg.norm(rel, axis=2)
        cols = [s / dist[:, None], _wrap(np.arctan2(rel[:, :, 1], rel[:, :, 0]) - heading[:, None])]
        if k == 3:
            polar = np.arccos(np.clip(delta[:, 2] / dist, -1, 1))
            phi = np.arccos(np.clip(np.divide(rel[:, :, 2], s, out=np.zeros_like(s), where=s > 0),
                                    -1, 1))
            cols.append(phi - polar[:, None])
        coords = np.stack(cols, axis=2)                               # (P, m, k)
        if k == 3 and vehicle.kind == "asv":   # an ASV's polar offset is unused: keep it in bounds
            coords[:, :, 2] = 0.5 * (enc.shell_lower[:, 2] + enc.shell_upper[:, 2])
        # The shells are relative (s / l): as the vehicle closes in they widen, so an old
        # control point may now belong to another shell. Each new shell takes the first old
        # point of the particle that lies inside it (points behind the vehicle fall outside
        # every shell and are dropped); a shell left empty is regenerated.
        lo, hi = enc.shell_lower[None, :, None], enc.shell_upper[None, :, None]
        inside = np.all((coords[:, None] >= lo) & (coords[:, None] <= hi), axis=3)  # (P, m, m)
        has = inside.any(axis=2)
        chosen = coords[np.arange(count)[:, None], inside.argmax(axis=2)]
        sl = slice(i * m * k, (i + 1) * m * k)
        block = out[:, sl].reshape(count, m, k)
        out[:, sl] = np.where(has[:, :, None], chosen, block).reshape(count, -1)
        kept += int(has.sum())
        # Speed fraction and departure: kept where still inside their windows.
        for col, prev in ((n_ctrl + n_point + i, previous.speeds[take, j]),
                          (n_ctrl + n_point + enc.n_vehicles + i,
                           np.zeros(count) if previous.departures.size == 0
                           else previous.departures[take, j])):
            ok = (prev >= lower[col]) & (prev <= upper[col])
            out[:, col] = np.where(ok, prev, fresh[:, col])
    return out, kept, count * enc.n_vehicles * m


def replan_rendezvous(problem: RendezvousProblem, state: FleetReplanState | None,
                      settings: PathSettings, optimiser: OptimiserSettings,
                      rng: np.random.Generator, scheme: str = "replan") -> FleetReplan:
    """Re-plan the fleet's rendezvous from every vehicle's current (predicted) state: the
    vehicles' ``start`` are their positions at ``problem.t0`` (= t + dt), and the point (a
    ``fixed`` one may move) and speeds are chosen again by DSSD-QPSO (chapter 5), starting
    from the previous cycle's population (Algorithm 4.1) unless ``scheme`` is "reactive" or
    there is no ``state``. Vehicles are matched by id; a vehicle new to the fleet gets fresh
    control points. A vehicle inside an obstacle's keep-out region plans its way out (its
    plan is flagged infeasible with the violation) rather than failing the fleet."""
    if scheme not in SCHEMES:
        raise ValueError(f"unknown re-planning scheme {scheme!r}; valid: {', '.join(SCHEMES)}")
    enc = encode(problem, settings)
    initial, kept, total = None, 0, 0
    if state is not None and scheme == "replan":
        initial, kept, total = _reused_fleet(enc, state, optimiser.population, rng)
    plan = plan_rendezvous(problem, settings, optimiser, rng, initial=initial,
                           start_in_obstacle=True)
    population = plan.population if plan.population is not None else enc.initial(2, rng)
    new_state = _fleet_state(enc, population, 0 if state is None else state.cycle + 1)
    return FleetReplan(plan, new_state, kept, total)
