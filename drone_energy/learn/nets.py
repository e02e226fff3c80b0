"""The DDPG networks: tiny explicit MLPs (CleanRL style), the actor convertible to the numpy runtime."""

from __future__ import annotations

import torch
from torch import nn

from drone_energy.actor_runtime import Network


def mlp(sizes: list[int]) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


class ActorNet(nn.Module):
    def __init__(self, n_obs: int, n_act: int, hidden: tuple[int, ...]) -> None:
        super().__init__()
        self.body = mlp([n_obs, *hidden, n_act])

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return torch.sigmoid(self.body(obs))

    def to_numpy(self) -> Network:
        linears = [m for m in self.body if isinstance(m, nn.Linear)]
        return Network([(m.weight.detach().numpy().T.copy(), m.bias.detach().numpy().copy()) for m in linears])


class CriticNet(nn.Module):
    """Q(obs, u). `input_scale` multiplies the inputs: Q has a step where 100 u_s crosses the
    belief mean, and resolving it to a % point needs first-layer weights of 100 / input_scale.

    `relative`: the critic also sees u - ref, ref = xhat/100 (the belief mean the action mapping
    compares u with), so that step sits at 0 of an input for every state, not on a
    state-dependent line; the actor's gradient still flows through u."""

    def __init__(self, n_obs: int, n_act: int, hidden: tuple[int, ...], input_scale: float = 1.0,
                 relative: bool = False) -> None:
        super().__init__()
        self.body = mlp([n_obs + n_act * (2 if relative else 1), *hidden, 1])
        self.input_scale = input_scale
        self.relative = relative

    def forward(self, obs: torch.Tensor, act: torch.Tensor, ref: torch.Tensor) -> torch.Tensor:
        parts = [obs, act, act - ref] if self.relative else [obs, act]
        return self.body(self.input_scale * torch.cat(parts, dim=1))
