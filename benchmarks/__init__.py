"""Benchmarks of speed and quality (``fleet bench``): the planner, the runtime and the logs."""
