"""drone_energy: onboard energy management for drone swarms.

The core (model, belief, solver, policies, evaluate, onboard) imports numpy,
scipy and pyyaml only; ROS lives in drone_energy.nodes, msg_adapters and sim.
"""

__version__ = "0.1.0"
