"""Which plan a vehicle follows: the atomic plan-update rule, pure.

A plan replaces the current one only when it is for this vehicle and newer: a higher
(epoch, sequence) pair than the one held, where the epoch is the coordinator's leadership term
(a standby that takes over starts a higher epoch) and the sequence counts plans within a term.
A newer plan whose ``valid_from`` lies in the future waits as pending until the sim clock gets
there; whatever arrives stale or for another vehicle is refused with a reason.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from protocols.messages import Plan


@dataclass(frozen=True, eq=False)
class PlanBook:
    vehicle: str
    current: Plan | None = None
    pending: Plan | None = None

    def version(self) -> tuple[int, int]:
        newest = self.pending or self.current
        return (newest.epoch, newest.sequence) if newest is not None else (-1, -1)


def offer(book: PlanBook, plan: Plan) -> tuple[PlanBook, str | None]:
    """The book after ``plan`` is offered, and why it was refused (None when taken)."""
    if plan.vehicle != book.vehicle:
        return book, f"plan for {plan.vehicle}, not {book.vehicle}"
    if (plan.epoch, plan.sequence) <= book.version():
        return book, (f"stale plan (epoch {plan.epoch}, sequence {plan.sequence}) after "
                      f"{book.version()}")
    if len(plan.path) < 2 or len(plan.times_ns) != len(plan.path):
        return book, "plan needs at least two points with one time each"
    return replace(book, pending=plan), None


def due(book: PlanBook, now_ns: int) -> tuple[PlanBook, bool]:
    """Promote the pending plan once the clock reaches its valid-from time; True if it did."""
    if book.pending is not None and now_ns >= book.pending.valid_from_ns:
        return replace(book, current=book.pending, pending=None), True
    return book, False
