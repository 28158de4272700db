"""A SIGTERM that arrives while a component is still starting up (importing numpy, numba,
zenoh) must stop it cleanly, not kill it: :func:`install` notes the request until the
component's event loop takes over signal handling (``fleet.components.serve``)."""

from __future__ import annotations

import signal

requested: list[int] = []


def _note(signum, frame) -> None:
    requested.append(signum)


def install(*signals: int) -> None:
    """Note ``signals`` (default SIGTERM) instead of acting on them."""
    for sig in signals or (signal.SIGTERM,):
        signal.signal(sig, _note)
