"""The coordinator's picture of the fleet, and when it must plan: pure functions.

Members are the vehicles of the mission. Each has its last reported state and whether its
liveliness token is up. The coordinator plans when every live member has reported the same
state round and (a) no plan exists yet, (b) the fleet changed (a member lost, joined or back),
(c) a member asked for recovery, (d) new knowledge made a member's committed plan unsafe (a
detection, or an uncertainty grown over it: :func:`with_hazards`), or (e) the periodic re-plan
is due.

Re-plans that keep failing back off (:func:`with_failure`): a re-plan that found no safe plan
(infeasible, or rejected as entering a keep-out region at the time the vehicle would be
there), or whose plan was found unsafe again before it had held for the back-off's base
interval, is a failure. After n failures in a row, a re-plan owed only to hazards waits until
``base 2^(n-1)`` (at most ``cap``) after the last failure (:func:`deferred`); a plan that holds
for ``base`` resets the count (:func:`with_settled`), and so does new knowledge: a fleet change
(:func:`with_change`, :func:`with_liveliness`) or a new obstacle track (:func:`with_knowledge`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from protocols.messages import VehicleState


@dataclass(frozen=True, eq=False)
class Member:
    state: VehicleState | None = None
    stamp_ns: int = -1
    alive: bool = False


@dataclass(frozen=True, eq=False)
class FleetView:
    members: dict[str, Member]
    planned_for: frozenset[str] = frozenset()   # the members the current plan covers
    planned_at_ns: int = -1
    changes: tuple[str, ...] = ()                # why a re-plan is owed, oldest first
    flagged: frozenset[str] = frozenset()        # the hazards already owed or answered
    failures: int = 0                            # failed re-plans in a row (back-off)
    retry_at_ns: int = -1                        # no hazard re-plan before this (back-off)
    settle_ns: int = -1                          # the last plan holds by then: a success

    @classmethod
    def expecting(cls, ids: tuple[str, ...]) -> FleetView:
        return cls({vid: Member() for vid in ids})

    def alive(self) -> list[str]:
        return [vid for vid, m in self.members.items() if m.alive]

    def travelling(self) -> list[str]:
        """Live members with a state that take part and have not arrived (a vehicle still on
        its own survey joins when it asks for recovery)."""
        return [vid for vid, m in self.members.items()
                if m.alive and m.state is not None and m.state.mode not in ("arrived", "surveying")]

    def arrived(self) -> list[str]:
        return [vid for vid, m in self.members.items()
                if m.state is not None and m.state.mode == "arrived"]


def with_state(view: FleetView, state: VehicleState, stamp_ns: int) -> FleetView:
    m = view.members[state.vehicle]
    if stamp_ns < m.stamp_ns:
        return view
    members = dict(view.members)
    members[state.vehicle] = replace(m, state=state, stamp_ns=stamp_ns)
    return replace(view, members=members)


def with_liveliness(view: FleetView, vid: str, alive: bool) -> FleetView:
    m = view.members[vid]
    if m.alive == alive:
        return view
    members = dict(view.members)
    members[vid] = replace(m, alive=alive)
    changes = view.changes
    if view.planned_at_ns >= 0:
        changes = changes + (f"{vid} {'joined' if alive else 'lost'}",)
        view = with_knowledge(view)
    return replace(view, members=members, changes=changes)


def with_change(view: FleetView, why: str) -> FleetView:
    """A re-plan is owed for ``why`` (a fleet change: new knowledge, so no back-off)."""
    return replace(with_knowledge(view), changes=view.changes + (why,))


def with_knowledge(view: FleetView) -> FleetView:
    """New knowledge (a fleet change, a new obstacle track): the back-off starts afresh."""
    return replace(view, failures=0, retry_at_ns=-1)


def backoff_interval(failures: int, base_ns: int, cap_ns: int) -> int:
    """How long (ns) after the last of ``failures`` failed re-plans in a row the next re-plan
    owed only to hazards waits: 0 for none, then ``base``, ``2 base``, ``4 base``, ... at most
    ``cap``."""
    if failures <= 0 or base_ns <= 0:
        return 0
    return int(min(cap_ns, base_ns * 2 ** min(failures - 1, 62)))


def with_failure(view: FleetView, stamp_ns: int, base_ns: int, cap_ns: int,
                 retry: str | None = None) -> FleetView:
    """The view after a failed re-plan at ``stamp_ns``: one more failure in a row, and the
    next hazard re-plan deferred by :func:`backoff_interval`; ``retry`` (a re-plan that found
    no safe plan) is owed again, once the back-off has run."""
    n = view.failures + 1
    changes = view.changes if retry is None else view.changes + (retry,)
    return replace(view, failures=n, retry_at_ns=stamp_ns + backoff_interval(n, base_ns, cap_ns),
                   settle_ns=-1, changes=changes)


def with_published(view: FleetView, stamp_ns: int, base_ns: int) -> FleetView:
    """A plan made at ``stamp_ns`` went out: a success once it holds for ``base``."""
    return replace(view, settle_ns=stamp_ns + base_ns)


def unsettled(view: FleetView, stamp_ns: int) -> bool:
    """Whether the last plan went out less than the back-off's base interval before."""
    return view.settle_ns >= 0 and stamp_ns < view.settle_ns


def with_settled(view: FleetView, stamp_ns: int) -> FleetView:
    """The last plan has held for the base interval by ``stamp_ns``: the failures are over."""
    if view.settle_ns < 0 or stamp_ns < view.settle_ns:
        return view
    return replace(view, failures=0, retry_at_ns=-1, settle_ns=-1)


def deferred(view: FleetView, stamp_ns: int) -> bool:
    """Whether the owed re-plan waits: the last re-plans failed and the back-off runs."""
    return bool(view.changes) and view.failures > 0 and stamp_ns < view.retry_at_ns


def with_hazards(view: FleetView, hazards: dict[str, str]) -> FleetView:
    """The view once ``hazards`` are known: key (one per vehicle, plan and obstacle track) ->
    why that plan is unsafe. Each new one is owed a re-plan at once; one already flagged is
    not owed again (a re-plan that found no way round does not repeat every round)."""
    new = [k for k in hazards if k not in view.flagged]
    if not new:
        return view
    return replace(view, flagged=view.flagged | frozenset(new),
                   changes=view.changes + tuple(hazards[k] for k in new))


def round_complete(view: FleetView, stamp_ns: int) -> bool:
    """True when every live member has reported a state stamped at or after ``stamp_ns``."""
    live = [m for m in view.members.values() if m.alive]
    return bool(live) and all(m.stamp_ns >= stamp_ns for m in live)


def plan_reason(view: FleetView, stamp_ns: int, replan_period_ns: int) -> str | None:
    """Why the coordinator should plan now (None: keep the current plan); an unsafe committed
    plan (:func:`with_hazards`) is one of the ``changes`` and comes before the periodic
    re-plan."""
    if not view.travelling():
        return None
    if view.planned_at_ns < 0:
        return "mission start"
    if view.changes:
        return None if deferred(view, stamp_ns) else "; ".join(view.changes)
    missing = set(view.travelling()) - view.planned_for
    if missing:
        return f"{', '.join(sorted(missing))} without a plan"
    if replan_period_ns > 0 and stamp_ns - view.planned_at_ns >= replan_period_ns:
        return "periodic re-plan"
    return None


def planned(view: FleetView, members: list[str], stamp_ns: int,
            consumed: int | None = None) -> FleetView:
    """The view once a plan for ``members`` at ``stamp_ns`` is out; the first ``consumed``
    changes (those known when planning began; all by default) are answered by it."""
    rest = () if consumed is None else view.changes[consumed:]
    return replace(view, planned_for=frozenset(members), planned_at_ns=stamp_ns, changes=rest)
