"""The recorder process: every message on the bus into ``run.mcap``.

It subscribes to ``**`` and appends each payload, unchanged, to its key's channel
(:class:`protocols.mcap_log.LogWriter`), flushing at least every ``flush_period`` seconds; on
SIGINT/SIGTERM it writes the summary and index so the file is complete. A metadata record holds
the scenario, the seed, the versions and whatever the launcher passes (component pids, hosts).
"""

from __future__ import annotations

import asyncio
import logging
import time
from pathlib import Path

from protocols import keys
from protocols.bus import Bus
from protocols.mcap_log import LogWriter

log = logging.getLogger("recorder")


class Recorder:
    def __init__(self, bus: Bus, path: Path, metadata: dict[str, str],
                 flush_period: float = 0.25) -> None:
        self.bus = bus
        self.path = path
        self.metadata = metadata
        self.flush_period = flush_period
        self.writer: LogWriter | None = None
        self.received = 0
        self.bytes = 0
        self._last_flush = 0.0

    def _on_sample(self, key: str, payload: bytes) -> None:
        self.received += 1
        self.bytes += len(payload)
        self.writer.write(key, payload, time.time_ns())
        now = time.monotonic()
        if now - self._last_flush >= self.flush_period:
            self._last_flush = now
            self.writer.flush()

    async def run(self, stop: asyncio.Event) -> dict:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.writer = LogWriter(self.path)
        self.writer.metadata("run", self.metadata)
        sub = self.bus.subscribe(keys.ALL, self._on_sample)
        token = self.bus.declare_token(keys.alive("recorder"))
        try:
            while not stop.is_set():
                try:
                    await asyncio.wait_for(stop.wait(), self.flush_period)
                except asyncio.TimeoutError:
                    self.writer.flush()
        finally:
            sub.close()
            token.close()
            self.writer.finish()
        log.info("recorded %d messages (%d bytes) to %s", self.received, self.bytes, self.path)
        return {"messages": self.received, "bytes": self.bytes, "path": str(self.path)}
