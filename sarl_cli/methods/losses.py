"""The paper's losses (Eq. 8-13, SPEC §4.2) as plain functions of latents.

The paper's distances are Euclidean norms; ``squared=True`` uses squared distances instead,
as most peers (C-SWM, PRAE) do.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from sarl_cli.actions import ActionSpace


def distance(a: torch.Tensor, b: torch.Tensor, squared: bool = False) -> torch.Tensor:
    """Row-wise ‖a − b‖₂ (or its square)."""
    sq = (a - b).pow(2).sum(dim=-1)
    return sq if squared else (sq + 1e-12).sqrt()


def transition_loss(next_latent, predicted, squared: bool = False) -> torch.Tensor:
    """L_T = mean ‖φ_e(o') − T̄(φ_e(o), x)‖."""
    return distance(next_latent, predicted, squared).mean()


def reward_loss(reward: torch.Tensor, predicted: torch.Tensor) -> torch.Tensor:
    """L_R = mean |r − R̄(φ_e(o), x)|."""
    return (reward - predicted).abs().mean()


def contrastive_loss(
    negatives: torch.Tensor,
    anchors: torch.Tensor,
    hinge: float = 1.0,
    squared: bool = False,
    valid: torch.Tensor | None = None,
) -> torch.Tensor:
    """L_c = mean max(0, ε − ‖s̄'_n − T̄(s̄, x)‖), pushing anchors (predictions) away from
    negatives; the mean runs over the rows where ``valid`` (all rows when None)."""
    hinges = F.relu(hinge - distance(negatives, anchors, squared))
    if valid is None:
        return hinges.mean()
    return (hinges * valid).sum() / valid.sum().clamp(min=1)


def action_loss(
    decoded: torch.Tensor, actions: torch.Tensor, action_space: ActionSpace
) -> torch.Tensor:
    """L_δ of δ_d's output ``decoded`` for the env ``actions``: the one place that decides.

    Discrete actions (the paper, Eq. 13): cross-entropy(δ_d(ψ_e(s̄, a)), a) of (B, K) logits.
    A box (the paper's footnote, "the mean squared error loss between the action and the
    predicted action"): mean over the batch of ‖δ_d(ψ_e(s̄, a)) − a‖², the squared error
    summed over the d action components (not averaged over them, as ``F.mse_loss`` would).
    """
    if action_space.is_discrete:
        return F.cross_entropy(decoded, actions)
    return (decoded - actions).pow(2).sum(dim=-1).mean()
