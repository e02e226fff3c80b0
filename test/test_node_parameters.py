"""Every node parameter is in its params file with its default, and in the README."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from drone_energy.nodes.belief_node import PARAMETERS as BELIEF
from drone_energy.nodes.mavlink_bridge import PARAMETERS as BRIDGE
from sim.sim_node import PARAMETERS as SIM

REPO = Path(__file__).resolve().parent.parent


def triples(table) -> tuple:
    """(name, default, description) of a recipe table (drone_energy.nodes.recipe.Param) or a name -> pair dict."""
    if isinstance(table, dict):
        return tuple((name, default, text) for name, (default, text) in table.items())
    return tuple((p.name, p.default, p.description) for p in table)


BELIEF_PARAMETERS, SIM_PARAMETERS, BRIDGE_PARAMETERS = triples(BELIEF), triples(SIM), triples(BRIDGE)


@pytest.mark.parametrize(("params", "file"), [(BELIEF_PARAMETERS, "belief_node.yaml"), (SIM_PARAMETERS, "sim_node.yaml"),
                                              (BRIDGE_PARAMETERS, "mavlink_bridge.yaml")])
def test_params_file_mirrors_the_declared_parameters(params, file):
    doc = yaml.safe_load((REPO / "config" / file).read_text())
    assert doc["/**"]["ros__parameters"] == {name: default for name, default, _ in params}
    readme = (REPO / "README.md").read_text()
    section = readme[readme.index("## ROS 2 runtime"):]
    for name, _, description in params:
        assert description and f"| `{name}` |" in section, name
