"""Configuration files (core, no ROS): where they live, the YAML reading and the sections the core reads.

`load_file` is what the CLI's `--config`, the nodes' `config` parameter and the swarm runner
all call: the `model:` section as `ModelParams` and the `solver:` section as keyword options
of `solver.solve_exact`. Errors are one-line `ConfigError`s naming the file and the key.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import yaml

from drone_energy.errors import ConfigError
from drone_energy.model import ModelParams

PACKAGE = "drone_energy"
CHECKOUT = Path(__file__).resolve().parent.parent


def package_share(package: str) -> Path:
    """share/<package> of an installed package: the ament index's answer (`ament_index_python`, the
    lookup `ros2 run` uses: AMENT_PREFIX_PATH's prefixes with the package's index marker), else
    sys.prefix/share/<package> (a venv used without AMENT_PREFIX_PATH, or without the index)."""
    try:  # pure Python, no ROS runtime; comes with the ROS wheels, optional for the core
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    except ImportError:
        return Path(sys.prefix) / "share" / package
    try:
        return Path(get_package_share_directory(package))
    except (PackageNotFoundError, OSError):  # OSError: AMENT_PREFIX_PATH unset
        return Path(sys.prefix) / "share" / package


def share_dir() -> Path:
    """Where config/ lives: the source checkout, else the package's share directory (`package_share`)."""
    if (CHECKOUT / "config" / "default.yaml").is_file():
        return CHECKOUT
    return package_share(PACKAGE)


DEFAULT_CONFIG = share_dir() / "config" / "default.yaml"

#: The `solver:` keys and their types (keyword options of `solver.solve_exact`).
SOLVER_KEYS = {"dx": float, "x_min": float, "x_max": float, "miss_levels": int}


def load_config(path: str | Path | None = None) -> dict[str, Any]:
    """Read a YAML config file (default: the embedded defaults) as a mapping."""
    path = Path(path) if path is not None else DEFAULT_CONFIG
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read config ({exc.strerror or exc})") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        line = getattr(getattr(exc, "problem_mark", None), "line", None)
        at = f" at line {line + 1}" if line is not None else ""
        raise ConfigError(f"{path}: not valid YAML{at}") from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping at the top level")
    return data


def load_params(path: str | Path | None = None) -> ModelParams:
    """The `model:` section of a config file as validated parameters."""
    data = load_config(path)
    where = f"{path}: model" if path is not None else "model"
    return ModelParams.from_mapping(data.get("model"), where=where)


def solver_options(section: Any, where: str = "") -> dict[str, Any]:
    """The `solver:` section (None: empty) as checked keyword options; `where` prefixes errors."""
    solver = section or {}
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
    return options


def load_file(path: str | Path | None) -> tuple[ModelParams, dict[str, Any]]:
    """Model parameters and solver options from a config file (None or "": the embedded defaults)."""
    path = path or None
    data = load_config(path)
    where = f"{path}: " if path else ""
    return ModelParams.from_mapping(data.get("model"), where=f"{where}model"), solver_options(data.get("solver"), where)
