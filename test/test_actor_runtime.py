"""Exported actors: numpy runtime == torch == ONNX, clear errors for bad artifacts, CLI use."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
import torch

from drone_energy.actor_runtime import ACTOR_VERSION, MANIFEST, WEIGHTS, Actor, ActorPolicy, load_actor, observe
from drone_energy.cli import main
from drone_energy.errors import PolicyFileError
from drone_energy.learn.ddpg import ActorNet
from drone_energy.learn.export import export_actor, torch_actor
from drone_energy.model import ModelParams
from drone_energy.policies import policy_from_spec

P = ModelParams()


def trained_like(mode: str, mapping: str, seed: int = 0) -> Actor:
    from drone_energy.actor_runtime import ACTION_MAPPINGS, obs_size

    torch.manual_seed(seed)
    net = ActorNet(obs_size(mode, P), ACTION_MAPPINGS[mapping], (128, 64))
    return Actor(net.to_numpy(), mode, mapping, P)


@pytest.fixture
def artifact(tmp_path):
    return export_actor(trained_like("mean_time", "threshold"), tmp_path / "actor")


@pytest.mark.parametrize("mode", ["history", "belief", "mean", "mean_time"])
def test_numpy_runtime_matches_torch_and_onnx(tmp_path, mode):
    import onnxruntime

    directory = export_actor(trained_like(mode, "target", seed=1), tmp_path / mode)
    actor = load_actor(directory, expect=P)
    rng = np.random.default_rng(0)
    n = actor.net.sizes[0]
    obs = rng.uniform(-1.0, 2.0, (500, n)).astype(np.float32)
    ours = actor.net(obs)
    with torch.no_grad():
        ref = torch_actor(actor)(torch.as_tensor(obs)).numpy()
    np.testing.assert_allclose(ours, ref, atol=1e-5)
    session = onnxruntime.InferenceSession(str(directory / "actor.onnx"))
    onnx_out = session.run(None, {"obs": obs})[0]
    np.testing.assert_allclose(ours, onnx_out, atol=1e-5)
    assert actor.manifest["model_hash"] == P.hash() and actor.manifest["version"] == ACTOR_VERSION
    assert actor.manifest["obs_mode"] == mode


def test_act_is_vectorized_and_scalar(artifact):
    policy = policy_from_spec(f"actor:{artifact}", P)
    mean = np.linspace(0, 100, 50)
    var = np.full(50, 1.56)
    batch = policy.act(7, mean, var, mean)
    one = np.array([policy.act(7, np.array(m), np.array(1.56), np.array(m)) for m in mean])
    # float32 BLAS rounds a batch and a single row differently: equal to float32 precision.
    np.testing.assert_allclose(batch, one, atol=1e-4)
    assert batch.shape == (50,) and (batch >= 0).all() and (mean + batch <= 100 + 1e-9).all()
    u = load_actor(artifact).net(observe("mean_time", P, 7, mean, var))
    assert u.shape == (50, 2)


def test_runtime_does_not_import_torch():
    code = "import sys, drone_energy.actor_runtime, drone_energy.policies; print('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"


def _edit_manifest(directory, **changes):
    doc = json.loads((directory / MANIFEST).read_text())
    doc.update(changes)
    (directory / MANIFEST).write_text(json.dumps(doc))


@pytest.mark.parametrize("damage, message", [
    (lambda d: (d / MANIFEST).write_text("{not json"), "not JSON"),
    (lambda d: _edit_manifest(d, format="something/else"), "not a drone_energy actor"),
    (lambda d: _edit_manifest(d, version=99), "format version 99"),
    (lambda d: _edit_manifest(d, model_hash="0" * 16), "model_hash does not match"),
    (lambda d: _edit_manifest(d, obs_mode="pixels"), "unknown observation mode"),
    (lambda d: _edit_manifest(d, layers=[3, 128, 64, 2]), "layer shapes"),
    (lambda d: (d / WEIGHTS).write_bytes((d / WEIGHTS).read_bytes()[:-7] + b"garbage"), "SHA-256"),
    (lambda d: (d / WEIGHTS).unlink(), "cannot read"),
    (lambda d: (d / MANIFEST).unlink(), "not an actor artifact"),
])
def test_bad_artifacts_are_clear_errors(artifact, damage, message):
    damage(artifact)
    with pytest.raises(PolicyFileError, match=message):
        policy_from_spec(f"actor:{artifact}", P)


def test_artifact_for_other_parameters_is_refused(artifact):
    with pytest.raises(PolicyFileError, match="other model parameters.*fixed_cost"):
        load_actor(artifact, expect=P.replace(fixed_cost=7.0))


def test_cli_evaluate_actor(artifact, capsys):
    assert main(["evaluate", "--policy", f"actor:{artifact}", "--episodes", "300", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["episodes"] == 300 and out["mean"] > 0
    assert main(["evaluate", "--policy", "actor:/nonexistent/dir", "--episodes", "10"]) == 2
    assert "not an actor artifact" in capsys.readouterr().err


def test_history_actor_keeps_lockstep_histories(tmp_path):
    """A history actor on a batch equals the same actor stepped one episode at a time."""
    from drone_energy.evaluate import draw, evaluate

    directory = export_actor(trained_like("history", "threshold", seed=2), tmp_path / "h")
    d = draw(P, 20, 3)
    batch = evaluate(P, policy_from_spec(f"actor:{directory}", P), draws=d).episode_costs
    single = ActorPolicy(load_actor(directory))
    from drone_energy.evaluate import Draws

    one = [evaluate(P, single, draws=Draws(d.x0[i:i + 1], d.consumption[i:i + 1], d.noise[i:i + 1])).mean
           for i in range(20)]
    np.testing.assert_allclose(batch, one, rtol=1e-7)  # float32 network: batch and row round differently


def test_table_files_share_the_document_checks(tmp_path):
    """read_document/document_params serve (s,S) tables too: same clear errors."""
    from drone_energy.policies import TablePolicy
    from drone_energy.solver import solve_discretized

    path = tmp_path / "table.json"
    TablePolicy.from_solution(solve_discretized(P, 2.0)).save(path)
    assert TablePolicy.load(path, expect=P).s.shape == (P.horizon, 1)
    with pytest.raises(PolicyFileError, match="solved for other model parameters"):
        TablePolicy.load(path, expect=P.replace(horizon=10))
    doc = json.loads(path.read_text())
    path.write_text(json.dumps({**doc, "version": 7}))
    with pytest.raises(PolicyFileError, match="format version 7"):
        TablePolicy.load(path)


@pytest.mark.parametrize("mode, mapping", [("mean_time", "threshold"), ("belief", "target"), ("mean", "threshold")])
def test_act_one_is_act_bit_for_bit(tmp_path, mode, mapping):
    """The onboard float path gives the very floats of `act` on 0-d arrays."""
    policy = ActorPolicy(load_actor(export_actor(trained_like(mode, mapping, seed=3), tmp_path / mode)))
    rng = np.random.default_rng(1)
    for t, mean, var in zip(rng.integers(0, 60, 300), rng.uniform(-20, 120, 300), rng.uniform(0, 30, 300), strict=True):
        one = policy.act_one(int(t), float(mean), float(var), float(mean))
        arr = policy.act(np.array(t), np.array(mean), np.array(var), np.array(mean))
        assert isinstance(one, float) and one == float(arr)
