"""A SIGTERM that arrives while a component is still starting up (importing numpy, numba,
zenoh) must stop it cleanly, not kill it: :func:`install` notes the request until the
component's event loop takes over signal handling (``fleet.components.serve``)."""

from __future__ import annotations

import signal

requested: list[int] = []


def _note(signum, frame) -> None:
    requested.append(signum)


def install() -> None:
    signal.signal(signal.SIGTERM, _note)
