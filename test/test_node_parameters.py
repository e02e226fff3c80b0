"""Every node parameter is in its params file with its default, and in the user guide (docs/guide/)."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from drone_energy.nodes.belief_node import PARAMETERS as BELIEF_PARAMETERS
from drone_energy.nodes.mavlink_bridge import PARAMETERS as BRIDGE
from sim.sim_node import PARAMETERS as SIM_PARAMETERS

REPO = Path(__file__).resolve().parent.parent
BRIDGE_PARAMETERS = BRIDGE


@pytest.mark.parametrize(("params", "file"), [(BELIEF_PARAMETERS, "belief_node.yaml"), (SIM_PARAMETERS, "sim_node.yaml"),
                                              (BRIDGE_PARAMETERS, "mavlink_bridge.yaml")])
def test_params_file_mirrors_the_declared_parameters(params, file):
    doc = yaml.safe_load((REPO / "config" / file).read_text())
    assert doc["/**"]["ros__parameters"] == {q.name: q.default for q in params}
    guide = "".join((REPO / "docs" / "guide" / page).read_text() for page in ("runtime.md", "mavlink.md"))
    for q in params:
        assert q.description and f"| `{q.name}` |" in guide, q.name
