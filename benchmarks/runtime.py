"""``fleet bench run``: the distributed fleet's speed, and the bus's latency on loopback.

One ``fleet run`` of the scenario (the default fleet unless given) in a temporary directory:
wall and sim seconds, the real-time factor, executed S/M, the simulator's lockstep round trip
(publish a tick to the last answer). Then a latency probe: a separate process publishes real
``fleet/<id>/state`` messages at 200 Hz with the wall clock in their stamp, and this process
decodes each and takes ``time.time_ns() - stamp`` (one host, one clock): p50/p99 in ms.
"""

from __future__ import annotations

import asyncio
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from fleet.components import check_run
from fleet.launcher import ANY_LOOPBACK_PORT, DEFAULT_SCENARIO, Launcher
from fleet.scenario.reader import load_scenario
from protocols import keys
from protocols.inbox import Outbox
from protocols.messages import VehicleState, decode
from protocols.zenoh_bus import Endpoints, ZenohBus, listening, open_session

PROBE_MESSAGES = 2000
PROBE_RATE = 200.0


def bench_run(scenario: str | None = None) -> dict:
    path = Path(scenario) if scenario else DEFAULT_SCENARIO
    sc = load_scenario(path)
    check_run(sc)      # what fleet run refuses, refused here too: exit 2, nothing launched
    with tempfile.TemporaryDirectory(prefix="fleet-bench-") as tmp:
        summary = Launcher(sc, path, Path(tmp), progress=False).run()
        import json
        sim = json.loads((Path(tmp) / "components" / "sim.json").read_text())
    latency = state_latency()
    return {"scenario": sc.name, "all_met": summary["all_met"],
            "wall_seconds": summary["wall_seconds"], "sim_seconds": summary["sim_seconds"],
            "real_time_factor": summary["real_time_factor"], "M": summary["M"],
            "S": summary["S"], "S_over_M": summary["S_over_M"],
            "first_plan_seconds": summary["planned"]["planner_seconds"],
            "plans": summary["replans"], "lockstep_answer_ms": sim.get("answer_ms", {}),
            "state_latency_ms": latency}


def state_latency(count: int = PROBE_MESSAGES, rate: float = PROBE_RATE) -> dict:
    """One-way latency of state messages between two processes on loopback (ms)."""

    async def listen() -> list[float]:
        loop = asyncio.get_running_loop()
        session = open_session(Endpoints(listen=(ANY_LOOPBACK_PORT,), report_listening=True))
        ep = listening(session)[0]             # the port the system gave the listener
        bus = ZenohBus("probe-sub", session, loop)
        got: list[float] = []
        done = asyncio.Event()

        def on_state(key: str, payload: bytes) -> None:
            env = decode(payload, VehicleState)
            got.append((time.time_ns() - env.stamp_ns) / 1e6)
            if len(got) >= count:
                done.set()
        sub = bus.subscribe(keys.state("probe"), on_state)
        pub = subprocess.Popen([sys.executable, "-m", "benchmarks.runtime", ep, str(count),
                                str(rate)])
        try:
            await asyncio.wait_for(done.wait(), timeout=30 + count / rate)
        except TimeoutError:   # reported as received < sent
            print(f"state latency probe: {len(got)} of {count} messages arrived",
                  file=sys.stderr)
        finally:
            pub.wait(timeout=30)
            sub.close()
            bus.close()
        return got

    got = asyncio.run(listen())
    if not got:
        return {"received": 0}
    a = np.asarray(got[len(got) // 10:])        # the first tenth warms the connection up
    return {"p50": float(np.percentile(a, 50)), "p99": float(np.percentile(a, 99)),
            "max": float(a.max()), "received": len(got), "sent": count}


def _publish(ep: str, count: int, rate: float) -> None:
    session = open_session(Endpoints(connect=(ep,)))
    bus = ZenohBus("probe-pub", session, asyncio.new_event_loop())
    out = Outbox(bus, "probe")
    time.sleep(1.0)                             # let the subscription propagate
    p = np.array([1.0, 2.0, -10.0])
    for _ in range(count):
        msg = VehicleState("probe", "auv", p, p, 0.5, 1.5, 10.0, "following", 1, 1)
        out.send(keys.state("probe"), msg, time.time_ns())
        time.sleep(1.0 / rate)
    time.sleep(0.5)
    bus.close()


if __name__ == "__main__":
    _publish(sys.argv[1], int(sys.argv[2]), float(sys.argv[3]))
