"""The one exception root of the fleet's code, and the wire layer's errors under it.

Every error this project raises on purpose derives from :class:`ProtocolError`, so that a
caller can catch the project's errors apart from Python's own. The front door turns
:class:`BadInput` into exit code 2 with a one-line reason.
"""

from __future__ import annotations


class ProtocolError(Exception):
    """Root of every error the fleet's packages raise."""


class MessageRejected(ProtocolError):
    """A payload that is not a valid message; ``reason`` says what was wrong."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


class LogError(ProtocolError):
    """A log that cannot be read (missing, truncated, corrupt)."""


class TransportError(ProtocolError):
    """The Zenoh session could not be opened (a bad endpoint, nobody listening)."""


class BadInput(ProtocolError):
    """Input a command refuses (a flag, a file, a request that clashes with the bus): exit 2."""
