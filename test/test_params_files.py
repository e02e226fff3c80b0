"""The shipped params files (config/<node>.yaml) are the ones drone_energy.nodes.params_files generates from the
nodes' parameter tables, and every node with a table has one.

That the running nodes declare what the files say is test_node_parameters.py's (it asks the real processes);
here the files are compared with the tables, byte for byte, and read back.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from drone_energy.nodes.params_files import CONFIG, NODES, render, yaml_value

REPO = Path(__file__).resolve().parent.parent


@pytest.mark.parametrize("name", sorted(NODES))
def test_the_shipped_params_file_is_the_generated_one(name):
    shipped = REPO / "config" / f"{name}.yaml"
    assert shipped.is_file(), f"{shipped} missing: python -m drone_energy.nodes.params_files"
    assert shipped.read_text() == render(name), f"{shipped} is stale: python -m drone_energy.nodes.params_files"


@pytest.mark.parametrize("name", sorted(NODES))
def test_a_params_file_reads_back_as_its_table(name):
    doc = yaml.safe_load(render(name))
    assert list(doc) == ["/**"]
    values = doc["/**"]["ros__parameters"]
    table = {p.name: p.default for p in NODES[name].table}
    assert list(values) == list(table)
    for key, default in table.items():
        assert type(values[key]) is type(default) and values[key] == default, key
        if isinstance(default, list):
            assert [type(x) for x in values[key]] == [type(x) for x in default], key


def test_literals_keep_their_type():
    for v in (True, 0, -3, 1.0, 1e-05, 2.5e20, "", "true", "1", "it's", "a: b", [""], [1.0, 2.0], ["x", "y"]):
        back = yaml.safe_load(f"k: {yaml_value(v)}")["k"]
        assert type(back) is type(v) and back == v, (v, yaml_value(v))
    with pytest.raises(ValueError):
        yaml_value(float("nan"))


def test_every_node_with_a_parameter_table_has_a_params_file():
    """A module of drone_energy/nodes/ or sim/ that defines PARAMETERS is a node: it is in NODES."""
    defining = set()
    for f in [*(REPO / "drone_energy" / "nodes").glob("*.py"), *(REPO / "sim").glob("*.py")]:
        for node in ast.parse(f.read_text()).body:
            targets = [node.target] if isinstance(node, ast.AnnAssign) else getattr(node, "targets", [])
            if any(isinstance(t, ast.Name) and t.id == "PARAMETERS" for t in targets):
                defining.add(f.stem)
    assert "recipe" not in defining and len(defining) >= 5, defining
    assert defining == set(NODES)


def test_check_finds_a_stale_file_and_the_writer_fixes_it(tmp_path):
    run = [sys.executable, "-m", "drone_energy.nodes.params_files", "--out", str(tmp_path)]
    assert subprocess.run([*run, "--check"], capture_output=True, text=True, timeout=120).returncode == 1  # none yet
    assert subprocess.run(run, capture_output=True, text=True, timeout=120).returncode == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(f"{n}.yaml" for n in NODES)
    assert subprocess.run([*run, "--check"], capture_output=True, text=True, timeout=120).returncode == 0
    edited = tmp_path / "sim_node.yaml"
    edited.write_text(edited.read_text() + "    # a comment typed by hand\n")
    out = subprocess.run([*run, "--check"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 1 and "sim_node.yaml" in out.stderr
    assert CONFIG == REPO / "config"
