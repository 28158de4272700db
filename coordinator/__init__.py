"""The fleet coordinator: pure planning (``coordinator.planning``) and, later, its process shell."""
