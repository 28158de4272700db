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
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO

from mcap.reader import make_reader
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from protocols.errors import LogError
from protocols.messages import MESSAGE_TYPES, SCHEMA_VERSION, Envelope, MessageRejected, decode

MESSAGE_ENCODING = "msgpack"
MAVLINK_ENCODING = "mavlink"
SCHEMA_ENCODING = "fleet-msgpack/v1"
PROFILE = "fleet-rendezvous"


def schema_text(kind: str) -> bytes:
    """The schema record's data for a message kind: its body fields and their types, as JSON.

    Parameters
    ----------
    kind : str
        A message kind, e.g. ``state``.

    Returns
    -------
    bytes
        The JSON.
    """
    cls = MESSAGE_TYPES[kind]
    return json.dumps({"kind": kind, "schema_version": SCHEMA_VERSION,
                       "fields": {name: {"kind": s.kind, "shape": list(s.shape), "dtype": s.dtype}
                                  for name, s in cls.SPECS.items()}}).encode()


class LogWriter:
    """Append bus messages to an MCAP file; ``finish()`` writes the index and summary.

    Parameters
    ----------
    output : str, Path or binary file
        The log file (opened, and closed by :meth:`finish`) or an open file.
    chunk_size : int
        Bytes per compressed chunk.
    """

    def __init__(self, output: str | Path | IO[bytes], chunk_size: int = 64 * 1024) -> None:
        # The writer owns the file it opens until finish() closes it.
        self._file = open(output, "wb") if isinstance(output, (str, Path)) else output  # noqa: SIM115
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self._writer.start(PROFILE, "fleet-rendezvous")
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self.messages = 0
        self.undecodable = 0    # payloads kept raw on a schema-less channel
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
        """One bus payload on its key's channel.

        Undecodable payloads are kept too, on a schema-less channel, and counted in
        ``undecodable``; MAVLink frames (``fleet/<id>/mavlink``) go raw on channels of message
        encoding ``mavlink``.

        Parameters
        ----------
        key : str
            The key it arrived on (the channel's topic).
        payload : bytes
            What arrived, unchanged.
        log_time_ns : int
            Wall-clock receive time, ns since the epoch.
        """
        if key.endswith("/mavlink"):
            self.write_raw(key, MAVLINK_ENCODING, payload, log_time_ns, log_time_ns)
            return
        try:
            env = decode(payload)
            kind, stamp, seq = env.message.KIND, env.stamp_ns, env.seq
        except MessageRejected:
            kind, stamp, seq = None, 0, 0
            self.undecodable += 1
        cid = self._channel(key, kind, MESSAGE_ENCODING)
        self._writer.add_message(cid, log_time_ns, payload, stamp, seq & 0xFFFFFFFF)
        self.messages += 1

    def write_raw(self, topic: str, encoding: str, payload: bytes, log_time_ns: int,
                  publish_time_ns: int) -> None:
        """A payload as it is, on a channel of the given message encoding.

        Parameters
        ----------
        topic : str
            The channel's topic.
        encoding : str
            Its message encoding, e.g. ``mavlink``.
        payload : bytes
            The bytes.
        log_time_ns, publish_time_ns : int
            Receive and publish times, ns.
        """
        cid = self._channel(topic, None, encoding)
        self._writer.add_message(cid, log_time_ns, payload, publish_time_ns)
        self.messages += 1

    def write_json(self, topic: str, schema_name: str, schema: bytes, data: bytes,
                   log_time_ns: int, publish_time_ns: int) -> None:
        """A JSON message with a JSON Schema (the Foxglove mirrors).

        Parameters
        ----------
        topic : str
            The channel's topic, e.g. ``foxglove/obstacles``.
        schema_name : str
            The schema's name, e.g. ``foxglove.SceneUpdate``.
        schema : bytes
            The JSON Schema (registered once per name).
        data : bytes
            The message as JSON.
        log_time_ns, publish_time_ns : int
            Receive and publish times, ns.
        """
        cid = self._channels.get(topic)
        if cid is None:
            sid = self._schemas.get(schema_name)
            if sid is None:
                sid = self._schemas[schema_name] = self._writer.register_schema(
                    schema_name, "jsonschema", schema)
            cid = self._channels[topic] = self._writer.register_channel(topic, "json", sid, {})
        self._writer.add_message(cid, log_time_ns, data, publish_time_ns)
        self.messages += 1

    def metadata(self, name: str, data: dict[str, str]) -> None:
        """A metadata record.

        Parameters
        ----------
        name : str
            The record's name, e.g. ``run``.
        data : dict
            Its entries, values written as text.
        """
        self._writer.add_metadata(name, {k: str(v) for k, v in data.items()})

    def flush(self) -> None:
        """Close the chunk in progress and push it to the OS: a crash after this loses
        nothing written so far (the file then lacks its summary; see :func:`recover`)."""
        self._writer.flush()

    def finish(self) -> None:
        """Write the summary and index and close the file (once; later calls do nothing)."""
        if not self.finished:
            self.finished = True
            self._writer.finish()
            self._file.flush()
            self._file.close()


def _open(path: str | Path) -> IO[bytes]:
    """``path`` opened for reading; :class:`LogError` naming why it cannot be."""
    try:
        return open(path, "rb")
    except OSError as exc:
        raise LogError(f"{path}: cannot open ({exc.strerror})") from None


@dataclass(frozen=True)
class LoggedMessage:
    """One message of a log: its key, receive and publish times (ns) and its payload."""

    key: str
    log_time_ns: int
    publish_time_ns: int
    payload: bytes

    def decoded(self) -> Envelope:
        """The payload decoded (:func:`protocols.messages.decode`; it may raise
        :class:`MessageRejected`)."""
        return decode(self.payload)


def read_log(path: str | Path, topics: Callable[[str], bool] | None = None,
             log_time_order: bool = False) -> Iterator[LoggedMessage]:
    """The messages of a log, in file order.

    The recorder writes in receive order, which is log-time order, and file order is several
    times faster to read than the reader's merge by log time.

    Parameters
    ----------
    path : str or Path
        The log file.
    topics : callable, optional
        ``topics(topic)`` is True for the channels wanted (all when None).
    log_time_order : bool
        Merge the chunks by log time instead.

    Yields
    ------
    LoggedMessage
        Each message.

    Raises
    ------
    LogError
        When the file cannot be opened or is damaged (with a hint to recover it).
    """
    with _open(path) as f:
        try:
            reader = make_reader(f)
            wanted = None
            if topics is not None:
                summary = reader.get_summary()
                if summary is not None:
                    wanted = [c.topic for c in summary.channels.values() if topics(c.topic)]
            for _, channel, message in reader.iter_messages(topics=wanted,
                                                            log_time_order=log_time_order):
                if topics is not None and not topics(channel.topic):
                    continue
                yield LoggedMessage(channel.topic, message.log_time, message.publish_time,
                                    message.data)
        except LogError:
            raise
        except Exception as exc:
            raise LogError(f"{path}: damaged log ({type(exc).__name__}: {exc}); try "
                           f"`fleet log recover {path} --out FIXED.mcap`") from None


def read_metadata(path: str | Path) -> dict[str, dict[str, str]]:
    """The metadata records of a log.

    Parameters
    ----------
    path : str or Path
        The log file.

    Returns
    -------
    dict
        Each record's entries by record name.
    """
    with open(path, "rb") as f:
        reader = make_reader(f)
        return {m.name: dict(m.metadata) for m in reader.iter_metadata()}


@dataclass(frozen=True)
class Recovery:
    """What :func:`recover` salvaged: messages, channels, metadata records, and where and why
    the input stopped being readable (None when it was whole)."""

    messages: int
    channels: int
    metadata: int
    damage: str | None


def recover(source: str | Path, target: str | Path) -> Recovery:
    """Copy every readable record of a damaged log into a valid, indexed one.

    ``source`` is stream-read in file order; reading stops at the first damaged record (a file
    cut short by a crash ends in a partial chunk).

    Parameters
    ----------
    source : str or Path
        The damaged log.
    target : str or Path
        The log to write.

    Returns
    -------
    Recovery
        What was salvaged, and where the source stopped being readable.

    Raises
    ------
    LogError
        When ``source`` cannot be opened.
    """
    with _open(source) as f, open(target, "wb") as out:
        writer = Writer(out, chunk_size=1024 * 1024, compression=CompressionType.ZSTD)
        writer.start(PROFILE, "fleet-rendezvous (recovered)")
        schemas: dict[int, int] = {}
        channels: dict[int, int] = {}
        counts = {"messages": 0, "metadata": 0}
        damage = None
        try:
            for record in StreamReader(f, validate_crcs=True).records:
                if isinstance(record, Schema) and record.id not in schemas:
                    schemas[record.id] = writer.register_schema(record.name, record.encoding,
                                                                record.data)
                elif isinstance(record, Channel) and record.id not in channels:
                    channels[record.id] = writer.register_channel(
                        record.topic, record.message_encoding, schemas.get(record.schema_id, 0),
                        dict(record.metadata))
                elif isinstance(record, Message) and record.channel_id in channels:
                    writer.add_message(channels[record.channel_id], record.log_time, record.data,
                                       record.publish_time, record.sequence)
                    counts["messages"] += 1
                elif isinstance(record, Metadata):
                    writer.add_metadata(record.name, dict(record.metadata))
                    counts["metadata"] += 1
        except Exception as exc:  # the damaged tail: a truncated or corrupt record
            damage = f"unreadable after byte {f.tell()}: {type(exc).__name__}: {exc}"[:300]
        writer.finish()
    return Recovery(counts["messages"], len(channels), counts["metadata"], damage)


def check_log(path: str | Path) -> str | None:
    """Why a file is not a complete, indexed log.

    Parameters
    ----------
    path : str or Path
        The log file.

    Returns
    -------
    str or None
        The reason, or None when the log is whole.
    """
    try:
        with open(path, "rb") as f:
            reader = make_reader(f)
            summary = reader.get_summary()
            if summary is None:
                return "it has no summary or index (the writer did not finish: a crash?)"
    except OSError as exc:
        return f"cannot open ({exc.strerror})"
    except Exception as exc:
        return f"{type(exc).__name__}: {exc}"
    return None
