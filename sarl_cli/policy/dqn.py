"""DQN on latent states (the paper's baseline): Q(s̄) over the K env actions.

ε-greedy exploration with a constant ε (Table 2), a Polyak-averaged target network, the Huber
loss, and one update per env step; ``double_q`` swaps in the Double DQN target (beyond the
paper). :meth:`DQN.reference_update` is the textbook update with
autograd; :meth:`DQN.update`, the one training runs, computes the same gradient by hand, and a
test holds the two to the same numbers.
"""

from __future__ import annotations

import copy
from typing import TYPE_CHECKING

import numpy as np
import torch
import torch.nn.functional as F

from sarl_cli.actions import ActionSpace
from sarl_cli.policy.agents import (
    FusedAdamStep,
    SeedSlices,
    SoftUpdate,
    ensemble_of,
    load_member_states,
    member_state,
    soft_update_params,
    stacked,
)
from sarl_cli.policy.config import PolicyConfig
from sarl_cli.policy.explicit_mlp import ExplicitMLP
from sarl_cli.torch_utils import mlp

if TYPE_CHECKING:
    from sarl_cli.repr.api import Representation


class DQN:
    """Q-networks of a group of seeds, one ensemble member each.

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
        hidden = (config.hidden,) * 2
        networks = stacked(lambda: mlp(latent_dim, n_actions, hidden), list(seeds))
        self.q = ensemble_of(networks).to(device)
        self.q_target = copy.deepcopy(self.q).requires_grad_(False)
        self.q_opt = torch.optim.Adam(self.q.parameters(), lr=config.lr, fused=True)
        self.q_step = FusedAdamStep(self.q_opt, len(seeds))
        self.sync_target = SoftUpdate(self.q_target, self.q)
        self.q_net, self.q_target_net = ExplicitMLP(self.q), ExplicitMLP(self.q_target)
        self.updates = 0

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
        return self.q(latents).argmax(-1)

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

    def reference_update(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """The textbook DQN update (Mnih et al. 2015) with autograd and Adam, per seed."""
        cfg = self.config
        with torch.no_grad():  # y = r + γ (1 − d) max_a' Q⁻(s̄', a')
            best_next = self.next_value(self.q_target, self.q, batch["next_latent"])
            target = batch["reward"] + cfg.gamma * (1.0 - batch["terminal"]) * best_next
        q = self.q(batch["latent"]).gather(2, batch["action"][..., None]).squeeze(2)
        loss = F.smooth_l1_loss(q, target, reduction="none").mean(dim=1)  # (S,)
        self.q_opt.zero_grad()
        loss.sum().backward()  # seeds share no weights: each gets its own gradient
        self.q_opt.step()
        soft_update_params(self.q, self.q_target, cfg.tau)
        self.updates += 1
        return {"q_loss": loss.detach(), "q_mean": q.detach().mean(dim=1)}

    def update(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """:meth:`reference_update`, with the gradient written out by hand (same numbers)."""
        cfg = self.config
        action = batch["action"][..., None]
        best_next = self.next_value(
            lambda x: self.q_target_net.forward(x)[0],
            lambda x: self.q_net.forward(x)[0],
            batch["next_latent"],
        )
        target = torch.addcmul(batch["reward"], 1.0 - batch["terminal"], best_next, value=cfg.gamma)
        q_all, inputs = self.q_net.forward(batch["latent"])
        q = q_all.gather(2, action).squeeze(2)  # (S, B)
        # Huber loss (δ = 1), mean over each seed's batch: its gradient is the clipped error / B.
        grad_q = (q - target).clamp_(-1.0, 1.0).div_(q.shape[1])
        self.q_net.backward(inputs, torch.zeros_like(q_all).scatter_(2, action, grad_q[..., None]))
        self.q_step.step()
        self.sync_target(cfg.tau)
        self.updates += 1
        loss = F.smooth_l1_loss(q, target, reduction="none").mean(dim=1)
        return {"q_loss": loss, "q_mean": q.mean(dim=1)}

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

    def _parts(self) -> dict[str, SeedSlices]:
        return {
            "q": SeedSlices(self.q, 1, True, self.q_opt),
            "q_target": SeedSlices(self.q_target, 1, True),
        }

    def member_state_dict(self, index: int) -> dict[str, torch.Tensor]:
        return member_state(self._parts(), index, self.updates)

    def load_member_state_dicts(self, states: list[dict[str, torch.Tensor]]) -> None:
        self.updates = load_member_states(self._parts(), states)
