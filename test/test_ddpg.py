"""DDPG training: seeded and repeatable; the train command writes artifact, log and curve."""

from __future__ import annotations

import csv
import json

import numpy as np

from drone_energy.actor_runtime import load_actor
from drone_energy.cli import main
from drone_energy.learn.ddpg import preset_with, train
from drone_energy.model import ModelParams

P = ModelParams()
TINY = dict(episodes=96, num_envs=32, learning_starts=1000, eval_every=32, eval_episodes=100)


def _weights(result):
    return np.concatenate([np.concatenate([w.ravel(), b]) for w, b in result.actor.net.weights])


def test_same_seed_same_actor_other_seed_other_actor():
    preset = preset_with("fast", **TINY)
    a = train(P, "mean_time", preset, seed=5, progress=False)
    b = train(P, "mean_time", preset, seed=5, progress=False)
    c = train(P, "mean_time", preset, seed=6, progress=False)
    np.testing.assert_array_equal(_weights(a), _weights(b))
    assert a.best.mean == b.best.mean
    assert not np.array_equal(_weights(a), _weights(c))
    assert [p.episodes for p in a.history] == [32, 64, 96]
    # the kept checkpoint is the best evaluated one
    assert a.best.mean == min(p.cost for p in a.history)


def test_time_budget_stops_training():
    preset = preset_with("paper", episodes=10_000, eval_episodes=50, eval_every=1000)
    r = train(P, "mean", preset, seed=0, time_budget=0.5, progress=False)
    assert r.episodes < 10_000 and r.history and r.history[-1].episodes == r.episodes


def test_train_command_writes_artifact_log_and_curve(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["train", "--obs", "belief", "--preset", "paper", "--episodes", "60", "--seed", "1",
                 "--out", str(out), "--no-progress"]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["episodes"] == 60 and summary["obs"] == "belief"
    actor = load_actor(out, expect=P)
    assert actor.obs_mode == "belief" and actor.mapping == "target"
    assert actor.manifest["training"]["seed"] == 1 and actor.manifest["preset_name"] == "paper"
    rows = list(csv.DictReader(open(out / "training_log.csv")))
    assert rows and float(rows[-1]["best_cost"]) == summary["eval_cost"]
    assert (out / "learning_curve.png").stat().st_size > 5000
    assert (out / "actor.onnx").is_file()
    assert main(["evaluate", "--policy", f"actor:{out}", "--episodes", "200"]) == 0


def test_training_improves_on_the_untrained_actor():
    """A short seeded `fast` run beats its own initial (untrained) actor by far, on the same draws."""
    import torch

    from drone_energy.actor_runtime import ActorPolicy, obs_size
    from drone_energy.evaluate import draw, evaluate
    from drone_energy.learn.ddpg import ActorNet, make_actor
    from drone_energy.policies import FailsafePolicy

    preset = preset_with("fast", episodes=640, eval_every=320, eval_episodes=500)
    torch.manual_seed(7)  # train() seeds torch so, then builds the actor first: this is its initial network
    initial = ActorNet(obs_size("mean_time", P), 2, preset.actor_hidden).to_numpy()
    draws = draw(P, 2000, seed=99)
    before = evaluate(P, ActorPolicy(make_actor(initial, "mean_time", preset, P)), draws=draws).mean
    r = train(P, "mean_time", preset, seed=7, progress=False)
    after = evaluate(P, ActorPolicy(r.actor), draws=draws).mean
    failsafe = evaluate(P, FailsafePolicy(30.0), draws=draws).mean
    # measured: about 92 after, 148 before and for the failsafe (the optimum is about 88)
    assert after < before - 30 and after < failsafe - 30, (after, failsafe, before)


def test_primal_dual_training_prices_risk_and_keeps_a_checkpoint_within_the_budget():
    """Under --risk-budget the multiplier follows the online actor's measured count, multiplicatively."""
    import math

    preset = preset_with("fast", **{**TINY, "episodes": 160}, risk_budget=0.5)
    r = train(P, "mean_time", preset, seed=3, progress=False)
    price = preset.dual_init
    for row in r.log_rows:  # lambda <- lambda exp(dual_lr clip(log((count + 1/n) / budget), -1, 1))
        ratio = (row["online_critical_per_mission"] + 1 / preset.eval_episodes) / 0.5
        price *= math.exp(preset.dual_lr * min(1.0, max(-1.0, math.log(ratio))))
        assert row["risk_price"] == round(price, 4)
    counts = [row["critical_per_mission"] for row in r.log_rows]
    if any(c <= 0.5 for c in counts):  # a checkpoint within the budget beats every one above it
        assert r.best.risk()["critical_per_mission"] <= 0.5
    else:
        assert r.best.risk()["critical_per_mission"] == min(counts)
    plain = train(P, "mean_time", preset_with("fast", **TINY), seed=3, progress=False)
    assert plain.log_rows[0]["risk_price"] == 0
