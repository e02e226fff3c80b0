"""Errors that the CLI and the nodes report as one line, without a traceback."""


class DroneEnergyError(Exception):
    """Base class: a problem the user can fix (bad config, bad file, bad input)."""


class ConfigError(DroneEnergyError):
    """A configuration value is missing, unknown or out of range."""


class PolicyFileError(DroneEnergyError):
    """A policy or artifact file is corrupted, of an unknown format or for other parameters."""
