"""Options shared by several subcommands; the loading itself is `drone_energy.config` (core)."""

from __future__ import annotations

import argparse
from typing import Any

from drone_energy.config import load_file
from drone_energy.model import ModelParams


def add_config_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", metavar="F", help="YAML config with a model: section (default: embedded defaults)")


def load(args: argparse.Namespace) -> tuple[ModelParams, dict[str, Any]]:
    """Model parameters and solver options from --config (defaults where absent)."""
    return load_file(args.config)
