"""Replay stores of latent transitions for a group of seeds, in preallocated numpy arrays."""

from __future__ import annotations

import numpy as np
import torch


class ReplayBuffer:
    """One ring buffer of (s̄, action, r, s̄', terminal) per seed, side by side.

    The seeds of a group step in lockstep, so their stores fill together and share one
    cursor; each is sampled with its own seed's generator, and its contents are its own.
    ``action`` is ā (TD3), the env action rescaled to [−1, 1]^d (td3-raw) or an index (DQN).

    Args:
        seeds: the number of stores.
        capacity: transitions each keeps; the oldest are overwritten.
        latent_dim: size of s̄.
        action_shape: ``(dim ā,)`` for continuous actions, ``()`` for discrete ones.
        action_dtype: float32 or int64.
    """

    FIELDS = ("latent", "action", "reward", "next_latent", "terminal")

    def __init__(
        self, seeds: int, capacity: int, latent_dim: int, action_shape: tuple, action_dtype
    ) -> None:
        self.capacity = capacity
        self.latent = np.zeros((seeds, capacity, latent_dim), np.float32)
        self.action = np.zeros((seeds, capacity, *action_shape), action_dtype)
        self.reward = np.zeros((seeds, capacity), np.float32)
        self.next_latent = np.zeros((seeds, capacity, latent_dim), np.float32)
        self.terminal = np.zeros((seeds, capacity), np.float32)
        self.rows = np.arange(seeds)[:, None]
        self.size = 0
        self.position = 0

    def add(self, latent, action, reward, next_latent, terminal) -> None:
        """One transition per seed: arrays with a leading seed axis."""
        i = self.position
        self.latent[:, i], self.action[:, i], self.reward[:, i] = latent, action, reward
        self.next_latent[:, i], self.terminal[:, i] = next_latent, terminal
        self.position = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample(
        self, batch_size: int, rngs: list[np.random.Generator], device
    ) -> dict[str, torch.Tensor]:
        """(S, batch_size, ...) tensors: row i drawn from seed i's store with ``rngs[i]``."""
        idx = np.stack([rng.integers(self.size, size=batch_size) for rng in rngs])
        return {
            name: torch.from_numpy(getattr(self, name)[self.rows, idx]).to(device)
            for name in self.FIELDS
        }

    def seed_state_dict(self, seed: int) -> dict[str, torch.Tensor]:
        """Store ``seed``'s filled part, as tensors (for its resumable checkpoint)."""
        state = {
            name: torch.from_numpy(getattr(self, name)[seed, : self.size].copy())
            for name in self.FIELDS
        }
        state["cursor"] = torch.tensor([self.size, self.position])
        return state

    def load_seed_state_dict(self, seed: int, state: dict[str, torch.Tensor]) -> None:
        """Inverse of :meth:`seed_state_dict`; every seed of a group has the same cursor."""
        size, position = (int(v) for v in state["cursor"])
        # Until a store is full its cursor is its size: a store saved exactly full by a
        # shorter run (cursor back at 0) goes on filling when a longer one gives it room.
        position = position if size == self.capacity else size
        if self.size and (size, position) != (self.size, self.position):
            raise ValueError("the seeds of one group have replay stores of different sizes")
        self.size, self.position = size, position
        for name in self.FIELDS:
            getattr(self, name)[seed, :size] = state[name].numpy()
