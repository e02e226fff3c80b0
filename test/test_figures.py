"""`drone-energy figures`: the policy-structure plot and the trajectory plot from a mission record."""

import json

import numpy as np

from drone_energy.cli import main
from drone_energy.evaluate import draw, simulate
from drone_energy.figures import load_mission, mission_record
from drone_energy.model import ModelParams
from drone_energy.policies import StaticPolicy


def test_figures_from_a_mission_record(tmp_path, capsys):
    p = ModelParams()
    costs, _, tr = simulate(p, StaticPolicy(25, 60), draw(p, 3, seed=4), keep=True)
    reading = tr.reading.copy()
    reading[1, 7] = np.nan  # a missed reading is stored as null and plotted as a gap
    doc = mission_record(p, "static:25,60", 4, reading, tr.mean, tr.var, tr.action, costs, level=tr.level)
    mission = tmp_path / "mission.json"
    mission.write_text(json.dumps(doc))
    assert load_mission(mission)["drones"][1]["reading"][7] is None
    assert main(["figures", "--out", str(tmp_path), "--mission", str(mission), "--drone", "1"]) == 0
    out = capsys.readouterr().out
    assert "DDPG actors" in out  # present or absent, the command says which
    for name in ("policy_structure.png", "mission_trajectory.png"):
        assert (tmp_path / name).stat().st_size > 20_000
    assert main(["figures", "--out", str(tmp_path), "--mission", str(mission), "--drone", "3"]) == 2
