"""The wire's time base: integer nanoseconds of simulation time (DESIGN.md section 2)."""

from __future__ import annotations

NS = 1_000_000_000
"""Nanoseconds per second: ``stamp_ns / NS`` is seconds, ``round(t * NS)`` a wire stamp."""
