"""``fleet mavlink``: every vehicle's MAVLink frames to a ground station over UDP.

Subscribes to ``fleet/*/mavlink`` and sends each frame, unchanged (signed if the vehicles
sign), as one UDP datagram to HOST:PORT, where MAVProxy or QGroundControl listens
(``udpin:HOST:PORT``); every vehicle appears under its own system id.
"""

from __future__ import annotations

import asyncio
import logging
import socket
from collections import Counter

from protocols import keys

log = logging.getLogger("mavlink")


def parse_udp(text: str) -> tuple[str, int]:
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(f"--udp {text!r}: expected HOST:PORT, e.g. 127.0.0.1:14550")
    return host, int(port)


class MavlinkBridge:
    def __init__(self, bus, target: tuple[str, int]) -> None:
        self.bus = bus
        self.target = target
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.frames: Counter[str] = Counter()

    def _on_frame(self, key: str, payload: bytes) -> None:
        vid = keys.vehicle_of(key) or "?"
        try:
            self.sock.sendto(payload, self.target)
            self.frames[vid] += 1
        except OSError as exc:
            self.frames["send-errors"] += 1
            if self.frames["send-errors"] <= 5:
                log.warning("cannot send to %s:%d: %s", *self.target, exc)

    async def run(self, stop: asyncio.Event) -> dict:
        sub = self.bus.subscribe("fleet/*/mavlink", self._on_frame)
        log.info("forwarding MAVLink to udp %s:%d", *self.target)
        try:
            await stop.wait()
        finally:
            sub.close()
            self.sock.close()
        return {"frames": dict(self.frames), "target": f"{self.target[0]}:{self.target[1]}"}
