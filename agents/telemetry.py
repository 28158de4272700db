"""The agent's MAVLink telemetry: what a ground station sees of the vehicle.

Every ``period`` seconds of sim time the agent publishes its MAVLink 2 frames, one Zenoh sample
per frame, on ``fleet/<id>/mavlink`` (:class:`protocols.mavlink_codec.MavlinkSender`); whenever
the track being followed changes (a coordinator's plan comes into force, or the agent's own
re-planning adopts a new path), its waypoints as a mission, before any MISSION_CURRENT that
refers to it; with them, the guidance figures as NAMED_VALUE_FLOAT (lag behind the plan's
clock, cross-track error, time to the rendezvous).

MISSION_CURRENT carries the segment of the track in force (the agent's ``hint``, reset to 0 when
a track is adopted), so it always indexes the mission last sent.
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
        self.track_sent = None     # the track whose points were last sent as the mission
        self.missions = 0
        self.frames = 0

    def _publish(self, frames: list[bytes]) -> None:
        for f in frames:
            self.bus.publish(self.key, f)
        self.frames += len(frames)

    def __call__(self, agent, nav: NavSample, stamp_ns: int) -> None:
        track = agent.track
        segment = agent.state.hint if track is not None else 0
        if track is not None and track is not self.track_sent:
            self.track_sent = track
            self.missions += 1
            self._publish(self.sender.mission(track.points, segment))
        if stamp_ns % self.period_ns:
            return
        t = stamp_ns / NS
        steer = agent.last_steer
        self._publish(self.sender.telemetry(Telemetry(
            t, agent.settings.kind, agent.mode, np.asarray(nav.position), np.asarray(nav.velocity),
            nav.heading, nav.speed_water, nav.energy, segment)))
        if steer is not None and agent.track is not None:
            self._publish(self.sender.named(t, {
                "lag_s": steer.lag, "xtrack_m": steer.cross_track,
                "to_meet_s": agent.track.rendezvous_time - t}))
