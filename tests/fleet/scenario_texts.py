"""Scenario texts shared by the command-line tests (imported as ``scenario_texts``, as
``tests/services`` imports ``fuzz_receivers``)."""

from __future__ import annotations


def crossing(name: str, obstacles: tuple[tuple[float, float, float], ...], population: int,
             iterations: int, samples: int) -> str:
    """A tiny single-AUV crossing of a weak four-vortex 5 x 5 km field, from (500, 500) to a
    fixed point (4500, 4400), past ``obstacles`` (x, y, sigma), with a small swarm."""
    blocks = "".join(f"[[obstacles]]\nposition = [{x}, {y}]\nsigma = {sigma}\n\n"
                     for x, y, sigma in obstacles)
    return f"""
name = "{name}"
seed = 5

[ocean]
size = [5000.0, 5000.0]
grid = [30, 30]
vortices = 4
peak_speed = [0.1, 0.3]

{blocks}[[vehicles]]
id = "auv1"
kind = "auv"
start = [500.0, 500.0]
speed = 1.5

[rendezvous]
scheme = "fixed"
point = [4500.0, 4400.0]

[planner]
population = {population}
iterations = {iterations}
control_points = 6
samples = {samples}
"""
