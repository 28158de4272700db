"""The simulated ocean: the pure world model (``sim_ocean.model``) and, later, its process shell."""
