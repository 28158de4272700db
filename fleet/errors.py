"""The front door's bad-input errors (under ``protocols.errors``): exit 2 with a one-line reason."""

from __future__ import annotations

from protocols.errors import BadInput


class FleetInputError(BadInput):
    """Bad input from the user (a scenario, a flag, a data file): exit code 2."""


class ScenarioError(FleetInputError):
    """A scenario key is missing, unknown, of the wrong type or out of range."""

    def __init__(self, source: str, key: str, value: object, expected: str) -> None:
        self.source = source
        self.key = key
        self.value = value
        self.expected = expected
        shown = "(missing)" if value is _MISSING else repr(value)
        super().__init__(f"{source}: {key} = {shown}: expected {expected}")


class _Missing:
    def __repr__(self) -> str:
        return "(missing)"


_MISSING = _Missing()
