"""Compact frames for the acoustic link (issue 16 part 2, docs/comms.md): a plan and a status.

A plan goes as its B-spline control polygon (start, the m control points, the goal), quantised
on a grid of :data:`RESOLUTION_M` (0.5 m): the start absolute, every other point relative to the
quantised start, so each coordinate the receiver decodes is within RESOLUTION_M / 2 of the
sender's. The receiver rebuilds the path with the project's one B-spline evaluator
(``coordinator.planning.bspline.path_points``) from :attr:`CompactPlan.polygon`, which is
exactly what :func:`quantise_polygon` gives the sender: both ends rebuild the identical path.
Each path point is a convex combination of the polygon's points (the subdivision matrix's rows
are non-negative and sum to one), so the rebuilt path is within RESOLUTION_M / 2 per axis
(RESOLUTION_M / 2 * sqrt(dims) in distance, :func:`rebuild_error_bound`) of the path of the
unquantised polygon.

Plan layout (big-endian), ``27 + 6 m`` bytes in 2D, ``31 + 8 m`` in 3D (m control points):

====  ======  ==========================================================================
size  type    field
====  ======  ==========================================================================
1     u8      kind (high nibble, 1 = plan) | 3D flag (bit 3) | version (bits 0-2)
1     u8      B-spline order (high nibble) | polygon points - 2 (low nibble, 2..17 points)
2     u16     epoch (the coordinator's term)
2     u16     sequence (the plan's number in its term)
4     u32     valid from, sim ms (up to 49.7 days)
3     u24     meeting time after valid-from, 0.1 s (up to 19.4 days)
2     u16     planned water speed, mm/s
6|8   i24 x2  start x, y on the grid (+ i16 z in 3D), absolute: +-4194 km
6|8   ...     each further polygon point relative to the quantised start, same types
====  ======  ==========================================================================

Status layout, 21 bytes: kind|version (u8), stamp in sim ms (u32), x and y (i24 on the grid),
depth (u16, 0.25 m: 0..16384 m), heading (u16, 2 pi / 65536 rad, east = 0, counter-clockwise),
speed over ground (u16, cm/s), epoch and sequence of the plan the vehicle holds (u16 each).

Source and destination are the modem's own link addresses (the Micro-Modem's cycle-init
header), not part of these payloads. ``python -m protocols.comms_frames --table`` prints the
size table of docs/comms.md.
"""

from __future__ import annotations

import argparse
import math
import struct
from dataclasses import dataclass

import numpy as np

from protocols.errors import MessageRejected

RESOLUTION_M = 0.5            # the position grid of both frames
DEPTH_RESOLUTION_M = 0.25     # status depth
VERSION = 0
KIND_PLAN = 1
KIND_STATUS = 2
_PLAN_HEAD = struct.Struct(">BBHHI")       # + u24 meeting + u16 speed
_STATUS = struct.Struct(">BI3s3sHHHHH")
_I24 = 1 << 23
_U16 = 1 << 16


def plan_bytes(control_points: int, dims: int = 2) -> int:
    """Size of a plan frame with ``control_points`` between start and goal."""
    return 15 + (6 if dims == 2 else 8) * (control_points + 2)


STATUS_BYTES = _STATUS.size                # 21
SMALLEST_MESSAGE_BYTES = STATUS_BYTES      # the smallest kind: a frame must hold it


@dataclass(frozen=True, eq=False)
class CompactPlan:
    """A decoded plan: the quantised polygon (n, dims) the path is rebuilt from."""

    polygon: np.ndarray
    order: int
    epoch: int
    sequence: int
    valid_from_s: float
    meeting_s: float
    speed_mps: float


@dataclass(frozen=True)
class CompactStatus:
    """A decoded status frame."""

    stamp_s: float
    x: float
    y: float
    depth: float
    heading: float
    speed_mps: float
    epoch: int
    sequence: int


def _i24(v: int) -> bytes:
    if not -_I24 <= v < _I24:
        raise ValueError(f"{v * RESOLUTION_M} m is beyond the frame's +-{_I24 * RESOLUTION_M} m")
    return (v & 0xFFFFFF).to_bytes(3, "big")


def _from_i24(b: bytes) -> int:
    v = int.from_bytes(b, "big")
    return v - (1 << 24) if v >= _I24 else v


def _u(value: float, scale: float, bits: int, name: str) -> int:
    q = round(value / scale)
    if not 0 <= q < (1 << bits):
        raise ValueError(f"{name} = {value} does not fit {bits} bits at {scale}")
    return q


def _grid(polygon: np.ndarray) -> np.ndarray:
    """The integer grid coordinates: the start absolute, the rest relative to it."""
    p = np.asarray(polygon, dtype=float)
    start = np.round(p[0] / RESOLUTION_M)
    return np.vstack([start, np.round((p[1:] - start * RESOLUTION_M) / RESOLUTION_M)]).astype(
        np.int64)


def _polygon(grid: np.ndarray) -> np.ndarray:
    start = grid[0] * RESOLUTION_M
    return np.vstack([start, start + grid[1:] * RESOLUTION_M])


def quantise_polygon(polygon: np.ndarray) -> np.ndarray:
    """The polygon a receiver decodes from ``polygon``: the sender follows this one too."""
    return _polygon(_grid(polygon))


def rebuild_error_bound(dims: int) -> float:
    """Largest distance between a rebuilt path point and the unquantised path's, m."""
    return RESOLUTION_M / 2 * math.sqrt(dims)


def encode_plan(polygon: np.ndarray, order: int, epoch: int, sequence: int,
                valid_from_s: float, meeting_s: float, speed_mps: float) -> bytes:
    """A plan frame (the module docstring's layout); ValueError when a field does not fit."""
    poly = np.asarray(polygon, dtype=float)
    n, dims = poly.shape
    if dims not in (2, 3) or not 2 <= n <= 17 or not 2 <= order <= 15:
        raise ValueError(f"a plan frame holds 2..17 polygon points in 2D or 3D of order 2..15, "
                         f"got {n} points in {dims}D of order {order}")
    if not (0 <= epoch < _U16 and 0 <= sequence < _U16):
        raise ValueError(f"epoch {epoch} and sequence {sequence} must fit 16 bits")
    grid = _grid(poly)
    out = bytearray(_PLAN_HEAD.pack((KIND_PLAN << 4) | ((dims == 3) << 3) | VERSION,
                                    (order << 4) | (n - 2), epoch, sequence,
                                    _u(valid_from_s, 1e-3, 32, "valid_from_s")))
    out += _u(meeting_s - valid_from_s, 0.1, 24, "meeting time after valid-from").to_bytes(
        3, "big")
    out += struct.pack(">H", _u(speed_mps, 1e-3, 16, "speed_mps"))
    for row in grid:
        out += _i24(int(row[0])) + _i24(int(row[1]))
        if dims == 3:
            if not -(1 << 15) <= row[2] < (1 << 15):
                raise ValueError(f"z offset {row[2] * RESOLUTION_M} m does not fit 16 bits")
            out += struct.pack(">h", int(row[2]))
    return bytes(out)


def decode_plan(data: bytes) -> CompactPlan:
    """The plan of a frame; :class:`MessageRejected` when it is not a whole plan frame."""
    if len(data) < _PLAN_HEAD.size + 5 or data[0] >> 4 != KIND_PLAN or data[0] & 7 != VERSION:
        raise MessageRejected(f"not a version-{VERSION} plan frame ({len(data)} bytes)")
    dims = 3 if data[0] & 8 else 2
    order, n = data[1] >> 4, (data[1] & 15) + 2
    size = 15 + (6 if dims == 2 else 8) * n
    if len(data) != size:
        raise MessageRejected(f"a plan frame of {n} points in {dims}D has {size} bytes, "
                              f"got {len(data)}")
    _, _, epoch, sequence, valid_ms = _PLAN_HEAD.unpack_from(data)
    meeting_ds = int.from_bytes(data[10:13], "big")
    (speed_mm,) = struct.unpack_from(">H", data, 13)
    step = 6 if dims == 2 else 8
    grid = np.zeros((n, dims), dtype=np.int64)
    for i in range(n):
        at = 15 + i * step
        grid[i, 0] = _from_i24(data[at:at + 3])
        grid[i, 1] = _from_i24(data[at + 3:at + 6])
        if dims == 3:
            (grid[i, 2],) = struct.unpack_from(">h", data, at + 6)
    return CompactPlan(polygon=_polygon(grid), order=order, epoch=epoch, sequence=sequence,
                       valid_from_s=valid_ms * 1e-3, meeting_s=valid_ms * 1e-3 + meeting_ds * 0.1,
                       speed_mps=speed_mm * 1e-3)


def encode_status(stamp_s: float, x: float, y: float, depth: float, heading: float,
                  speed_mps: float, epoch: int, sequence: int) -> bytes:
    """A status frame; a depth above the surface (< 0) is sent as 0."""
    if not (0 <= epoch < _U16 and 0 <= sequence < _U16):
        raise ValueError(f"epoch {epoch} and sequence {sequence} must fit 16 bits")
    turn = round((heading % (2 * math.pi)) / (2 * math.pi) * _U16) % _U16
    return _STATUS.pack((KIND_STATUS << 4) | VERSION, _u(stamp_s, 1e-3, 32, "stamp_s"),
                        _i24(round(x / RESOLUTION_M)), _i24(round(y / RESOLUTION_M)),
                        _u(max(depth, 0.0), DEPTH_RESOLUTION_M, 16, "depth"), turn,
                        _u(speed_mps, 0.01, 16, "speed_mps"), epoch, sequence)


def decode_status(data: bytes) -> CompactStatus:
    if len(data) != STATUS_BYTES or data[0] != (KIND_STATUS << 4) | VERSION:
        raise MessageRejected(f"not a version-{VERSION} status frame ({len(data)} bytes)")
    _, ms, x, y, depth, turn, speed, epoch, sequence = _STATUS.unpack(data)
    return CompactStatus(stamp_s=ms * 1e-3, x=_from_i24(x) * RESOLUTION_M,
                         y=_from_i24(y) * RESOLUTION_M, depth=depth * DEPTH_RESOLUTION_M,
                         heading=turn * 2 * math.pi / _U16, speed_mps=speed * 0.01,
                         epoch=epoch, sequence=sequence)


# The message kinds that cross a modelled link, and the frames of docs/comms.md's table.
MESSAGE_KINDS: tuple[tuple[str, int], ...] = (
    ("status", STATUS_BYTES),
    ("plan 2D, 6 control points (default)", plan_bytes(6, 2)),
    ("plan 3D, 6 control points", plan_bytes(6, 3)),
    ("plan 2D, 10 control points", plan_bytes(10, 2)),
    ("plan 3D, 12 control points", plan_bytes(12, 3)),
)
ACOUSTIC_FRAMES = (32, 64, 256)     # Micro-Modem FH-FSK rate 0; PSK rates 1-2; PSK rates 3-5
IRIDIUM_MESSAGE_BYTES = 340         # = sim_ocean.model.comms_channel.IRIDIUM_BYTES (tested)


def size_table() -> str:
    """The message-size table of docs/comms.md (Markdown)."""
    head = ["message", "bytes"] + [f"{f} B acoustic frames" for f in ACOUSTIC_FRAMES] + [
        "airtime at 80 bps", "airtime at 5 kbps", "Iridium SBD (340 B)"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name, size in MESSAGE_KINDS:
        cells = [name, str(size)] + [str(math.ceil(size / f)) for f in ACOUSTIC_FRAMES] + [
            f"{size * 8 / 80:.2f} s", f"{size * 8 / 5000:.3f} s",
            "fits" if size <= IRIDIUM_MESSAGE_BYTES else "too large"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m protocols.comms_frames",
                                     description="Sizes of the compact acoustic frames.")
    parser.add_argument("--table", action="store_true", help="print docs/comms.md's size table")
    args = parser.parse_args(argv)
    if args.table:
        print(size_table())
    else:
        for name, size in MESSAGE_KINDS:
            print(f"{size:4d}  {name}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
