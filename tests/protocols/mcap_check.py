"""An MCAP file checked with the ``mcap`` library's readers and the spec, record by record."""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import zstandard
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader

CHUNK, MESSAGE_INDEX, MESSAGE, FOOTER = 0x06, 0x07, 0x05, 0x02


def check_mcap(path: Path) -> dict:
    """Raise AssertionError unless ``path`` is a complete, indexed MCAP file.

    Checked: every record reads with CRCs validated (chunks, data section); the summary's CRC;
    statistics against the messages the reader yields (file order and log-time order); each
    chunk index points at its chunk, each message index entry at a message record of its
    channel and log time inside the decompressed chunk.

    Returns
    -------
    dict
        ``messages``, ``chunks``, ``topics`` (messages per topic), ``metadata`` (records by
        name), ``schemas`` (names).
    """
    with open(path, "rb") as f:
        for _ in StreamReader(f, validate_crcs=True).records:
            pass
    data = path.read_bytes()
    assert data[:8] == b"\x89MCAP0\r\n" and data[-8:] == b"\x89MCAP0\r\n"
    footer = len(data) - 8 - 29
    opcode, length, summary_start, _, crc = struct.unpack_from("<BQQQI", data, footer)
    assert opcode == FOOTER and length == 20 and summary_start > 0
    assert zlib.crc32(data[summary_start:footer + 25]) == crc, "summary CRC"
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        stats = summary.statistics
        got = [(c.topic, m.log_time) for _, c, m in reader.iter_messages(log_time_order=False)]
        ordered = [m.log_time for _, _, m in reader.iter_messages(log_time_order=True)]
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    assert len(got) == stats.message_count == len(ordered)
    assert ordered == sorted(ordered)
    assert len(summary.chunk_indexes) == stats.chunk_count
    assert sum(stats.channel_message_counts.values()) == stats.message_count
    assert len(metadata) <= stats.metadata_count
    indexed = 0
    for ci in summary.chunk_indexes:
        assert data[ci.chunk_start_offset] == CHUNK
        body = ci.chunk_start_offset + 9
        start, end, usize, ucrc, clen = struct.unpack_from("<QQQII", data, body)
        assert (start, end, usize) == (ci.message_start_time, ci.message_end_time,
                                       ci.uncompressed_size)
        comp = data[body + 32:body + 32 + clen].decode()
        (size,) = struct.unpack_from("<Q", data, body + 32 + clen)
        assert comp == ci.compression == "zstd" and size == ci.compressed_size
        raw = zstandard.ZstdDecompressor().decompress(
            data[body + 40 + clen:body + 40 + clen + size], max_output_size=usize)
        assert len(raw) == usize and zlib.crc32(raw) == ucrc
        assert ci.chunk_start_offset + ci.chunk_length == min(ci.message_index_offsets.values())
        for cid, at in ci.message_index_offsets.items():
            op, _, channel, nbytes = struct.unpack_from("<BQHI", data, at)
            assert op == MESSAGE_INDEX and channel == cid
            entries = struct.unpack_from(f"<{nbytes // 8}Q", data, at + 15)
            for log_time, offset in zip(entries[::2], entries[1::2], strict=True):
                op, _, mc, _, mt = struct.unpack_from("<BQHIQ", raw, offset)
                assert op == MESSAGE and mc == cid and mt == log_time
                assert start <= log_time <= end
                indexed += 1
    assert indexed == stats.message_count, "every message indexed once"
    topics: dict[str, int] = {}
    for topic, _ in got:
        topics[topic] = topics.get(topic, 0) + 1
    return {"messages": len(got), "chunks": stats.chunk_count, "topics": topics,
            "metadata": metadata, "schemas": sorted(s.name for s in summary.schemas.values())}
