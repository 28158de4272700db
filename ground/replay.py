"""``fleet replay``: a recorded run back onto the bus, on its original keys and timing.

Messages go out in log-time order, unchanged (msgpack messages and raw MAVLink frames alike),
spaced by their recorded wall-clock gaps divided by ``speed``, so that a coordinator, the
ground-station bridge or an analyser downstream sees the run as if it were live. The vehicles'
liveliness tokens are declared for the duration, as live vehicles would. A replay onto a bus
where one of the log's vehicles is live is refused unless ``force`` is given: two sources of
the same vehicle's state would confuse every consumer.
"""

from __future__ import annotations

import asyncio
import logging
import time

from protocols import keys
from protocols.errors import BadInput
from protocols.mcap_log import read_log

log = logging.getLogger("replay")


class Replayer:
    def __init__(self, bus, path: str, speed: float = 1.0, force: bool = False,
                 tokens: bool = True, settle: float = 1.0) -> None:
        if not speed > 0:
            raise BadInput(f"--speed must be > 0, got {speed}")
        self.bus = bus
        self.path = path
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
        messages = [m for m in read_log(self.path) if not m.key.startswith("foxglove/")]
        vehicles = sorted({v for m in messages if (v := keys.vehicle_of(m.key))
                           and m.key.startswith("fleet/")})
        clash = sorted(set(vehicles) & await self._live_names())
        if clash and not self.force:
            raise BadInput(f"refusing to replay {self.path}: {', '.join(clash)} "
                                  "live on this bus (use --force to replay anyway)")
        tokens = [self.bus.declare_token(keys.alive(v)) for v in vehicles] if self.tokens else []
        await asyncio.sleep(0.3)   # let subscribers see the tokens before the first message
        started = time.monotonic()
        first = messages[0].log_time_ns if messages else 0
        try:
            for m in messages:
                if stop.is_set():
                    break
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
        return {"messages": self.sent, "of": len(messages), "wall_seconds": wall,
                "vehicles": vehicles, "speed": self.speed}
