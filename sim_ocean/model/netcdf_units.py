"""Units of a NetCDF current file, read and converted with cf-units (UDUNITS-2, the CF library).

Every velocity (u, v, w), the depth axis and a numeric time axis must carry a ``units``
attribute that UDUNITS understands and that is of the right kind (a speed, a length, a time or
a time reference); it is converted to SI (m s-1, m, s). A missing, unparseable or wrongly
dimensioned unit is refused with :class:`CurrentDataError` naming the variable and the unit
found. :class:`AssumedUnits` (the scenario's ``[ocean] assume_units``) states a unit for a
quantity in place of the file's attribute. cf-units is imported on first use (it takes about
0.2 s, and every process that reads a scenario imports this module for :class:`AssumedUnits`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import re

import numpy as np

_REFERENCE = re.compile(r"\s+(?:since|after|from|ref)\s+", re.IGNORECASE)
VELOCITY = "velocity"
DEPTH = "depth"
TIME = "time"
HORIZONTAL = "horizontal"
QUANTITIES = (VELOCITY, DEPTH, TIME, HORIZONTAL)
SI = {VELOCITY: "m s-1", DEPTH: "m", TIME: "s", HORIZONTAL: "m"}
_KIND = {VELOCITY: "a speed such as 'm s-1', 'cm s-1' or 'knots'",
         DEPTH: "a length such as 'm' or 'km'",
         TIME: "a time such as 's', 'hours' or 'hours since 2024-01-01'",
         HORIZONTAL: "a length such as 'm' or 'km'"}


class CurrentDataError(ValueError):
    """The dataset holds no recognisable currents, or they cannot be put on a grid."""


@dataclass(frozen=True)
class AssumedUnits:
    """Units stated by the user for each quantity, in place of the file's ``units`` attributes.

    Parameters
    ----------
    velocity, depth, time, horizontal : str, optional
        UDUNITS strings for u/v/w, the depth axis, a numeric time axis and projected x/y axes.
    """

    velocity: str | None = None
    depth: str | None = None
    time: str | None = None
    horizontal: str | None = None

    def get(self, quantity: str) -> str | None:
        return getattr(self, quantity)


def unit_problem(quantity: str, text: str) -> str | None:
    """Why ``text`` is not a unit of ``quantity`` (None when it is one)."""
    if not text.strip():
        return f"a unit: {_KIND[quantity]}"
    import cf_units
    try:
        unit = cf_units.Unit(text)
    except ValueError:
        return f"a UDUNITS unit ({_KIND[quantity]})"
    if quantity == TIME and unit.is_time_reference():
        return None
    if not unit.is_convertible(SI[quantity]):
        return f"{_KIND[quantity]} (convertible to {SI[quantity]})"
    return None


def to_si(values: np.ndarray, name: str, attrs: Mapping, quantity: str,
          assumed: AssumedUnits | None = None, missing: str | None = None) -> np.ndarray:
    """``values`` of variable ``name`` converted from its unit to SI.

    Parameters
    ----------
    values : ndarray
        The variable's numbers.
    name : str
        The variable's name (for the error).
    attrs : mapping
        Its attributes (``units`` is read).
    quantity : str
        One of :data:`QUANTITIES`.
    assumed : AssumedUnits, optional
        A unit the user stated, used instead of the attribute.
    missing : str, optional
        The unit to take when there is no attribute and none assumed; without it that is an
        error.

    Returns
    -------
    ndarray
        The values in SI (for a time reference ``U since E``: seconds, as differences keep).

    Raises
    ------
    CurrentDataError
        Naming the variable and the unit found when it is missing or not of that quantity.
    """
    stated = assumed.get(quantity) if assumed is not None else None
    text = stated if stated is not None else attrs.get("units")
    where = f"[ocean] assume_units.{quantity}" if stated is not None else "its units attribute"
    if text is None or not str(text).strip():
        if missing is not None:
            text = missing
        else:
            raise CurrentDataError(
                f"variable {name!r} has no units ({quantity}: expected {_KIND[quantity]}); "
                f"state it with [ocean] assume_units.{quantity}")
    text = str(text)
    problem = unit_problem(quantity, text)
    if problem is not None:
        raise CurrentDataError(f"variable {name!r} has unit {text!r} ({where}): expected "
                               f"{problem}; state it with [ocean] assume_units.{quantity}")
    import cf_units
    unit = cf_units.Unit(text)
    a = np.asarray(values, dtype=float)
    if unit.is_time_reference():
        # 'U since EPOCH': the numbers count U from the epoch; differences are durations in U.
        unit = cf_units.Unit(_REFERENCE.split(text, maxsplit=1)[0].strip())
    return np.asarray(unit.convert(a, cf_units.Unit(SI[quantity])), dtype=float)
