"""DQN on latent states (the paper's baseline): Q(s̄) over the K env actions.

ε-greedy exploration with a constant ε (Table 2), a Polyak-averaged target network, the Huber
loss, and one update per env step. :meth:`DQN.reference_update` is the textbook update with
autograd; :meth:`DQN.update`, the one training runs, computes the same gradient by hand, and a
test holds the two to the same numbers.
"""

from __future__ import annotations

import copy
from typing import TYPE_CHECKING

import numpy as np
import torch
import torch.nn.functional as F

from sarl_cli.policy.agents import (
    FusedAdamStep,
    NumpyMLP,
    SoftUpdate,
    load_parts,
    save_parts,
    soft_update_params,
)
from sarl_cli.policy.config import PolicyConfig
from sarl_cli.policy.explicit_mlp import ExplicitMLP
from sarl_cli.torch_utils import mlp

if TYPE_CHECKING:
    from sarl_cli.repr.api import Representation


class DQN:
    """Args: config, latent_dim, n_actions, device."""

    #: DQN acts on env actions: it has no latent action, and replay stores action indices.
    action_dim = None
    replay_action = ((), np.int64)

    def __init__(self, config: PolicyConfig, latent_dim: int, n_actions: int, device):
        self.config, self.n_actions, self.device = config, n_actions, device
        self.q = mlp(latent_dim, n_actions, (config.hidden,) * 2).to(device)
        self.q_target = copy.deepcopy(self.q).requires_grad_(False)
        self.q_opt = torch.optim.Adam(self.q.parameters(), lr=config.lr, fused=True)
        self.q_step = FusedAdamStep(self.q_opt)
        self.sync_target = SoftUpdate(self.q_target, self.q)
        self.q_net, self.q_target_net = ExplicitMLP(self.q), ExplicitMLP(self.q_target)
        self.q_numpy = NumpyMLP(self.q) if torch.device(device).type == "cpu" else None
        self.updates = 0

    @classmethod
    def build(cls, config: PolicyConfig, rep: Representation, n_actions: int, device) -> DQN:
        """A Q-network on ``rep``'s latent states (any representation will do)."""
        return cls(config, rep.latent_dim, n_actions, device)

    def env_actions(self, latents: torch.Tensor, greedy: torch.Tensor) -> torch.Tensor:
        """:meth:`greedy` already returns env actions."""
        return greedy

    @torch.no_grad()
    def greedy(self, latents: torch.Tensor) -> torch.Tensor:
        return self.q(latents).argmax(-1)

    def random_action(self, latent: np.ndarray, rng: np.random.Generator):
        action = int(rng.integers(self.n_actions))
        return action, action

    def act(self, latent: np.ndarray, explore: bool, rng: np.random.Generator):
        if explore and rng.random() < self.config.epsilon:
            return self.random_action(latent, rng)
        if self.q_numpy is not None:
            action = int(self.q_numpy(latent).argmax())
        else:
            action = int(self.greedy(torch.from_numpy(latent[None]).to(self.device))[0])
        return action, action

    def reference_update(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """The textbook DQN update (Mnih et al. 2015) with autograd and Adam."""
        cfg = self.config
        with torch.no_grad():  # y = r + γ (1 − d) max_a' Q⁻(s̄', a')
            best_next = self.q_target(batch["next_latent"]).max(-1).values
            target = batch["reward"] + cfg.gamma * (1.0 - batch["terminal"]) * best_next
        q = self.q(batch["latent"]).gather(1, batch["action"][:, None]).squeeze(1)
        loss = F.smooth_l1_loss(q, target)
        self.q_opt.zero_grad()
        loss.backward()
        self.q_opt.step()
        soft_update_params(self.q, self.q_target, cfg.tau)
        self.updates += 1
        return {"q_loss": loss.detach(), "q_mean": q.detach().mean()}

    def update(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """:meth:`reference_update`, with the gradient written out by hand (same numbers)."""
        cfg = self.config
        action = batch["action"][:, None]
        best_next = self.q_target_net.forward(batch["next_latent"])[0].amax(-1)
        target = torch.addcmul(batch["reward"], 1.0 - batch["terminal"], best_next, value=cfg.gamma)
        q_all, inputs = self.q_net.forward(batch["latent"])
        q = q_all.gather(1, action).squeeze(1)
        # Huber loss (δ = 1), mean over the batch: its gradient is the clipped error / B.
        grad_q = (q - target).clamp_(-1.0, 1.0).div_(len(q))
        self.q_net.backward(inputs, torch.zeros_like(q_all).scatter_(1, action, grad_q[:, None]))
        self.q_step.step()
        self.sync_target(cfg.tau)
        self.updates += 1
        return {"q_loss": F.smooth_l1_loss(q, target), "q_mean": q.mean()}

    def _parts(self):
        return {"q": self.q, "q_target": self.q_target}, {"q_opt": self.q_opt}

    def state_dict(self) -> dict[str, torch.Tensor]:
        return save_parts(*self._parts(), self.updates)

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        self.updates = load_parts(state, *self._parts())
