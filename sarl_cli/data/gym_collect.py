"""Random interaction with any gymnasium env, batched through gymnasium's vector envs.

``n_envs`` copies step together in a ``SyncVectorEnv`` (on a few cores the async one only adds
process overhead) in ``SAME_STEP`` autoreset mode: a copy whose episode ends is reset within
the same ``step`` call, its true last frame and info arrive in ``info["final_obs"]`` and
``info["final_info"]``, and the returned frame is the new episode's first. So every row is a
real transition (no row of an ignored action, as ``NEXT_STEP`` mode would give), and a final
step's ``next_obs`` is the true last frame. Copy ``i`` is seeded ``seed + i`` once, at the first
reset; later resets draw from its own generator, so a copy's stream replays exactly as one
plain env reset with that seed and then stepped and reset in turn (a test checks this).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, SyncVectorEnv

from sarl_cli.data.episode_ids import EpisodeIds
from sarl_cli.envs.registry import ResolvedEnv
from sarl_cli.envs.third_party import EnvFacts, make_env, probe
from sarl_cli.errors import UsageError


class VectorSource:
    """The transitions of ``n_envs`` copies of a wrapped gymnasium env under random actions.

    Attributes:
        facts: frame shape, action space and ground-truth size and source of the env.
    """

    def __init__(self, env: ResolvedEnv, n_envs: int, seed: int) -> None:
        self.env = env
        self.seed = seed
        self.facts: EnvFacts = probe(env.env_id, env.kwargs, env.obs, seed)
        self.n_envs = n_envs

    def _vector_env(self) -> SyncVectorEnv:
        env, shape = self.env, self.facts.frame_shape

        def make() -> gym.Env:
            return make_env(env.env_id, env.kwargs, env.obs, shape)

        return SyncVectorEnv([make] * self.n_envs, autoreset_mode=AutoresetMode.SAME_STEP)

    def _states(self, info: dict[str, Any], rows: np.ndarray | None = None) -> np.ndarray:
        """(n, state_dim) ground truth from a vector info (``rows``: only those copies)."""
        n = self.n_envs if rows is None else int(rows.sum())
        dim = self.facts.state_dim
        if dim == 0:
            return np.zeros((n, 0), np.float32)
        present = info.get("_state", np.zeros(self.n_envs, bool))
        wanted = np.ones(self.n_envs, bool) if rows is None else rows
        if not present[wanted].all():
            raise UsageError(f"{self.env.env_id} left info['state'] out of a step")
        states = np.asarray(info["state"], dtype=np.float32).reshape(self.n_envs, -1)[wanted]
        if states.shape[1] != dim:
            raise UsageError(f"{self.env.env_id} changed the size of info['state']")
        return states

    def run(self, rng: np.random.Generator, writer, on_progress: Callable[[int], None]) -> int:
        """Step with uniformly random actions until ``writer`` is full; returns the episodes."""
        n = self.n_envs
        vec = self._vector_env()
        try:
            obs, info = vec.reset(seed=self.seed)
            state = self._states(info)
            episodes = EpisodeIds(n)
            while writer.written < writer.n_rows:
                action = self.facts.action_space.sample(rng, n)
                next_obs, reward, terminated, truncated, info = vec.step(action)
                done = terminated | truncated
                final_obs, final_state = next_obs.copy(), self._states(info)
                if done.any():  # the true last frames; next_obs holds the reset ones
                    final_obs[done] = np.stack(list(info["final_obs"][done]))
                    final_state[done] = self._states(info["final_info"], done)
                rows = {
                    "obs": obs,
                    "action": action,
                    "reward": np.asarray(reward, np.float32),
                    "next_obs": final_obs,
                    "terminated": terminated,
                    "truncated": truncated & ~terminated,
                    "episode": episodes.current,
                    "state": state,
                    "next_state": final_state,
                }
                episodes.write(writer, rows, on_progress)
                if done.any():
                    episodes.restart(done)
                obs, state = next_obs, self._states(info)
        finally:
            vec.close()
        return episodes.count
