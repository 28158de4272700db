"""Run logs in MCAP: everything that crossed the bus, one channel per key expression.

Channels carry the bus payloads unchanged (message encoding ``msgpack``, see
:mod:`protocols.messages`); each message kind has a schema record (encoding
``fleet-msgpack/v1``, its data the JSON list of the kind's body fields and their types).
``log_time`` is the wall-clock receive time (ns since the epoch), ``publish_time`` the message's
sim-time stamp (ns), ``sequence`` the low 32 bits of the sender's sequence number. Chunks are
zstd-compressed and small, and the file is flushed often, so a crash loses little.

The writer's memory does not grow with the file: each closed chunk's index record goes to an
unnamed scratch file beside the log (freed by the OS even after a SIGKILL) and is copied into
the summary at the end, so a recorder that closes a chunk every 0.25 s for days holds only the
open chunk, its schemas and channels and per-channel counts.

A log may be split, as rosbag2 splits a bag at a maximum file size and duration: ``run.mcap``,
then ``run-0001.mcap``, ``run-0002.mcap``, ... beside it (:func:`log_files`), each a complete,
indexed MCAP file with its own schema and channel records and every metadata record of the run.
The first file names the set.
"""

from __future__ import annotations

import heapq
import json
import re
import struct
import tempfile
import zlib
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import (
    Channel,
    DataEnd,
    Footer,
    Header,
    Message,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from mcap.stream_reader import StreamReader

from protocols.errors import LogError
from protocols.messages import MESSAGE_TYPES, SCHEMA_VERSION, Envelope, MessageRejected, decode

MESSAGE_ENCODING = "msgpack"
MAVLINK_ENCODING = "mavlink"
SCHEMA_ENCODING = "fleet-msgpack/v1"
PROFILE = "fleet-rendezvous"
MAGIC = b"\x89MCAP0\r\n"
MIN_SPLIT_BYTES = 64 * 1024      # one chunk
MIN_SPLIT_SECONDS = 1.0

# The records written per message and per chunk, packed here (the spec's layouts; the library's
# record classes are used for the rest): a message (opcode, record length, channel id,
# sequence, log time, publish time), a chunk's head (message start and end times, uncompressed
# size and CRC, compression "zstd", compressed length), a message index's head (channel id,
# bytes of its (log time, offset) pairs), a chunk index (times, the chunk's offset and length,
# then the bytes of its (channel id, message index offset) pairs; the tail: message index
# length, compression, compressed and uncompressed sizes).
_MESSAGE_HEAD = struct.Struct("<BQHIQQ")
_MESSAGE_FIELDS = _MESSAGE_HEAD.size - 9
_CHUNK_HEAD = struct.Struct("<BQQQQII4sQ")
_INDEX_HEAD = struct.Struct("<BQHI")
_CHUNK_INDEX_HEAD = struct.Struct("<BQQQQQI")
_CHUNK_INDEX_TAIL = struct.Struct("<QI4sQQ")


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


def _record(record) -> bytes:
    """A record's bytes."""
    builder = RecordBuilder()
    record.write(builder)
    return builder.end()


class McapFile:
    """One chunked, indexed MCAP file, written with memory that does not grow with it.

    The ``mcap`` library's writer keeps a chunk index object per chunk until ``finish()``
    (about 1.5 KB a chunk with the fleet's channels: 0.5 GB a day at four chunks a second).
    Here each chunk index record is written, as bytes, to an unnamed scratch file in
    ``scratch_dir`` when its chunk closes and copied into the summary at the end; what stays
    in memory is the open chunk, the schema and channel records, the metadata index (a record
    per metadata record) and a message count per channel. The file is what the library writes:
    header, chunks each followed by its message indexes, metadata records, data end (with the
    data section's CRC), summary (schemas, channels, statistics, chunk indexes, metadata
    indexes, summary offsets) and footer (with the summary's CRC).

    Parameters
    ----------
    out : binary file
        Where to write (left open by :meth:`finish`).
    chunk_size : int
        A chunk closes once its uncompressed records pass this many bytes.
    library : str
        The header's library field.
    scratch_dir : str, optional
        Where the scratch file lives (the system's temporary directory when None).
    """

    def __init__(self, out: IO[bytes], chunk_size: int = 64 * 1024, library: str = PROFILE,
                 scratch_dir: str | None = None) -> None:
        self._out = out
        self._chunk_size = chunk_size
        self._offset = 0
        self._crc = 0
        self._chunk = bytearray()
        self._chunk_messages: dict[int, list[int]] = {}    # log time, offset, ...
        self._chunk_start = self._chunk_end = 0
        self._zstd = zstandard.ZstdCompressor()
        # Unnamed (O_TMPFILE, or unlinked at once): nothing is left behind by a crash.
        self._scratch = tempfile.TemporaryFile(dir=scratch_dir)  # noqa: SIM115
        self._schemas: list[Schema] = []
        self._channels: list[Channel] = []
        self._metadata_index: list[MetadataIndex] = []
        self._counts: dict[int, int] = {}
        self.messages = 0
        self.chunks = 0
        self.first_log_time = self.last_log_time = 0
        self._emit(MAGIC + _record(Header(PROFILE, library)))

    @property
    def size(self) -> int:
        """Bytes written to the file so far (the open chunk not included)."""
        return self._offset

    def _emit(self, data: bytes | bytearray) -> None:
        self._out.write(data)
        self._offset += len(data)
        self._crc = zlib.crc32(data, self._crc)

    def _grow_chunk(self) -> None:
        if len(self._chunk) > self._chunk_size:
            self._close_chunk()

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        """A schema record; returns its id (from 1)."""
        schema = Schema(id=len(self._schemas) + 1, name=name, encoding=encoding, data=data)
        self._schemas.append(schema)
        self._chunk += _record(schema)
        self._grow_chunk()
        return schema.id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int,
                         metadata: dict[str, str] | None = None) -> int:
        """A channel record; returns its id (from 1)."""
        channel = Channel(id=len(self._channels) + 1, topic=topic,
                          message_encoding=message_encoding, schema_id=schema_id,
                          metadata=dict(metadata or {}))
        self._channels.append(channel)
        self._chunk += _record(channel)
        self._grow_chunk()
        return channel.id

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int,
                    sequence: int = 0) -> None:
        """A message record in the open chunk (closed once it passes ``chunk_size``)."""
        if not self._chunk_messages:
            self._chunk_start = self._chunk_end = log_time
        else:
            self._chunk_start = min(self._chunk_start, log_time)
            self._chunk_end = max(self._chunk_end, log_time)
        if not self.messages:
            self.first_log_time = self.last_log_time = log_time
        else:
            self.first_log_time = min(self.first_log_time, log_time)
            self.last_log_time = max(self.last_log_time, log_time)
        index = self._chunk_messages.get(channel_id)
        if index is None:
            index = self._chunk_messages[channel_id] = []
        index += (log_time, len(self._chunk))
        self._chunk += _MESSAGE_HEAD.pack(Opcode.MESSAGE, _MESSAGE_FIELDS + len(data), channel_id,
                                          sequence, log_time, publish_time)
        self._chunk += data
        self._counts[channel_id] = self._counts.get(channel_id, 0) + 1
        self.messages += 1
        self._grow_chunk()

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """A metadata record, between chunks (the open chunk stays open)."""
        record = _record(Metadata(name=name, metadata=dict(data)))
        self._metadata_index.append(MetadataIndex(offset=self._offset, length=len(record),
                                                  name=name))
        self._emit(record)

    def _close_chunk(self) -> None:
        if not self._chunk_messages:      # schema and channel records wait for a message
            return
        raw = bytes(self._chunk)
        compressed = self._zstd.compress(raw)
        chunk_start = self._offset
        # The chunk, then its message indexes, then (to the scratch file) its chunk index.
        parts = [_CHUNK_HEAD.pack(Opcode.CHUNK, 44 + len(compressed), self._chunk_start,
                                  self._chunk_end, len(raw), zlib.crc32(raw), 4, b"zstd",
                                  len(compressed)), compressed]
        chunk_length = _CHUNK_HEAD.size + len(compressed)
        at = chunk_start + chunk_length
        offsets: list[int] = []
        for cid, entries in self._chunk_messages.items():
            offsets += (cid, at)
            parts.append(_INDEX_HEAD.pack(Opcode.MESSAGE_INDEX, 6 + 8 * len(entries), cid,
                                          8 * len(entries)))
            parts.append(struct.pack(f"<{len(entries)}Q", *entries))
            at += _INDEX_HEAD.size + 8 * len(entries)
        self._emit(b"".join(parts))
        k = len(offsets) // 2
        record = b"".join((
            _CHUNK_INDEX_HEAD.pack(Opcode.CHUNK_INDEX, 68 + 10 * k, self._chunk_start,
                                   self._chunk_end, chunk_start, chunk_length, 10 * k),
            struct.pack("<" + "HQ" * k, *offsets),
            _CHUNK_INDEX_TAIL.pack(at - chunk_start - chunk_length, 4, b"zstd", len(compressed),
                                   len(raw))))
        self._scratch.write(record)
        self.chunks += 1
        self._chunk.clear()
        self._chunk_messages = {}

    def flush(self) -> None:
        """Close the open chunk (if it holds a message) and push everything to the OS."""
        self._close_chunk()
        self._out.flush()

    def finish(self) -> None:
        """Close the open chunk; write the data end, the summary and the footer."""
        self._close_chunk()
        self._emit(_record(DataEnd(self._crc)))
        summary_start = self._offset
        summary_crc = 0
        groups: list[SummaryOffset] = []

        def put(data: bytes) -> None:
            nonlocal summary_crc
            summary_crc = zlib.crc32(data, summary_crc)
            self._emit(data)

        def group(opcode: int, records: Iterable[bytes]) -> None:
            start = self._offset
            for data in records:
                put(data)
            if self._offset > start:
                groups.append(SummaryOffset(group_opcode=opcode, group_start=start,
                                            group_length=self._offset - start))

        stats = Statistics(message_count=self.messages, schema_count=len(self._schemas),
                           channel_count=len(self._channels), attachment_count=0,
                           metadata_count=len(self._metadata_index), chunk_count=self.chunks,
                           message_start_time=self.first_log_time,
                           message_end_time=self.last_log_time,
                           channel_message_counts=dict(self._counts))
        group(Opcode.SCHEMA, (_record(s) for s in self._schemas))
        group(Opcode.CHANNEL, (_record(c) for c in self._channels))
        group(Opcode.STATISTICS, [_record(stats)])
        group(Opcode.CHUNK_INDEX, self._scratch_blocks())
        group(Opcode.METADATA_INDEX, (_record(m) for m in self._metadata_index))
        offsets_start = self._offset
        for g in groups:
            put(_record(g))
        summary_crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start,
                                             offsets_start), summary_crc)
        self._emit(_record(Footer(summary_start=summary_start, summary_offset_start=offsets_start,
                                  summary_crc=summary_crc)) + MAGIC)
        self._out.flush()
        self._scratch.close()

    def _scratch_blocks(self) -> Iterator[bytes]:
        self._scratch.seek(0)
        while block := self._scratch.read(1 << 20):
            yield block


def companion(first: Path, part: int) -> Path:
    """The ``part``-th file (from 1) of the split set that ``first`` names:
    ``run.mcap`` -> ``run-0001.mcap``.

    Parameters
    ----------
    first : Path
        The set's first file.
    part : int
        Which later file.

    Returns
    -------
    Path
        Its path, beside ``first``.
    """
    return first.with_name(f"{first.stem}-{part:04d}{first.suffix}")


def _companions(first: Path) -> dict[int, Path]:
    pattern = re.compile(re.escape(first.stem) + r"-(\d{4,})" + re.escape(first.suffix) + "$")
    try:
        names = [p for p in first.parent.iterdir() if p.is_file()]
    except OSError:
        return {}
    return {int(m.group(1)): p for p in names if (m := pattern.match(p.name))}


def log_files(path: str | Path) -> list[Path]:
    """The files of the log that ``path`` names, in order: ``path`` and the later files of
    its split set beside it (``run-0001.mcap``, ...; none when it was not split).

    A later file given alone (``run-0003.mcap``) is a log of its own: only it.

    Parameters
    ----------
    path : str or Path
        A log file, the first of its set.

    Returns
    -------
    list of Path
        The set's files.

    Raises
    ------
    LogError
        When ``path`` is not a file or a file is missing from the middle of the set.
    """
    first = Path(path)
    if not first.is_file():
        raise LogError(f"{first}: no such log file")
    parts = _companions(first)
    if parts and sorted(parts) != list(range(1, len(parts) + 1)):
        missing = min(set(range(1, max(parts) + 1)) - set(parts))
        raise LogError(f"{first}: {companion(first, missing).name} is missing from its split set "
                       f"({len(parts) + 1} of {max(parts) + 1} files)")
    return [first] + [parts[k] for k in sorted(parts)]


def _remove_companions(first: Path) -> None:
    """Remove the later files of an earlier set at ``first``, which is about to be replaced."""
    for p in _companions(first).values():
        p.unlink()


class LogWriter:
    """Append bus messages to an MCAP log; ``finish()`` writes the index and summary.

    With ``split_bytes`` or ``split_seconds`` the log is a split set: once the current file
    has reached ``split_bytes`` bytes (checked at each message; a file may pass it by the one
    chunk it had open) or a message arrives ``split_seconds`` or more of log time after the
    file's first, the file is finished (complete and indexed) and the next one,
    :func:`companion`, begins with every metadata record written so far; its schemas and
    channels are registered again as they are used. Opening a log replaces an earlier set of
    the same name: its later files are removed.

    Parameters
    ----------
    output : str, Path or binary file
        The log file (opened, and closed by :meth:`finish`) or an open file (not split).
    chunk_size : int
        Bytes per compressed chunk.
    split_bytes : int, optional
        Start a new file past this size (None or 0: never).
    split_seconds : float, optional
        Start a new file after this much log time (None or 0: never).
    before_split : callable, optional
        Called just before a file is finished to start the next one (to add a metadata
        record that every later file should carry, say).
    """

    def __init__(self, output: str | Path | IO[bytes], chunk_size: int = 64 * 1024,
                 split_bytes: int | None = None, split_seconds: float | None = None,
                 before_split: Callable[[], None] | None = None) -> None:
        if split_bytes is not None and split_bytes < 0:
            raise ValueError(f"split_bytes must be >= 0, got {split_bytes}")
        if split_seconds is not None and split_seconds < 0:
            raise ValueError(f"split_seconds must be >= 0, got {split_seconds}")
        self.split_bytes = split_bytes or 0
        self.split_ns = int((split_seconds or 0) * 1e9)
        self.path: Path | None = None
        if isinstance(output, (str, Path)):
            self.path = Path(output)
            _remove_companions(self.path)
        elif self.split_bytes or self.split_ns:
            raise ValueError("a log written to an open file cannot be split")
        self.paths: list[Path] = []
        self.chunk_size = chunk_size
        self.before_split = before_split
        self._metadata: dict[str, dict[str, str]] = {}
        self.messages = 0
        self.undecodable = 0    # payloads kept raw on a schema-less channel
        self.finished = False
        self._open(output)

    def _open(self, output: str | Path | IO[bytes]) -> None:
        # The writer owns the file it opens until finish() (or the next split) closes it.
        if isinstance(output, (str, Path)):
            self.paths.append(Path(output))
            self._file: IO[bytes] = open(output, "wb")  # noqa: SIM115
            scratch = str(Path(output).parent)
        else:
            self._file, scratch = output, None
        self._mcap = McapFile(self._file, self.chunk_size, "fleet-rendezvous", scratch)
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        for name, data in self._metadata.items():
            self._mcap.add_metadata(name, data)

    @property
    def files(self) -> int:
        """How many files the log has so far."""
        return max(1, len(self.paths))

    def _split_due(self, log_time_ns: int) -> bool:
        m = self._mcap
        if not m.messages:
            return False
        return bool((self.split_ns and log_time_ns - m.first_log_time >= self.split_ns)
                    or (self.split_bytes and m.size >= self.split_bytes))

    def _split(self) -> None:
        if self.before_split is not None:
            self.before_split()
        self._mcap.finish()
        self._file.close()
        assert self.path is not None
        self._open(companion(self.path, len(self.paths)))

    def _add(self, cid_of: Callable[[], int], log_time_ns: int, payload: bytes,
             publish_time_ns: int, sequence: int = 0) -> None:
        if self._split_due(log_time_ns):
            self._split()
        self._mcap.add_message(cid_of(), log_time_ns, payload, publish_time_ns, sequence)
        self.messages += 1

    def _schema(self, kind: str | None) -> int:
        if kind is None:
            return 0
        sid = self._schemas.get(kind)
        if sid is None:
            sid = self._schemas[kind] = self._mcap.register_schema(
                f"fleet.{kind}", SCHEMA_ENCODING, schema_text(kind))
        return sid

    def _channel(self, key: str, kind: str | None, encoding: str) -> int:
        cid = self._channels.get(key)
        if cid is None:
            cid = self._channels[key] = self._mcap.register_channel(
                key, encoding, self._schema(kind), {"key_expr": key})
        return cid

    def write(self, key: str, payload: bytes, log_time_ns: int) -> Envelope | None:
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

        Returns
        -------
        Envelope or None
            The payload decoded (to name its channel's schema), so that a caller need not
            decode it again; None for a MAVLink frame or an undecodable payload.
        """
        if key.endswith("/mavlink"):
            self.write_raw(key, MAVLINK_ENCODING, payload, log_time_ns, log_time_ns)
            return None
        env: Envelope | None
        try:
            env = decode(payload)
            kind, stamp, seq = env.message.KIND, env.stamp_ns, env.seq
        except MessageRejected:
            env, kind, stamp, seq = None, None, 0, 0
            self.undecodable += 1
        self._add(lambda: self._channel(key, kind, MESSAGE_ENCODING), log_time_ns, payload,
                  stamp, seq & 0xFFFFFFFF)
        return env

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
        self._add(lambda: self._channel(topic, None, encoding), log_time_ns, payload,
                  publish_time_ns)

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
            The JSON Schema (registered once per name and file).
        data : bytes
            The message as JSON.
        log_time_ns, publish_time_ns : int
            Receive and publish times, ns.
        """
        def channel() -> int:
            cid = self._channels.get(topic)
            if cid is None:
                sid = self._schemas.get(schema_name)
                if sid is None:
                    sid = self._schemas[schema_name] = self._mcap.register_schema(
                        schema_name, "jsonschema", schema)
                cid = self._channels[topic] = self._mcap.register_channel(topic, "json", sid, {})
            return cid
        self._add(channel, log_time_ns, data, publish_time_ns)

    def metadata(self, name: str, data: dict[str, str]) -> None:
        """A metadata record, in this file and in every later file of a split set (the last
        record of each name).

        Parameters
        ----------
        name : str
            The record's name, e.g. ``run``.
        data : dict
            Its entries, values written as text.
        """
        record = {k: str(v) for k, v in data.items()}
        self._metadata[name] = record
        self._mcap.add_metadata(name, record)

    def flush(self) -> None:
        """Close the chunk in progress and push it to the OS: a crash after this loses
        nothing written so far (the file then lacks its summary; see :func:`recover`)."""
        self._mcap.flush()

    def finish(self) -> None:
        """Write the summary and index and close the file (once; later calls do nothing)."""
        if not self.finished:
            self.finished = True
            self._mcap.finish()
            self._file.close()


def _damaged(path: str | Path, why: Exception | str) -> LogError:
    """The error for a log that cannot be read whole (an exception met reading it, or the
    reason), with the hint to recover it."""
    if isinstance(why, Exception):
        why = f"damaged log ({type(why).__name__}: {why})"
    return LogError(f"{path}: {why}; try `fleet log recover {path} --out FIXED.mcap`")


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
            raise _damaged(path, exc) from None


def read_log_set(paths: Sequence[str | Path], topics: Callable[[str], bool] | None = None
                 ) -> Iterator[LoggedMessage]:
    """The messages of several log files merged in log-time order (each file read in file
    order, which is the recorder's receive order); a split set's files follow one another.

    Parameters
    ----------
    paths : sequence of str or Path
        The files (a split set: :func:`log_files`).
    topics : callable, optional
        ``topics(topic)`` is True for the channels wanted (all when None).

    Yields
    ------
    LoggedMessage
        Each message; at equal log times, the earlier file's first.

    Raises
    ------
    LogError
        When a file cannot be opened or is damaged.
    """
    if len(paths) == 1:
        yield from read_log(paths[0], topics)
        return
    yield from heapq.merge(*(read_log(p, topics) for p in paths),
                           key=lambda m: m.log_time_ns)


@dataclass(frozen=True)
class LogSummary:
    """What a log file's summary says: messages per channel topic and the log-time span (ns)."""

    counts: dict[str, int]
    start_ns: int
    end_ns: int


def read_summary(path: str | Path) -> LogSummary:
    """Messages per topic and the log-time span of a log file, from its summary alone.

    Parameters
    ----------
    path : str or Path
        The log file.

    Returns
    -------
    LogSummary
        The counts (channels without messages left out) and span.

    Raises
    ------
    LogError
        When the file cannot be opened, is damaged or has no summary.
    """
    with _open(path) as f:
        try:
            summary = make_reader(f).get_summary() if _ends_in_magic(f) else None
        except Exception as exc:
            raise _damaged(path, exc) from None
    if summary is None or summary.statistics is None:
        raise _damaged(path, UNFINISHED)
    per = summary.statistics.channel_message_counts
    counts: dict[str, int] = {}
    for i, c in summary.channels.items():
        if per.get(i, 0):
            counts[c.topic] = counts.get(c.topic, 0) + per[i]
    return LogSummary(counts, summary.statistics.message_start_time,
                      summary.statistics.message_end_time)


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
    """What :func:`recover` salvaged: messages, channels (distinct topics), metadata records,
    where and why the input stopped being readable (None when it was whole; for a set, each
    damaged file's reason after its name), the files written and, per source file, why it
    stopped being readable (None: whole)."""

    messages: int
    channels: int
    metadata: int
    damage: str | None
    files: tuple[str, ...] = field(default=())
    damaged: tuple[str | None, ...] = field(default=())


def _recover_file(source: Path, target: Path) -> tuple[int, set[str], int, str | None]:
    """One file's readable records into ``target``: messages, topics, metadata, damage."""
    with _open(source) as f, open(target, "wb") as out:
        writer = McapFile(out, 1024 * 1024, "fleet-rendezvous (recovered)", str(target.parent))
        schemas: dict[int, int] = {}
        channels: dict[int, int] = {}
        topics: set[str] = set()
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
                    topics.add(record.topic)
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
    return counts["messages"], topics, counts["metadata"], damage


def recover(source: str | Path | Sequence[str | Path], target: str | Path) -> Recovery:
    """Copy every readable record of a damaged log into a valid, indexed one.

    Each source file is stream-read in file order; reading stops at its first damaged record
    (a file cut short by a crash ends in a partial chunk). A split set (``source`` its first
    file, or a list of files) is recovered file by file into a set named by ``target``:
    ``target``, then ``target-0001.mcap``, ... (:func:`companion`), in the same order.

    Parameters
    ----------
    source : str, Path or sequence of them
        The damaged log: a file (with the rest of its set beside it, :func:`log_files`) or the
        files.
    target : str or Path
        The (first) log file to write; an earlier set there is replaced.

    Returns
    -------
    Recovery
        What was salvaged, and where the sources stopped being readable.

    Raises
    ------
    LogError
        When a source cannot be opened, or a target is also a source.
    """
    sources = log_files(source) if isinstance(source, (str, Path)) else [Path(p) for p in source]
    if not sources:
        raise LogError("no log files to recover")
    first = Path(target)
    targets = [first] + [companion(first, k) for k in range(1, len(sources))]
    # Every target, and every later file of an earlier set at the target (removed below).
    replaced = targets + list(_companions(first).values())
    clash = {p.resolve() for p in sources} & {t.resolve() for t in replaced}
    if clash:
        raise LogError(f"{sorted(clash)[0]}: would be overwritten by the recovered log; "
                       "write it elsewhere")
    for p in sources:
        _open(p).close()
    first.parent.mkdir(parents=True, exist_ok=True)
    _remove_companions(first)
    messages, metadata, topics, damaged = 0, 0, set(), []
    for src, dst in zip(sources, targets, strict=True):
        n, t, m, why = _recover_file(src, dst)
        messages, metadata = messages + n, metadata + m
        topics |= t
        damaged.append(why)
    damage = [why if len(sources) == 1 else f"{src.name}: {why}"
              for src, why in zip(sources, damaged, strict=True) if why is not None]
    return Recovery(messages, len(topics), metadata, "; ".join(damage) or None,
                    tuple(str(t) for t in targets), tuple(damaged))


UNFINISHED = "it has no summary or index (the writer did not finish: a crash?)"


def _ends_in_magic(f: IO[bytes]) -> bool:
    """Whether an open log ends as a finished one does, in the footer's magic (rewound)."""
    size = f.seek(0, 2)
    f.seek(max(0, size - len(MAGIC)))
    tail = f.read(len(MAGIC))
    f.seek(0)
    return size >= 2 * len(MAGIC) and tail == MAGIC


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
            if not _ends_in_magic(f):
                return UNFINISHED
            reader = make_reader(f)
            summary = reader.get_summary()
            if summary is None:
                return UNFINISHED
    except OSError as exc:
        return f"cannot open ({exc.strerror})"
    except Exception as exc:
        return f"{type(exc).__name__}: {exc}"
    return None
