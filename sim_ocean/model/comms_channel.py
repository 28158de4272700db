"""The physical links between vehicles: acoustic under water, radio (and Iridium) at the surface.

A pure channel model (docs/comms.md): given where the sender and its receivers are, how many
bytes go, when they are handed to the modem and the TDMA schedule, it says for each receiver when
the message arrives or why it does not. Time is sim seconds (floats); the shells convert to
nanoseconds rounding *up* (:func:`ceil_ns`), so a logged delay is never shorter than the physics.

The media
---------
* A vehicle is **at the surface** when its depth (-z) is at most :data:`SURFACE_DEPTH_M`
  (0.5 m: an ASV at z = 0, an AUV that has surfaced, within GPS/radio antenna reach).
* Two vehicles both at the surface and within ``radio_range_m`` use **radio**: no TDMA, the
  radio is its own channel; delay = range / c_light + bytes * 8 / radio_bitrate_bps, no loss
  within range.
* Otherwise, within ``acoustic_range_m``, **acoustic** (every vehicle carries a modem; a surface
  vehicle's transducer hangs below its hull): the sender transmits in its own TDMA slot,
  delay >= range / sound_speed + bytes * 8 / acoustic_bitrate_bps, and the loss curve
  :func:`acoustic_loss_at` decides each receiver's packet independently.
* Otherwise, both at the surface and ``iridium`` on: **Iridium SBD**: at most
  :data:`IRIDIUM_BYTES` (340) bytes, a fixed ``iridium_latency_s`` (minutes), no range limit.
* Otherwise the message is dropped ``out_of_range``.

TDMA and half duplex
--------------------
The cycle ``tdma_cycle_s`` is split into one equal slot per vehicle, in the fleet's order. A
sender transmits only inside its slot, and only in the slot's first part: the last
``guard_s = acoustic_range_m / sound_speed_mps`` seconds of every slot are a guard, so that every
reception of a slot's transmission ends before the next slot starts. At any instant at most one
modem transmits and no modem transmits while it is still receiving, so half duplex holds by
construction (a modem receiving cannot transmit) and there are no collisions; the tests check
both on the intervals. A message waits for the first window of its sender's slots, at or after
both its send time and the end of the sender's previous transmission (one queue per modem),
that has room for its whole transmit time; a message whose transmit time exceeds a whole window
never fits and is dropped ``too_large`` (it is not split across slots). A message longer than
``acoustic_frame_bytes`` goes as ceil(bytes / frame) frames back to back in that window, and is
delivered only when every frame arrives: its loss is 1 - (1 - p)^frames.

The loss curve
--------------
Packet (frame) loss grows with range r as a logistic in x = r / acoustic_range_m,
``p(x) = 1 / (1 + exp(-k (x - 1)))`` with ``k = ln((1 - p0) / p0)``: p(0) = p0 =
``acoustic_loss`` near the source, 50 % at the rated range, dropped beyond it. The S shape is
the link's "transitional region" (Zuniga and Krishnamachari, SECON 2004); anchoring it at p0
and 50 % at the range is this model's choice (docs/comms.md). p0 = 0 is a perfect link inside
the range.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from enum import StrEnum

import numpy as np

SURFACE_DEPTH_M = 0.5        # depth (-z) at or above which a vehicle is at the surface
LIGHT_SPEED_MPS = 299_792_458.0
IRIDIUM_BYTES = 340          # Iridium SBD mobile-originated message limit


class CommsModel(StrEnum):
    IDEAL = "ideal"          # today's perfect LAN: no channel model
    ACOUSTIC = "acoustic"    # acoustic submerged, radio (and Iridium) at the surface


class Medium(StrEnum):
    ACOUSTIC = "acoustic"
    RADIO = "radio"
    IRIDIUM = "iridium"


class DropReason(StrEnum):
    OUT_OF_RANGE = "out_of_range"   # no medium reaches the receiver
    LOSS = "loss"                   # the loss curve drew a lost frame
    TOO_LARGE = "too_large"         # longer than a slot window, or than an Iridium message


@dataclass(frozen=True)
class ChannelParams:
    """The ``[comms]`` table (scenarios/README.md; defaults and their sources: docs/comms.md)."""

    model: CommsModel = CommsModel.IDEAL
    acoustic_range_m: float = 3000.0
    acoustic_bitrate_bps: float = 5000.0
    acoustic_frame_bytes: int = 256
    acoustic_loss: float = 0.05
    sound_speed_mps: float = 1500.0
    tdma_cycle_s: float = 20.0
    radio_range_m: float = 10000.0
    radio_bitrate_bps: float = 100000.0
    iridium: bool = False
    iridium_latency_s: float = 120.0

    @property
    def guard_s(self) -> float:
        """The end of every TDMA slot left silent: the longest acoustic propagation."""
        return self.acoustic_range_m / self.sound_speed_mps

    def transmit_s(self, medium: Medium, nbytes: int) -> float:
        """Time to put ``nbytes`` on the medium at its bit rate (Iridium: in its latency)."""
        if medium is Medium.ACOUSTIC:
            return nbytes * 8.0 / self.acoustic_bitrate_bps
        if medium is Medium.RADIO:
            return nbytes * 8.0 / self.radio_bitrate_bps
        return 0.0


@dataclass(frozen=True)
class TdmaSchedule:
    """One slot per member, in order, each ``cycle_s / len(members)`` long; the last
    ``guard_s`` of a slot is silent."""

    cycle_s: float
    members: tuple[str, ...]
    guard_s: float

    def __post_init__(self) -> None:
        if self.cycle_s <= 0 or not self.members or self.guard_s < 0:
            raise ValueError(f"a TDMA schedule needs a cycle > 0 s, members and a guard >= 0 "
                             f"(got {self.cycle_s}, {self.members}, {self.guard_s})")

    @property
    def slot_s(self) -> float:
        return self.cycle_s / len(self.members)

    @property
    def window_s(self) -> float:
        """How long a sender may transmit in each of its slots."""
        return max(0.0, self.slot_s - self.guard_s)

    def slot_start(self, member: str, cycle: int) -> float:
        return cycle * self.cycle_s + self.members.index(member) * self.slot_s

    def next_window(self, member: str, earliest: float, duration: float) -> float | None:
        """The first start >= ``earliest`` inside one of ``member``'s transmit windows with
        room for ``duration`` seconds; None when no window is that long."""
        if duration > self.window_s:
            return None
        first = self.slot_start(member, 0)
        cycle = max(0, math.floor((earliest - first) / self.cycle_s))
        while True:
            start = self.slot_start(member, cycle)
            begin = max(start, earliest)
            if begin + duration <= start + self.window_s:
                return begin
            cycle += 1


def schedule_for(params: ChannelParams, members: Sequence[str]) -> TdmaSchedule:
    """The fleet's TDMA schedule: one slot per vehicle in scenario order."""
    return TdmaSchedule(params.tdma_cycle_s, tuple(members), params.guard_s)


def acoustic_loss_at(params: ChannelParams, range_m: float | np.ndarray) -> float | np.ndarray:
    """Frame loss probability at ``range_m`` (the logistic of the module docstring); 1 beyond
    ``acoustic_range_m``."""
    x = np.asarray(range_m, dtype=float) / params.acoustic_range_m
    p0 = params.acoustic_loss
    if p0 <= 0.0:
        p = np.where(x <= 1.0, 0.0, 1.0)
    else:
        k = math.log((1.0 - p0) / p0)
        p = np.where(x <= 1.0, 1.0 / (1.0 + np.exp(-k * (x - 1.0))), 1.0)
    return float(p) if np.ndim(p) == 0 else p


def at_surface(position: np.ndarray) -> bool:
    """Depth -z at most :data:`SURFACE_DEPTH_M` (a 2D position is at z = 0)."""
    p = np.asarray(position, dtype=float)
    return len(p) < 3 or -p[2] <= SURFACE_DEPTH_M


def medium_between(params: ChannelParams, a: np.ndarray, b: np.ndarray) -> Medium | None:
    """The medium a message between positions ``a`` and ``b`` takes; None: out of range."""
    r = distance(a, b)
    surface = at_surface(a) and at_surface(b)
    if surface and r <= params.radio_range_m:
        return Medium.RADIO
    if r <= params.acoustic_range_m:
        return Medium.ACOUSTIC
    if surface and params.iridium:
        return Medium.IRIDIUM
    return None


def distance(a: np.ndarray, b: np.ndarray) -> float:
    a3, b3 = np.zeros(3), np.zeros(3)
    a3[: len(a)] = a
    b3[: len(b)] = b
    return float(np.linalg.norm(a3 - b3))


@dataclass(frozen=True)
class Outcome:
    """What became of one message at one receiver: delivered at ``delivered_s``, or dropped
    (``reason`` set, ``delivered_s`` None). The fields of ``comms/delivery`` and
    ``comms/drop`` (DESIGN.md section 5), in seconds."""

    src: str
    dst: str
    medium: Medium
    sent_s: float
    bytes: int
    range_m: float
    delivered_s: float | None = None
    reason: DropReason | None = None
    tx_start_s: float | None = None     # when the sender's modem began (acoustic: in its slot)
    tx_end_s: float | None = None

    @property
    def delivered(self) -> bool:
        return self.reason is None


@dataclass(frozen=True)
class ChannelState:
    """When each sender's modem and radio are next free (one transmit queue per device)."""

    free_at: Mapping[tuple[str, Medium], float] = field(default_factory=dict)

    def free(self, src: str, medium: Medium) -> float:
        return self.free_at.get((src, medium), -math.inf)

    def busy_until(self, src: str, medium: Medium, t: float) -> ChannelState:
        return replace(self, free_at={**self.free_at, (src, medium): t})


def transmit(params: ChannelParams, schedule: TdmaSchedule, state: ChannelState, src: str,
             positions: Mapping[str, np.ndarray], dsts: Sequence[str], nbytes: int,
             sent_s: float, rng: np.random.Generator) -> tuple[tuple[Outcome, ...], ChannelState]:
    """Send ``nbytes`` from ``src`` to each of ``dsts`` at sim time ``sent_s``.

    One transmission per medium reaches every receiver on it (acoustic and radio broadcast);
    each receiver's loss is drawn independently from ``rng`` (per frame, in the order of
    ``dsts`` within each medium). Ranges
    are taken at the positions given (those at the send time: over the few seconds of a
    transmission a vehicle moves metres). Returns one :class:`Outcome` per receiver and the
    channel state with the sender's device busy until its transmission ends.
    """
    if nbytes <= 0:
        raise ValueError(f"a message has at least one byte, got {nbytes}")
    here = positions[src]
    by_medium: dict[Medium, list[tuple[str, float]]] = {}
    outcomes: dict[str, Outcome] = {}
    for dst in dsts:
        r = distance(here, positions[dst])
        medium = medium_between(params, here, positions[dst])
        if medium is None:
            fallback = (Medium.RADIO if at_surface(here) and at_surface(positions[dst])
                        else Medium.ACOUSTIC)
            outcomes[dst] = Outcome(src, dst, fallback, sent_s, nbytes, r,
                                    reason=DropReason.OUT_OF_RANGE)
        else:
            by_medium.setdefault(medium, []).append((dst, r))
    for medium, receivers in by_medium.items():
        window = _window(params, schedule, state, src, medium, nbytes, sent_s)
        if window is None:
            for dst, r in receivers:
                outcomes[dst] = Outcome(src, dst, medium, sent_s, nbytes, r,
                                        reason=DropReason.TOO_LARGE)
            continue
        start, end = window
        state = state.busy_until(src, medium, end)
        frames = math.ceil(nbytes / params.acoustic_frame_bytes)
        for dst, r in receivers:
            lost = False
            if medium is Medium.ACOUSTIC:
                p = float(acoustic_loss_at(params, r))
                lost = bool(np.any(rng.random(frames) < p))
            arrive = end + _propagation_s(params, medium, r)
            outcomes[dst] = Outcome(src, dst, medium, sent_s, nbytes, r,
                                    delivered_s=None if lost else arrive,
                                    reason=DropReason.LOSS if lost else None,
                                    tx_start_s=start, tx_end_s=end)
    return tuple(outcomes[d] for d in dsts), state


def _window(params: ChannelParams, schedule: TdmaSchedule, state: ChannelState, src: str,
            medium: Medium, nbytes: int, sent_s: float) -> tuple[float, float] | None:
    """When the sender's device transmits the message: (start, end), or None if it never fits."""
    duration = params.transmit_s(medium, nbytes)
    earliest = max(sent_s, state.free(src, medium))
    if medium is Medium.ACOUSTIC:
        start = schedule.next_window(src, earliest, duration)
        return None if start is None else (start, start + duration)
    if medium is Medium.IRIDIUM and nbytes > IRIDIUM_BYTES:
        return None
    return earliest, earliest + duration


def _propagation_s(params: ChannelParams, medium: Medium, range_m: float) -> float:
    if medium is Medium.ACOUSTIC:
        return range_m / params.sound_speed_mps
    if medium is Medium.RADIO:
        return range_m / LIGHT_SPEED_MPS
    return params.iridium_latency_s


def minimum_delay_s(params: ChannelParams, medium: Medium, range_m: float, nbytes: int) -> float:
    """The physics floor of a delivery's delay: propagation + transmit time (the log check)."""
    return _propagation_s(params, medium, range_m) + params.transmit_s(medium, nbytes)


def out_of_contact(params: ChannelParams, positions: Mapping[str, np.ndarray]) -> tuple[str, ...]:
    """The vehicles that no medium links to any other vehicle (the start-of-run warning)."""
    return tuple(v for v, p in positions.items()
                 if all(medium_between(params, p, q) is None
                        for w, q in positions.items() if w != v))


def ceil_ns(t_s: float) -> int:
    """Sim seconds as integer nanoseconds, rounded up (a delivery is never early)."""
    return math.ceil(round(t_s * 1e9, 3))
