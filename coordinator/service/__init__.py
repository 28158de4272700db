"""Layer 4: the coordinator process (a shell around coordinator.planning)."""
