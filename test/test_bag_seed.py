"""Replay-buffer seeding from a recorded bag: the transitions are the env's, training runs from them."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from drone_energy.actor_runtime import charge_from_output, load_actor, output_for_charge
from drone_energy.cli import main
from drone_energy.evaluate import Draws
from drone_energy.learn.bag_seed import episodes_from_missions, seeding_from_bags
from drone_energy.learn.env import BatchEnv
from drone_energy.mission import load, missions
from drone_energy.model import ModelParams

P = ModelParams()
SAMPLE = Path(__file__).resolve().parent.parent / "bags" / "sample_4drones_seed1"


def test_sS_mapping_charges_below_u_s_up_to_the_larger_output():
    mean = np.array([10.0, 30.0, 50.0, 19.0])
    u = np.array([[0.2, 0.1], [0.4, 0.6], [0.3, 0.9], [0.2, 0.18]])
    # 10 < 20: up to max(20, 10); 30 < 40: up to 60; 50 >= 30: none; 19 < 20: up to 20 (threshold: none)
    np.testing.assert_array_equal(charge_from_output("sS", mean, u), [10.0, 30.0, 0.0, 1.0])
    assert charge_from_output("threshold", mean, u)[3] == 0.0


@pytest.mark.parametrize("mapping", ["target", "threshold", "sS"])
def test_output_for_charge_round_trips(mapping):
    rng = np.random.default_rng(0)
    mean = rng.uniform(0, 100, 1000)
    charge = np.where(rng.random(1000) < 0.5, 0.0, rng.uniform(0, 1, 1000) * (100 - mean))
    u = output_for_charge(mapping, mean, charge)
    assert u.shape == (1000, 1 if mapping == "target" else 2) and (u >= 0).all() and (u <= 1).all()
    back = charge_from_output(mapping, mean, u)
    np.testing.assert_allclose(back, charge, rtol=0, atol=1e-9)
    assert (back[charge == 0] == 0).all()  # "no charge" comes back exactly


@pytest.mark.parametrize("mode", ["mean_time", "history"])
def test_bag_transitions_are_what_the_env_gives_for_the_recorded_mission(mode):
    """Draws rebuilt from the recorded truth make BatchEnv fly the recorded missions: same
    observations, and costs equal to the recorded ones and to the bag seeding's."""
    mapping = "threshold"
    seeding = seeding_from_bags([SAMPLE], P, mode, mapping)
    assert len(seeding.used) == 4 and not seeding.skipped and seeding.transitions == 4 * P.horizon
    (ep,) = seeding.episodes
    ms = [m for log in load([SAMPLE]).values() for m in missions(log)]
    level = np.array([[t["level"] for t in m.truth] for m in ms])
    reading = np.array([m.readings() for m in ms])
    charge = np.array([m.charges() for m in ms])
    recorded_cost = np.array([[t["cost"] for t in m.truth] for m in ms])
    assert (charge > 0).any() and (level[:, 1:] > 0).all()
    consumption = np.full_like(level, P.mean_consumption)  # the last step's D is not recorded
    consumption[:, :-1] = level[:, :-1] + charge[:, :-1] - level[:, 1:]
    draws = Draws(level[:, 0].copy(), consumption, reading - level)
    env = BatchEnv(P, mode, mapping)
    obs = env.reset(4, seed=0, draws=draws)
    for t in range(P.horizon):
        np.testing.assert_allclose(ep.obs[:, t], obs, rtol=0, atol=1e-9)
        np.testing.assert_allclose(ep.ref[:, t], env.belief.mean / 100, rtol=0, atol=1e-9)
        obs, cost, a = env.step(ep.u[:, t])
        np.testing.assert_allclose(a, charge[:, t], rtol=0, atol=1e-9)
        if t < P.horizon - 1:
            np.testing.assert_allclose(cost, ep.cost[:, t], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(ep.cost, recorded_cost, rtol=1e-9, atol=1e-9)
    assert obs is None and ep.complete


def test_train_from_a_bag_end_to_end(tmp_path, capsys):
    out = tmp_path / "seeded"
    args = ["train", "--obs", "mean_time", "--episodes", "64", "--seed", "3", "--out", str(out), "--no-progress",
            "--seed-from-bag", str(SAMPLE)]
    assert main(args) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    summary = json.loads(lines[-1])
    assert summary["seeded_transitions"] == 4 * P.horizon and summary["episodes"] == 64
    actor = load_actor(out, expect=P)
    assert actor.manifest["training"]["seeded_transitions"] == 200
    assert actor.manifest["training_seed_bags"]["bags"] == [str(SAMPLE)]
    assert len(actor.manifest["training_seed_bags"]["missions"]) == 4


def test_unusable_missions_are_skipped_with_a_reason(tmp_path, capsys):
    m0, m1, m2, m3 = [m for log in load([SAMPLE]).values() for m in missions(log)]
    ms = [replace(m0, truth=[]), replace(m1, beliefs=m1.beliefs[:10] + m1.beliefs[11:]),
          replace(m2, beliefs=m2.beliefs[:30]), m3]
    s = episodes_from_missions(ms, P, "mean", "target")
    assert "ground truth" in s.skipped["/drone_0#0"] and "missing" in s.skipped["/drone_1#0"]
    assert s.used == ["/drone_2#0", "/drone_3#0"]
    # the truncated mission gives the 29 transitions it completes, the whole one all 50
    assert [e.complete for e in s.episodes] == [False, True] and s.transitions == 29 + 50
    assert main(["train", "--obs", "mean", "--episodes", "10", "--seed-from-bag", str(tmp_path),
                 "--no-progress", "--out", str(tmp_path / "x")]) == 2
    assert "no .mcap or .db3 files" in capsys.readouterr().err
