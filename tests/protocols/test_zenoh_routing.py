"""Every sample reaches the handlers of its own key, however loaded the receiving loop.

Publishers run in their own processes (real Zenoh peers on loopback, multicast scouting off),
each putting on many keys shaped like the fleet's (``fleet/<id>/plan``, ``sim/<id>/nav``,
``fleet/<id>/state``); every payload names the key it was put on and its number. The
receiving :class:`ZenohBus` subscribes as the components do (exact keys and ``*``/``**``
wildcards, several subscriptions per key) on an event loop made slow on purpose: every
handler call takes 0.2 ms and the loop is blocked for 50 ms every 100 ms, so the hand-off from
Zenoh's threads to the loop queues thousands of samples. Each handler checks that the key it
is given matches its subscription and is the key inside the payload; a sample for another key
is misrouted.
"""

from __future__ import annotations

import asyncio
import json
import subprocess
import sys
import time
from collections import Counter

import pytest

from protocols.bus import intersects
from protocols.zenoh_bus import Endpoints, ZenohBus, listening, open_session

PUBLISHER = r"""
import json, sys
from protocols.zenoh_bus import Endpoints, ZenohBus, open_session
import asyncio
endpoint = sys.argv[1]
first, vehicles, rounds = (int(a) for a in sys.argv[2:5])
async def main():
    bus = ZenohBus(f"pub{first}", open_session(Endpoints(connect=(endpoint,))),
                   asyncio.get_running_loop())
    print("ready", flush=True)
    sys.stdin.readline()
    for n in range(rounds):
        for v in range(first, first + vehicles):
            for key in (f"fleet/v{v}/plan", f"sim/v{v}/nav", f"fleet/v{v}/state"):
                bus.publish(key, json.dumps([key, n], separators=(",", ":")).encode()
                            + b" " * (n % 7) * 100)
        if n % 50 == 0:
            await asyncio.sleep(0)
    bus.close()                      # sends everything queued first
    print("sent", flush=True)
asyncio.run(main())
"""

PROCESSES, VEHICLES, ROUNDS = 4, 10, 150     # 120 keys, 18,000 samples
SUBSCRIPTIONS = ("fleet/*/plan", "sim/*/nav", "fleet/*/state", "fleet/**", "sim/v3/nav",
                 "fleet/v17/plan", "fleet/v17/plan")   # the last twice: two handlers, one key


@pytest.mark.slow
async def test_every_sample_reaches_the_handlers_of_its_own_key_under_a_slow_loop():
    ep = Endpoints(listen=("tcp/127.0.0.1:0",), report_listening=True)
    session = open_session(ep)
    bus = ZenohBus("hub", session, asyncio.get_running_loop())
    endpoint = listening(session)[0]
    got: list[Counter] = [Counter() for _ in SUBSCRIPTIONS]
    misrouted: list[tuple[str, str, str]] = []

    def handler(k: int):
        expr = SUBSCRIPTIONS[k]

        def on_sample(key: str, payload: bytes) -> None:
            inside = json.loads(payload.split(b" ")[0])[0]
            if inside != key or not intersects(expr, key):
                misrouted.append((expr, key, inside))
            got[k][key] += 1
            time.sleep(0.0002)                       # a handler that takes its time
        return on_sample
    subs = [bus.subscribe(expr, handler(k)) for k, expr in enumerate(SUBSCRIPTIONS)]

    async def stall() -> None:                       # the loop is busy half the time
        while True:
            time.sleep(0.05)
            await asyncio.sleep(0.05)
    staller = asyncio.ensure_future(stall())
    children = [subprocess.Popen([sys.executable, "-c", PUBLISHER, endpoint,
                                  str(p * VEHICLES), str(VEHICLES), str(ROUNDS)],
                                 stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
                for p in range(PROCESSES)]
    try:
        for child in children:
            assert child.stdout.readline().strip() == "ready"
        await asyncio.sleep(1.0)                     # the publishers' routes to us are up
        for child in children:
            child.stdin.write("go\n")
            child.stdin.flush()
        loop = asyncio.get_running_loop()
        for child in children:
            line = await asyncio.wait_for(loop.run_in_executor(None, child.stdout.readline),
                                          120)
            assert line.strip() == "sent"
        keys = [f"{kind}/v{v}/{topic}" for v in range(PROCESSES * VEHICLES)
                for kind, topic in (("fleet", "plan"), ("sim", "nav"), ("fleet", "state"))]
        want = [{key: ROUNDS for key in keys if intersects(expr, key)} for expr in SUBSCRIPTIONS]
        deadline = time.monotonic() + 300           # the slow loop drains 50k handler calls
        while any(sum(got[k].values()) < sum(want[k].values()) for k in range(len(want))) \
                and time.monotonic() < deadline:
            await asyncio.sleep(0.2)
        await asyncio.sleep(0.5)                     # anything beyond would be a duplicate
    finally:
        staller.cancel()
        for child in children:
            child.kill()
            child.wait()
        for sub in subs:
            sub.close()
        bus.close()
    assert misrouted == []
    # each subscription got every sample of every key it matches, each exactly once
    for k, expr in enumerate(SUBSCRIPTIONS):
        assert dict(got[k]) == want[k], expr


AGENT = r"""
import asyncio, json, sys, time
from protocols.zenoh_bus import Endpoints, ZenohBus, open_session
endpoint, vid = sys.argv[1], sys.argv[2]
async def main():
    bus = ZenohBus(vid, open_session(Endpoints(listen=("tcp/127.0.0.1:0",), connect=(endpoint,))),
                   asyncio.get_running_loop())
    got, misrouted = {}, []
    def handler(own):
        def on_sample(key, payload):
            inside = json.loads(payload.split(b" ")[0])[0]
            if inside != key or key != own:
                misrouted.append([own, key, inside])
            got[own] = got.get(own, 0) + 1
            time.sleep(0.0002)
        return on_sample
    subs = [bus.subscribe(k, handler(k)) for k in (f"fleet/{vid}/plan", f"sim/{vid}/nav",
                                                   f"sim/{vid}/detections")]
    print("ready", flush=True)
    loop = asyncio.get_running_loop()
    async def stall():
        while True:
            time.sleep(0.05)
            await asyncio.sleep(0.05)
    staller = asyncio.ensure_future(stall())
    await loop.run_in_executor(None, sys.stdin.readline)   # "report"
    staller.cancel()
    print(json.dumps({"got": got, "misrouted": misrouted}), flush=True)
    bus.close()
asyncio.run(main())
"""

FORWARDED = r"""
import asyncio, json, sys
from protocols.zenoh_bus import Endpoints, ZenohBus, open_session
endpoint, vehicles, rounds = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
async def main():
    bus = ZenohBus("coordinator", open_session(Endpoints(listen=("tcp/127.0.0.1:0",),
                                                         connect=(endpoint,))),
                   asyncio.get_running_loop())
    print("ready", flush=True)
    sys.stdin.readline()
    for n in range(rounds):
        for v in range(vehicles):
            key = f"fleet/a{v}/plan"
            bus.publish(key, json.dumps([key, n], separators=(",", ":")).encode())
        await asyncio.sleep(0)
    bus.close()
    print("sent", flush=True)
asyncio.run(main())
"""


@pytest.mark.slow
async def test_in_the_fleets_topology_no_agent_gets_a_sample_of_another_key():
    """The topology of ``fleet run``: the simulator (the hub, here this process) puts each
    vehicle's navigation and detections; the coordinator and the agents listen on ports of
    their own and connect to the hub, whose gossip meshes them, so the coordinator's plans
    reach the agents on links of their own. Each agent's loop is slow (as above) and checks
    every sample against the key it subscribed."""
    vehicles, rounds = 8, 400
    ep = Endpoints(listen=("tcp/127.0.0.1:0",), report_listening=True)
    session = open_session(ep)
    hub = ZenohBus("sim", session, asyncio.get_running_loop())
    endpoint = listening(session)[0]

    def start(code: str, *args: str) -> subprocess.Popen:
        return subprocess.Popen([sys.executable, "-c", code, endpoint, *args],
                                stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    agents = [start(AGENT, f"a{v}") for v in range(vehicles)]
    coordinator = start(FORWARDED, str(vehicles), str(rounds))
    loop = asyncio.get_running_loop()

    async def line(child: subprocess.Popen) -> str:
        return (await asyncio.wait_for(loop.run_in_executor(None, child.stdout.readline),
                                       120)).strip()
    try:
        for child in (*agents, coordinator):
            assert await line(child) == "ready"
        await asyncio.sleep(1.0)
        coordinator.stdin.write("go\n")
        coordinator.stdin.flush()
        for n in range(rounds):
            for v in range(vehicles):
                for topic in ("nav", "detections"):
                    key = f"sim/a{v}/{topic}"
                    hub.publish(key, json.dumps([key, n], separators=(",", ":")).encode()
                                + b" " * (n % 5) * 200)
            await asyncio.sleep(0)
        assert await line(coordinator) == "sent"
        await asyncio.sleep(3.0)   # what is queued at the agents' slow loops drains
        reports = []
        for child in agents:
            child.stdin.write("report\n")
            child.stdin.flush()
            reports.append(json.loads(await line(child)))
    finally:
        for child in (*agents, coordinator):
            child.kill()
            child.wait()
        hub.close()
    for v, report in enumerate(reports):
        assert report["misrouted"] == []
        assert report["got"] == {f"fleet/a{v}/plan": rounds, f"sim/a{v}/nav": rounds,
                                 f"sim/a{v}/detections": rounds}
