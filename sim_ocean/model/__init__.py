"""Layer 2, the world model: pure functions on numpy arrays and frozen dataclasses.

Currents (analytic Lamb vortices, gridded, NetCDF), vehicle kinematics in a current, obstacles,
moving targets and terrain. The simulator and the planner both use this one model.
"""
