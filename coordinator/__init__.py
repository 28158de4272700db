"""The fleet coordinator: pure planning (``coordinator.planning``) and its process shell
(``coordinator.service``)."""
