"""Ground-side processes on the fleet bus: the recorder, replay and the MAVLink bridge."""
