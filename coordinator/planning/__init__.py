"""Layer 3, planning: pure functions on numpy arrays, frozen dataclasses and an explicit
``numpy.random.Generator``. No I/O, no clock, no global random state.
"""
