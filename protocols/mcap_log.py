"""Run logs in MCAP: everything that crossed the bus, one channel per key expression.

Channels carry the bus payloads unchanged (message encoding ``msgpack``, see
:mod:`protocols.messages`); each message kind has a schema record (encoding
``fleet-msgpack/v1``, its data the JSON list of the kind's body fields and their types).
``log_time`` is the wall-clock receive time (ns since the epoch), ``publish_time`` the message's
sim-time stamp (ns), ``sequence`` the low 32 bits of the sender's sequence number. Chunks are
zstd-compressed and small, and the file is flushed often, so a crash loses little.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO

from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from protocols.messages import MESSAGE_TYPES, SCHEMA_VERSION, Envelope, MessageRejected, decode

MESSAGE_ENCODING = "msgpack"
MAVLINK_ENCODING = "mavlink"
SCHEMA_ENCODING = "fleet-msgpack/v1"
PROFILE = "fleet-rendezvous"


class LogError(Exception):
    """A log that cannot be read (missing, truncated, corrupt)."""


def schema_text(kind: str) -> bytes:
    cls = MESSAGE_TYPES[kind]
    return json.dumps({"kind": kind, "schema_version": SCHEMA_VERSION,
                       "fields": {name: {"kind": s.kind, "shape": list(s.shape), "dtype": s.dtype}
                                  for name, s in cls.SPECS.items()}}).encode()


class LogWriter:
    """Append bus messages to an MCAP file; ``finish()`` writes the index and summary."""

    def __init__(self, output: str | Path | IO[bytes], chunk_size: int = 64 * 1024) -> None:
        self._file = open(output, "wb") if isinstance(output, (str, Path)) else output
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self._writer.start(PROFILE, "fleet-rendezvous")
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self.messages = 0
        self.finished = False

    def _schema(self, kind: str | None) -> int:
        if kind is None:
            return 0
        sid = self._schemas.get(kind)
        if sid is None:
            sid = self._schemas[kind] = self._writer.register_schema(
                f"fleet.{kind}", SCHEMA_ENCODING, schema_text(kind))
        return sid

    def _channel(self, key: str, kind: str | None, encoding: str) -> int:
        cid = self._channels.get(key)
        if cid is None:
            cid = self._channels[key] = self._writer.register_channel(
                key, encoding, self._schema(kind), {"key_expr": key})
        return cid

    def write(self, key: str, payload: bytes, log_time_ns: int) -> None:
        """One bus payload; undecodable payloads are kept too (schema-less channel). MAVLink
        frames (``fleet/<id>/mavlink``) go raw on channels of message encoding ``mavlink``."""
        if key.endswith("/mavlink"):
            self.write_raw(key, MAVLINK_ENCODING, payload, log_time_ns, log_time_ns)
            return
        try:
            env = decode(payload)
            kind, stamp, seq = env.message.KIND, env.stamp_ns, env.seq
        except MessageRejected:
            kind, stamp, seq = None, 0, 0
        cid = self._channel(key, kind, MESSAGE_ENCODING)
        self._writer.add_message(cid, log_time_ns, payload, stamp, seq & 0xFFFFFFFF)
        self.messages += 1

    def write_raw(self, topic: str, encoding: str, payload: bytes, log_time_ns: int,
                  publish_time_ns: int) -> None:
        cid = self._channel(topic, None, encoding)
        self._writer.add_message(cid, log_time_ns, payload, publish_time_ns)
        self.messages += 1

    def metadata(self, name: str, data: dict[str, str]) -> None:
        self._writer.add_metadata(name, {k: str(v) for k, v in data.items()})

    def flush(self) -> None:
        self._file.flush()

    def finish(self) -> None:
        if not self.finished:
            self.finished = True
            self._writer.finish()
            self._file.flush()
            self._file.close()


@dataclass(frozen=True)
class LoggedMessage:
    key: str
    log_time_ns: int
    publish_time_ns: int
    payload: bytes

    def decoded(self) -> Envelope:
        return decode(self.payload)


def read_log(path: str | Path) -> Iterator[LoggedMessage]:
    """Every message of a log in log-time order."""
    try:
        f = open(path, "rb")
    except OSError as exc:
        raise LogError(f"{path}: cannot open ({exc.strerror})") from None
    with f:
        try:
            reader = make_reader(f)
            for _, channel, message in reader.iter_messages(log_time_order=True):
                yield LoggedMessage(channel.topic, message.log_time, message.publish_time,
                                    message.data)
        except LogError:
            raise
        except Exception as exc:
            raise LogError(f"{path}: damaged log ({type(exc).__name__}: {exc}); try "
                           f"`fleet log recover {path} --out FIXED.mcap`") from None


def read_metadata(path: str | Path) -> dict[str, dict[str, str]]:
    with open(path, "rb") as f:
        reader = make_reader(f)
        return {m.name: dict(m.metadata) for m in reader.iter_metadata()}
