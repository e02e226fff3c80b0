"""Learning on the core (torch allowed here, never in the core): environments, DDPG, export."""

from drone_energy.learn.env import ENV_ID, register

register()

__all__ = ["ENV_ID", "register"]
