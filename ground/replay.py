"""``fleet replay``: a recorded run back onto the bus, on its original keys and timing.

Messages go out in log-time order, unchanged (msgpack messages and raw MAVLink frames alike),
the files of a split set (or several logs) merged and streamed as they are read, spaced by their
recorded wall-clock gaps divided by ``speed``, so that a coordinator, the
ground-station bridge or an analyser downstream sees the run as if it were live. The vehicles'
liveliness tokens are declared for the duration, as live vehicles would. A replay onto a bus
where one of the log's vehicles is live is refused unless ``force`` is given: two sources of
the same vehicle's state would confuse every consumer. Under ``--secure`` the replay runs as
its own identity, ``replay``, which the router lets put exactly the keys a recorded run of the
fleet holds (:func:`protocols.authority.put_keys`) and declare the vehicles' tokens.
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections.abc import Sequence
from pathlib import Path

from protocols import authority, keys
from protocols.errors import BadInput
from protocols.mcap_log import read_log_set, read_summary

log = logging.getLogger("replay")

_NOT_IN_A_KEY = set("*$#?")


def replayable(topic: str) -> bool:
    """Whether a channel is one of the fleet's keys that can be put back on the bus: under a
    root of the key space, and a valid Zenoh key (no empty chunk, no wildcard or ``#?``).
    A log's other channels (another tool's topics, the recorder's Foxglove mirrors) are
    skipped, not published."""
    chunks = topic.split("/")
    return (chunks[0] in keys.ROOTS and all(chunks)
            and not any(c in _NOT_IN_A_KEY for c in topic))


class Replayer:
    def __init__(self, bus, path: str | Path | Sequence[str | Path], speed: float = 1.0,
                 force: bool = False, tokens: bool = True, settle: float = 1.0) -> None:
        if not speed > 0:
            raise BadInput(f"--speed must be > 0, got {speed}")
        self.bus = bus
        self.paths = [Path(path)] if isinstance(path, (str, Path)) else [Path(p) for p in path]
        self.path = str(self.paths[0]) if len(self.paths) == 1 else \
            f"{self.paths[0]} (+{len(self.paths) - 1} files)"
        self.speed = speed
        self.force = force
        self.tokens = tokens
        self.settle = settle
        self.sent = 0

    async def _live_names(self) -> set[str]:
        live: set[str] = set()

        def seen(key: str, alive: bool) -> None:
            name = keys.alive_name(key)
            if name and alive:
                live.add(name)
        watch = self.bus.watch_tokens(f"{keys.ALIVE}/*", seen)
        await asyncio.sleep(self.settle)
        watch.close()
        return live

    async def run(self, stop: asyncio.Event) -> dict:
        # The Foxglove mirrors are the recorder's own; only what crossed the bus goes back.
        counts: dict[str, int] = {}
        for p in self.paths:
            for topic, n in read_summary(p).counts.items():
                counts[topic] = counts.get(topic, 0) + n
        total = sum(n for topic, n in counts.items() if replayable(topic))
        foreign = sorted(t for t in counts if not replayable(t) and not t.startswith("foxglove/"))
        if foreign:
            log.warning("skipping %d messages on %d channels that are not fleet keys (%s)",
                        sum(counts[t] for t in foreign), len(foreign),
                        ", ".join(repr(t) for t in foreign[:3]) + (", ..." if len(foreign) > 3
                                                                   else ""))
        vehicles = sorted({v for topic in counts if (v := keys.vehicle_of(topic))
                           and topic.startswith("fleet/") and authority.is_vehicle(v)})
        clash = sorted(set(vehicles) & await self._live_names())
        if clash and not self.force:
            raise BadInput(f"refusing to replay {self.path}: {', '.join(clash)} "
                                  "live on this bus (use --force to replay anyway)")
        tokens = [self.bus.declare_token(keys.alive(v)) for v in vehicles] if self.tokens else []
        await asyncio.sleep(0.3)   # let subscribers see the tokens before the first message
        started = time.monotonic()
        first: int | None = None
        try:
            for m in read_log_set(self.paths, replayable):
                if stop.is_set():
                    break
                if first is None:
                    first = m.log_time_ns
                due = started + (m.log_time_ns - first) / 1e9 / self.speed
                delay = due - time.monotonic()
                if delay > 0:
                    await asyncio.sleep(delay)
                self.bus.publish(m.key, m.payload)
                self.sent += 1
            await asyncio.sleep(0.3)
        finally:
            for t in tokens:
                t.close()
        wall = time.monotonic() - started
        log.info("replayed %d messages of %s in %.1f s", self.sent, self.path, wall)
        return {"messages": self.sent, "of": total, "wall_seconds": wall,
                "skipped": sum(counts[t] for t in foreign),
                "vehicles": vehicles, "speed": self.speed, "files": len(self.paths)}
