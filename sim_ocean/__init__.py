"""The simulated ocean: the pure world model (``sim_ocean.model``), the world model on the wire
(``sim_ocean.wire``) and the simulator process (``sim_ocean.service``)."""
