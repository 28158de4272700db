"""The distributed fleet's subcommands: ``run`` and the single components of a deployment.

``fleet run`` launches everything on loopback; ``fleet sim``, ``fleet coordinator``,
``fleet agent --id ID``, ``fleet recorder`` and ``fleet router`` run one component each, for
separate hosts (``--listen``/``--connect`` Zenoh endpoints, ``--mode peer|client|router``).
"""

from __future__ import annotations

import argparse
import errno
import json
import math
import socket
import sys
from pathlib import Path

from fleet.errors import FleetInputError
from protocols.errors import TransportError

EXIT_OK, EXIT_FAILURE = 0, 1


def _endpoints(args: argparse.Namespace):
    from protocols.zenoh_bus import Endpoints
    _positive_seconds(args.connect_timeout, "--connect-timeout")
    _check_listen(tuple(args.listen or ()))
    try:
        config = getattr(args, "zenoh_config", None)
        if config and not Path(config).is_file():
            raise FleetInputError(f"--zenoh-config {config}: no such file")
        endpoints = Endpoints(args.mode, tuple(args.listen or ()), tuple(args.connect or ()),
                              args.connect_timeout, config_file=config,
                              report_listening=bool(getattr(args, "ready_file", None)))
    except ValueError as exc:
        raise FleetInputError(str(exc)) from None
    if config:
        from protocols.zenoh_bus import rust_free, zenoh_config
        try:
            zenoh_config(endpoints)   # a file Zenoh cannot parse is bad input, said on one line
        except Exception as exc:  # zenoh raises its own ZError with a multi-line parser report
            raise FleetInputError(f"--zenoh-config {config}: not a valid Zenoh configuration "
                                  f"({rust_free(str(exc))})") from None
    return endpoints


def _positive_seconds(value: float | None, flag: str) -> None:
    """A duration flag: None (not given) or finite seconds > 0."""
    if value is not None and not (value > 0 and math.isfinite(value)):
        raise FleetInputError(f"{flag} {value:g}: expected seconds > 0")


def _check_listen(endpoints: tuple[str, ...]) -> None:
    """Each ``--listen`` TCP/UDP endpoint resolves and its port is free, so that a port in use
    is one line and exit 2 before a session is opened (Zenoh would say it with two Rust
    source paths). Port 0 (the system picks one) and other protocols are left to Zenoh."""
    for ep in endpoints:
        proto, _, address = ep.partition("/")
        host, sep, port = address.split("#", 1)[0].split("?", 1)[0].rpartition(":")
        if proto not in ("tcp", "udp") or not sep or not port.isdigit():
            continue
        host = host.strip("[]")
        kind = socket.SOCK_STREAM if proto == "tcp" else socket.SOCK_DGRAM
        try:
            family, kind, _, _, where = socket.getaddrinfo(host, int(port), type=kind)[0]
        except (socket.gaierror, UnicodeError) as exc:
            why = exc.strerror if isinstance(exc, socket.gaierror) else str(exc)
            raise FleetInputError(f"--listen {ep}: cannot resolve {host!r} ({why})") from None
        if int(port) == 0:
            continue
        with socket.socket(family, kind) as probe:
            if kind == socket.SOCK_STREAM:   # a closing connection's TIME_WAIT is no owner
                probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            try:
                probe.bind(where)
            except OSError as exc:
                if exc.errno == errno.EADDRINUSE:   # not bad input: a retry may find it free
                    raise TransportError(f"--listen {ep}: port {port} is in use (another "
                                         "component or router listens there?)") from None
                why = {errno.EADDRNOTAVAIL: f"{host} is not an address of this machine",
                       errno.EACCES: f"not allowed to listen on port {port}"}.get(
                    exc.errno, exc.strerror or str(exc))
                raise FleetInputError(f"--listen {ep}: {why}") from None


def _coordinator_on(name: str | None, scenario) -> None:
    """``--coordinator-on ID`` names a vehicle of the scenario (exit 2 otherwise)."""
    ids = [v.id for v in scenario.vehicles]
    if name is not None and name not in ids:
        raise FleetInputError(f"--coordinator-on {name}: no such vehicle (vehicles: "
                              f"{', '.join(ids)})")


def _edge(args: argparse.Namespace):
    from fleet.components import Edge
    return Edge(_endpoints(args), Path(args.stats) if args.stats else None, args.log_level,
                Path(args.ready_file) if getattr(args, "ready_file", None) else None)


def _scenario(args: argparse.Namespace):
    from fleet.launcher import DEFAULT_SCENARIO
    from fleet.scenario.reader import load_scenario
    path = Path(args.scenario) if args.scenario else DEFAULT_SCENARIO
    return path, load_scenario(path)


def cmd_sim(args: argparse.Namespace) -> int:
    from fleet.components import check_inputs, serve, sim_service
    _positive_seconds(args.time_limit, "--time-limit")
    _, scenario = _scenario(args)
    check_inputs(scenario)
    return serve("sim", _edge(args), lambda bus: sim_service(scenario, bus, args.time_limit,
                                                             tuple(args.wait_for), args.soak))


def cmd_coordinator(args: argparse.Namespace) -> int:
    from fleet.components import check_inputs, coordinator_service, serve
    _, scenario = _scenario(args)
    check_inputs(scenario, coordinator=True)
    return serve(args.name, _edge(args),
                 lambda bus: coordinator_service(scenario, bus, args.name, args.epoch,
                                                 args.standby))


def cmd_agent(args: argparse.Namespace) -> int:
    from fleet.components import Together, agent_service, check_inputs, coordinator_service, serve
    _, scenario = _scenario(args)
    check_inputs(scenario, coordinator=args.coordinator, agents=(args.id,))   # before connecting
    if not args.coordinator:
        return serve(args.id, _edge(args), lambda bus: agent_service(scenario, bus, args.id))
    return serve(args.id, _edge(args), lambda bus: Together({
        args.id: agent_service(scenario, bus, args.id),
        "coordinator": coordinator_service(scenario, bus)}))


def _size(text: str) -> int:
    """``--split-bytes``: bytes, or with a K, M or G suffix (binary: 1K = 1024)."""
    from protocols.mcap_log import MIN_SPLIT_BYTES
    units = {"K": 1 << 10, "M": 1 << 20, "G": 1 << 30}
    t = text.strip().upper().removesuffix("B").removesuffix("I")
    scale = units.get(t[-1:], 1)
    try:
        value = float(t[:-1] if t[-1:] in units else t) * scale
    except ValueError:
        value = math.nan
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r}: a size in bytes, e.g. 1G, 512M or "
                                         "1000000 (0: never split)")
    if value != int(value) or (value != 0 and not value >= MIN_SPLIT_BYTES):
        raise argparse.ArgumentTypeError(f"{text!r}: 0 (never split) or a whole number of bytes "
                                         f">= {MIN_SPLIT_BYTES} (one chunk)")
    return int(value)


def _seconds(text: str) -> float:
    """``--split-seconds``: 0 (never) or at least a second."""
    from protocols.mcap_log import MIN_SPLIT_SECONDS
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (value == 0 or value >= MIN_SPLIT_SECONDS) or math.isinf(value):
        raise argparse.ArgumentTypeError(f"{text!r}: 0 (never split) or seconds >= "
                                         f"{MIN_SPLIT_SECONDS:g}")
    return value


def scenario_metadata(scenario, path: str) -> dict[str, str]:
    """What a log's ``run`` metadata says of its scenario, as ``fleet run`` records it: the name
    and seed (``fleet analyze`` heads its report with them), the file, the vehicles and their
    drag constants (for the waiting energy e)."""
    return {"scenario": scenario.name, "scenario_file": str(path), "seed": str(scenario.seed),
            "vehicles": json.dumps([v.id for v in scenario.vehicles]),
            "drag_constants": json.dumps({v.id: v.drag_constant for v in scenario.vehicles})}


def cmd_recorder(args: argparse.Namespace) -> int:
    from fleet.components import serve
    from fleet.outputs import output_file
    from ground.recorder import DEFAULT_SPLIT_BYTES, DEFAULT_SPLIT_SECONDS, Recorder
    output_file(args.out, "--out")   # before the session: a log that cannot be written is lost
    metadata = {}
    if args.metadata:
        try:
            metadata = json.loads(Path(args.metadata).read_text())
        except (OSError, ValueError) as exc:
            raise FleetInputError(f"{args.metadata}: cannot read the metadata JSON ({exc})") \
                from None
        if not isinstance(metadata, dict):
            raise FleetInputError(f"{args.metadata}: expected a JSON object of metadata "
                                  f"(key: value), got {type(metadata).__name__}")
    origin = None
    split_bytes, split_seconds = DEFAULT_SPLIT_BYTES, DEFAULT_SPLIT_SECONDS
    if args.scenario:
        _, scenario = _scenario(args)
        for key, value in scenario_metadata(scenario, args.scenario).items():
            metadata.setdefault(key, value)       # the launcher's metadata, if given, first
        origin = scenario.origin
        if scenario.run.log_split_bytes is not None:
            split_bytes = scenario.run.log_split_bytes
        if scenario.run.log_split_seconds is not None:
            split_seconds = scenario.run.log_split_seconds
    split_bytes = split_bytes if args.split_bytes is None else args.split_bytes
    split_seconds = split_seconds if args.split_seconds is None else args.split_seconds
    return serve("recorder", _edge(args), lambda bus: Recorder(
        bus, Path(args.out), metadata, origin=origin,
        metadata_file=Path(args.metadata) if args.metadata else None,
        split_bytes=split_bytes, split_seconds=split_seconds))


def cmd_mavlink(args: argparse.Namespace) -> int:
    from fleet.components import serve
    from ground.mavlink_bridge import MavlinkBridge, resolve_udp
    try:
        target = resolve_udp(args.udp)   # once, at start: a name that does not resolve is exit 2
    except ValueError as exc:
        raise FleetInputError(str(exc)) from None
    return serve("mavlink", _edge(args), lambda bus: MavlinkBridge(bus, target))


def _log_files(arg: str, recorded: bool = False) -> list[Path]:
    """The files of the log an argument names: a run directory (the log its summary.json
    names, ``run-recovered.mcap`` after a recorder kill, else or when ``recorded`` its
    run.mcap) or a log file with the rest of its split set beside it."""
    from protocols.mcap_log import LogError, log_files
    path = Path(arg)
    if path.is_dir():
        name = "run.mcap"
        try:
            named = json.loads((path / "summary.json").read_text()).get("log")
        except (OSError, ValueError, AttributeError):
            named = None
        if not recorded and isinstance(named, str) and (path / named).is_file():
            name = named
        if not (path / name).is_file():
            raise FleetInputError(f"{arg}: no run.mcap in this directory")
        path = path / name
    elif not path.exists():
        raise FleetInputError(f"{arg}: no such log file or run directory")
    try:
        files = log_files(path)
    except LogError as exc:
        raise FleetInputError(str(exc)) from None
    for f in files:
        _check_mcap(f)
    return files


def _check_mcap(path: Path) -> None:
    """A file that is not MCAP at all (empty, text, another format) is named as such, not as
    a damaged log to recover."""
    from protocols.mcap_log import MAGIC
    try:
        with open(path, "rb") as f:
            head = f.read(len(MAGIC))
    except OSError as exc:
        raise FleetInputError(f"{path}: cannot read ({exc.strerror})") from None
    if not head:
        raise FleetInputError(f"{path}: an empty file, not an MCAP log")
    if head != MAGIC:
        raise FleetInputError(f"{path}: not an MCAP log (it does not begin with MCAP's magic "
                              "bytes)")


def _log_set(args: list[str], recorded: bool = False) -> list[Path]:
    """The files of several log arguments (:func:`_log_files`), each once."""
    files: list[Path] = []
    for arg in args:
        files += [p for p in _log_files(arg, recorded)
                  if p.resolve() not in {f.resolve() for f in files}]
    return files


def cmd_log_recover(args: argparse.Namespace) -> int:
    from fleet.outputs import output_file
    from protocols.mcap_log import LogError, recover
    output_file(args.out, "--out")
    sources = _log_set(args.input, recorded=True)
    try:
        result = recover(sources, args.out)
    except LogError as exc:
        raise FleetInputError(str(exc)) from None
    for source, why in zip(sources, result.damaged, strict=True):
        print(f"{source}: {'whole' if why is None else 'damaged, ' + why}")
    more = f" (+ {len(result.files) - 1} more files: {Path(result.files[1]).name} ...)" \
        if len(result.files) > 1 else ""
    print(f"wrote {args.out}{more}: {result.messages} messages on {result.channels} channels, "
          f"{result.metadata} metadata records")
    return EXIT_OK if result.messages else EXIT_FAILURE


def cmd_analyze(args: argparse.Namespace) -> int:
    if len(args.logs) > 2:
        raise FleetInputError(f"fleet analyze takes one or two logs, not {len(args.logs)}")
    from fleet.analysis import analyze, load_run, side_by_side, text_report
    from fleet.fleet_log import check_fleet_log
    from fleet.outputs import picture_file
    from protocols.mcap_log import LogError
    plot = picture_file(args.plot) if args.plot else None   # before reading the logs
    runs = []
    for arg in args.logs:
        files = _log_files(arg)
        check_fleet_log(arg, files, "analyze")
        try:
            run = load_run(files[0])
        except LogError as exc:
            raise FleetInputError(str(exc)) from None
        runs.append((run, analyze(run)))
    figures = [f for _, f in runs]
    if args.json:
        print(json.dumps(figures[0] if len(figures) == 1 else {"a": figures[0], "b": figures[1]},
                         indent=1))
    elif len(figures) == 1:
        print(text_report(figures[0]))
    else:
        print(side_by_side(*figures))
    sys.stdout.flush()    # the figures first: a plot that fails does not take them with it
    if plot is not None:
        from fleet.run_plot import plot_runs
        try:
            plot_runs(runs, plot)
        except OSError as exc:
            print(f"fleet analyze: cannot write the plot {plot} ({exc.strerror or exc})",
                  file=sys.stderr)
            return EXIT_FAILURE
        print(f"wrote {args.plot}", file=sys.stderr)
    return EXIT_OK


def cmd_replay(args: argparse.Namespace) -> int:
    from fleet.components import serve
    from fleet.fleet_log import check_fleet_log
    from ground.replay import Replayer
    from protocols.mcap_log import check_log
    if not (args.speed > 0 and math.isfinite(args.speed)):
        raise FleetInputError(f"--speed must be > 0, got {args.speed}")
    files = _log_set(args.logs)
    for f in files:
        why = check_log(f)
        if why:
            raise FleetInputError(f"{f}: {why}; try `fleet log recover {f} --out FIXED.mcap`")
    check_fleet_log(" ".join(args.logs), files, "replay")
    return serve("replay", _edge(args), lambda bus: Replayer(bus, files, args.speed,
                                                             args.force, not args.no_tokens))


def cmd_security_init(args: argparse.Namespace) -> int:
    from fleet.outputs import clear_credentials, credentials_dir
    from fleet.security import init
    _, scenario = _scenario(args)
    _coordinator_on(args.coordinator_on, scenario)
    out = credentials_dir(args.out, args.force)   # an earlier set: refused unless --force
    if args.force:
        clear_credentials(out)
    files = init(scenario, out, args.coordinator_on)
    print(f"wrote {len(files)} configurations and the credentials to {args.out}:")
    print(f"  router: fleet router --listen EP --zenoh-config {files['router']}")
    print(f"  each component: --mode client --connect EP --zenoh-config {args.out}/<id>.json5")
    return EXIT_OK


def cmd_router(args: argparse.Namespace) -> int:
    import asyncio
    from dataclasses import replace

    from fleet.components import serve
    from protocols.zenoh_bus import listening

    class Router:
        """A Zenoh router (no zenohd here): routes for clients and peers until stopped."""

        def __init__(self, bus) -> None:
            self.bus = bus

        async def run(self, stop):
            loop = asyncio.get_running_loop()
            endpoints = await loop.run_in_executor(None, listening, self.bus.session, "router")
            print(f"fleet router: listening on {', '.join(endpoints) or 'no endpoint'}; "
                  f"components connect with --mode client --connect "
                  f"{endpoints[0] if endpoints else 'EP'} (SIGINT or SIGTERM to stop)",
                  flush=True)
            await stop.wait()
            return {"listen": list(endpoints)}
    edge = _edge(args)
    edge = replace(edge, endpoints=replace(edge.endpoints, report_listening=True))
    return serve("router", edge, lambda bus: Router(bus))


def _compile_stage(path: Path) -> None:
    """The first stage of ``fleet run`` when numba's cache is cold (a fresh clone, or a
    kernel's source changed): compile the kernels once, in one process, with its lines on
    stderr, rather than in every component at once while the simulator waits at t = 0
    (:mod:`fleet.warmup`). A failure here is not the run's: the components compile then."""
    import subprocess

    from fleet.warmup import cold_kernels
    if not cold_kernels():
        return
    code = subprocess.call([sys.executable, "-m", "fleet.warmup", str(path),
                            "--prefix", "fleet run: "], stdout=sys.stderr)
    if code == 130:
        raise KeyboardInterrupt
    if code != 0:
        print(f"fleet run: compiling the kernels failed (exit {code}); the components "
              "compile them on their own", file=sys.stderr)


def _run_limits(args: argparse.Namespace) -> None:
    """``fleet run``'s durations: a time limit and a wall limit of seconds > 0, a finite
    restart delay (negative: never restart)."""
    _positive_seconds(args.time_limit, "--time-limit")
    _positive_seconds(args.wall_limit, "--wall-limit")
    if not math.isfinite(args.restart_after):
        raise FleetInputError(f"--restart-after {args.restart_after:g}: expected seconds "
                              "(negative: never)")


def _faults_in_time(args: argparse.Namespace, scenario, faults) -> None:
    """A drill due at a sim time the run never reaches is refused (it would never happen)."""
    from fleet.components import default_time_limit
    if args.time_limit:
        limit, source = args.time_limit, "--time-limit"
    elif scenario.run.time_limit:
        limit, source = scenario.run.time_limit, "[run] time_limit"
    else:
        limit = default_time_limit(scenario)
        source = "the default: 3 x the slowest vehicle's run across the area"
    for f in faults:
        if not f.percent and f.value >= limit:
            raise FleetInputError(f"--fault {f.text!r}: due at {f.value:,.0f} s, but the run "
                                  f"ends at the sim time limit of {limit:,.0f} s ({source})")


def cmd_run(args: argparse.Namespace) -> int:
    from fleet.launcher import Launcher, LaunchError
    from fleet.outputs import clear_run, run_dir
    from fleet.run_summary import summary_text
    from fleet.components import check_run, planner_delay
    _run_limits(args)
    path, scenario = _scenario(args)
    planner_delay()   # the test hook's variable is bad input before launch, not a launch failure
    _coordinator_on(args.coordinator_on, scenario)
    from fleet.faults import parse_fault
    ids = tuple(v.id for v in scenario.vehicles)
    faults = tuple(parse_fault(f, ids) for f in args.fault)
    if args.coordinator_on and any(f.target == "coordinator" for f in faults):
        raise FleetInputError("kill:coordinator with --coordinator-on: kill the vehicle "
                              f"{args.coordinator_on} instead (the coordinator rides in it)")
    _faults_in_time(args, scenario, faults)
    if args.mavlink_udp:
        from ground.mavlink_bridge import resolve_udp
        try:
            resolve_udp(args.mavlink_udp, "--mavlink-udp")
        except ValueError as exc:
            raise FleetInputError(str(exc)) from None
    out = run_dir(args.out or Path("out") / f"run-{scenario.name}", args.force,
                  create_parent=not args.out)   # the default's out/ is made; a given parent not
    check_run(scenario, args.standby_coordinator)
    if args.force:
        clear_run(out)   # the earlier run's files, so that none is taken for this run's
    _compile_stage(path)   # after every check: bad input is refused before compiling
    launcher = Launcher(scenario, path, out, wall_limit=args.wall_limit,
                        time_limit=args.time_limit,
                        progress="status" if sys.stderr.isatty() else "lines",
                        coordinator_on=args.coordinator_on, mavlink_udp=args.mavlink_udp,
                        faults=faults, standby=args.standby_coordinator,
                        restart_after=args.restart_after, secure=args.secure, soak=args.soak)
    try:
        summary = launcher.run()
    except LaunchError as exc:   # not a mission result: no summary was written
        print(f"fleet run: launch failed: {' '.join(str(exc).split())}", file=sys.stderr)
        return EXIT_FAILURE
    if args.json:
        print(json.dumps(summary, indent=1))
    else:
        print(summary_text(summary))
        print(f"  wrote {out / 'summary.json'} and {out / summary['log']}")
    if args.soak:
        to_the_end = summary["stop_reason"] == "sim time limit reached"
        return EXIT_OK if summary["all_met"] and to_the_end else EXIT_FAILURE
    return EXIT_OK if summary["all_met"] else EXIT_FAILURE


def _zenoh_args(p: argparse.ArgumentParser, scenario: bool = True,
                modes: tuple[str, ...] = ("peer", "client", "router")) -> None:
    if scenario:
        p.add_argument("scenario", nargs="?", help="scenario TOML file (default: the demo's)")
    p.add_argument("--listen", action="append", metavar="EP",
                   help="Zenoh endpoint to listen on, e.g. tcp/127.0.0.1:7447 (repeatable)")
    p.add_argument("--connect", action="append", metavar="EP",
                   help="Zenoh endpoint to connect to (repeatable)")
    p.add_argument("--mode", default=modes[0], choices=modes,
                   help=f"Zenoh session mode (default {modes[0]})" if len(modes) > 1
                   else f"Zenoh session mode: {modes[0]} only")
    p.add_argument("--connect-timeout", type=float, default=5.0, metavar="S",
                   help="give up and exit 1 when no endpoint answers within S seconds (default 5)")
    p.add_argument("--zenoh-config", metavar="FILE.json5",
                   help="a Zenoh configuration file (credentials, access control, TLS); the "
                   "flags above override its mode and endpoints")
    p.add_argument("--stats", metavar="FILE.json", help="write the component's statistics on exit")
    p.add_argument("--ready-file", metavar="FILE.json",
                   help="once the session is open, write the endpoints it really listens on "
                   "here (with --listen tcp/127.0.0.1:0 the system picks a free port)")
    p.add_argument("--log-level", default="INFO", choices=("DEBUG", "INFO", "WARNING", "ERROR"))


def add_runtime_commands(sub) -> None:
    p = sub.add_parser("run", help="launch the whole fleet as separate processes over Zenoh",
                       description="Launch the simulator, the coordinator, the recorder and one "
                       "agent per vehicle as separate OS processes (Zenoh peers on loopback, "
                       "multicast scouting off), run to rendezvous, record DIR/run.mcap, write "
                       "DIR/summary.json and print the summary. Exit 0 when every vehicle met.")
    p.add_argument("scenario", nargs="?",
                   help="scenario TOML file (default: scenarios/default.toml)")
    p.add_argument("--out", metavar="DIR", help="output directory (default out/run-NAME)")
    p.add_argument("--fault", action="append", default=[], metavar="F",
                   help="fault drill kill:TARGET@WHEN (repeatable)")
    p.add_argument("--standby-coordinator", action="store_true",
                   help="start a second coordinator that takes over if the first is lost")
    p.add_argument("--restart-after", type=float, default=2.0, metavar="S",
                   help="restart an agent killed by a drill after S wall seconds (default 2; "
                   "negative: never)")
    p.add_argument("--coordinator-on", metavar="ID",
                   help="run the coordinator inside this vehicle's agent (an ASV, say) instead "
                   "of as its own process")
    p.add_argument("--mavlink-udp", metavar="HOST:PORT",
                   help="also bridge every vehicle's MAVLink to a ground station on UDP HOST:PORT")
    p.add_argument("--time-limit", type=float, metavar="S", help="sim seconds before giving up")
    p.add_argument("--wall-limit", type=float, default=600.0, metavar="S",
                   help="wall-clock seconds before giving up (default 600)")
    p.add_argument("--soak", action="store_true",
                   help="keep the fleet running to the sim time limit after the rendezvous "
                   "(vehicles keep station), sampling every component's memory")
    p.add_argument("--secure", action="store_true",
                   help="authenticate every component and enforce the access-control list "
                   "through a router (fleet security init's configuration, in DIR/security)")
    p.add_argument("--json", action="store_true", help="print summary.json instead of the text")
    p.add_argument("--force", action="store_true",
                   help="replace an earlier run in DIR (its files are removed first)")
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("sim", help="run the simulated ocean alone (owns the sim clock)",
                       description="Run the simulated ocean of SCENARIO as one component, for a "
                       "deployment on separate hosts (fleet run starts it for you). It owns the "
                       "sim clock and plays the true current field: it waits until every "
                       "vehicle's agent and the coordinator are on the bus, then each tick moves "
                       "every vehicle by its last command and publishes the navigation samples, "
                       "sensor readings and obstacle reports (in lockstep, the next tick waits "
                       "for everyone's answer). It ends the mission: once every vehicle of the "
                       "latest plan has reported its arrival it announces mission-complete on "
                       "fleet/sim/events and exits 0 (unless --soak), or at the time limit; the "
                       "other components keep running until stopped (docs/deployment.md).")
    _zenoh_args(p)
    p.add_argument("--time-limit", type=float, metavar="S", help="sim seconds to run at most")
    p.add_argument("--soak", action="store_true",
                   help="run to the time limit even after the mission is complete")
    p.add_argument("--wait-for", action="append", default=[], metavar="NAME",
                   help="also wait for this component's liveliness before tick 0 (repeatable)")
    p.set_defaults(func=cmd_sim)

    p = sub.add_parser("coordinator", help="run the fleet coordinator alone",
                       description="Run the fleet coordinator of SCENARIO as one component, for "
                       "a deployment on separate hosts (fleet run starts it for you). It plans "
                       "the rendezvous (paths, meeting point, speeds) once every vehicle has "
                       "reported, sends each vehicle its plan, re-plans every [run] "
                       "replan_period and when a vehicle is lost or joins (the simulator, not "
                       "the coordinator, declares the mission complete once every vehicle of "
                       "the latest plan has arrived); it runs until SIGINT or SIGTERM. With "
                       "--standby it follows and takes over only when no other coordinator is "
                       "alive.")
    _zenoh_args(p)
    p.add_argument("--name", default="coordinator", help="its id on the bus (default coordinator)")
    p.add_argument("--epoch", type=int, default=1, help="leadership epoch of its plans (default 1)")
    p.add_argument("--standby", action="store_true",
                   help="follow until no other coordinator is alive, then take the lead")
    p.set_defaults(func=cmd_coordinator)

    p = sub.add_parser("agent", help="run one vehicle's agent alone",
                       description="Run the agent of one vehicle of SCENARIO (--id) as one "
                       "component, on the vehicle (fleet run starts one per vehicle for you). "
                       "It reports the vehicle's state, follows the coordinator's newest plan "
                       "with line-of-sight guidance on the plan's clock, re-plans locally on its "
                       "own current measurements when [run] agent_replan_period is set, sends "
                       "MAVLink telemetry, and keeps station once arrived; it runs until SIGINT "
                       "or SIGTERM. --coordinator runs the fleet coordinator in the same "
                       "process (on the ASV, say).")
    _zenoh_args(p)
    p.add_argument("--id", required=True, help="the vehicle id (a [[vehicles]] id of the scenario)")
    p.add_argument("--coordinator", action="store_true",
                   help="also run the fleet coordinator in this process (e.g. on the ASV)")
    p.set_defaults(func=cmd_agent)

    p = sub.add_parser("recorder", help="record every bus message to an MCAP file",
                       description="Record every message on the bus (key expression **), "
                       "unchanged, to an MCAP log, one channel per key, with Foxglove-viewable "
                       "JSON beside the vehicles' states, plans and the obstacles; fleet analyze "
                       "and fleet replay work from that log alone. Given SCENARIO, the log's "
                       "metadata names the scenario, its seed and vehicles (fleet analyze shows "
                       "them) and the log follows its [run] log_split_* settings. It runs until "
                       "SIGINT or SIGTERM, then writes the log's summary and index: stop it "
                       "after the others so that it records their last messages.")
    _zenoh_args(p)
    p.add_argument("--out", required=True, metavar="FILE.mcap",
                   help="the log file (the first of its split set: FILE-0001.mcap, ... beside "
                   "it; an earlier set of that name is replaced)")
    p.add_argument("--metadata", metavar="FILE.json", help="key/value metadata to record")
    p.add_argument("--split-bytes", type=_size, metavar="SIZE",
                   help="start the next file of the set once a file reaches SIZE bytes (K, M, G "
                   "suffixes; 0: never); default the scenario's [run] log_split_bytes, else 1G")
    p.add_argument("--split-seconds", type=_seconds, metavar="S",
                   help="start the next file after S seconds of recording (0: never); default "
                   "the scenario's [run] log_split_seconds, else 3600")
    p.set_defaults(func=cmd_recorder)

    p = sub.add_parser("mavlink", help="bridge every vehicle's MAVLink to a ground station (UDP)",
                       description="Forward every vehicle's MAVLink 2 frames (fleet/*/mavlink) "
                       "to a ground station listening on UDP HOST:PORT (MAVProxy: --master "
                       "udpin:HOST:PORT; QGroundControl: a UDP comm link on PORT).")
    _zenoh_args(p, scenario=False)
    p.add_argument("--udp", required=True, metavar="HOST:PORT", help="where the GCS listens")
    p.set_defaults(func=cmd_mavlink)

    p = sub.add_parser("replay", help="republish a log on its original keys",
                       description="Republish every message of LOG on its original key with the "
                       "original timing divided by --speed, declaring the vehicles' liveliness "
                       "tokens meanwhile, so that a coordinator, the MAVLink bridge or an "
                       "analyser sees the run as if live. Refused when one of the log's vehicles "
                       "is live on the bus, unless --force. LOG is a log file (with the rest of "
                       "its split set, LOG-0001.mcap ..., found beside it), a run directory "
                       "(its run.mcap, or the log its summary.json names) or several files: "
                       "all are played merged in log-time order.")
    p.add_argument("logs", nargs="+", metavar="LOG", help="log file(s) or a run directory")
    _zenoh_args(p, scenario=False)
    p.add_argument("--speed", type=float, default=1.0, help="time scale (default 1: real time)")
    p.add_argument("--force", action="store_true", help="replay even if a vehicle is live")
    p.add_argument("--no-tokens", action="store_true", help="do not declare liveliness tokens")
    p.set_defaults(func=cmd_replay)

    p = sub.add_parser("analyze", help="metrics of a recorded run (two logs: side by side)",
                       description="Per vehicle: departure, planned and executed arrival, "
                       "waiting, energy, waiting energy, path length, minimum clearance to "
                       "obstacles and to other vehicles; for the fleet M, S, E and e, from the "
                       "log alone. Two logs are two runs, put side by side. A run's log is its "
                       "directory (its run.mcap, or the log its summary.json names) or its "
                       "first file, run.mcap: the rest of a split set (run-0001.mcap, ...) is "
                       "found beside it.")
    p.add_argument("logs", nargs="+", metavar="LOG", help="one or two runs: a run directory or a "
                   "log's first file")
    p.add_argument("--json", action="store_true", help="print the figures as JSON")
    p.add_argument("--plot", metavar="FILE.png", help="tracks over the current, obstacles, the "
                   "rendezvous point and the arrival timeline")
    p.set_defaults(func=cmd_analyze)

    p = sub.add_parser("log", help="work on run logs (MCAP)")
    logs = p.add_subparsers(dest="log_command", required=True, parser_class=type(p))
    q = logs.add_parser("recover",
                        help="rewrite the readable part of a damaged log as a valid file",
                        description="Stream-read every record of IN that is readable (a log cut "
                        "short by a crash ends in a partial chunk) and write them to OUT as a "
                        "valid, indexed MCAP file. A split set (IN its first file with "
                        "IN-0001.mcap ... beside it, a run directory, or several files) is "
                        "recovered file by file into the set OUT, OUT-0001.mcap, ... Exit 0 "
                        "when messages were recovered, 1 when none were.")
    q.add_argument("input", nargs="+", metavar="IN",
                   help="log file(s) or a run directory")
    q.add_argument("--out", required=True, metavar="OUT.mcap",
                   help="the recovered log (the first file of the recovered set)")
    q.set_defaults(func=cmd_log_recover)

    p = sub.add_parser("security", help="credentials and access control for a fleet")
    sec = p.add_subparsers(dest="security_command", required=True, parser_class=type(p))
    q = sec.add_parser("init", help="write the router's and every component's Zenoh configuration",
                       description="Write DIR/credentials.txt (a random password per identity), "
                       "DIR/router.json5 (user/password authentication and an access-control "
                       "list: only the coordinators put plans, each vehicle only its own keys) "
                       "and DIR/<identity>.json5 for each component (see docs/deployment.md).")
    q.add_argument("scenario", nargs="?", help="scenario TOML file (default: the demo's)")
    q.add_argument("--out", required=True, metavar="DIR")
    q.add_argument("--coordinator-on", metavar="ID",
                   help="the vehicle whose agent also runs the coordinator")
    q.add_argument("--force", action="store_true",
                   help="replace the credentials already in DIR (every password changes)")
    q.set_defaults(func=cmd_security_init)

    p = sub.add_parser("router", help="run a Zenoh router (for client-mode components)",
                       description="Run a Zenoh router, so that components in client mode "
                       "need to know one address only (--mode client --connect EP): on the ASV, "
                       "say. It prints the endpoints it listens on once it is up (its read-only "
                       "admin space is on to learn them; --listen tcp/0.0.0.0:0 lets the system "
                       "pick the port), routes until SIGINT or SIGTERM, and with --zenoh-config "
                       "enforces authentication and access control (fleet security init).")
    _zenoh_args(p, scenario=False, modes=("router",))   # another mode is no router: exit 2
    p.set_defaults(func=cmd_router)
