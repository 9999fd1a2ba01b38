"""A fixed-size replay buffer of latent transitions, held in preallocated numpy arrays."""

from __future__ import annotations

import numpy as np
import torch


class ReplayBuffer:
    """Ring buffer of (s̄, action, r, s̄', terminal); ``action`` is ā (TD3) or an index (DQN).

    Args:
        capacity: transitions kept; the oldest are overwritten.
        latent_dim: size of s̄.
        action_shape: ``(dim ā,)`` for continuous actions, ``()`` for discrete ones.
        action_dtype: float32 or int64.
    """

    FIELDS = ("latent", "action", "reward", "next_latent", "terminal")

    def __init__(self, capacity: int, latent_dim: int, action_shape: tuple, action_dtype) -> None:
        self.capacity = capacity
        self.latent = np.zeros((capacity, latent_dim), np.float32)
        self.action = np.zeros((capacity, *action_shape), action_dtype)
        self.reward = np.zeros(capacity, np.float32)
        self.next_latent = np.zeros((capacity, latent_dim), np.float32)
        self.terminal = np.zeros(capacity, np.float32)
        self.size = 0
        self.position = 0

    def add(self, latent, action, reward: float, next_latent, terminal: bool) -> None:
        i = self.position
        self.latent[i], self.action[i], self.reward[i] = latent, action, reward
        self.next_latent[i], self.terminal[i] = next_latent, terminal
        self.position = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample(self, batch_size: int, rng: np.random.Generator, device) -> dict[str, torch.Tensor]:
        idx = rng.integers(self.size, size=batch_size)
        return {name: torch.from_numpy(getattr(self, name)[idx]).to(device) for name in self.FIELDS}

    def state_dict(self) -> dict[str, torch.Tensor]:
        """The filled part, as tensors (for resumable checkpoints)."""
        state = {
            name: torch.from_numpy(getattr(self, name)[: self.size].copy()) for name in self.FIELDS
        }
        state["cursor"] = torch.tensor([self.size, self.position])
        return state

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        self.size, self.position = (int(v) for v in state["cursor"])
        for name in self.FIELDS:
            getattr(self, name)[: self.size] = state[name].numpy()
