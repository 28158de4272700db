"""The recorder's memory over many flushes: the figures of docs/logs.md (issue 13, item 5).

The recorder (:class:`ground.recorder.Recorder`, on a bus stand-in, with its Foxglove mirrors)
gets the default fleet's bus traffic one sample at a time, in the proportions of a real
`fleet run` of scenarios/default.toml (per vehicle and state report: 11 MAVLink frames, 3
navigation samples and commands, an ADCP profile and detections; the clock, obstacle reports,
a plan per vehicle), with ``flush_period = 0``: every sample closes a chunk and flushes, as the
live recorder does every 0.25 s (345,600 times a day). Memory is read at checkpoints, after a
garbage collection: Python's allocated blocks (``sys.getallocatedblocks``, free to read), the
resident set size, and with ``trace`` tracemalloc's traced bytes (three times slower).
``--library`` drives the ``mcap`` library's own writer the same way instead, for the figure
before the change.

``python tests/protocols/recorder_memory.py --flushes 100000 [--trace] [--library]
[--per-flush N]`` prints the figures as JSON.
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import json
import math
import os
import sys
import tempfile
import time
import tracemalloc
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from ground.recorder import Recorder
from protocols import keys
from protocols.messages import (Clock, Command, CurrentProfile, NavSample, ObstacleReport, Plan,
                                VehicleState, encode)

VEHICLES = ("asv1", "auv1", "auv2")
NS = 10**9


def traffic() -> list[tuple[str, bytes]]:
    """One round of the default fleet's bus traffic (see the module's docstring)."""
    out: list[tuple[str, bytes]] = []
    pts = np.column_stack([np.linspace(0, 3e4, 50), np.linspace(0, 2e4, 50), np.zeros(50)])
    times = np.linspace(0, 3600, 50).astype(np.int64) * NS
    seq = 0

    def put(key: str, message, sender: str) -> None:
        nonlocal seq
        seq += 1
        out.append((key, encode(message, sender, seq, seq * NS)))
    for k in range(3):
        put(keys.CLOCK, Clock(k, 5 * NS, True, 0.0), "sim")
        for i, v in enumerate(VEHICLES):
            p = np.array([1000.0 * i + k, 2.0, -3.0])
            put(keys.nav(v), NavSample(v, k, p, p * 0, 0.5, p * 0, 1.0, 1.5), "sim")
            put(keys.command(v), Command(v, k, np.array([1.0, 0.5, 0.0])), v)
            out += [(keys.mavlink(v), b"\xfd\x1c" + bytes(38))] * 4
    for i, v in enumerate(VEHICLES):
        p = np.array([1000.0 * i, 2.0, -3.0])
        put(keys.state(v), VehicleState(v, "auv", p, p * 0, 0.1, 1.5, 1.0, "following", 1, 1), v)
        put(keys.adcp(v), CurrentProfile(v, np.zeros((10, 3)), np.zeros((10, 3))), "sim")
        put(keys.plan(v), Plan(v, "c-1", 1, i, 0, pts, times, 1.5, pts[-1], int(times[-1]),
                               VEHICLES), "coordinator")
        out.append((f"sim/{v}/detections", b"\x90"))       # kept raw: undecodable
    put(keys.OBSTACLES, ObstacleReport(("o0", "o1"), np.array([[1e4, 1e4, 0], [2e4, 5e3, 0]]),
                                       np.zeros((2, 3)), np.array([500.0, 400.0]),
                                       np.array([0.01, 0.01])), "sim")
    return out


class _Bus:
    """What the recorder needs of a bus when it is driven by hand: nothing."""


@contextlib.contextmanager
def _tracing(on: bool) -> Iterator[None]:
    """tracemalloc on for the block when ``on``."""
    if on:
        tracemalloc.start()
    try:
        yield
    finally:
        if on:
            tracemalloc.stop()


def _memory(trace: bool) -> dict[str, int]:
    gc.collect()
    with open("/proc/self/statm") as f:
        rss = int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    out = {"blocks": sys.getallocatedblocks(), "rss_bytes": rss}
    if trace:
        out["traced_bytes"] = tracemalloc.get_traced_memory()[0]
    return out


def drive_recorder(directory: Path, flushes: int, checkpoints: tuple[int, ...],
                   trace: bool = False, per_flush: int = 1) -> dict:
    """``flushes`` samples into a recorder that flushes after each; memory at the checkpoints.

    Parameters
    ----------
    directory : Path
        Where the log goes (``run.mcap``, not split).
    flushes : int
        Samples, each followed by a chunk closed and flushed.
    checkpoints : tuple of int
        After how many flushes to read the memory.
    trace : bool
        Also tracemalloc's traced bytes (slower).
    per_flush : int
        Samples per flush (a real run's chunk holds about 14 channels' messages).

    Returns
    -------
    dict
        ``memory`` (by checkpoint: blocks, rss_bytes, traced_bytes), ``chunks`` (closed and
        flushed), ``messages`` (written, mirrors included), ``seconds``, ``log_bytes``.
    """
    round_ = traffic()
    rec = Recorder(_Bus(), directory / "run.mcap", {"scenario": "memory"}, flush_period=0.0,
                   split_bytes=0, split_seconds=0)
    with _tracing(trace):
        rec.open()
        memory = {}
        started = time.perf_counter()
        n = 0
        for i in range(flushes):
            for j in range(per_flush):
                key, payload = round_[n % len(round_)]
                n += 1
                # The policy flushes once flush_period has passed: at the last sample only.
                rec._last_flush = -1.0 if j == per_flush - 1 else math.inf
                rec._on_sample(key, payload)
            if i + 1 in checkpoints:
                memory[i + 1] = _memory(trace)
        seconds = time.perf_counter() - started
        chunks = rec.writer._mcap.chunks
        rec.close()
    return {"memory": memory, "chunks": chunks, "messages": rec.writer.messages,
            "seconds": seconds, "log_bytes": (directory / "run.mcap").stat().st_size}


def drive_library(directory: Path, flushes: int, checkpoints: tuple[int, ...],
                  trace: bool = False, per_flush: int = 1) -> dict:
    """The same traffic through the ``mcap`` library's writer, flushed after each message (the
    recorder's writer before issue 13)."""
    from mcap.writer import CompressionType, Writer
    round_ = traffic()
    with _tracing(trace), open(directory / "library.mcap", "wb") as f:
        w = Writer(f, chunk_size=64 * 1024, compression=CompressionType.ZSTD)
        w.start("fleet-rendezvous", "library")
        cids = {key: w.register_channel(key, "msgpack", 0) for key, _ in round_}
        memory = {}
        started = time.perf_counter()
        n = 0
        for i in range(flushes):
            for _ in range(per_flush):
                key, payload = round_[n % len(round_)]
                w.add_message(cids[key], 10**18 + n, payload, n)
                n += 1
            w.flush()
            if i + 1 in checkpoints:
                memory[i + 1] = _memory(trace)
        seconds = time.perf_counter() - started
        w.finish()
    return {"memory": memory, "chunks": flushes, "messages": n, "seconds": seconds,
            "log_bytes": (directory / "library.mcap").stat().st_size}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--flushes", type=int, default=100_000)
    ap.add_argument("--library", action="store_true", help="the mcap library's writer instead")
    ap.add_argument("--trace", action="store_true", help="also tracemalloc's traced bytes")
    ap.add_argument("--per-flush", type=int, default=1, metavar="N",
                    help="samples per flush (default 1; a real run's chunks hold ~14)")
    args = ap.parse_args()
    points = (args.flushes // 10, args.flushes)
    drive = drive_library if args.library else drive_recorder
    with tempfile.TemporaryDirectory() as tmp:
        r = drive(Path(tmp), args.flushes, points, args.trace, args.per_flush)
    first, last = r["memory"][points[0]], r["memory"][points[-1]]
    span = points[1] - points[0]
    r["growth"] = {k: last[k] - first[k] for k in last}
    r["growth_per_flush"] = {k: (last[k] - first[k]) / span for k in last}
    r["bytes_per_day_at_4_flushes_per_s"] = {k: v * 4 * 86_400 for k, v in
                                             r["growth_per_flush"].items() if k != "blocks"}
    r["writer"] = "mcap library" if args.library else "recorder (protocols.mcap_log)"
    print(json.dumps(r, indent=1))
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
    sys.exit(main())
