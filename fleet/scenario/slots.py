"""The rendezvous slots a scenario gives out, checked against its charted obstacles.

With a deterministic point (the ``fixed``, ``centroid`` and ``mass-centre`` schemes) every
vehicle's slot in a fleet of two or more is known from the file alone
(:mod:`coordinator.planning.slots`): a slot inside the keep-out region of a charted obstacle at
t = 0 is bad input (exit 2, naming the key). The optimised schemes choose their point while
planning; there a slot in an obstacle is a cost, and an infeasible plan if the planner cannot
avoid it. So does a moving rendezvous target (``[rendezvous.target]``): its slots ride on the
ship's predicted position at a meeting time found while planning. A single vehicle has no
rendezvous slot: its goal inside an obstacle stays an infeasible plan (exit 1), the
path-planning problem of chapters 2-3. A ``fixed`` point that is itself inside a charted
obstacle is the point's own check (:func:`fleet.offline.check_places`, which names
``rendezvous.point`` and why the point cannot be there), not a slot's.
"""

from __future__ import annotations

import numpy as np

from coordinator.planning.rendezvous import RendezvousScheme, scheme_point
from coordinator.planning.slots import assign_slots
from fleet.errors import ScenarioError
from fleet.scenario.specs import Scenario
from protocols.vehicles import VehicleKind


def scenario_slots(scenario: Scenario) -> dict[str, np.ndarray] | None:
    """Every vehicle's slot (d,) by id, for a fleet of two or more whose scheme's point is
    deterministic; else None."""
    rv = scenario.rendezvous
    if rv.scheme.optimised or len(scenario.vehicles) < 2 or scenario.target is not None:
        return None
    starts = np.array([v.start for v in scenario.vehicles], dtype=float)
    speeds = np.array([v.speed for v in scenario.vehicles], dtype=float)
    kinds = [v.kind for v in scenario.vehicles]
    surface = scenario.dims == 2 or any(k == VehicleKind.ASV for k in kinds)
    point = scheme_point(rv, starts, speeds, surface)
    offsets = assign_slots(point, starts, speeds, kinds, rv.separation)
    return {v.id: point + offsets[i] for i, v in enumerate(scenario.vehicles)}


def check_slots(scenario: Scenario) -> None:
    """Raise :class:`ScenarioError` (exit 2) when a vehicle's rendezvous slot lies inside a
    charted obstacle's keep-out region (``keep_out_sigmas`` sigma) at t = 0; an uncharted
    obstacle (``known = false``) is no planner's knowledge, so not checked.

    Parameters
    ----------
    scenario : Scenario
        The scenario.
    """
    slots = scenario_slots(scenario)
    obstacles = scenario.obstacles
    if slots is None or not len(obstacles):
        return
    centres = obstacles.centres(0.0)
    radii = obstacles.keep_out_radius(0.0)
    charted = np.array([k not in scenario.uncharted for k in range(len(obstacles))], dtype=bool)
    rv = scenario.rendezvous

    def inside(point: np.ndarray) -> np.ndarray:
        p = np.zeros(3)
        p[:point.size] = point
        return np.flatnonzero(charted & (np.linalg.norm(centres - p, axis=1) < radii))

    if rv.scheme == RendezvousScheme.FIXED and inside(np.asarray(rv.point, float)).size:
        return   # the point itself: check_places names it
    key, value = (("rendezvous.point", list(rv.point)) if rv.scheme == RendezvousScheme.FIXED
                  else ("rendezvous.scheme", rv.scheme.value))
    for vid, slot in slots.items():
        hit = inside(slot)
        if hit.size:
            j = int(hit[0])
            raise ScenarioError(
                scenario.source, key, value,
                f"rendezvous slots clear of the charted obstacles, but {vid}'s slot "
                f"{np.round(slot, 1).tolist()} (separation {rv.separation:g} m) is inside "
                f"obstacles[{j}]'s keep-out region (radius {radii[j]:.0f} m at t = 0)")
