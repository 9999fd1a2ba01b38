"""DQN on latent states (the paper's baseline): Q(s̄) over the K env actions.

ε-greedy exploration with a constant ε (Table 2), a Polyak-averaged target network, the Huber
loss, and one update per env step.
"""

from __future__ import annotations

import copy

import numpy as np
import torch
import torch.nn.functional as F

from sarl_cli.methods.nets import mlp
from sarl_cli.policy.agents import FusedAdamStep, NumpyMLP, SoftUpdate, load_parts, save_parts
from sarl_cli.policy.config import PolicyConfig


class DQN:
    """Args: config, latent_dim, n_actions, device."""

    def __init__(self, config: PolicyConfig, latent_dim: int, n_actions: int, device):
        self.config, self.n_actions, self.device = config, n_actions, device
        self.q = mlp(latent_dim, n_actions, (config.hidden,) * 2).to(device)
        self.q_target = copy.deepcopy(self.q).requires_grad_(False)
        self.q_opt = torch.optim.Adam(self.q.parameters(), lr=config.lr, fused=True)
        self.q_step = FusedAdamStep(self.q_opt)
        self.sync_target = SoftUpdate(self.q_target, self.q)
        self.q_numpy = NumpyMLP(self.q) if torch.device(device).type == "cpu" else None
        self.updates = 0

    @torch.no_grad()
    def greedy(self, latents: torch.Tensor) -> torch.Tensor:
        return self.q(latents).argmax(-1)

    def random_action(self, rng: np.random.Generator):
        action = int(rng.integers(self.n_actions))
        return action, action

    def act(self, latent: np.ndarray, explore: bool, rng: np.random.Generator):
        if explore and rng.random() < self.config.epsilon:
            return self.random_action(rng)
        if self.q_numpy is not None:
            action = int(self.q_numpy(latent).argmax())
        else:
            action = int(self.greedy(torch.from_numpy(latent[None]).to(self.device))[0])
        return action, action

    def update(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        cfg = self.config
        with torch.no_grad():
            best_next = self.q_target(batch["next_latent"]).max(-1).values
            target = batch["reward"] + cfg.gamma * (1.0 - batch["terminal"]) * best_next
        q = self.q(batch["latent"]).gather(1, batch["action"][:, None]).squeeze(1)
        loss = F.smooth_l1_loss(q, target)
        self.q_step.zero_grad()
        loss.backward()
        self.q_step.step()
        self.sync_target(cfg.tau)
        self.updates += 1
        return {"q_loss": loss}

    def _parts(self):
        return {"q": self.q, "q_target": self.q_target}, {"q_opt": self.q_opt}

    def state_dict(self) -> dict[str, torch.Tensor]:
        return save_parts(*self._parts(), self.updates)

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        self.updates = load_parts(state, *self._parts())
