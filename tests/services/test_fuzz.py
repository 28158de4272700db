"""Every receiver survives malformed input and counts it exactly (issue 8: 10,000 each; issue 13:
each payload under its own reason, so accepted garbage cannot hide among other refusals)."""

from __future__ import annotations

import msgpack
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import fuzz_receivers
from fuzz_receivers import Mutator, fuzz
from protocols.inbox import Inbox
from protocols.messages import NavSample, encode


def mismatches(results: dict) -> list[str]:
    """What in a fuzz run differs from exact accounting: each malformed payload rejected as
    ``invalid``, each replayed copy as ``replayed``, each valid first copy accepted, nothing
    under any other reason; the MAVLink parser accepting exactly the frames left unchanged."""
    wrong = []
    for name, r in results.items():
        if r["crashes"]:
            wrong.append(f"{name}: {r['crashes']} crashes")
        if name == "recorder":
            if r["recorded"] != r["sent"] or not r["log_valid"]:
                wrong.append(f"recorder: recorded {r['recorded']} of {r['sent']}")
        elif name == "mavlink":
            if r["accepted"] != r["unchanged"]:
                wrong.append(f"mavlink: accepted {r['accepted']}, unchanged {r['unchanged']}")
        else:
            expected = {"invalid": r["malformed"], "replayed": r["replayed"]}
            if r["rejected_by_reason"] != expected:
                wrong.append(f"{name}: rejected {r['rejected_by_reason']}, expected {expected}")
            if r["accepted"] != r["valid"]:
                wrong.append(f"{name}: accepted {r['accepted']} of {r['valid']} valid")
    return wrong


@pytest.mark.slow
def test_ten_thousand_malformed_messages_per_receiver_crash_nothing_and_are_counted_exactly():
    results = fuzz(10_000, seed=1)
    assert len(results) == 22
    assert mismatches(results) == []
    for name, r in results.items():
        assert r["sent"] == 10_000, name
        if name not in ("recorder", "mavlink"):
            assert r["rejected"] == r["sent"], name
            assert set(r["by_mutation"]) == set(Mutator.NAMES), name
    # seeded: the mix of classes is fixed; the MAVLink parser takes only untouched frames
    assert results["agent.plan"]["malformed"] == 9_025
    assert results["agent.plan"]["replayed"] == 975
    assert results["mavlink"]["unchanged"] == results["mavlink"]["accepted"] == 6   # of 9 frames


def test_a_malformed_payload_that_got_through_is_a_mismatch(monkeypatch):
    """Control: plant a "malformed" payload the inbox takes (a valid message in place of the
    unknown-field mutation) and the exact accounting reports every receiver. The old check
    (rejected >= sent) let such a payload through whenever other refusals, such as stale plans
    refused after the inbox took them, made up the count."""
    make = Mutator.make

    def planted(self, name):
        if name == "unknown-field":
            return encode(fuzz_receivers._valid(self.kind, sender=self.sender), self.sender,
                          self._next_seq(), 0)
        return make(self, name)

    monkeypatch.setattr(Mutator, "make", planted)
    results = fuzz(300, seed=1)
    wrong = mismatches(results)
    inboxes = [n for n in results if n not in ("recorder", "mavlink")]
    assert len(inboxes) == 20
    assert sorted(w.split(":")[0] for w in wrong) == sorted(inboxes + inboxes)
    r = results["agent.plan"]
    planted_n = r["by_mutation"]["unknown-field"]
    assert r["rejected_by_reason"]["invalid"] == r["malformed"] - planted_n
    assert r["accepted"] == r["valid"] + planted_n


_any = st.recursive(st.one_of(st.none(), st.booleans(), st.integers(), st.floats(),
                              st.text(max_size=10), st.binary(max_size=30)),
                    lambda inner: st.one_of(st.lists(inner, max_size=4),
                                            st.dictionaries(st.text(max_size=6), inner,
                                                            max_size=4)),
                    max_leaves=10)


@settings(max_examples=400, deadline=None)
@given(header=st.dictionaries(st.sampled_from(["v", "kind", "sender", "seq", "stamp_ns", "body"]),
                              _any, max_size=6),
       body=st.dictionaries(st.sampled_from(list(NavSample.SPECS) + ["x"]), _any, max_size=9))
def test_arbitrary_structures_through_an_inbox_are_accepted_only_when_valid(header, body):
    inbox = Inbox("fuzz")
    raw = {"v": 1, "kind": "nav", "sender": "sim", "seq": 5, "stamp_ns": 0, **header}
    if isinstance(raw.get("body"), dict) or "body" not in header:
        raw["body"] = body
    try:
        payload = msgpack.packb(raw, use_bin_type=True)
    except (TypeError, ValueError, OverflowError):
        return
    env = inbox.accept("sim/auv1/nav", payload, NavSample)
    assert (env is None) == (inbox.rejected_total == 1)
    if env is not None:
        nav = env.message
        assert np.all(np.isfinite(nav.position)) and nav.position.shape == (3,)


def test_a_replayed_message_is_counted_once_per_replay():
    inbox = Inbox("fuzz")
    m = encode(NavSample("auv1", 1, np.zeros(3), np.zeros(3), 0.0, np.zeros(3), 0.0, 0.0),
               "sim", 3, 0)
    assert inbox.accept("sim/auv1/nav", m, NavSample) is not None
    for _ in range(5):
        assert inbox.accept("sim/auv1/nav", m, NavSample) is None
    assert inbox.rejected == {"replayed": 5}
