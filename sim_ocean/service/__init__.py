"""Layer 4: the simulated ocean process (a shell around sim_ocean.model)."""
