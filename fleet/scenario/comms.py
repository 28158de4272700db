"""The ``[comms]`` table (scenarios/README.md, docs/comms.md): the physical links between
vehicles, read into :class:`sim_ocean.model.comms_channel.ChannelParams`.

Bad values are exit 2 naming the key path: a bit rate, range, sound speed, cycle or latency that
is not > 0, a loss outside [0, 1), an acoustic frame smaller than the smallest message
(:data:`protocols.comms_frames.SMALLEST_MESSAGE_BYTES`), and, with ``model = "acoustic"``, a TDMA
cycle whose per-vehicle slot, less the guard, cannot carry that smallest message.
"""

from __future__ import annotations

from collections.abc import Sequence

from fleet.scenario.table import Table
from protocols.comms_frames import SMALLEST_MESSAGE_BYTES
from sim_ocean.model.comms_channel import ChannelParams, CommsModel, Medium, schedule_for

_D = ChannelParams()


def parse_comms(t: Table | None, members: Sequence[str]) -> ChannelParams:
    """``[comms]`` of a fleet whose vehicles (TDMA slot order) are ``members``; absent: ideal."""
    if t is None:
        return ChannelParams()

    def positive(name: str, default: float) -> float:
        return t.number(name, default, lo=0.0, lo_open=True)

    params = ChannelParams(
        model=t.choice("model", CommsModel, _D.model.value),
        acoustic_range_m=positive("acoustic_range_m", _D.acoustic_range_m),
        acoustic_bitrate_bps=positive("acoustic_bitrate_bps", _D.acoustic_bitrate_bps),
        acoustic_frame_bytes=t.integer("acoustic_frame_bytes", _D.acoustic_frame_bytes, lo=1),
        acoustic_loss=t.number("acoustic_loss", _D.acoustic_loss, lo=0.0),
        sound_speed_mps=positive("sound_speed_mps", _D.sound_speed_mps),
        tdma_cycle_s=positive("tdma_cycle_s", _D.tdma_cycle_s),
        radio_range_m=positive("radio_range_m", _D.radio_range_m),
        radio_bitrate_bps=positive("radio_bitrate_bps", _D.radio_bitrate_bps),
        iridium=t.flag("iridium", _D.iridium),
        iridium_latency_s=positive("iridium_latency_s", _D.iridium_latency_s))
    if params.acoustic_loss >= 1.0:
        raise t.error("acoustic_loss", params.acoustic_loss,
                      "a packet loss near the source in [0, 1)")
    if params.acoustic_frame_bytes < SMALLEST_MESSAGE_BYTES:
        raise t.error("acoustic_frame_bytes", params.acoustic_frame_bytes,
                      f"a frame of at least {SMALLEST_MESSAGE_BYTES} bytes (the smallest "
                      "message, a status frame)")
    if params.model is CommsModel.ACOUSTIC and members:
        schedule = schedule_for(params, members)
        need = params.transmit_s(Medium.ACOUSTIC, SMALLEST_MESSAGE_BYTES)
        if schedule.window_s < need:
            least = len(members) * (params.guard_s + need)
            raise t.error("tdma_cycle_s", params.tdma_cycle_s,
                          f"a cycle of at least {least:.6g} s for {len(members)} vehicles (each "
                          f"slot: a {params.guard_s:.6g} s guard for the range plus "
                          f"{need:.6g} s for a {SMALLEST_MESSAGE_BYTES}-byte status)")
    t.done()
    return params
