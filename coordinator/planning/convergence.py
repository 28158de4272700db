"""The stopping rule of (3-41): the weighted average relative change of the best fitness."""

from __future__ import annotations

from collections.abc import Sequence

STOP_WINDOW = 20
STOP_TOLERANCE = 1e-6


def weighted_change(history: Sequence[float], window: int = STOP_WINDOW) -> float | None:
    """The weighted average relative change of the best fitness, (3-41).

    E = sum_{i=1..window} |F_{I-i} - F_{I-i-1}| / |F_{I-i}| * 0.5^(i-1).

    Parameters
    ----------
    history : sequence of float
        The best fitness after each iteration, newest last.
    window : int
        Iterations the average spans.

    Returns
    -------
    float or None
        E, or None while ``history`` holds fewer than window + 1 values.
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
    """Whether the stopping rule (3-41) fires.

    Parameters
    ----------
    history : sequence of float
        The best fitness after each iteration, newest last.
    tolerance : float
        The rule fires when the weighted change falls below it.
    window : int
        Iterations the average spans.

    Returns
    -------
    bool
        True once the weighted change of :func:`weighted_change` is below ``tolerance``.
    """
    e = weighted_change(history, window)
    return e is not None and e < tolerance
