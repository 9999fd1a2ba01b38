"""The networks the agents share: ensemble layers (a seed's twin critics as one layer of two
members) and the twin critic Q₁, Q₂ of TD3 and SAC."""

from __future__ import annotations

import torch
from torch import nn


class EnsembleLinear(nn.Module):
    """``members`` independent linear layers as one batched matmul: (E, B, in) -> (E, B, out).

    Each member is initialised like ``nn.Linear``. A seed's twin critics are one such layer
    of two members, so both critics update in the matrix products of one.
    """

    def __init__(self, members: int, in_features: int, out_features: int) -> None:
        super().__init__()
        layers = [nn.Linear(in_features, out_features) for _ in range(members)]
        self.weight = nn.Parameter(torch.stack([layer.weight.T for layer in layers]).detach())
        self.bias = nn.Parameter(torch.stack([layer.bias[None] for layer in layers]).detach())

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.baddbmm(self.bias, x, self.weight)

    def first(self, x: torch.Tensor) -> torch.Tensor:
        """The first member alone: (1, B, in) -> (1, B, out)."""
        return torch.baddbmm(self.bias[:1], x, self.weight[:1])


class TwinCritic(nn.Module):
    """Q₁(s̄, ā) and Q₂(s̄, ā) of one seed, each 2×hidden ReLU, evaluated together as the two
    members of its ensemble layers."""

    def __init__(self, latent_dim: int, action_dim: int, hidden: int) -> None:
        super().__init__()
        self.net = nn.Sequential(
            EnsembleLinear(2, latent_dim + action_dim, hidden),
            nn.ReLU(),
            EnsembleLinear(2, hidden, hidden),
            nn.ReLU(),
            EnsembleLinear(2, hidden, 1),
        )

    def forward(self, latent: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """(2, B): [0] is Q₁, [1] is Q₂."""
        return self.net(pair(latent, action)).view(2, len(latent))

    def q1(self, latent: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """Q₁ alone (B,): what TD3's actor maximises, at half the cost of both."""
        x = torch.cat([latent, action], dim=-1)[None]
        for layer in self.net:
            x = layer.first(x) if isinstance(layer, EnsembleLinear) else layer(x)
        return x.view(len(latent))


def pair(latent: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
    """[s̄, ā] (B, in) as the (2, B, in) input of a seed's twin critics (one copy, expanded)."""
    return torch.cat([latent, action], dim=-1).expand(2, -1, -1)
