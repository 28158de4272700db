"""Scenario files (TOML, DESIGN.md section 3; the keys in scenarios/README.md).

- :mod:`fleet.scenario.table`: a TOML table read key by key, every value checked.
- :mod:`fleet.scenario.reader`: :func:`~fleet.scenario.reader.load_scenario`, the whole file.
- :mod:`fleet.scenario.specs`: what the file says (:class:`~fleet.scenario.specs.Scenario`).
- :mod:`fleet.scenario.world`: the world it describes
  (:func:`~fleet.scenario.world.build_world`).
- :mod:`fleet.scenario.studies`: the ``[montecarlo]`` and ``[replanning]`` study tables.
"""
