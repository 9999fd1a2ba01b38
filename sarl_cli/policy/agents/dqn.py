"""DQN on latent states (the paper's baseline): Q(s̄) over the K env actions.

ε-greedy exploration with a constant ε (Table 2), a Polyak-averaged target network, the Huber
loss, and one update per env step; ``double_q`` swaps in the Double DQN target (beyond the
paper). The update is the textbook one, with autograd; its loss is a method of its own
(:meth:`DQNMember.q_loss`). A group holds a :class:`DQNMember` per seed, each
computing in calls of its own (:mod:`~sarl_cli.policy.agents.protocol`).
"""

from __future__ import annotations

import copy
from typing import TYPE_CHECKING

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from sarl_cli.actions import ActionSpace
from sarl_cli.policy.agents.protocol import (
    FusedAdamStep,
    MemberGroup,
    SoftUpdate,
    load_member_state,
    member_state,
    per_seed,
    seeded,
)
from sarl_cli.policy.config import PolicyConfig
from sarl_cli.torch_utils import mlp

if TYPE_CHECKING:
    from sarl_cli.repr.api import Representation


class DQNMember:
    """One seed's Q-network, its Polyak-averaged target and its optimizer; batches are (B, ...)
    transitions of this seed alone."""

    def __init__(
        self, config: PolicyConfig, latent_dim: int, n_actions: int, device, seed: int
    ) -> None:
        self.config = config
        hidden = (config.hidden,) * 2
        self.q = seeded(lambda: mlp(latent_dim, n_actions, hidden), seed).to(device)
        self.q_target = copy.deepcopy(self.q).requires_grad_(False)
        self.q_opt = torch.optim.Adam(self.q.parameters(), lr=config.lr, fused=True)
        self.q_step = FusedAdamStep(self.q_opt)
        self.sync_target = SoftUpdate(self.q_target, self.q)
        self.updates = 0

    def q_loss(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        """The Huber loss of Q(s̄, a) against y, and Q(s̄, a) itself (B,)."""
        cfg = self.config
        with torch.no_grad():  # y = r + γ (1 − d) max_a' Q⁻(s̄', a')
            best_next = self.next_value(self.q_target, self.q, batch["next_latent"])
            target = batch["reward"] + cfg.gamma * (1.0 - batch["terminal"]) * best_next
        q = self.q(batch["latent"]).gather(1, batch["action"][:, None]).squeeze(1)
        return F.smooth_l1_loss(q, target), q

    def update(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """One DQN update (Mnih et al. 2015) with autograd and Adam, then the target follows."""
        loss, q = self.q_loss(batch)
        self.q_opt.zero_grad()
        loss.backward()
        self.q_step.step()
        self.sync_target(self.config.tau)
        self.updates += 1
        return {"q_loss": loss.detach(), "q_mean": q.detach().mean()}

    @torch.no_grad()
    def next_value(self, q_target, q_online, next_latent: torch.Tensor) -> torch.Tensor:
        """The bootstrap value of s̄': max_a' Q⁻(s̄', a'), or with ``double_q`` Q⁻ at the
        online network's argmax, which does not pick and value an action with the same
        noise."""
        values = q_target(next_latent)
        if not self.config.double_q:
            return values.amax(-1)
        best = q_online(next_latent).argmax(-1, keepdim=True)
        return values.gather(-1, best).squeeze(-1)

    def _parts(self) -> tuple[dict[str, nn.Module], dict[str, torch.optim.Optimizer]]:
        return {"q": self.q, "q_target": self.q_target}, {"q": self.q_opt}

    def state_dict(self) -> dict[str, torch.Tensor]:
        """The one-seed checkpoint layout: ``nn.Linear`` weights (out, in), Adam's moments
        alike, and the update count."""
        return member_state(*self._parts(), self.updates)

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        self.updates = load_member_state(*self._parts(), state)


class DQN(MemberGroup):
    """DQN for a group of seeds: a :class:`DQNMember` per seed, each computing on its own.

    Args: config, latent_dim, n_actions, device, seeds (one member per seed, initialised from
    it).
    """

    #: DQN acts on env actions: it has no latent action, and replay stores action indices.
    action_dim = None
    replay_action = ((), np.int64)

    def __init__(
        self, config: PolicyConfig, latent_dim: int, n_actions: int, device, seeds: list[int]
    ):
        self.config, self.n_actions, self.device = config, n_actions, device
        self.members = [DQNMember(config, latent_dim, n_actions, device, s) for s in seeds]

    @classmethod
    def build(
        cls,
        config: PolicyConfig,
        rep: Representation,
        action_space: ActionSpace,
        device,
        seeds: list[int],
    ) -> DQN:
        """Q-networks over ``action_space``'s K actions on ``rep``'s latent states (any
        representation will do)."""
        return cls(config, rep.latent_dim, action_space.n, device, seeds)

    def env_actions(self, latents: torch.Tensor, greedy: torch.Tensor) -> torch.Tensor:
        """:meth:`greedy` already returns env actions."""
        return greedy

    @torch.no_grad()
    def greedy(self, latents: torch.Tensor) -> torch.Tensor:
        return per_seed(self.members, lambda member, s: member.q(s).argmax(-1), latents)

    def act(self, latents: torch.Tensor, mode: str, rngs: list[np.random.Generator]):
        """ε-greedy: with probability ε (or always, in the start steps) a uniformly random
        action, else argmax Q; each seed draws from its own generator."""
        greedy = self.greedy(latents[:, None, :])[:, 0].cpu().numpy()
        actions = np.empty(len(rngs), np.int64)
        epsilon = self.config.epsilon
        for i, rng in enumerate(rngs):
            explores = mode == "random" or (mode == "explore" and rng.random() < epsilon)
            actions[i] = rng.integers(self.n_actions) if explores else greedy[i]
        return actions, actions.copy()
