"""The wire: every message round-trips; whatever is malformed is rejected and counted."""

from __future__ import annotations

import contextlib
import math

import msgpack
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from protocols import keys
from protocols.inbox import Inbox
from protocols.messages import (SCHEMA_VERSION, Ack, Clock, Command, CurrentForecast,
                                CurrentProfile, FleetEvent, MessageRejected, NavSample,
                                ObstacleReport, Plan, VehicleState, decode, encode, readable)

V3 = np.array([1.0, -2.0, 0.0])


def samples():
    return [
        NavSample("auv1", 4, V3, V3 * 0.1, 0.3, V3 * 0.01, 12.5, 1.4),
        VehicleState("auv1", "auv", V3, V3, 0.1, 1.5, 3.0, "following", 1, 7, -1),
        Command("auv1", 4, np.array([0.5, 0.5, 0.0])),
        Plan("auv1", "coordinator-1-1", 1, 3, 0, np.zeros((5, 3)),
             np.arange(5, dtype=np.int64) * 10**9, 1.5, V3, 4 * 10**9, ("auv1", "asv1")),
        CurrentForecast(0, np.arange(3.0), np.arange(4.0), np.zeros(1), np.zeros(1),
                        np.ones((1, 1, 4, 3), np.float32), np.zeros((1, 1, 4, 3), np.float32),
                        np.zeros((1, 1, 4, 3), np.float32)),
        CurrentProfile("auv1", np.zeros((10, 3)), np.ones((10, 3)) * 0.2),
        ObstacleReport(("obstacle0",), np.zeros((1, 3)), np.zeros((1, 3)), np.ones(1),
                       np.zeros(1)),
        Clock(3, 5 * 10**9, True, 0.0),
        Ack("coordinator", 3),
        FleetEvent("arrived", "auv1", "", 9200.0),
    ]


@pytest.mark.parametrize("message", samples(), ids=lambda m: m.KIND)
def test_every_message_round_trips(message):
    payload = encode(message, "sender-1", 42, 5_000_000_000)
    env = decode(payload, type(message))
    assert (env.sender, env.seq, env.stamp_ns) == ("sender-1", 42, 5_000_000_000)
    for name in message.SPECS:
        a, b = getattr(message, name), getattr(env.message, name)
        if isinstance(a, np.ndarray):
            assert b.shape == a.shape and np.array_equal(b, a)
        else:
            assert a == b
    assert readable(payload)["kind"] == message.KIND


def _raw(message, **changes):
    raw = msgpack.unpackb(encode(message, "s", 1, 0), raw=False)
    for path, value in changes.items():
        where = raw
        parts = path.split("__")
        for p in parts[:-1]:
            where = where[p]
        if value is KeyError:
            del where[parts[-1]]
        else:
            where[parts[-1]] = value
    return msgpack.packb(raw, use_bin_type=True)


def _array(a, dtype="<f8"):
    a = np.asarray(a, dtype=np.float64 if dtype == "<f8" else np.int64)
    return {"dtype": dtype, "shape": list(a.shape), "data": a.tobytes()}


NAV = samples()[0]
BAD = {
    "wrong schema version": _raw(NAV, v=SCHEMA_VERSION + 1),
    "unknown kind": _raw(NAV, kind="teleport"),
    "unknown field": _raw(NAV, body__colour="red"),
    "missing field": _raw(NAV, body__heading=KeyError),
    "NaN number": _raw(NAV, body__heading=math.nan),
    "inf in array": _raw(NAV, body__position=_array([1.0, math.inf, 0.0])),
    "wrong array shape": _raw(NAV, body__position=_array([1.0, 2.0])),
    "text for a number": _raw(NAV, body__energy="lots"),
    "bool for an int": _raw(NAV, body__tick=True),
    "negative stamp": _raw(NAV, stamp_ns=-5),
    "out of range": _raw(NAV, body__speed_water=1e6),
    "short array data": _raw(NAV, body__position={"dtype": "<f8", "shape": [3], "data": b"\0" * 8}),
    "huge array claim": _raw(NAV, body__position={"dtype": "<f8", "shape": [10**9, 3],
                                                  "data": b""}),
    "not a map": msgpack.packb([1, 2, 3]),
    "not msgpack": b"\xc1\xff\x00garbage",
    "empty": b"",
    "header key missing": _raw(NAV, seq=KeyError),
}


@pytest.mark.parametrize("case", list(BAD), ids=list(BAD))
def test_malformed_messages_are_rejected_with_a_reason(case):
    with pytest.raises(MessageRejected) as info:
        decode(BAD[case])
    assert info.value.reason


def test_wrong_kind_for_the_key_is_rejected():
    with pytest.raises(MessageRejected, match="expected"):
        decode(encode(Ack("x", 1), "x", 1, 0), NavSample)


def test_inbox_counts_rejections_and_replays_and_never_raises():
    inbox = Inbox("test")
    good = [encode(NAV, "sim", seq, 0) for seq in (1, 2, 3)]
    assert inbox.accept("sim/auv1/nav", good[1], NavSample) is not None
    assert inbox.accept("sim/auv1/nav", good[0], NavSample) is None      # older sequence
    assert inbox.accept("sim/auv1/nav", good[1], NavSample) is None      # replayed
    assert inbox.accept("sim/auv1/nav", good[2], NavSample, sender="other") is None
    for payload in BAD.values():
        assert inbox.accept("sim/auv1/nav", payload, NavSample) is None
    assert inbox.accepted == 1
    assert inbox.rejected == {"replayed": 2, "wrong-sender": 1, "invalid": len(BAD)}


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=400))
def test_random_bytes_never_escape_the_decoder(payload):
    with contextlib.suppress(MessageRejected):
        decode(payload)


_leaf = st.one_of(st.none(), st.booleans(), st.integers(-2**63, 2**64 - 1), st.floats(),
                  st.text(max_size=20), st.binary(max_size=40))
_values = st.recursive(_leaf, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=8), inner, max_size=4)),
    max_leaves=12)


@settings(max_examples=300, deadline=None)
@given(st.sampled_from(samples()), st.dictionaries(st.sampled_from(
    ["vehicle", "tick", "position", "path", "times_ns", "u", "heading", "ids", "mode", "extra"]),
    _values, max_size=3))
def test_mutated_bodies_are_decoded_or_rejected(message, mutation):
    raw = msgpack.unpackb(encode(message, "s", 1, 0), raw=False)
    raw["body"].update(mutation)
    try:
        env = decode(msgpack.packb(raw, use_bin_type=True))
    except MessageRejected:
        return
    for name, spec in env.message.SPECS.items():   # what got through obeys its spec
        value = getattr(env.message, name)
        if spec.kind == "float":
            assert math.isfinite(value)
        if spec.kind == "array":
            assert np.all(np.isfinite(value))


def test_key_space_helpers():
    assert keys.vehicle_of(keys.state("auv1")) == "auv1"
    assert keys.vehicle_of("fleet/events") is None
    assert keys.alive_name(keys.alive("coordinator")) == "coordinator"
    assert keys.valid_id("asv-1") and not keys.valid_id("a/b") and not keys.valid_id("*")
