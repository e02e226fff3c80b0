"""rclpy nodes: thin shells around the core (adapt the message, call the core, publish).

Every node is built with the one recipe of `drone_energy.nodes.recipe` (typed parameter table,
validation, run, shut down); `run_node` and `freeze_startup_objects` are re-exported here.
"""

from drone_energy.nodes.recipe import freeze_startup_objects, run_node

__all__ = ["freeze_startup_objects", "run_node"]
