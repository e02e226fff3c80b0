"""Options and loaders shared by several subcommands."""

from __future__ import annotations

import argparse
from typing import Any

from drone_energy.errors import ConfigError
from drone_energy.model import ModelParams, load_config

SOLVER_KEYS = {"dx": float, "x_min": float, "x_max": float, "miss_levels": int}


def add_config_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", metavar="F", help="YAML config with a model: section (default: embedded defaults)")


def load(args: argparse.Namespace) -> tuple[ModelParams, dict[str, Any]]:
    """Model parameters and solver options from --config (defaults where absent)."""
    return load_file(args.config)


def load_file(path: str | None) -> tuple[ModelParams, dict[str, Any]]:
    """Model parameters and solver options from a config file (None or "": the embedded defaults)."""
    path = path or None
    data = load_config(path)
    where = f"{path}: " if path else ""
    params = ModelParams.from_mapping(data.get("model"), where=f"{where}model")
    solver = data.get("solver") or {}
    if not isinstance(solver, dict):
        raise ConfigError(f"{where}solver: expected a mapping")
    options: dict[str, Any] = {}
    for key, value in solver.items():
        if key not in SOLVER_KEYS:
            raise ConfigError(f"{where}solver.{key}: unknown key (known: {', '.join(SOLVER_KEYS)})")
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{where}solver.{key}: expected a number, got {value!r}")
        options[key] = SOLVER_KEYS[key](value)
    if options.get("dx", 1.0) <= 0:
        raise ConfigError(f"{where}solver.dx: must be > 0 (got {options['dx']})")
    return params, options
