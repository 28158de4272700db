"""Layer 1, the wire: key expressions, message types, codecs and frame conversions.

Everything that crosses a process boundary is defined here; it imports third-party code only.
"""
