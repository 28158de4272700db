"""Compact acoustic frames (protocols.comms_frames, docs/comms.md): the plan round trip and its
rebuild error bound, the status frame, and every kind's size against the frames per medium."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

from coordinator.planning.bspline import path_points, subdivision_matrix
from protocols.comms_frames import (ACOUSTIC_FRAMES, IRIDIUM_MESSAGE_BYTES, MESSAGE_KINDS,
                                    RESOLUTION_M, SMALLEST_MESSAGE_BYTES, STATUS_BYTES,
                                    decode_plan, decode_status, encode_plan, encode_status,
                                    main, plan_bytes, quantise_polygon, rebuild_error_bound,
                                    size_table)
from protocols.errors import MessageRejected
from sim_ocean.model.comms_channel import IRIDIUM_BYTES, ChannelParams

ROOT = Path(__file__).resolve().parents[2]


def _polygon(rng: np.random.Generator, m: int, dims: int, extent: float) -> np.ndarray:
    start = rng.uniform(0, extent, dims)
    goal = rng.uniform(0, extent, dims)
    inner = start + np.linspace(0, 1, m + 2)[1:-1, None] * (goal - start) + rng.normal(
        0, extent / 20, (m, dims))
    poly = np.vstack([start, inner, goal])
    if dims == 3:
        poly[:, 2] = -np.abs(poly[:, 2]) / 50      # depths of a few hundred metres
    return poly


@pytest.mark.parametrize(("dims", "m"), [(2, 6), (3, 6), (2, 10), (3, 15)])
def test_plan_round_trip_rebuilds_the_identical_path_within_the_bound(dims, m):
    rng = np.random.default_rng(dims * 100 + m)
    worst = 0.0
    for _ in range(50):
        poly = _polygon(rng, m, dims, 100_000.0)
        frame = encode_plan(poly, 4, epoch=3, sequence=41, valid_from_s=1234.567,
                            meeting_s=40_321.0, speed_mps=1.853)
        assert len(frame) == plan_bytes(m, dims)
        plan = decode_plan(frame)
        assert plan.order == 4 and (plan.epoch, plan.sequence) == (3, 41)
        assert plan.valid_from_s == pytest.approx(1234.567, abs=1e-9)
        assert plan.meeting_s == pytest.approx(40_321.0, abs=0.05 + 1e-9)
        assert plan.speed_mps == pytest.approx(1.853, abs=5e-4)
        sent = quantise_polygon(poly)
        assert np.array_equal(plan.polygon, sent)
        assert np.max(np.abs(plan.polygon - poly)) <= RESOLUTION_M / 2 + 1e-9
        rebuilt = path_points(plan.polygon, 4, 1152)
        assert np.array_equal(rebuilt, path_points(sent, 4, 1152))     # identical: 0 m
        err = np.linalg.norm(rebuilt - path_points(poly, 4, 1152), axis=1)
        assert err.max() <= rebuild_error_bound(dims) + 1e-9
        worst = max(worst, float(err.max()))
    assert worst > 0.1      # the quantisation is real, and the bound is not vacuous


def test_the_bound_rests_on_a_convex_subdivision_matrix():
    for n in (2, 8, 17):
        s = subdivision_matrix(n, 4, 1152)
        assert s.min() >= 0.0 and np.allclose(s.sum(axis=1), 1.0)
    assert rebuild_error_bound(2) == pytest.approx(0.25 * math.sqrt(2))


def test_plan_frame_refuses_what_it_cannot_hold():
    poly = np.array([[0.0, 0.0], [1000.0, 0.0], [2000.0, 0.0]])
    with pytest.raises(ValueError, match="16 bits"):
        encode_plan(poly, 4, 70_000, 0, 0.0, 10.0, 1.0)
    with pytest.raises(ValueError, match="beyond"):
        encode_plan(poly * 5000.0, 4, 0, 0, 0.0, 10.0, 1.0)
    with pytest.raises(ValueError, match="meeting"):
        encode_plan(poly, 4, 0, 0, 100.0, 10.0, 1.0)
    frame = encode_plan(poly, 4, 0, 0, 0.0, 10.0, 1.0)
    for broken in (frame[:-1], frame + b"\0", b"\x20" + frame[1:], b""):
        with pytest.raises(MessageRejected):
            decode_plan(broken)


def test_status_round_trip():
    frame = encode_status(stamp_s=3600.25, x=-12_345.3, y=67_890.8, depth=152.1,
                          heading=-math.pi / 4, speed_mps=1.97, epoch=2, sequence=9)
    assert len(frame) == STATUS_BYTES == 21
    s = decode_status(frame)
    assert s.stamp_s == pytest.approx(3600.25) and (s.epoch, s.sequence) == (2, 9)
    assert abs(s.x + 12_345.3) <= 0.25 and abs(s.y - 67_890.8) <= 0.25
    assert abs(s.depth - 152.1) <= 0.125 and s.speed_mps == pytest.approx(1.97)
    assert s.heading == pytest.approx(7 * math.pi / 4, abs=2 * math.pi / 65536)
    assert decode_status(encode_status(0.0, 0.0, 0.0, -0.3, 0.0, 0.0, 0, 0)).depth == 0.0
    with pytest.raises(MessageRejected):
        decode_status(frame[:-1])
    with pytest.raises(MessageRejected):
        decode_status(encode_plan(np.zeros((2, 2)), 4, 0, 0, 0.0, 0.0, 0.0)[:21])


def test_every_kind_fits_the_frames_of_each_medium():
    defaults = ChannelParams()
    assert IRIDIUM_MESSAGE_BYTES == IRIDIUM_BYTES == 340
    sizes = dict(MESSAGE_KINDS)
    assert SMALLEST_MESSAGE_BYTES == min(sizes.values()) == sizes["status"]
    # every kind fits one default acoustic frame and one Iridium message
    assert all(size <= defaults.acoustic_frame_bytes for size in sizes.values())
    assert all(size <= IRIDIUM_BYTES for size in sizes.values())
    # the status fits the smallest Micro-Modem frame (FH-FSK, 32 B); the default 2D plan a 64 B
    assert sizes["status"] <= ACOUSTIC_FRAMES[0]
    assert sizes["plan 2D, 6 control points (default)"] == 63 <= ACOUSTIC_FRAMES[1]
    rng = np.random.default_rng(0)
    for dims in (2, 3):
        for m in (1, 6, 15):
            frame = encode_plan(_polygon(rng, m, dims, 5000.0), 4, 0, 0, 0.0, 1.0, 1.0)
            assert len(frame) == plan_bytes(m, dims)


def test_docs_size_table_is_the_commands_output(capsys):
    assert main(["--table"]) == 0
    printed = capsys.readouterr().out.strip()
    assert printed == size_table()
    doc = (ROOT / "docs" / "comms.md").read_text(encoding="utf-8")
    assert size_table() in doc, "regenerate with: python -m protocols.comms_frames --table"
    assert re.search(r"python -m protocols\.comms_frames --table", doc)
