"""Configuration in the core: the share directory lookup and load_file (the CLI, nodes and swarm use it)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from drone_energy import config
from drone_energy.errors import ConfigError
from drone_energy.model import ModelParams


def test_share_dir_is_the_checkout_then_the_ament_index_then_sys_prefix(tmp_path, monkeypatch):
    assert config.share_dir() == config.CHECKOUT  # tests run from the checkout
    monkeypatch.setattr(config, "CHECKOUT", tmp_path / "no_checkout")
    prefix = tmp_path / "install"
    (prefix / "share" / "ament_index" / "resource_index" / "packages").mkdir(parents=True)
    (prefix / "share" / "ament_index" / "resource_index" / "packages" / "drone_energy").write_text("")
    (prefix / "share" / "drone_energy").mkdir()
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(prefix))
    assert config.share_dir() == prefix / "share" / "drone_energy"
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path / "elsewhere"))
    assert config.share_dir() == Path(sys.prefix) / "share" / "drone_energy"
    monkeypatch.delenv("AMENT_PREFIX_PATH")
    assert config.share_dir() == Path(sys.prefix) / "share" / "drone_energy"


def test_load_file_reads_model_and_solver_sections(tmp_path):
    assert config.load_file(None) == config.load_file("") == (ModelParams(), config.load_config()["solver"])
    f = tmp_path / "c.yaml"
    f.write_text("model:\n  horizon: 10\nsolver:\n  dx: 0.5\n  miss_levels: 3\n")
    params, options = config.load_file(str(f))
    assert params == ModelParams(horizon=10) and options == {"dx": 0.5, "miss_levels": 3}
    assert isinstance(options["miss_levels"], int)
    for text, where in [("solver:\n  speed: 1\n", "solver.speed: unknown key"),
                        ("solver:\n  dx: true\n", "solver.dx: expected a number"),
                        ("solver: 3\n", "solver: expected a mapping"),
                        ("model:\n  horizon: -1\n", "model.horizon")]:
        f.write_text(text)
        with pytest.raises(ConfigError, match=where):
            config.load_file(str(f))
