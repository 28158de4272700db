"""ZenohBus publishing never blocks the event loop, and loses nothing a live peer can take.

A subscriber runs in its own process (a real Zenoh peer on loopback): one whose callback blocks
(its session alive, its receive path stuck), one that is SIGSTOPped, and one that is slow but
keeps reading. The publisher's event loop runs a 5 ms ticker meanwhile; its lateness is the
loop's responsiveness. Before the sender thread, ``publish`` put on the loop thread and a put
that found no room waited there for the whole block timeout (5 s: measured 4997 ms).
"""

from __future__ import annotations

import asyncio
import json
import os
import signal
import subprocess
import sys
import time

import pytest

from protocols.zenoh_bus import Endpoints, ZenohBus, listening, open_session

SUBSCRIBER = r"""
import json, sys, time
from protocols.zenoh_bus import Endpoints, open_session
endpoint, mode = sys.argv[1], sys.argv[2]
session = open_session(Endpoints(connect=(endpoint,), lease_ms=800))   # a stopped peer lapses soon
seen = {}
first = []
def on_sample(sample):
    key = str(sample.key_expr)
    if key == "test/done":
        print(json.dumps(seen), flush=True)
        return
    if not first and mode != "slow":
        first.append(1)
        print("got", flush=True)
        if mode == "block":
            time.sleep(1e6)          # the receive path of this session is stuck from now on
    if mode == "slow":
        seen.setdefault(key, []).append(int.from_bytes(sample.payload.to_bytes()[:4], "big"))
        time.sleep(0.001)            # about 64 MB/s of 64 KB messages: slower than loopback
sub = session.declare_subscriber("test/**", on_sample)
print("ready", session.zid(), flush=True)
sys.stdin.readline()
session.close()
"""


def _publisher(block_timeout_s: float, lease_ms: int = 800) -> tuple[ZenohBus, str]:
    ep = Endpoints(listen=("tcp/127.0.0.1:0",), report_listening=True,
                   block_timeout_s=block_timeout_s, lease_ms=lease_ms)
    session = open_session(ep)
    bus = ZenohBus("publisher", session, asyncio.get_running_loop(),
                   block_timeout_s=block_timeout_s)
    return bus, listening(session)[0]


def _subscriber(endpoint: str, mode: str) -> tuple[subprocess.Popen, str]:
    child = subprocess.Popen([sys.executable, "-c", SUBSCRIBER, endpoint, mode],
                             stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    line = child.stdout.readline().split()
    assert line[:1] == ["ready"], line
    return child, line[1]


class Ticker:
    """A task that sleeps 5 ms over and over and keeps how late each wake-up was (s)."""

    def __init__(self) -> None:
        self.lateness: list[float] = []
        self.task = asyncio.ensure_future(self._run())

    async def _run(self) -> None:
        while True:
            t = time.monotonic()
            await asyncio.sleep(0.005)
            self.lateness.append(time.monotonic() - t - 0.005)

    def stop(self) -> float:
        self.task.cancel()
        return max(self.lateness)


async def _flood_until(bus: ZenohBus, payload: bytes, seconds: float, child=None,
                       on_first=None) -> None:
    """Publish ``payload`` every millisecond; call ``on_first`` once the child got one; go on
    ``seconds`` after that."""
    loop = asyncio.get_running_loop()
    got = loop.run_in_executor(None, child.stdout.readline)
    since = None
    while since is None or time.monotonic() - since < seconds:
        await asyncio.sleep(0.001)
        bus.publish("test/ctl", payload)
        if since is None and got.done():
            assert got.result().strip() == "got"
            if on_first is not None:
                on_first()
            since = time.monotonic()


def _end(child: subprocess.Popen) -> None:
    child.kill()
    os.kill(child.pid, signal.SIGCONT) if child.poll() is None else None
    child.wait(10)


def test_a_subscriber_whose_callback_blocks_does_not_stall_the_publishers_loop():
    async def main() -> tuple[float, dict, str]:
        bus, endpoint = _publisher(block_timeout_s=2.0)
        child, zid = _subscriber(endpoint, "block")
        try:
            ticker = Ticker()
            await _flood_until(bus, b"x" * 32768, 4.0, child)
            late = ticker.stop()
            return late, bus.stats(), zid
        finally:
            _end(child)
            bus.close()

    late, stats, zid = asyncio.run(main())
    # The positive control: a put really waited the whole block timeout (the peer was stuck),
    # and that peer was declared lost; the loop meanwhile never waited a fraction of that.
    assert stats["put_max_ms"] >= 1800, stats
    assert stats["peers_lost"] >= 1 and stats["lost"][0]["key"] == "test/ctl", stats
    assert stats["lost"][0]["peers"] == [zid], stats
    assert late < 0.5, f"the loop was {late * 1e3:.0f} ms late"
    assert stats["failed"] == 0 and stats["telemetry_dropped"] == 0


def test_a_sigstopped_subscriber_does_not_stall_the_publishers_loop():
    async def main() -> tuple[float, ZenohBus, bool, bool]:
        bus, endpoint = _publisher(block_timeout_s=2.0)
        child, zid = _subscriber(endpoint, "stop")
        try:
            connected = zid in {str(z) for z in bus.session.info.peers_zid()}
            ticker = Ticker()
            await _flood_until(bus, b"x" * 262144, 4.0, child,
                               on_first=lambda: os.kill(child.pid, signal.SIGSTOP))
            late = ticker.stop()
            gone = zid not in {str(z) for z in bus.session.info.peers_zid()}
            return late, bus, connected, gone
        finally:
            _end(child)
            bus.close()                       # flushes what is still queued

    late, bus, connected, gone = asyncio.run(main())
    stats = bus.stats()
    assert connected and gone, "the stopped peer was connected, then dropped (lease or block)"
    assert late < 0.5, f"the loop was {late * 1e3:.0f} ms late ({stats})"
    assert stats["sent"] == stats["published"] and stats["pending"] == 0, stats


def test_a_slow_subscriber_gets_every_message_in_order_and_the_loop_keeps_ticking():
    count = 1200                     # 64 KB each, 77 MB: far more than loopback buffers hold

    async def main() -> tuple[float, dict, dict, float, float]:
        # The subscriber reads on Zenoh's receive thread, seconds behind: with the fleet's
        # 0.8 s lease it would (rightly) take the publisher for dead, so the publisher
        # announces a 10 s lease here; its block timeout stays the default 5 s.
        bus, endpoint = _publisher(block_timeout_s=5.0, lease_ms=10_000)
        child, _ = _subscriber(endpoint, "slow")
        try:
            await asyncio.sleep(0.5)          # the subscription reaches the publisher
            ticker = Ticker()
            filler = b"x" * (65536 - 4)
            started = time.monotonic()
            for i in range(count):
                bus.publish("test/a" if i % 2 == 0 else "test/b", i.to_bytes(4, "big") + filler)
                if i % 100 == 0:
                    await asyncio.sleep(0)
            bus.publish("test/done", b"")
            handed_off = time.monotonic() - started
            while bus.stats()["pending"] and time.monotonic() - started < 60:
                await asyncio.sleep(0.01)
            drained = time.monotonic() - started
            loop = asyncio.get_running_loop()
            line = await asyncio.wait_for(loop.run_in_executor(None, child.stdout.readline), 60)
            late = ticker.stop()
            return late, bus.stats(), json.loads(line), handed_off, drained
        finally:
            child.stdin.write("\n")
            child.stdin.close()
            child.wait(10)
            bus.close()

    late, stats, seen, handed_off, drained = asyncio.run(main())
    assert seen["test/a"] == list(range(0, count, 2))      # nothing lost, in order per key
    assert seen["test/b"] == list(range(1, count, 2))
    assert stats["sent"] == count + 1 and stats["peers_lost"] == 0, stats
    # The positive control: the subscriber held the sender back (it took the sender a second
    # or more to put what the loop handed it in milliseconds); the loop never waited for it.
    assert drained > 0.5, (drained, stats)
    assert handed_off < 0.5 and late < 0.5, (handed_off, late)


@pytest.mark.parametrize("bad", [0.0, -1.0])
def test_a_block_timeout_must_be_positive(bad):
    with pytest.raises(ValueError, match="block timeout"):
        Endpoints(block_timeout_s=bad)
