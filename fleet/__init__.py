"""The front door: the ``fleet`` command, scenario files, reports, plots and benchmarks."""

__version__ = "0.1.0"
