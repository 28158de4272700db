"""``python -m benchmarks.runtime_report --out docs/`` (``make docs-figures``): every measured
figure of docs/runtime.md, docs/reliability.md and docs/logs.md, regenerated.

It runs the measurements, each with the command a user would type (``fleet run``, its fault
drills, ``fleet analyze``, ``fleet plan``, the benchmarks of ``fleet bench``, the fuzzer), and
rewrites the text between each pair of marker comments in those documents::

    <!-- generated: NAME (make docs-figures; do not edit by hand) -->
    ...
    <!-- end generated: NAME -->

Only the marked blocks change. A figure in the prose around them is not this script's: it names
the command that measured it (rerun that to regenerate it) or says it was a one-off. Every block
says when, on which machine and under what load it was measured (the load average over the
last minute, before and after). One pass takes about 10 minutes on a 2-core machine (the
three-day soak and the fifty-vehicle run are most of it); ``--only`` regenerates some blocks,
``--work DIR`` keeps the runs' directories (summary.json, run.mcap) for inspection.

CI does not run it: the figures are measurements of one machine at one time, not tests.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import re
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT = ROOT / "scenarios" / "default.toml"
MINI = ROOT / "tests" / "data" / "mini-fleet.toml"
FIFTY = ROOT / "scenarios" / "fleet-50.toml"
FUZZER = ROOT / "tests" / "services" / "fuzz_receivers.py"
SOAK_SECONDS = 259200.0             # three days of sim time, as `make soak`
DOCS = ("runtime.md", "reliability.md", "logs.md")

BEGIN = "<!-- generated: {name} (make docs-figures; do not edit by hand) -->"
END = "<!-- end generated: {name} -->"


# ---- measuring -------------------------------------------------------------------------------
class Runs:
    """The measurements, each run once and kept (``work`` holds their directories)."""

    def __init__(self, work: Path, fuzz_count: int) -> None:
        self.work = work
        self.fuzz_count = fuzz_count
        self.cache: dict[str, dict] = {}

    def _once(self, name: str, measure: Callable[[], dict]) -> dict:
        if name not in self.cache:
            started = time.monotonic()
            load = os.getloadavg()[0]
            sys.stderr.write(f"[runtime_report] {name} ...\n")
            result = measure()
            result["_wall"] = time.monotonic() - started
            result["_load"] = (load, os.getloadavg()[0])
            self.cache[name] = result
            sys.stderr.write(f"[runtime_report] {name}: {result['_wall']:.0f} s\n")
        return self.cache[name]

    def fleet_run(self, name: str, *flags: str, scenario: Path | None = None) -> dict:
        """``fleet run [SCENARIO] --out WORK/NAME --json FLAGS``: its exit code, summary.json
        and the simulator's statistics."""
        def measure() -> dict:
            out = self.work / name
            argv = [sys.executable, "-m", "fleet", "run"] + ([str(scenario)] if scenario else [])
            argv += ["--out", str(out), "--force", "--json", *flags]   # --work kept: again
            proc = subprocess.run(argv, capture_output=True, text=True, cwd=ROOT, timeout=1800)
            if proc.returncode not in (0, 1):
                raise RuntimeError(f"{' '.join(argv[2:])}: exit {proc.returncode}: "
                                   f"{proc.stderr[-1000:]}")
            sim = _json(out / "components" / "sim.json")
            return {"command": _command(argv), "code": proc.returncode, "out": out,
                    "summary": json.loads(proc.stdout), "sim": sim}
        return self._once(name, measure)

    def analyze(self, name: str) -> dict:
        """``fleet analyze`` of a run's log (the one its summary names)."""
        run = self.cache[name]

        def measure() -> dict:
            log = run["out"] / run["summary"]["log"]
            proc = subprocess.run([sys.executable, "-m", "fleet", "analyze", str(log), "--json"],
                                  capture_output=True, text=True, cwd=ROOT, timeout=600,
                                  check=True)
            return json.loads(proc.stdout)
        return self._once(f"analyze {name}", measure)

    def plan(self, scenario: Path) -> dict:
        def measure() -> dict:
            proc = subprocess.run([sys.executable, "-m", "fleet", "plan", str(scenario),
                                   "--json"], capture_output=True, text=True, cwd=ROOT,
                                  timeout=900, check=True)
            return json.loads(proc.stdout)
        return self._once(f"plan {scenario.name}", measure)

    def call(self, name: str, measure: Callable[[], dict]) -> dict:
        return self._once(name, measure)

    def fuzz(self) -> dict:
        def measure() -> dict:
            out = self.work / "fuzz.json"
            subprocess.run([sys.executable, str(FUZZER), "--count", str(self.fuzz_count),
                            "--json", str(out)], capture_output=True, text=True, cwd=ROOT,
                           timeout=3600, check=False)
            return json.loads(out.read_text())
        return self._once("fuzz", measure)


def _json(path: Path) -> dict:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return {}


def _command(argv: list[str]) -> str:
    """The command as a user types it: ``fleet ...`` with paths relative to the checkout and
    without the generator's own ``--out``, ``--force`` and ``--json``."""
    words, skip = ["fleet"], False
    for word in argv[3:]:
        if skip:
            skip = False
            continue
        if word == "--out":
            skip = True
            continue
        if word in ("--json", "--force"):
            continue
        path = Path(word)
        if path.is_absolute() and ROOT in path.parents:
            word = str(path.relative_to(ROOT))
        words.append(word)
    return " ".join(words)


def recorder_kill_loss(seconds: float = 4.0, rate: float = 200.0) -> dict:
    """A ``fleet recorder`` process SIGKILLed while a peer publishes states at ``rate`` Hz:
    how much of the tail ``fleet log recover`` cannot get back (the procedure of
    tests/protocols/test_mcap_log.py)."""
    import numpy as np
    import zenoh

    from protocols.mcap_log import read_log, recover
    from protocols.messages import VehicleState, encode
    from protocols.zenoh_bus import Endpoints, zenoh_config
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with tempfile.TemporaryDirectory(prefix="fleet-kill-") as tmp:
        out = Path(tmp) / "run.mcap"
        rec = subprocess.Popen([sys.executable, "-m", "fleet", "recorder", "--out", str(out),
                                "--listen", f"tcp/127.0.0.1:{port}"], cwd=ROOT,
                               stderr=subprocess.DEVNULL)
        session = zenoh.open(zenoh_config(Endpoints(connect=(f"tcp/127.0.0.1:{port}",),
                                                    connect_timeout_s=30.0)))
        try:
            deadline = time.monotonic() + 30
            while time.monotonic() < deadline and not list(
                    session.liveliness().get("fleet/alive/recorder", timeout=1.0)):
                time.sleep(0.2)
            time.sleep(0.5)
            pub = session.declare_publisher("fleet/auv1/state")
            sent: list[float] = []
            started = time.monotonic()
            k = 0
            p = np.array([1.0, 2.0, -10.0])
            while time.monotonic() - started < seconds:
                pub.put(encode(VehicleState("auv1", "auv", p, p, 0.5, 1.5, 10.0, "following",
                                            1, k), "auv1", k + 1, k))
                sent.append(time.monotonic())
                k += 1
                time.sleep(1.0 / rate)
            rec.send_signal(signal.SIGKILL)
            killed = time.monotonic()
            rec.wait(timeout=10)
        finally:
            session.close()
        fixed = Path(tmp) / "fixed.mcap"
        recover(out, fixed)
        kept = sum(1 for _ in read_log(fixed, lambda topic: topic.startswith("fleet/")))
    lost_from = sent[kept] if kept < len(sent) else killed
    return {"sent": len(sent), "kept": kept, "lost_s": killed - lost_from,
            "rate_hz": len(sent) / seconds}


# ---- formatting ------------------------------------------------------------------------------
def _n(x: float | None, places: int = 0) -> str:
    return "-" if x is None else f"{x:,.{places}f}"


def _pct(x: float | None, places: int = 2) -> str:
    return "-" if x is None else f"{100 * x:.{places}f} %"


def _when(*results: dict) -> str:
    """When and under what load: the 1-minute load average before the first and after the
    last measurement of the block."""
    loads = [r["_load"] for r in results if "_load" in r]
    load = (f"load average {loads[0][0]:.1f} before, {loads[-1][1]:.1f} after"
            if loads else "load not recorded")
    wall = sum(r.get("_wall", 0.0) for r in results)
    return (f"Measured {datetime.date.today().isoformat()} on {socket.gethostname()} "
            f"({platform.machine()}, {os.cpu_count()} cores, {load}; {wall:.0f} s to measure) "
            "by `make docs-figures` (`python -m benchmarks.runtime_report --out docs/`).")


def _verdict(summary: dict) -> str:
    """All met, or which vehicles did not arrive and why (those with the same reason grouped)."""
    missing = summary.get("log_missing_arrivals") or []
    source = (f" (figures from the bus: `{summary['log']}` lacks {len(missing)} of the arrivals "
              "the launcher saw)" if missing else "")
    if summary["all_met"]:
        return "all met" + source
    by_reason: dict[str, list[str]] = {}
    for vid, why in summary["not_met"].items():
        by_reason.setdefault(why, []).append(vid)
    return (f"NOT all met, {len(summary['not_met'])} of {len(summary['vehicles'])} did not "
            "arrive: " + "; ".join(f"{', '.join(ids)}: {why}" for why, ids in by_reason.items())
            + source)


def _share(summary: dict) -> str:
    if summary["all_met"]:
        return f"executed S {_pct(summary['S_over_M'])} of M"
    return "no executed S (not all met)"


# ---- the blocks ------------------------------------------------------------------------------
def block_runtime_measured(runs: Runs) -> str:
    d = runs.fleet_run("default")
    s, sim = d["summary"], d["sim"]
    latency = runs.call("state latency", _state_latency)
    f = runs.fleet_run("fifty", scenario=FIFTY)
    fs, fsim = f["summary"], f["sim"]
    ans, fans = sim.get("answer_ms", {}), fsim.get("answer_ms", {})
    rows = [
        ("default fleet (ASV + 2 AUVs, stale forecast, agents re-planning)",
         f"{_verdict(s)}; {s['sim_seconds']:,.0f} s of sim time in {s['wall_seconds']:.1f} s "
         f"wall ({s['real_time_factor']:.0f}x real time); {_share(s)}; "
         f"{s['plans_published']} plans published; first plan "
         f"{s['planned'].get('planner_seconds') or 0:.1f} s to compute", f"`{d['command']}`"),
        ("lockstep round trip (publish a tick to its last answer)",
         f"p50 {_n(ans.get('p50'), 1)} ms, p90 {_n(ans.get('p90'), 1)} ms, p99 "
         f"{_n(ans.get('p99'), 1)} ms, max {_n(ans.get('max'), 0)} ms over "
         f"{ans.get('count', 0):,} ticks; {sim.get('resent_ticks', 0)} re-requested after 0.5 s",
         "same run, `DIR/components/sim.json` `answer_ms`"),
        ("state-message latency between two processes on loopback",
         f"p50 {_n(latency.get('p50'), 2)} ms, p99 {_n(latency.get('p99'), 2)} ms "
         f"({latency.get('received', 0):,} of {latency.get('sent', 0):,} received)",
         "`fleet bench run --json`, `state_latency_ms`"),
        ("fifty vehicles",
         f"{_verdict(fs)}; {_share(fs)}; {fs['sim_seconds']:,.0f} s "
         f"of sim time in {fs['wall_seconds']:.0f} s wall; lockstep round trip p50 "
         f"{_n(fans.get('p50'), 0)} ms with {len(fs['components'])} processes",
         f"`{f['command']}`"),
    ]
    lines = [_when(d, latency, f), "",
             "| what | figure | command |", "|---|---|---|"]
    lines += [f"| {a} | {b} | {c} |" for a, b, c in rows]
    return "\n".join(lines)


def _state_latency() -> dict:
    from benchmarks.runtime import state_latency
    return state_latency()


def block_runtime_first_plan(runs: Runs) -> str:
    """`fleet plan` against the first plan of `fleet run`, on the default and the mini fleet."""
    rows, measured = [], []
    for name, scenario in (("default", DEFAULT), ("mini", MINI)):
        run = runs.fleet_run(name, scenario=None if scenario == DEFAULT else scenario)
        plan = runs.plan(scenario)
        first = run["summary"]["planned"]
        measured += [run, plan]
        same = all(first.get(k) is not None and abs(first[k] - plan[k]) <= 1e-6 * abs(plan[k])
                   for k in ("M", "E"))
        point = [round(x) for x in plan["rendezvous_point"]]
        rows.append(f"| `{scenario.relative_to(ROOT)}` | M {plan['M']:,.0f} s, S "
                    f"{plan['S']:,.1f} s, E {plan['E']:,.0f}, point {point} | "
                    f"M {_n(first.get('M'))} s, S {_n(first.get('S'), 1)} s, E "
                    f"{_n(first.get('E'))}, point "
                    f"{[round(x) for x in first.get('rendezvous_point') or []]} | "
                    f"{'the same plan' if same else 'a different plan'} |")
    return "\n".join([_when(*measured), "",
                      "| scenario | `fleet plan SCENARIO --json` | first plan of `fleet run "
                      "SCENARIO` (`summary.json` `planned`) | |", "|---|---|---|---|", *rows])


def block_runtime_own_replanning(runs: Runs) -> str:
    """The default fleet with and without the agents' own re-planning, against the difference
    between two runs of the unchanged scenario."""
    with_ = runs.fleet_run("default")
    again = runs.fleet_run("default-again")
    text = DEFAULT.read_text()
    off = re.sub(r"(?m)^agent_replan_period\s*=.*$", "agent_replan_period = 0.0", text)
    path = runs.work / "default-no-agent-replan.toml"
    path.write_text(off)
    without = runs.fleet_run("no-agent-replan", scenario=path)
    a, b, c = without["summary"], with_["summary"], again["summary"]
    rows = [("agents not re-planning (`agent_replan_period = 0` in a copy of the scenario)", a,
             "`fleet run COPY.toml`"),
            ("agents re-planning every 600 s (the scenario)", b, f"`{with_['command']}`"),
            ("the same, run again", c, f"`{again['command']}`")]
    lines = [_when(with_, again, without), "",
             "| the default fleet | executed M | executed S | E | command |",
             "|---|---|---|---|---|"]
    lines += [f"| {label} | {_n(r['M'])} s | {_n(r['S'], 1)} s | {_n(r['E'])} | {cmd} |"
              for label, r, cmd in rows]
    if None not in (a["S"], b["S"], c["S"]):
        effect, noise = abs(a["S"] - b["S"]), abs(b["S"] - c["S"])
        lines += ["", f"The agents' re-planning changed S by {effect:.1f} s; two runs of the "
                  f"unchanged scenario differed by {noise:.1f} s: "
                  + ("no effect shown beyond run-to-run variation" if effect <= noise
                     else "more than run-to-run variation in this one pair of runs") + "."]
    return "\n".join(lines)


def block_runtime_fifty_waiting(runs: Runs) -> str:
    f = runs.fleet_run("fifty", scenario=FIFTY)
    s = f["summary"]
    planned = s["planned"]
    share = (planned["S"] / planned["M"]) if planned.get("M") else None
    executed = (_pct(s["S_over_M"], 2) if s["all_met"]
                else f"not defined ({_verdict(s)})")
    return (f"{_when(f)} Fifty vehicles (`{f['command']}`): planned S {_pct(share, 1)} of M "
            f"(the first plan), executed {executed}.")


DRILLS = (   # (label, flags, scenario: None for the default)
    ("vehicle killed, restarted", ("--fault", "kill:auv1@30%"), None),
    ("vehicle killed, never restarted", ("--fault", "kill:auv1@60%", "--restart-after", "-1"),
     None),
    ("vehicle hung", ("--fault", "hang:auv2@40%"), None),
    ("coordinator killed, no standby", ("--fault", "kill:coordinator@30%"), None),
    ("coordinator killed, `--standby-coordinator`",
     ("--fault", "kill:coordinator@30%", "--standby-coordinator"), MINI),
    ("recorder killed", ("--fault", "kill:recorder@30%"), None),
)


def block_reliability_drills(runs: Runs) -> str:
    rows, measured = [], []
    detect, takeover = [], []
    for label, flags, scenario in DRILLS:
        name = "drill-" + re.sub(r"[^a-z0-9]+", "-", label.lower()).strip("-")
        r = runs.fleet_run(name, *flags, scenario=scenario)
        measured.append(r)
        s = r["summary"]
        (fault,) = s["faults"]
        if fault["target"] not in ("coordinator", "recorder") and \
                fault.get("detected_after_s") is not None:
            detect.append((fault["fault"], fault["detected_after_s"]))
        if fault.get("takeover_after_s") is not None:
            takeover.append((fault["fault"], fault["takeover_after_s"]))
        log = f"; data in `{s['log']}`" if s["log"] != "run.mcap" else ""
        rows.append(f"| {label} | {fault['outcome']} | {_verdict(s)} (exit {r['code']}){log} | "
                    f"`{r['command']}` |")
    worst = max((t for _, t in detect), default=None)
    lines = [_when(*measured), "",
             "| drill | outcome (`summary.json` `faults[].outcome`) | mission | command |",
             "|---|---|---|---|", *rows, ""]
    lines.append("Targets: detection of a lost vehicle <= 1 s: "
                 + (f"{'met' if worst <= 1.0 else 'NOT met'} (slowest {worst:.3f} s, "
                    + ", ".join(f"{f} {t:.3f} s" for f, t in detect) + ")"
                    if worst is not None else "not measured (no detection)")
                 + "; takeover by the standby <= 2 s: "
                 + (", ".join(f"{'met' if t <= 2.0 else 'NOT met'} ({t:.3f} s)"
                              for _, t in takeover) or "not measured") + ".")
    return "\n".join(lines)


def block_reliability_fuzz(runs: Runs) -> str:
    fz = runs.fuzz()
    results = fz["results"]
    sent = sum(r["sent"] for r in results.values())
    crashes = sum(r["crashes"] for r in results.values())
    inbox = {k: r for k, r in results.items() if k not in ("recorder", "mavlink")}
    exact = [k for k, r in inbox.items()     # each payload under its own reason
             if r.get("rejected_by_reason") == {"invalid": r.get("malformed"),
                                                "replayed": r.get("replayed")}
             and r.get("accepted") == r.get("valid")]
    other = [f"{k} rejected {r.get('rejected_by_reason', {})} of {r.get('malformed', 0):,} "
             f"malformed and {r.get('replayed', 0):,} replayed"
             for k, r in inbox.items() if k not in exact]
    mav, rec = results.get("mavlink", {}), results.get("recorder", {})
    text = (f"{len(results)} receivers x {runs.fuzz_count:,} payloads ({sent:,} messages) in "
            f"{fz['seconds']:.0f} s: {crashes} crashes; every malformed payload rejected as "
            f"invalid, every replayed copy as replayed and every valid copy accepted on "
            f"{len(exact)} of {len(inbox)} inbox receivers"
            + (f" (not: {', '.join(other)})" if other else "")
            + f"; the MAVLink parser accepted {mav.get('accepted', 0):,} of "
            f"{mav.get('sent', 0):,} frames ({mav.get('unchanged', 0):,} of them left "
            f"unchanged by the mutation); the recorder recorded "
            f"{rec.get('recorded', 0):,} of {rec.get('sent', 0):,} and its log "
            f"{'stayed valid' if rec.get('log_valid') else 'was NOT valid'}")
    return "\n".join([_when(fz), "", "| run | figure | command |", "|---|---|---|",
                      f"| {runs.fuzz_count:,} per receiver | {text} | "
                      f"`python tests/services/fuzz_receivers.py --count {runs.fuzz_count}` |",
                      "", "The long run (`make fuzz`, 100,000 per receiver) is not part of "
                      "this pass; it writes its figures to `out/fuzz.json`."])


def block_reliability_soak(runs: Runs) -> str:
    r = runs.fleet_run("soak", "--soak", "--time-limit", f"{SOAK_SECONDS:.0f}")
    s = r["summary"]
    rows = []
    for name, m in s["memory"].items():
        rows.append(f"| {name} | {m['rss_kb_first'] / 1024:.1f} -> {m['rss_kb_last'] / 1024:.1f} "
                    f"| {_pct(m['growth'], 1)} |")
    growth = [m["growth"] for m in s["memory"].values() if m.get("growth") is not None]
    samples = max((m["samples"] for m in s["memory"].values()), default=0)
    rejected = sum(s["rejected_messages"].values())
    size = (r["out"] / s["log"]).stat().st_size / 1e6 if (r["out"] / s["log"]).exists() else 0
    return "\n".join([
        _when(r), "",
        f"`{r['command']}` (`make soak`): {_verdict(s)}, stopped: {s['stop_reason']}; "
        f"{s['sim_seconds'] / 86400:.2f} days of sim time in {s['wall_seconds']:.0f} s wall; "
        f"{samples} memory samples; {rejected} messages rejected anywhere; "
        f"{r['sim'].get('late_ticks', 0)} ticks timed out, {r['sim'].get('resent_ticks', 0)} "
        f"re-requested after 0.5 s; a {size:.1f} MB log.", "",
        "| component | RSS first -> last (MB) | growth |", "|---|---|---|", *rows, "",
        f"Target (growth < 5 %): {'met' if growth and max(growth) < 0.05 else 'NOT met'} "
        f"(largest {_pct(max(growth) if growth else None, 1)})."])


def block_logs_measured(runs: Runs) -> str:
    from benchmarks.logs import bench_analyze, bench_recorder
    rec = runs.call("bench recorder", bench_recorder)
    day = runs.call("bench analyze", bench_analyze)
    kill = runs.call("recorder kill", recorder_kill_loss)
    d = runs.fleet_run("default")
    a = runs.analyze("default")
    s = d["summary"]
    keys = ("all_met", "M", "S", "E", "e", "plans_published", "planning_rounds")
    differ = [k for k in keys if s.get(k) != a.get(k)]
    arrivals = [vid for vid, v in s["vehicles"].items()
                if v["arrival_s"] != a["vehicles"].get(vid, {}).get("arrival_s")]
    agree = ("equal" if not differ and not arrivals and s["replans"] == a["plans"]
             else f"DIFFER on {', '.join(differ + arrivals)}")
    return "\n".join([
        _when(rec, day, kill, d, a), "",
        "| target | figure | command |", "|---|---|---|",
        f"| recorder keeps up with 50 vehicles x 10 Hz state and telemetry | "
        f"{rec['messages_per_second']:,.0f} messages/s for {rec['publish_seconds']:.0f} s "
        f"({rec['states_sent']:,} states + {rec['frames_sent']:,} MAVLink frames): "
        f"**{rec['drops']} drops**, recorder at {100 * rec['recorder_cpu_fraction']:.0f} % of "
        f"one core | `fleet bench recorder --json` |",
        f"| a recorder SIGKILLed mid-run loses at most its last second | lost the last "
        f"{kill['lost_s']:.2f} s ({kill['sent'] - kill['kept']} of {kill['sent']} messages at "
        f"{kill['rate_hz']:.0f} Hz) | `python -m benchmarks.runtime_report` (the procedure of "
        f"`tests/protocols/test_mcap_log.py::test_a_recorder_killed_mid_run_loses_at_most_its_"
        f"last_second`) |",
        f"| analysis of a day of sim time in <= 5 s | {day['seconds']:.1f} s for "
        f"{day['messages']:,} messages ({day['log_bytes'] / 1e6:.1f} MB; synthetic day of the "
        f"default fleet's traffic at 10 s ticks) | `fleet bench analyze --json` |",
        f"| `fleet analyze` agrees with `summary.json` (default scenario) | all_met, M "
        f"{_n(s['M'])} s, S {_n(s['S'], 1)} s, E {_n(s['E'], 2)}, e {_n(s['e'], 2)}, every "
        f"arrival, plans published {s['plans_published']} ({s['planning_rounds']} rounds): "
        f"{agree} | `{d['command']}`, then `fleet analyze DIR/run.mcap --json` |"])


BLOCKS: dict[str, tuple[str, Callable[[Runs], str]]] = {
    "runtime-first-plan": ("runtime.md", block_runtime_first_plan),
    "runtime-own-replanning": ("runtime.md", block_runtime_own_replanning),
    "runtime-fifty-waiting": ("runtime.md", block_runtime_fifty_waiting),
    "runtime-measured": ("runtime.md", block_runtime_measured),
    "reliability-drills": ("reliability.md", block_reliability_drills),
    "reliability-fuzz": ("reliability.md", block_reliability_fuzz),
    "reliability-soak": ("reliability.md", block_reliability_soak),
    "logs-measured": ("logs.md", block_logs_measured),
}


# ---- rewriting the documents -----------------------------------------------------------------
def replace_block(text: str, name: str, body: str) -> str:
    """``text`` with the lines between the markers of block ``name`` replaced by ``body``;
    a document without the markers is an error (the generator never guesses a place)."""
    begin, end = BEGIN.format(name=name), END.format(name=name)
    pattern = re.compile(re.escape(begin) + r"\n.*?" + re.escape(end), re.S)
    if not pattern.search(text):
        raise ValueError(f"no block {name!r}: expected the line {begin!r} and later {end!r}")
    return pattern.sub(lambda _: f"{begin}\n{body.rstrip()}\n{end}", text, count=1)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", required=True, metavar="DIR",
                   help="the docs folder whose runtime.md, reliability.md and logs.md to rewrite")
    p.add_argument("--only", action="append", choices=sorted(BLOCKS), metavar="BLOCK",
                   help=f"regenerate only this block (repeatable): {', '.join(BLOCKS)}")
    p.add_argument("--work", metavar="DIR", help="keep the runs here (default: a temporary "
                   "folder, removed afterwards)")
    p.add_argument("--fuzz-count", type=int, default=10_000, metavar="N",
                   help="payloads per receiver for the fuzz figures (default 10,000)")
    args = p.parse_args(argv)
    out = Path(args.out)
    docs = {name: out / name for name in DOCS}
    missing = [str(path) for path in docs.values() if not path.is_file()]
    if missing:
        print(f"--out {out}: no {', '.join(missing)}", file=sys.stderr)
        return 2
    started = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="fleet-docs-") as tmp:
        work = Path(args.work) if args.work else Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        runs = Runs(work, args.fuzz_count)
        texts = {name: path.read_text() for name, path in docs.items()}
        for block in args.only or list(BLOCKS):
            doc, make = BLOCKS[block]
            texts[doc] = replace_block(texts[doc], block, make(runs))
        for name, path in docs.items():
            if texts[name] != path.read_text():
                path.write_text(texts[name])
                print(f"wrote {path}")
    print(f"{time.monotonic() - started:.0f} s in all", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
