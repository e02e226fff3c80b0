"""`drone-energy figures`: the policy-structure plot and the trajectory plot from a mission record."""

import json

import numpy as np

from drone_energy.cli import main
from drone_energy.commands import figures as figures_command
from drone_energy.config import share_dir
from drone_energy.evaluate import draw, simulate
from drone_energy.figures import load_mission, mission_record, mission_trajectory
from drone_energy.model import ModelParams
from drone_energy.policies import StaticPolicy, policy_from_spec

SHIPPED = sorted(d.name for d in (share_dir() / "config" / "policies").iterdir() if (d / "actor.json").is_file())


def _mission(tmp_path, spec: str, policy) -> tuple:
    p = ModelParams()
    costs, _, tr = simulate(p, policy, draw(p, 3, seed=4), keep=True)
    reading = tr.reading.copy()
    reading[1, 7] = np.nan  # a missed reading is stored as null and plotted as a gap
    doc = mission_record(p, spec, 4, reading, tr.mean, tr.var, tr.action, costs, level=tr.level)
    mission = tmp_path / "mission.json"
    mission.write_text(json.dumps(doc))
    return mission, doc, tr


def test_figures_from_a_mission_record(tmp_path, capsys):
    mission, _, _ = _mission(tmp_path, "static:25,60", StaticPolicy(25, 60))
    assert load_mission(mission)["drones"][1]["reading"][7] is None
    assert main(["figures", "--out", str(tmp_path), "--mission", str(mission), "--drone", "1"]) == 0
    out = capsys.readouterr().out
    # The checkout ships actors: every one of them is found, loaded and named (none skipped).
    assert len(SHIPPED) >= 2
    root = share_dir() / "config" / "policies"
    assert f"DDPG actors (found under {root}): " + ", ".join(f"DDPG {n}" for n in SHIPPED) in out, out
    assert "skipped" not in out and "exact DP only" not in out
    for name in ("policy_structure.png", "mission_trajectory.png"):
        assert (tmp_path / name).stat().st_size > 20_000
    assert main(["figures", "--out", str(tmp_path), "--mission", str(mission), "--drone", "3"]) == 2


def test_figures_without_actors_says_so(tmp_path, capsys, monkeypatch):
    empty = tmp_path / "share"
    (empty / "config" / "policies").mkdir(parents=True)
    monkeypatch.setattr(figures_command, "share_dir", lambda: empty)  # a package installed without actors
    mission, _, _ = _mission(tmp_path, "static:25,60", StaticPolicy(25, 60))
    assert main(["figures", "--out", str(tmp_path), "--mission", str(mission)]) == 0
    out = capsys.readouterr().out
    assert f"DDPG actors: none under {empty / 'config' / 'policies'}; the structure figure shows the exact DP only" in out


def test_trajectory_shows_the_threshold_of_the_policy_flown(tmp_path, dp_table):
    # A mission flown with the risk-constrained table shows that table's s_t, not the paper objective's.
    p = ModelParams()
    dp = policy_from_spec(str(dp_table), p)
    risk = policy_from_spec("risk:0.001", p)
    _, doc, tr = _mission(tmp_path, "risk:0.001", risk)
    shown = mission_trajectory(doc, tmp_path / "risk.png", 0, dp)
    want, _ = risk.thresholds(np.arange(p.horizon), tr.var[0])
    assert shown.tolist() == want.tolist()
    dp_s, _ = dp.thresholds(np.arange(p.horizon), tr.var[0])
    assert np.all(shown > dp_s + 2)  # the constraint raises s_t by several points: the two are told apart
    # A static rule draws its LOW; an actor (no thresholds) falls back to the table given.
    _, doc, _ = _mission(tmp_path, "static:25,60", StaticPolicy(25, 60))
    assert mission_trajectory(doc, tmp_path / "static.png", 0, dp).tolist() == [25.0] * p.horizon
    doc["policy"] = f"actor:{share_dir() / 'config' / 'policies' / SHIPPED[0]}"
    assert mission_trajectory(doc, tmp_path / "actor.png", 0, dp).tolist() == dp_s.tolist()
