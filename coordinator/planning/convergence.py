"""The stopping rule of (3-41): the weighted average relative change of the best fitness."""

from __future__ import annotations

from collections.abc import Sequence

STOP_WINDOW = 20
STOP_TOLERANCE = 1e-6


def weighted_change(history: Sequence[float], window: int = STOP_WINDOW) -> float | None:
    """E = sum_{i=1..window} |F_{I-i} - F_{I-i-1}| / |F_{I-i}| * 0.5^(i-1), (3-41).

    ``history`` is the best fitness after each iteration, newest last; None until it holds
    window + 1 values.
    """
    if len(history) < window + 1:
        return None
    total = 0.0
    for i in range(1, window + 1):
        newer = history[-i]
        older = history[-i - 1]
        if newer != 0.0:
            total += abs((newer - older) / newer) * 0.5 ** (i - 1)
    return total


def converged(history: Sequence[float], tolerance: float = STOP_TOLERANCE,
              window: int = STOP_WINDOW) -> bool:
    """True once the weighted change (3-41) falls below ``tolerance``."""
    e = weighted_change(history, window)
    return e is not None and e < tolerance
