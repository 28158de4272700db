"""The channel model (sim_ocean.model.comms_channel, docs/comms.md): physics floor of every
delay, range, the loss curve against seeded draws, TDMA slots and half duplex."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from sim_ocean.model.comms_channel import (IRIDIUM_BYTES, ChannelParams, ChannelState,
                                           CommsModel, DropReason, Medium, TdmaSchedule,
                                           acoustic_loss_at, ceil_ns, medium_between,
                                           minimum_delay_s, out_of_contact, schedule_for,
                                           transmit)

GOOD = ChannelParams(model=CommsModel.ACOUSTIC, acoustic_range_m=3000.0,
                     acoustic_bitrate_bps=5000.0, acoustic_frame_bytes=256, acoustic_loss=0.0,
                     tdma_cycle_s=20.0)
POOR = ChannelParams(model=CommsModel.ACOUSTIC, acoustic_range_m=1000.0,
                     acoustic_bitrate_bps=80.0, acoustic_frame_bytes=32, acoustic_loss=0.10,
                     tdma_cycle_s=40.0)
FLEET = ("asv", "auv1", "auv2", "auv3")


def _pos(x: float, y: float = 0.0, z: float = -50.0) -> np.ndarray:
    return np.array([x, y, z])


def _send(params, positions, src, dsts, nbytes, t, seed=0, state=None):
    schedule = schedule_for(params, FLEET)
    return transmit(params, schedule, state or ChannelState(), src, positions, dsts, nbytes, t,
                    np.random.default_rng(seed))


def test_every_delivery_respects_the_physics_floor_and_its_slot():
    rng = np.random.default_rng(3)
    schedule = schedule_for(GOOD, FLEET)
    state = ChannelState()
    checked = 0
    for k in range(300):
        positions = {v: _pos(*rng.uniform(0, 2500, 2), -rng.uniform(5, 200)) for v in FLEET}
        src = FLEET[k % 4]
        dsts = [v for v in FLEET if v != src]
        nbytes = int(rng.integers(1, 257))
        sent = float(rng.uniform(0, 5000))
        outs, state = transmit(GOOD, schedule, state, src, positions, dsts, nbytes, sent, rng)
        for o in outs:
            assert o.medium is Medium.ACOUSTIC
            if not o.delivered:
                continue
            checked += 1
            floor = o.range_m / 1500.0 + nbytes * 8 / 5000.0
            assert o.delivered_s - o.sent_s >= floor - 1e-9
            assert ceil_ns(o.delivered_s) - ceil_ns(o.sent_s) >= math.floor(floor * 1e9)
            # inside the sender's window: slot start <= tx start, tx end <= slot end - guard
            slot = math.floor((o.tx_start_s - schedule.members.index(src) * 5.0) / 20.0)
            start = schedule.slot_start(src, slot)
            assert start - 1e-9 <= o.tx_start_s and o.tx_end_s <= start + 5.0 - 2.0 + 1e-9
    assert checked > 800


def test_delay_is_range_over_c_plus_transmit_time_when_the_slot_is_open():
    positions = {"asv": _pos(0.0, z=0.0), "auv1": _pos(1500.0)}
    # asv's slot is [0, 5) of each 20 s cycle; sent at t = 1 s it goes at once
    (o,), _ = _send(GOOD, positions, "asv", ["auv1"], 63, 1.0)
    assert o.delivered and o.tx_start_s == 1.0
    assert o.range_m == pytest.approx(math.hypot(1500.0, 50.0))
    assert o.delivered_s == pytest.approx(1.0 + 63 * 8 / 5000 + o.range_m / 1500.0)
    assert o.delivered_s - o.sent_s == pytest.approx(minimum_delay_s(GOOD, Medium.ACOUSTIC,
                                                                     o.range_m, 63))


def test_a_message_waits_for_its_senders_next_slot():
    positions = {"asv": _pos(0.0, z=0.0), "auv1": _pos(1000.0), "auv2": _pos(900.0)}
    # auv2's slot: [10, 15) s, window [10, 13) (guard 2 s); sent at 14 s -> next cycle, 30 s
    (o,), _ = _send(GOOD, positions, "auv2", ["asv"], 32, 14.0)
    assert o.tx_start_s == 30.0
    # sent at 12.99 s with 0.0512 s to transmit: does not fit before 13 s -> 30 s as well
    (o,), _ = _send(GOOD, positions, "auv2", ["asv"], 32, 12.99)
    assert o.tx_start_s == 30.0
    (o,), _ = _send(GOOD, positions, "auv2", ["asv"], 32, 12.9)
    assert o.tx_start_s == 12.9


def test_one_modem_queue_per_sender():
    positions = {"asv": _pos(0.0, z=0.0), "auv1": _pos(1000.0)}
    # 2.5 s windows would take 1562 bytes at 5 kbps; 1000 bytes take 1.6 s: two do not share one
    big = ChannelParams(**{**GOOD.__dict__, "acoustic_frame_bytes": 1000})
    (a,), state = _send(big, positions, "auv1", ["asv"], 1000, 5.0)
    (b,), _ = _send(big, positions, "auv1", ["asv"], 1000, 5.0, state=state)
    assert a.tx_start_s == 5.0 and b.tx_start_s == 25.0


def test_a_message_longer_than_a_slot_window_is_too_large():
    positions = {"asv": _pos(0.0, z=0.0), "auv1": _pos(500.0)}
    # POOR: 40 s / 4 = 10 s slots, guard 1000/1500 s: 9.33 s window = 93 bytes at 80 bps
    (o,), _ = _send(POOR, positions, "auv1", ["asv"], 93, 0.0)
    assert o.delivered or o.reason is DropReason.LOSS
    (o,), _ = _send(POOR, positions, "auv1", ["asv"], 94, 0.0)
    assert o.reason is DropReason.TOO_LARGE and o.delivered_s is None


def test_beyond_range_is_dropped_out_of_range():
    positions = {"asv": _pos(0.0, z=0.0), "auv1": _pos(2999.0, z=0.0), "auv2": _pos(3001.0)}
    near, far = _send(POOR, positions, "asv", ["auv1", "auv2"], 20, 0.0)[0]
    assert far.reason is DropReason.OUT_OF_RANGE and far.medium is Medium.ACOUSTIC
    # both at the surface, 2999 m: radio (10 km), no loss, light-speed propagation
    assert near.medium is Medium.RADIO and near.delivered
    assert near.delivered_s == pytest.approx(20 * 8 / 100000 + 2999.0 / 299_792_458.0)
    assert acoustic_loss_at(POOR, 1000.1) == 1.0


@pytest.mark.parametrize("fraction", [0.0, 0.5, 0.9])
def test_loss_rate_over_seeded_draws_follows_the_curve(fraction):
    r = fraction * POOR.acoustic_range_m
    expected = 1.0 / (1.0 + math.exp(-math.log(0.9 / 0.1) * (fraction - 1.0)))
    assert acoustic_loss_at(POOR, r) == pytest.approx(expected)
    assert acoustic_loss_at(POOR, 0.0) == pytest.approx(0.10)
    assert acoustic_loss_at(POOR, 1000.0) == pytest.approx(0.5)
    positions = {"asv": _pos(0.0, z=-1.0), "auv1": _pos(r, z=-1.0)}
    rng = np.random.default_rng(11)
    schedule = schedule_for(POOR, FLEET)
    n = 4000
    lost = sum(not transmit(POOR, schedule, ChannelState(), "asv", positions, ["auv1"], 20,
                            0.0, rng)[0][0].delivered for _ in range(n))
    sigma = math.sqrt(expected * (1 - expected) / n)
    assert abs(lost / n - expected) < 4 * sigma, (lost / n, expected)


def test_a_message_of_several_frames_is_lost_when_any_frame_is():
    positions = {"asv": _pos(0.0, z=-1.0), "auv1": _pos(0.0, z=-1.0)}
    rng = np.random.default_rng(5)
    schedule = schedule_for(POOR, FLEET)
    n = 4000   # 80 bytes = 3 frames of 32 at p0 = 0.1: 1 - 0.9^3 = 0.271 lost
    lost = sum(not transmit(POOR, schedule, ChannelState(), "asv", positions, ["auv1"], 80,
                            0.0, rng)[0][0].delivered for _ in range(n))
    assert abs(lost / n - 0.271) < 4 * math.sqrt(0.271 * 0.729 / n)


def test_half_duplex_no_modem_receives_while_it_transmits():
    """With the guard, every reception ends before the next slot starts, so the intervals a
    modem transmits and receives never overlap (and no two transmissions overlap)."""
    rng = np.random.default_rng(8)
    schedule = schedule_for(GOOD, FLEET)
    state = ChannelState()
    tx: dict[str, list[tuple[float, float]]] = {v: [] for v in FLEET}
    rx: dict[str, list[tuple[float, float]]] = {v: [] for v in FLEET}
    for _ in range(200):
        positions = {v: _pos(*rng.uniform(0, 2000, 2), -rng.uniform(5, 100)) for v in FLEET}
        src = FLEET[int(rng.integers(4))]
        dsts = [v for v in FLEET if v != src]
        outs, state = transmit(GOOD, schedule, state, src, positions, dsts,
                               int(rng.integers(10, 300)), float(rng.uniform(0, 2000)), rng)
        sent = [o for o in outs if o.tx_start_s is not None]
        tx[src].append((sent[0].tx_start_s, sent[0].tx_end_s))
        for o in sent:
            rx[o.dst].append((o.tx_start_s + o.range_m / 1500.0, o.tx_end_s + o.range_m / 1500))
    every_tx = sorted(i for v in FLEET for i in tx[v])
    assert all(a[1] <= b[0] + 1e-9 for a, b in itertools.pairwise(every_tx))
    for v in FLEET:
        for t0, t1 in tx[v]:
            assert all(r1 <= t0 + 1e-9 or t1 <= r0 + 1e-9 for r0, r1 in rx[v])


def test_iridium_at_the_surface_out_of_radio_range():
    params = ChannelParams(**{**GOOD.__dict__, "iridium": True, "iridium_latency_s": 90.0})
    positions = {"asv": _pos(0.0, z=0.0), "auv1": _pos(50000.0, z=0.0), "auv2": _pos(50000.0)}
    (o, sub), _ = _send(params, positions, "asv", ["auv1", "auv2"], IRIDIUM_BYTES, 3.0)
    assert o.medium is Medium.IRIDIUM and o.delivered_s == pytest.approx(93.0)
    assert sub.reason is DropReason.OUT_OF_RANGE    # submerged: no satellite link
    (o,), _ = _send(params, positions, "asv", ["auv1"], IRIDIUM_BYTES + 1, 3.0)
    assert o.reason is DropReason.TOO_LARGE


def test_surface_threshold_picks_the_medium():
    assert medium_between(GOOD, _pos(0, z=0.0), _pos(100, z=-0.5)) is Medium.RADIO
    assert medium_between(GOOD, _pos(0, z=0.0), _pos(100, z=-0.51)) is Medium.ACOUSTIC
    assert medium_between(GOOD, np.array([0.0, 0.0]), np.array([5000.0, 0.0])) is Medium.RADIO
    assert medium_between(GOOD, _pos(0), _pos(3000.1)) is None


def test_out_of_contact_names_the_isolated_vehicle():
    positions = {"asv": _pos(0, z=0.0), "auv1": _pos(2000.0), "auv2": _pos(9000.0)}
    assert out_of_contact(GOOD, positions) == ("auv2",)


def test_schedule_rejects_nonsense_and_finds_windows():
    with pytest.raises(ValueError):
        TdmaSchedule(0.0, ("a",), 1.0)
    s = TdmaSchedule(12.0, ("a", "b", "c"), 1.0)
    assert s.slot_s == 4.0 and s.window_s == 3.0
    assert s.next_window("c", 0.0, 1.0) == 8.0
    assert s.next_window("c", 10.5, 1.0) == 20.0
    assert s.next_window("a", 25.0, 0.5) == 25.0
    assert s.next_window("a", 1.0, 3.5) is None
