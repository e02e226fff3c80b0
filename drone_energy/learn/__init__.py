"""Learning on the core (torch allowed here, never in the core): environments, DDPG, export.

Importing this package has no side effect: call `drone_energy.learn.env.register()` to make
`gym.make(ENV_ID)` work.
"""

from drone_energy.learn.env import ENV_ID, register

__all__ = ["ENV_ID", "register"]
