"""Research studies above the front door: Monte Carlo comparisons, the thesis reproduction and
the re-planning study."""
