"""Write a trained actor as an artifact directory: actor.json + actor.npz + actor.onnx.

The numpy runtime (`drone_energy.actor_runtime`) reads the first two; the ONNX
file is the same network (observation in, sigmoid output u out) for any other
runtime. The ONNX graph is built from the very weights saved in the .npz.
"""

from __future__ import annotations

import hashlib
import warnings
from pathlib import Path

import torch

from drone_energy.actor_runtime import ONNX, Actor, write_actor
from drone_energy.learn.nets import ActorNet


def torch_actor(actor: Actor) -> ActorNet:
    """The artifact's network as a torch module (float32)."""
    sizes = actor.net.sizes
    net = ActorNet(sizes[0], sizes[-1], tuple(sizes[1:-1]))
    linears = [m for m in net.body if isinstance(m, torch.nn.Linear)]
    with torch.no_grad():
        for m, (w, b) in zip(linears, actor.net.weights, strict=True):
            m.weight.copy_(torch.as_tensor(w.T))
            m.bias.copy_(torch.as_tensor(b))
    return net.eval()


def export_actor(actor: Actor, directory: str | Path, extra: dict | None = None) -> Path:
    """Write the artifact; returns its directory."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    net = torch_actor(actor)
    onnx_path = directory / ONNX
    dummy = torch.zeros(1, actor.net.sizes[0])
    with warnings.catch_warnings():
        # The TorchScript exporter is deprecated in favour of dynamo, which needs onnxscript; it is what we want.
        warnings.simplefilter("ignore", DeprecationWarning)
        torch.onnx.export(net, (dummy,), str(onnx_path), input_names=["obs"], output_names=["u"],
                          dynamic_axes={"obs": {0: "batch"}, "u": {0: "batch"}}, dynamo=False)
    info = dict(actor.manifest.get("training", {}))
    meta = {"training": info, "onnx_file": ONNX, "onnx_sha256": hashlib.sha256(onnx_path.read_bytes()).hexdigest(),
            "onnx_io": {"input": "obs (batch, n_obs) float32", "output": "u (batch, k) in [0, 1]"}}
    return write_actor(directory, actor.net, actor.obs_mode, actor.mapping, actor.params, {**meta, **(extra or {})})
