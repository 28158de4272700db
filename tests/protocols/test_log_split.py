"""Split logs (issue 13, item 5): by size and by duration, each file a complete, indexed MCAP file
with its own schemas, channels and the run's metadata; nothing lost or duplicated across the set."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ground.recorder import Recorder
from mcap_check import check_mcap
from protocols.mcap_log import (LogError, LogWriter, companion, log_files, read_log_set,
                                read_metadata, recover)
from protocols.messages import VehicleState, decode, encode

MS = 10**6
T0 = 1_800_000_000 * 10**9


def _state(k: int) -> bytes:
    p = np.array([float(k), 2.0, -3.0])
    return encode(VehicleState("auv1", "auv", p, p * 0, 0.1, 1.5, float(k), "following", 1, k),
                  "auv1", k + 1, k * 10**9)


def _write(path, n: int, every_ms: int = 10, **split) -> LogWriter:
    """``n`` states (plan_seq = k) and as many MAVLink frames, a chunk flushed every 0.25 s."""
    w = LogWriter(path, **split)
    w.metadata("run", {"scenario": "split", "seed": 7})
    for k in range(n):
        t = T0 + k * every_ms * MS
        w.write("fleet/auv1/state", _state(k), t)
        w.write("fleet/auv1/mavlink", b"\xfd\x09" + k.to_bytes(4, "little") + bytes(30), t + 1)
        if (k + 1) % (250 // every_ms) == 0:
            w.flush()
    w.finish()
    return w


def _seqs(files) -> list[int]:
    return [decode(m.payload).message.plan_seq
            for m in read_log_set(files, lambda topic: topic.endswith("/state"))]


def test_a_log_split_by_duration_is_a_set_of_whole_files_holding_every_message_once(tmp_path):
    first = tmp_path / "run.mcap"
    w = _write(first, 1000, split_seconds=2.0)         # 10 s of log time at 100 Hz
    files = log_files(first)
    assert files == w.paths == [first] + [tmp_path / f"run-000{k}.mcap" for k in range(1, 5)]
    for k, f in enumerate(files):
        c = check_mcap(f)                              # valid with the mcap reader alone
        assert c["topics"] == {"fleet/auv1/state": 200, "fleet/auv1/mavlink": 200}, f
        assert c["schemas"] == ["fleet.state"]
        assert c["metadata"]["run"] == {"scenario": "split", "seed": "7"}
        seqs = _seqs([f])
        assert seqs == list(range(200 * k, 200 * (k + 1)))   # 2 s each, from 2k s on
    assert _seqs(files) == list(range(1000))            # none lost, none twice
    assert sum(len(list(read_log_set([f]))) for f in files) == 2000 == w.messages


def test_a_log_split_by_size_keeps_each_file_within_a_chunk_of_the_limit(tmp_path):
    first = tmp_path / "run.mcap"
    limit = 256 * 1024
    w = _write(first, 20_000, every_ms=1, split_bytes=limit, chunk_size=16 * 1024)
    files = log_files(first)
    sizes = [f.stat().st_size for f in files]
    assert len(files) == w.files >= 4, sizes
    for f, size in zip(files[:-1], sizes[:-1], strict=True):
        assert limit <= size <= limit + 16 * 1024 + 4096, (f, size)  # + one chunk + summary
        check_mcap(f)
    assert sizes[-1] <= limit + 16 * 1024 + 4096
    check_mcap(files[-1])
    assert _seqs(files) == list(range(20_000))
    assert all(read_metadata(f)["run"]["seed"] == "7" for f in files)


def test_a_set_is_found_from_its_first_file_and_a_gap_in_it_is_named(tmp_path):
    first = tmp_path / "run.mcap"
    _write(first, 600, split_seconds=1.0)
    files = log_files(first)
    assert len(files) == 6
    assert log_files(files[3]) == [files[3]]           # a later file alone is a log of its own
    files[2].unlink()
    with pytest.raises(LogError, match=r"run-0002\.mcap is missing from its split set"):
        log_files(first)
    with pytest.raises(LogError, match="no such log file"):
        log_files(tmp_path / "nothing.mcap")


def test_writing_a_log_again_replaces_the_earlier_set(tmp_path):
    first = tmp_path / "run.mcap"
    _write(first, 600, split_seconds=1.0)
    assert len(log_files(first)) == 6
    _write(first, 300)                                  # not split this time
    assert log_files(first) == [first] and _seqs([first]) == list(range(300))


def test_a_split_set_cut_short_by_a_crash_is_recovered_file_by_file(tmp_path):
    first = tmp_path / "run.mcap"
    _write(first, 1000, split_seconds=2.0)
    last = companion(first, 4)
    last.write_bytes(last.read_bytes()[: last.stat().st_size // 2])   # the killed recorder's
    fixed = tmp_path / "fixed.mcap"
    result = recover(first, fixed)
    assert result.files == tuple(str(p) for p in [fixed] + [companion(fixed, k)
                                                            for k in range(1, 5)])
    assert result.damage is not None and result.damage.startswith("run-0004.mcap: unreadable")
    recovered = log_files(fixed)
    counts = [check_mcap(f)["messages"] for f in recovered]
    assert len(recovered) == 5 and counts[:4] == [400] * 4       # the whole files, whole
    seqs = _seqs(recovered)
    assert seqs == list(range(len(seqs))) and 800 < len(seqs) < 1000    # a prefix of the run
    assert result.messages == sum(counts)
    assert result.channels == 2
    assert all(read_metadata(f)["run"]["scenario"] == "split" for f in recovered)
    with pytest.raises(LogError, match="would be overwritten"):
        recover(first, companion(first, 2))


class _Bus:
    pass


def test_the_recorder_splits_and_every_file_carries_the_run_and_its_components(tmp_path):
    meta = tmp_path / "metadata.json"
    meta.write_text(json.dumps({"components_started": {"sim": {"pid": 11, "role": "sim"}}}))
    rec = Recorder(_Bus(), tmp_path / "run.mcap", {"scenario": "rec", "seed": "3"},
                   flush_period=0.0, metadata_file=meta, split_bytes=64 * 1024, split_seconds=0)
    rec.open()
    for k in range(3000):
        rec._last_flush = -1.0
        rec._on_sample("fleet/auv1/state", _state(k))     # and its Foxglove mirror
    rec.close()
    files = log_files(tmp_path / "run.mcap")
    assert len(files) == rec.writer.files >= 3
    for f in files:
        c = check_mcap(f)
        assert c["metadata"]["run"] == {"scenario": "rec", "seed": "3"}
        assert json.loads(c["metadata"]["components"]["sim"]) == {"pid": 11, "role": "sim"}
        assert set(c["topics"]) == {"fleet/auv1/state", "foxglove/auv1/location"}
        assert c["schemas"] == ["fleet.state", "foxglove.LocationFix"]
    assert _seqs(files) == list(range(3000))
    assert rec.mirrored == 3000


def test_split_settings_below_their_floor_are_refused_by_the_writer(tmp_path):
    with pytest.raises(ValueError, match="split_bytes"):
        LogWriter(tmp_path / "a.mcap", split_bytes=-1)
    import io
    with pytest.raises(ValueError, match="cannot be split"):
        LogWriter(io.BytesIO(), split_seconds=5.0)


def test_the_file_check_catches_a_wrong_summary_crc(tmp_path):
    path = tmp_path / "run.mcap"
    _write(path, 100)
    check_mcap(path)
    data = bytearray(path.read_bytes())
    data[-12] ^= 0xFF                                   # the footer's summary CRC
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    with pytest.raises(AssertionError, match="summary CRC"):
        check_mcap(bad)


@pytest.mark.parametrize(("given", "k"), [("3.0", 3.0), ("inf", 2.0), ("nan", 2.0), ("-1", 2.0),
                                          ("many", 2.0), (None, 2.0)])
def test_the_recorders_obstacle_mirror_takes_a_finite_positive_keep_out_factor(tmp_path, given,
                                                                                k):
    """The keep-out spheres of ``foxglove/obstacles`` are 2 k sigma wide, k from the run's
    metadata; what is not a finite positive number is the default (an infinite sphere would
    not even be JSON)."""
    from protocols.messages import ObstacleReport
    meta = {"scenario": "rec"} if given is None else {"scenario": "rec", "keep_out_sigmas": given}
    rec = Recorder(_Bus(), tmp_path / "run.mcap", meta, flush_period=0.0)
    rec.open()
    report = ObstacleReport(("o0",), np.array([[1e3, 2e3, 0.0]]), np.zeros((1, 3)),
                            np.array([100.0]), np.array([0.0]))
    rec._on_sample("ocean/obstacles", encode(report, "sim", 1, 0))
    rec._on_sample("fleet/auv1/obstacles", encode(report, "auv1", 1, 0))   # not mirrored
    rec.close()
    mirrors = [m for m in read_log_set([tmp_path / "run.mcap"]) if m.key.startswith("foxglove/")]
    assert [m.key for m in mirrors] == ["foxglove/obstacles"] and rec.mirrored == 1
    sphere = json.loads(mirrors[0].payload)["entities"][0]["spheres"][0]
    assert sphere["size"]["x"] == 2 * k * 100.0
