"""The agent's MAVLink telemetry: what a ground station sees of the vehicle.

Every ``period`` seconds of sim time the agent publishes its MAVLink 2 frames, one Zenoh sample
per frame, on ``fleet/<id>/mavlink`` (:class:`protocols.mavlink_codec.MavlinkSender`); when a new
plan is in force, the plan's waypoints as a mission; with them, the guidance figures as
NAMED_VALUE_FLOAT (lag behind the plan's clock, cross-track error, time to the rendezvous).
"""

from __future__ import annotations

import numpy as np

from protocols import keys
from protocols.mavlink_codec import MavlinkSender, Telemetry
from protocols.messages import NavSample
from protocols.units import NS


class MavlinkTelemetry:
    def __init__(self, sender: MavlinkSender, bus, vehicle: str, period: float) -> None:
        self.sender = sender
        self.bus = bus
        self.key = keys.mavlink(vehicle)
        self.period_ns = int(round(period * NS))
        self.plans_sent = 0
        self.frames = 0

    def _publish(self, frames: list[bytes]) -> None:
        for f in frames:
            self.bus.publish(self.key, f)
        self.frames += len(frames)

    def __call__(self, agent, nav: NavSample, stamp_ns: int) -> None:
        if agent.plans_applied != self.plans_sent and agent.track is not None:
            self.plans_sent = agent.plans_applied
            self._publish(self.sender.mission(agent.track.points))
        if stamp_ns % self.period_ns:
            return
        t = stamp_ns / NS
        steer = agent.last_steer
        self._publish(self.sender.telemetry(Telemetry(
            t, agent.settings.kind, agent.mode, np.asarray(nav.position), np.asarray(nav.velocity),
            nav.heading, nav.speed_water, nav.energy, steer.segment if steer else 0)))
        if steer is not None and agent.track is not None:
            self._publish(self.sender.named(t, {
                "lag_s": steer.lag, "xtrack_m": steer.cross_track,
                "to_meet_s": agent.track.rendezvous_time - t}))
