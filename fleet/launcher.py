"""``fleet run``: the whole fleet as separate OS processes over Zenoh, to rendezvous.

Every component is its own ``python -m fleet`` process and Zenoh peer on its own loopback
endpoint, connected to the simulator's (multicast scouting off; peers find each other through
the sessions they share). No port is chosen in advance: every component listens on
``tcp/127.0.0.1:0``, so the system gives it a free port at bind, and writes the endpoint it got
to a ready file; the launcher starts the hub (the simulator, or the router under ``--secure``),
reads its endpoint, then starts the others connected to it and waits until each is ready. A
component that exits before it is ready is started again (``LAUNCH_ATTEMPTS`` in all); one that
still cannot start is a :class:`LaunchError`, not a mission result.

The launcher starts the recorder, the simulator, the coordinator and one agent per vehicle,
then watches the bus as one more peer: it stops the run once the simulator has ended the
mission (its mission-complete: every vehicle of the latest plan has arrived), or the sim time
limit passes, or a component dies, or the wall limit is reached; then it sends SIGTERM to every
child, waits for them to finish their files, reads the log with ``fleet analyze``'s code and
writes ``DIR/summary.json`` (``all_met`` only when every vehicle of the scenario arrived).
"""

from __future__ import annotations

import asyncio
import json
import logging
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fleet.components import LAUNCHER_PID_ENV
from fleet import lifecycle
from fleet.faults import Drill, FaultSpec
from fleet.mission_figures import (MissionRecord, PlanDeparture, has_arrived, newest_plan,
                                   plan_departure, vehicle_record)
from fleet.run_summary import BusObservations, ChildRecord, RunRecord, summarise
from fleet.scenario.specs import Scenario
from protocols import keys
from protocols.errors import ProtocolError
from protocols.inbox import Inbox
from protocols.messages import Clock, FleetEvent, Plan, VehicleState
from protocols.units import NS
from protocols.zenoh_bus import Endpoints, TransportError, ZenohBus, open_session

DEFAULT_SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "default.toml"
ANY_LOOPBACK_PORT = "tcp/127.0.0.1:0"   # the system picks a free port when the listener binds
LAUNCH_ATTEMPTS = 3                     # starts of a component before its launch has failed
EXIT_BAD_INPUT = 2                      # a component that refuses its input is not retried
READY_TIMEOUT = 60.0                    # seconds a started component has to open its session
ARRIVAL_GRACE_S = 5.0                   # wall seconds for the arrivals the simulator counted

log = logging.getLogger("launcher")


def _sim_time(seconds: float, scale: float | None = None) -> str:
    """Sim time for the progress lines: in hours when ``scale`` (default: the time itself, the
    mission's length for a plan) is an hour or more, else in seconds."""
    hours = (seconds if scale is None else scale) >= 3600
    return f"{seconds / 3600:.2f} h" if hours else f"{seconds:.0f} s"


class LaunchError(ProtocolError):
    """A component could not start (after its retries): ``fleet run`` exits 1 with this."""


def free_port() -> int:
    """A port that was free a moment ago. Racy: it can be taken (even handed out again by
    this very call) before whoever is told the number binds it, so nothing in the fleet uses
    it any more; listen on :data:`ANY_LOOPBACK_PORT` and read the port back instead
    (:func:`wait_ready`)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def read_ready(path: Path) -> dict | None:
    """A component's ready report (:func:`fleet.components.report_ready`), None before it."""
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        return None


def wait_ready(path: Path, process: subprocess.Popen, timeout: float = READY_TIMEOUT) -> dict:
    """Wait for a component started with ``--ready-file path`` to report; its report.

    Raises
    ------
    LaunchError
        When it exits first or does not report within ``timeout`` seconds.
    """
    deadline = time.monotonic() + timeout
    while True:
        report = read_ready(path)
        if report is not None:
            return report
        if process.poll() is not None:
            raise LaunchError(f"it exited with code {process.returncode} before it was ready")
        if time.monotonic() > deadline:
            raise LaunchError(f"it did not open its session within {timeout:.0f} s")
        time.sleep(0.02)


@dataclass
class Child:
    name: str
    role: str
    argv: list[str]
    log: Path
    process: subprocess.Popen | None = None
    exit_code: int | None = None
    started: float = 0.0
    killed: bool = False             # by a fault drill: its death is expected
    hung: bool = False
    pids: list[int] = field(default_factory=list)
    ready: Path | None = None        # the component writes its endpoints here once it is up
    hub: bool = False                # the others connect to it (the simulator, or the router)
    launch_attempts: int = 0

    def start(self, env: dict, retry: bool = False) -> None:
        """Start the process. ``retry``: again after a start that failed, still the same
        launch (the log goes on; the failed process does not count as a restart)."""
        if self.name != "coordinator":   # the planner uses every core; the others need one
            env = {**env, "NUMBA_NUM_THREADS": env.get("NUMBA_NUM_THREADS", "1")}
        self.log.parent.mkdir(parents=True, exist_ok=True)
        if self.ready is not None:
            self.ready.unlink(missing_ok=True)
        if retry and self.pids:
            self.pids.pop()
        else:
            self.launch_attempts = 0
        with open(self.log, "ab" if self.pids or retry else "wb") as out:
            self.process = subprocess.Popen(self.argv, stdout=out, stderr=subprocess.STDOUT,
                                            env=env, start_new_session=True)
        self.started = time.monotonic()
        self.killed = False
        self.launch_attempts += 1
        self.pids.append(self.process.pid)

    def ready_report(self) -> dict | None:
        """What it reported once its session was open (None: not yet)."""
        return read_ready(self.ready) if self.ready is not None else None

    def why_not_started(self) -> str:
        """The last line its log holds (the component's own one-line error), or its code."""
        try:
            lines = [line.strip() for line in self.log.read_text(errors="replace").splitlines()]
        except OSError:
            lines = []
        last = next((line for line in reversed(lines) if line), "")
        code = self.process.returncode if self.process is not None else None
        return " ".join(last.split()) or f"exited with code {code}"

    def kill(self) -> None:
        """SIGKILL the component (its whole process group), as a crash would."""
        if self.alive():
            self.killed = True
            os.killpg(self.process.pid, signal.SIGKILL)
            self.process.wait()

    def hang(self) -> None:
        """SIGSTOP the component: alive but silent, as a hung process; SIGKILLed at the end."""
        if self.alive():
            self.killed = True
            self.hung = True
            os.killpg(self.process.pid, signal.SIGSTOP)

    @property
    def pid(self) -> int | None:
        return self.process.pid if self.process else None

    def alive(self) -> bool:
        return self.process is not None and self.process.poll() is None

    def record(self) -> ChildRecord:
        """The child as the summary reports it."""
        return ChildRecord(self.name, self.role, self.pid, tuple(self.pids), self.exit_code,
                           self.log, self.killed)


@dataclass
class Watch:
    """What the launcher learns from the bus: enough to decide when to stop, and the fallback
    record of the run when its log does not hold all of it (after a recorder drill)."""

    vehicles: tuple[str, ...]           # the scenario's: every one must meet
    drag_constants: Mapping[str, float] = field(default_factory=dict)   # K of (5-9), (5-11)
    sim_t: float = 0.0
    sim_running: bool = True
    first_plans: dict[str, Plan] = field(default_factory=dict)
    plans: dict[str, Plan] = field(default_factory=dict)
    states: dict[str, VehicleState] = field(default_factory=dict)
    arrivals: dict[str, float] = field(default_factory=dict)
    events: list[dict] = field(default_factory=list)
    completed: tuple[str, ...] | None = None   # the simulator said: these met, mission over
    # (stamp_ns, state) of each vehicle up to its arrival, and each plan it was sent: its
    # departure and energies follow from them by fleet analyze's rules (vehicle_record)
    reports: dict[str, list[tuple[int, VehicleState]]] = field(default_factory=dict)
    plan_departures: dict[str, list[PlanDeparture]] = field(default_factory=dict)

    def expected(self) -> set[str]:
        """The vehicles that must meet: every vehicle of the scenario, restarted ones and
        those the latest plan dropped included."""
        return set(self.vehicles)

    def latest_fleet(self) -> set[str]:
        """The vehicles the latest plan expects at the rendezvous."""
        newest = newest_plan(self.plans.values())
        return set(newest.fleet) if newest is not None else set(self.vehicles)

    def all_met(self) -> bool:
        """Every vehicle of the scenario has arrived."""
        return bool(self.plans) and self.expected() <= set(self.arrivals)

    def latest_plan_met(self) -> bool:
        """Every vehicle of the latest plan has arrived: the simulator ends the mission there,
        with or without the vehicles that plan dropped."""
        return bool(self.plans) and self.latest_fleet() <= set(self.arrivals)

    def on_plan(self, plan: Plan) -> None:
        """A plan sent to a vehicle: its first, its newest (epoch, sequence), and every one's
        departure."""
        self.first_plans.setdefault(plan.vehicle, plan)
        self.plan_departures.setdefault(plan.vehicle, []).append(plan_departure(plan))
        old = self.plans.get(plan.vehicle)
        if old is None or (plan.epoch, plan.sequence) > (old.epoch, old.sequence):
            self.plans[plan.vehicle] = plan

    def on_state(self, stamp_ns: int, state: VehicleState) -> None:
        """A vehicle's own state report: its last, and those up to its first arrival."""
        vid = state.vehicle
        self.states[vid] = state
        if vid in self.arrivals:
            return
        self.reports.setdefault(vid, []).append((stamp_ns, state))
        if has_arrived(state):
            self.arrivals[vid] = state.arrived_ns / NS

    def observations(self) -> BusObservations:
        """A frozen copy of what has been seen so far; each vehicle's departure and energies
        by the rules of ``fleet analyze`` (:func:`fleet.mission_figures.vehicle_record`)."""
        records = {vid: vehicle_record(self.reports.get(vid, ()), self.first_plans.get(vid),
                                       self.plans.get(vid), self.plan_departures.get(vid, ()))
                   for vid in set(self.reports) | set(self.first_plans)}
        return BusObservations(
            self.vehicles, self.sim_t, frozenset(self.expected()), dict(self.first_plans),
            dict(self.plans), dict(self.states), dict(self.arrivals),
            {vid: r.energy_at_departure for vid, r in records.items()},
            {vid: r.energy_at_arrival for vid, r in records.items()
             if r.energy_at_arrival is not None}, tuple(self.events),
            {vid: r.departure_s for vid, r in records.items() if r.departure_s is not None},
            {vid: r.planned_departure_s for vid, r in records.items()
             if r.planned_departure_s is not None}, dict(self.drag_constants))


class Launcher:
    def __init__(self, scenario: Scenario, scenario_path: Path, out: Path,
                 wall_limit: float = 600.0, time_limit: float | None = None,
                 progress: bool | str = False, coordinator_on: str | None = None,
                 mavlink_udp: str | None = None, faults: tuple[FaultSpec, ...] = (),
                 standby: bool = False, restart_after: float = 2.0,
                 secure: bool = False, soak: bool = False) -> None:
        self.secure = secure
        self.soak = soak                  # run on to the time limit, sampling memory
        self.memory: dict[str, list[tuple[float, float, int]]] = {}
        self.security: dict[str, Path] = {}
        self.coordinator_on = coordinator_on
        self.mavlink_udp = mavlink_udp
        self.drills = [Drill(f) for f in faults]
        self.standby = standby
        self.restart_after = restart_after
        self.env: dict = {}
        self.scenario = scenario
        self.scenario_path = scenario_path
        self.out = out
        self.wall_limit = wall_limit
        self.time_limit = time_limit
        # progress on stderr: "status" (a terminal: stage lines and a status line), "lines"
        # (a pipe: stage lines only), False (nothing); True is "status"
        self.progress = "status" if progress is True else progress
        self._progress_plans: set[str] = set()               # the plan ids shown
        self._progress_shown = 0.0                           # when the status line was drawn
        self._progress_watch = time.monotonic()              # when the watch began
        self.children: list[Child] = []
        self.watch = Watch(tuple(v.id for v in scenario.vehicles),
                           {v.id: v.drag_constant for v in scenario.vehicles})
        self.inbox = Inbox("launcher")
        self.stop_reason = ""
        self.hub = ""                     # the hub's endpoint, once it has reported it
        self.log = "run.mcap"                      # the file that holds the run's data
        self.mission: MissionRecord | None = None  # the log's record (see _read_log)
        self.log_note: str | None = None
        self.log_recovered: dict | None = None
        self.log_missing: tuple[str, ...] = ()     # arrivals the bus showed and the log lacks
        self.unseen_arrivals: tuple[str, ...] = ()  # the simulator counted, the bus never showed

    # ---- processes ---------------------------------------------------------------------------
    def _argv(self, component: list[str], stats: Path, ready: Path,
              identity: str = "") -> list[str]:
        """The command line of a component, but for the hub's endpoint (:meth:`_connect`)."""
        scenario = [] if component[0] in ("mavlink", "router") else [str(self.scenario_path)]
        argv = [sys.executable, "-m", "fleet", *component, *scenario, "--stats", str(stats),
                "--ready-file", str(ready)]
        if self.secure:   # every component a client of the router, with its own credentials
            config = self.security["router" if component[0] == "router" else identity]
            argv += ["--zenoh-config", str(config)]
            if component[0] == "router":
                return argv + ["--listen", ANY_LOOPBACK_PORT]
            return argv + ["--mode", "client"]
        return argv + ["--listen", ANY_LOOPBACK_PORT]

    @staticmethod
    def _connect(child: Child, hub: str) -> None:
        """Point a child (not the hub) at the hub's endpoint, once that is known."""
        if "--connect" not in child.argv:
            child.argv += ["--connect", hub]

    def plan_children(self) -> None:
        """The children to start (:meth:`start_children`), none started yet."""
        specs = [("recorder", "recorder", ["recorder", "--out", str(self.out / "run.mcap"),
                                           "--metadata", str(self.out / "metadata.json")]),
                 ("sim", "sim", ["sim", "--wait-for", "recorder", "--wait-for", "launcher"]
                  + (["--time-limit", str(self.time_limit)] if self.time_limit else [])
                  + (["--soak"] if self.soak else [])),
                 ]
        if self.coordinator_on is None:
            specs.append(("coordinator", "coordinator", ["coordinator"]))
        if self.standby:
            specs.append(("coordinator-standby", "standby coordinator",
                          ["coordinator", "--name", "coordinator-standby", "--epoch", "2",
                           "--standby"]))
        if self.mavlink_udp:
            specs.append(("mavlink", "MAVLink bridge", ["mavlink", "--udp", self.mavlink_udp]))
        for v in self.scenario.vehicles:
            if v.id == self.coordinator_on:
                specs.append((v.id, f"agent ({v.kind}) + coordinator",
                              ["agent", "--id", v.id, "--coordinator"]))
            else:
                specs.append((v.id, f"agent ({v.kind})", ["agent", "--id", v.id]))
        if self.secure:
            from fleet.security import init
            self.security = init(self.scenario, self.out / "security", self.coordinator_on)
            specs.insert(0, ("router", "router", ["router"]))
        hub_name = "router" if self.secure else "sim"
        for name, role, component in specs:
            stats = self.out / "components" / f"{name}.json"
            ready = self.out / "components" / f"{name}.ready.json"
            identity = "coordinator" if name == "coordinator" else name
            argv = self._argv(component, stats, ready, identity)
            self.children.append(Child(name, role, argv, self.out / "logs" / f"{name}.log",
                                       ready=ready, hub=name == hub_name))

    def start_children(self) -> str:
        """Start the hub, then the others connected to it; the hub's endpoint."""
        hub = self.start_hub()
        self.start_others(hub)
        return hub

    def start_hub(self) -> str:
        """Start the hub (the simulator, or the router when secure) and wait until it listens;
        the endpoint it reported (the port the system gave it)."""
        env = dict(os.environ)
        env["PYTHONUNBUFFERED"] = "1"
        env[LAUNCHER_PID_ENV] = str(os.getpid())   # the children stop if the launcher dies
        self.env = env
        hub = next(c for c in self.children if c.hub)
        report = self._start_ready([hub])[hub.name]
        endpoints = [ep for ep in report.get("listen", ()) if ep.startswith("tcp/")]
        if not endpoints:
            raise LaunchError(f"{hub.name} could not start: it reported no TCP endpoint "
                              f"({report.get('listen')})")
        self.hub = endpoints[0]
        return self.hub

    def start_others(self, hub: str) -> None:
        """Start every child but the hub, connected to ``hub``, and wait until each is up."""
        rank = {"sim": 1, "recorder": 2}
        order = sorted((c for c in self.children if not c.hub),
                       key=lambda c: rank.get(c.name, 3))
        for child in order:
            self._connect(child, hub)
        self._start_ready(order, tuple(c for c in self.children if c.hub))

    def _start_ready(self, children: list[Child], needed: tuple[Child, ...] = (),
                     timeout: float = READY_TIMEOUT) -> dict[str, dict]:
        """Start ``children`` and wait until every one has opened its session (its ready file);
        one that exits first is started again, up to ``LAUNCH_ATTEMPTS`` starts in all, unless
        it refused its input (exit 2: it would refuse it again). The ``needed`` ones (the hub)
        must stay up meanwhile. Their reports by name.

        Raises
        ------
        LaunchError
            When one still cannot start, or is not ready within ``timeout`` seconds.
        """
        for child in children:
            child.start(self.env)
        waiting = list(children)
        reports: dict[str, dict] = {}
        deadline = time.monotonic() + timeout
        while waiting:
            for hub in needed:
                if not hub.alive():
                    raise LaunchError(f"{hub.name} exited while the others started: "
                                      f"{hub.why_not_started()}")
            for child in list(waiting):
                report = child.ready_report()
                if report is not None:
                    reports[child.name] = report
                    waiting.remove(child)
                elif not child.alive():
                    why = child.why_not_started()
                    refused = child.process is not None and \
                        child.process.returncode == EXIT_BAD_INPUT
                    if refused or child.launch_attempts >= LAUNCH_ATTEMPTS:
                        raise LaunchError(f"{child.name} could not start: {why}")
                    log.info("%s exited before it was ready (%s); starting it again",
                             child.name, why)
                    child.start(self.env, retry=True)
            if waiting and time.monotonic() > deadline:
                raise LaunchError(f"{waiting[0].name} could not start: no session within "
                                  f"{timeout:.0f} s")
            time.sleep(0.02)
        return reports

    def stop_children(self, grace: float = 10.0) -> None:
        for c in self.children:          # a hung drill target cannot answer SIGTERM
            if c.hung and c.alive():
                c.kill()
        # Agents and the coordinator first, the recorder last so it logs their goodbyes.
        for group in (lambda c: c.name not in ("sim", "recorder", "mavlink", "router"),
                      lambda c: c.name in ("sim", "mavlink"),
                      lambda c: c.name == "recorder", lambda c: c.name == "router"):
            batch = [c for c in self.children if group(c) and c.alive()]
            for c in batch:
                c.process.send_signal(signal.SIGTERM)
            deadline = time.monotonic() + grace
            for c in batch:
                try:
                    c.process.wait(max(0.1, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    c.process.kill()
                    c.process.wait()
        for c in self.children:
            if c.process is not None:
                c.exit_code = c.process.returncode

    # ---- the bus watch -----------------------------------------------------------------------
    def _on_clock(self, key: str, payload: bytes) -> None:
        env = self.inbox.accept(key, payload, Clock)
        if env is not None:
            self.watch.sim_t = env.stamp_ns / NS
            self.watch.sim_running = env.message.running

    def _on_plan(self, key: str, payload: bytes) -> None:
        env = self.inbox.accept(key, payload, Plan)
        if env is not None:
            self.watch.on_plan(env.message)

    def _on_state(self, key: str, payload: bytes) -> None:
        env = self.inbox.accept(key, payload, VehicleState)
        if env is not None:
            self.watch.on_state(env.stamp_ns, env.message)

    def _on_event(self, key: str, payload: bytes) -> None:
        env = self.inbox.accept(key, payload, FleetEvent)
        if env is not None:
            e = env.message
            self.watch.events.append({"t": env.stamp_ns / NS, "event": e.event,
                                      "subject": e.subject, "detail": e.detail, "value": e.value,
                                      "sender": env.sender, "wall": time.monotonic()})
            self._drill_event(e, env.sender)
            if e.event == "mission-complete":   # only the simulator's is accepted (the key's)
                self.watch.completed = tuple(v for v in e.detail.split(",") if v)

    def _endpoints(self, hub: str) -> Endpoints:
        """The launcher's own Zenoh endpoints: a peer of the hub, or a client when secure."""
        if self.secure:
            return Endpoints("client", (), (hub,), 30.0,
                             config_file=str(self.security["launcher"]))
        return Endpoints(listen=(ANY_LOOPBACK_PORT,), connect=(hub,), connect_timeout_s=30.0)

    async def _watch(self, hub: str) -> None:
        loop = asyncio.get_running_loop()
        session = await loop.run_in_executor(None, open_session, self._endpoints(hub))
        bus = ZenohBus("launcher", session, loop)
        # A SIGTERM during the launch was only noted (fleet.lifecycle): it stops the run now.
        interrupted = [signal.Signals(s).name for s in lifecycle.requested]
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, interrupted.append, signal.Signals(sig).name)
        subs = [bus.subscribe(keys.CLOCK, self._on_clock),
                bus.subscribe("fleet/*/plan", self._on_plan),
                bus.subscribe("fleet/*/state", self._on_state),
                bus.subscribe(keys.EVENTS, self._on_event)]
        token = bus.declare_token(keys.alive("launcher"))   # the simulator starts once we listen
        try:
            await self._watch_until_done(interrupted)
        finally:
            self._progress_end()
            token.close()
            for s in subs:
                s.close()
            bus.close()

    async def _watch_until_done(self, interrupted: list[str]) -> None:
        """Poll the watch until the run is over; ``self.stop_reason`` says why."""
        started = time.monotonic()
        last_sampled = 0.0
        self._progress_start()
        while True:
            await asyncio.sleep(0.05)
            if interrupted:
                self.stop_reason = f"interrupted ({interrupted[0]})"
                return
            if time.monotonic() - last_sampled > 2.0:
                last_sampled = time.monotonic()
                self._sample_memory()
            if self.watch.completed is not None and not self.soak:
                await self._await_arrivals()
                self.stop_reason = self._met_reason()
                return
            reason = self._stop_reason(started)
            if reason is not None:
                self.stop_reason = reason
                return
            self._show_progress()

    async def _await_arrivals(self) -> None:
        """Once the simulator has ended the mission: the arrivals it counted reach the launcher
        on the vehicles' own keys too, perhaps a moment later on a busy machine. Wait for them
        (for the bus record, which the summary's figures come from only when the log is short)
        while their agents live, at most ``ARRIVAL_GRACE_S``; those still unseen are noted
        (:attr:`unseen_arrivals`). Nothing the summary reports as a result waits on this: the
        stop reason is the simulator's word (:meth:`_met_reason`), the figures the log's."""
        deadline = time.monotonic() + ARRIVAL_GRACE_S
        while time.monotonic() < deadline:
            unseen = [v for v in self.watch.completed or () if v not in self.watch.arrivals]
            waiting = [v for v in unseen if (c := self._child(v)) is not None and c.alive()]
            if not waiting:
                break
            await asyncio.sleep(0.05)
        self.unseen_arrivals = tuple(v for v in self.watch.completed or ()
                                     if v not in self.watch.arrivals)

    def _met_reason(self) -> str:
        """Why the mission is over, once the simulator has said so (its mission-complete names
        the vehicles that met): every vehicle of the scenario met, or every vehicle of the
        latest plan did while the plan had dropped some (lost, not back in time); ``all_met``
        then says no. The simulator's word and the arrivals seen, never how soon they came."""
        met = set(self.watch.completed or ()) | set(self.watch.arrivals)
        missing = [v for v in self.watch.vehicles if v not in met]
        if not missing:
            return "all vehicles met"
        return f"the latest plan's vehicles met; {', '.join(missing)} not among them"

    def _stop_reason(self, started: float) -> str | None:
        """Why the run must stop short of the rendezvous now, if it must (after this poll's
        fault drills): the sim time limit, a component that died unbidden, the wall clock."""
        if not self.watch.sim_running:
            return "sim time limit reached"
        self._run_drills()
        dead = [c for c in self.children if not c.alive() and not c.killed]
        if dead:
            return f"{dead[0].name} exited with code {dead[0].process.returncode}"
        if time.monotonic() - started > self.wall_limit:
            return f"wall-clock limit of {self.wall_limit:.0f} s reached"
        return None

    def _sample_memory(self) -> None:
        """Resident set size (kB) of every live component, with sim and wall time."""
        for c in self.children:
            if not c.alive():
                continue
            try:
                status = Path(f"/proc/{c.pid}/status").read_text()
                rss = int(next(line for line in status.splitlines()
                               if line.startswith("VmRSS:")).split()[1])
            except (OSError, StopIteration, ValueError):
                continue
            self.memory.setdefault(c.name, []).append((self.watch.sim_t, time.monotonic(), rss))

    def memory_report(self) -> dict:
        """Per component: first and last RSS after the first tenth of the run, and the growth."""
        out = {}
        for name, samples in self.memory.items():
            if len(samples) < 3:
                continue
            settled = samples[max(1, len(samples) // 10):]
            first, last = settled[0][2], settled[-1][2]
            out[name] = {"samples": len(samples), "rss_kb_first": first, "rss_kb_last": last,
                         "rss_kb_max": max(s[2] for s in settled),
                         "growth": (last - first) / first if first else None}
        return out

    # ---- fault drills ------------------------------------------------------------------------
    def _mission_s(self) -> float | None:
        plans = list(self.watch.first_plans.values())
        return plans[0].rendezvous_time_ns / NS if plans else None

    def _child(self, name: str) -> Child | None:
        return next((c for c in self.children if c.name == name), None)

    def _run_drills(self) -> None:
        now = time.monotonic()
        for d in self.drills:
            child = self._child(d.spec.target)
            if d.killed_wall is None and d.spec.due(self.watch.sim_t, self._mission_s()):
                if child is None or not child.alive():
                    d.notes.append("target not running at the time of the drill")
                    d.killed_wall = now
                    continue
                child.hang() if d.spec.action == "hang" else child.kill()
                d.killed_wall, d.killed_sim = time.monotonic(), self.watch.sim_t
            elif (d.killed_wall is not None and d.restarted_wall is None and child is not None
                  and d.spec.action == "kill"
                  and d.spec.target in self.watch.vehicles and self.restart_after >= 0
                  and now - d.killed_wall >= self.restart_after and not child.alive()):
                child.start(self.env)
                d.restarted_wall = time.monotonic()

    def _drill_event(self, e: FleetEvent, sender: str) -> None:
        now = time.monotonic()
        for d in self.drills:
            if d.killed_wall is None:
                continue
            target = d.spec.target
            if e.event == "vehicle-lost" and e.subject == target and d.detected_wall is None:
                d.detected_wall = now
            elif e.event == "replanned" and f"{target} lost" in e.detail:
                d.replanned = True
            elif e.event == "leader" and target == "coordinator" and d.takeover_wall is None:
                d.takeover_wall = d.detected_wall = now
            elif (e.event == "vehicle-joined" and e.subject == target
                  and d.restarted_wall is not None and d.rejoined_wall is None):
                d.rejoined_wall = now
            elif e.event == "replanned" and f"{target} joined" in e.detail:
                d.replanned_on_rejoin = True
            if (e.event == "replanned" and target == "coordinator"
                    and sender == "coordinator-standby" and d.first_plan_wall is None
                    and not e.detail.startswith("infeasible")):
                d.first_plan_wall = now
                d.replanned = True

    # ---- progress on stderr -------------------------------------------------------------------
    # A line per stage (launched, planning, running, stopped) and per plan, on a terminal and
    # through a pipe alike; on a terminal also a status line, rewritten in place: the wait for
    # the first plan, then the sim time and each vehicle's distance to the rendezvous.
    def _say(self, line: str) -> None:
        """A stage's or a plan's line (over the status line on a terminal)."""
        if not self.progress:
            return
        clear = "\r\x1b[K" if self.progress == "status" else ""
        sys.stderr.write(f"{clear}fleet run: {line}\n")
        sys.stderr.flush()
        self._progress_shown = 0.0          # redraw the status line at once

    def _progress_start(self) -> None:
        """The launch is over and the watch begins: the launched and planning stages."""
        self._progress_watch = time.monotonic()
        launched = min((c.started for c in self.children if c.started), default=None)
        took = f" in {self._progress_watch - launched:.1f} s" if launched else ""
        self._say(f"launched {len(self.children)} processes{took} "
                  f"({', '.join(c.name for c in self.children)}; logs in {self.out / 'logs'})")
        self._say(f"planning the first rendezvous of {', '.join(self.watch.vehicles)} ...")

    def _plan_progress(self) -> None:
        """A line for each new plan (the newest (epoch, sequence) the vehicles were sent, once
        per plan id: a plan sent again to a vehicle that did not confirm it has a new sequence);
        after the first, the running stage."""
        newest = newest_plan(self.watch.plans.values())
        if newest is None or newest.plan_id in self._progress_plans:   # a plan sent again
            return
        first = not self._progress_plans
        self._progress_plans.add(newest.plan_id)
        p = newest.rendezvous_point
        wall = time.monotonic() - self._progress_watch
        meet = newest.rendezvous_time_ns / NS
        self._say(f"plan {newest.plan_id} at t = {_sim_time(newest.valid_from_ns / NS, meet)} "
                  f"({wall:.1f} s after launch): {', '.join(newest.fleet)} meet at "
                  f"({p[0] / 1000:.2f}, {p[1] / 1000:.2f}) km at t = {_sim_time(meet)}")
        if first:
            self._say("running to the rendezvous: the sim clock advances as fast as every "
                      "component answers")

    def _show_progress(self) -> None:
        """Called every poll of the watch: new plans' lines, and the status line at most every
        half second on a terminal."""
        if not self.progress:
            return
        self._plan_progress()
        if self.progress != "status" or time.monotonic() - self._progress_shown < 0.5:
            return
        self._progress_shown = time.monotonic()
        if not self._progress_plans:
            waited = time.monotonic() - self._progress_watch
            hint = ("  (a first run after a change to the planner compiles it: see "
                    f"{self.out / 'logs' / 'coordinator.log'})") if waited > 20 else ""
            sys.stderr.write(f"\r\x1b[Kplanning the first rendezvous: {waited:.0f} s{hint}")
            sys.stderr.flush()
            return
        parts = []
        for vid in self.watch.vehicles:
            s = self.watch.states.get(vid)
            plan = self.watch.plans.get(vid)
            if s is None or plan is None:
                parts.append(f"{vid} -")
                continue
            d = float(np.linalg.norm(np.asarray(plan.rendezvous_point) - np.asarray(s.position)))
            parts.append(f"{vid} {'met' if s.mode == 'arrived' else f'{d / 1000:.1f} km'}")
        sys.stderr.write(f"\r\x1b[Kt = {self.watch.sim_t / 3600:5.2f} h  " + "  ".join(parts))
        sys.stderr.flush()

    def _progress_end(self) -> None:
        """The watch is over: the stopped stage, with why, the sim time and the wall time."""
        if not self.progress:
            return
        self._plan_progress()
        wall = time.monotonic() - self._progress_watch
        self._say(f"stopped at t = {_sim_time(self.watch.sim_t)}, {wall:.0f} s after launch: "
                  f"{self.stop_reason or 'the watch ended'}; stopping the processes and "
                  "reading the log ...")

    # ---- the run -----------------------------------------------------------------------------
    def run(self) -> dict:
        """Launch, watch, stop, summarise; the summary.

        Raises
        ------
        LaunchError
            When a component (or the launcher's own session) could not start: every child
            started is stopped and no summary is written (the run never began).
        """
        self.out.mkdir(parents=True, exist_ok=True)
        (self.out / "summary.json").unlink(missing_ok=True)   # an older run's is not this one
        self.plan_children()
        wall_start = time.monotonic()
        metadata = self._metadata()
        try:
            hub = self.start_hub()
            metadata["hub"] = hub              # before the recorder starts: it records this
            (self.out / "metadata.json").write_text(json.dumps(metadata))
            self.start_others(hub)
        except BaseException:
            self.stop_children()
            raise
        metadata["components_started"] = {c.name: {"pid": c.pid, "role": c.role,
                                                   "host": socket.gethostname(),
                                                   "launch_attempts": c.launch_attempts}
                                          for c in self.children}
        (self.out / "metadata.json").write_text(json.dumps(metadata))
        try:
            asyncio.run(self._watch(hub))
        except KeyboardInterrupt:
            self.stop_reason = "interrupted"
        except TransportError as exc:   # the launcher's own session
            raise LaunchError(f"launcher could not start: {exc}") from None
        finally:
            self.stop_children()
        wall = time.monotonic() - wall_start
        self._read_log()
        summary = self.summary(wall)
        (self.out / "summary.json").write_text(json.dumps(summary, indent=1))
        return summary

    def _read_log(self) -> None:
        """Once the recorder has stopped: the log's record of the run, read with the code of
        ``fleet analyze``, for the summary's executed figures. After a recorder drill the log
        ends at the kill: its readable part is rewritten as ``run-recovered.mcap`` (the file
        that holds the run's data) and the figures come from the bus instead; so they do when
        the log lacks an arrival that the launcher saw on the bus (the recorder missed it)."""
        from fleet.analysis import load_run, mission_record
        from protocols.mcap_log import LogError, recover
        drill = next((d for d in self.drills if d.spec.target == "recorder" and d.killed_wall),
                     None)
        if drill is not None:       # the killed recorder left a partial file
            result = recover(self.out / "run.mcap", self.out / "run-recovered.mcap")
            self.log = "run-recovered.mcap"
            self.log_recovered = {"messages": result.messages, "damage": result.damage}
            when = (f" at t = {drill.killed_sim:.0f} s" if drill.killed_sim is not None else "")
            self.log_note = (f"the recorder was killed by the drill {drill.spec.text}{when}, "
                             f"so {self.log} ends there")
            if self.unseen_arrivals:
                self.log_note += (f"; the simulator counted the arrivals of "
                                  f"{', '.join(self.unseen_arrivals)}, which the launcher did "
                                  f"not see within {ARRIVAL_GRACE_S:g} s")
            return
        try:
            self.mission = mission_record(load_run(self.out / self.log))
        except (LogError, OSError) as exc:
            self.log_note = f"{self.log} could not be read ({exc})"
            return
        seen = set(self.watch.arrivals)
        logged = {v for v, r in self.mission.vehicles.items() if r.arrival_s is not None}
        missing = [v for v in self.watch.vehicles if v in seen - logged]
        if missing:                 # the recorder missed what the bus showed: the log is short
            self.mission = None
            self.log_missing = tuple(missing)
            self.log_note = (f"{self.log} lacks {len(missing)} of the {len(seen)} arrivals that "
                             f"the launcher saw on the bus ({', '.join(missing)}): the recorder "
                             "missed those states")
        elif logged - seen:
            self.log_note = (f"the launcher's watch missed the arrivals of "
                             f"{', '.join(sorted(logged - seen))}; the log has them")

    def _metadata(self) -> dict:
        import platform
        from importlib.metadata import version

        import zenoh  # noqa: F401  (version below)
        return {"scenario": self.scenario.name, "scenario_file": str(self.scenario_path),
                "seed": self.scenario.seed, "python": platform.python_version(),
                "fleet": version("fleet-rendezvous"), "eclipse-zenoh": version("eclipse-zenoh"),
                "host": socket.gethostname(),
                "vehicles": json.dumps([v.id for v in self.scenario.vehicles]),
                "drag_constants": json.dumps({v.id: v.drag_constant
                                              for v in self.scenario.vehicles}),
                "keep_out_sigmas": json.dumps(self.scenario.planner.keep_out_sigmas),
                "components": ", ".join(c.name for c in self.children)}

    def record(self) -> RunRecord:
        """The plain record of the finished run that the summary reads."""
        return RunRecord(self.scenario.name, self.scenario.seed, self.stop_reason, self.out,
                         self.watch.observations(), tuple(c.record() for c in self.children),
                         self._component_stats(), self.coordinator_on,
                         tuple(d.report() for d in self.drills), self.memory_report(),
                         self.mission, self.log, self.log_note, self.log_recovered,
                         self.log_missing)

    def _component_stats(self) -> dict[str, dict]:
        """The statistics file every child wrote ({} when missing or unreadable)."""
        stats = {}
        for c in self.children:
            path = self.out / "components" / f"{c.name}.json"
            try:
                stats[c.name] = json.loads(path.read_text())
            except (OSError, ValueError):
                stats[c.name] = {}
        return stats

    def summary(self, wall: float) -> dict:
        return summarise(self.record(), wall)


