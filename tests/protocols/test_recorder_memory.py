"""The recorder runs for days: its memory does not grow with the flushes (issue 13, item 5)."""

from __future__ import annotations

import pytest
from mcap.reader import make_reader

from recorder_memory import drive_library, drive_recorder


@pytest.mark.slow
def test_a_recorder_flushing_100000_times_holds_its_memory(tmp_path):
    # Every sample closes a chunk and flushes: 100,000 flushes are 7 h of the live recorder's
    # 0.25 s policy. The mcap library's writer grew 7.5 blocks and ~530 B a flush here.
    r = drive_recorder(tmp_path, 100_000, (10_000, 100_000))
    assert r["chunks"] == 100_000                      # each flush closed a chunk
    early, late = r["memory"][10_000], r["memory"][100_000]
    assert late["blocks"] - early["blocks"] < 500      # one heap int per channel count, at most
    assert late["rss_bytes"] - early["rss_bytes"] < 2 * 2**20
    with open(tmp_path / "run.mcap", "rb") as f:
        summary = make_reader(f).get_summary()
    assert len(summary.chunk_indexes) == summary.statistics.chunk_count == 100_000
    assert summary.statistics.message_count == r["messages"] > 100_000   # with the mirrors


def test_the_same_drive_sees_the_mcap_librarys_writer_grow(tmp_path):
    # The control: the measure above catches the growth the recorder had before.
    r = drive_library(tmp_path, 20_000, (2_000, 20_000))
    grown = r["memory"][20_000]["blocks"] - r["memory"][2_000]["blocks"]
    assert grown > 5 * 18_000, grown
