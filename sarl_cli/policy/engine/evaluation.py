"""Greedy evaluation of every seed of a group as one lockstep rollout (ε-greedy with
``eval_epsilon``).

Seed ``s`` plays ``eval_episodes`` episodes from the fixed start seeds
``1_000_003 * (s + 1) + k`` (the same starts at every evaluation, and whichever seeds share the
group). All episodes of all seeds step together in one loop (each seed's policy still acts
in calls of its own, :mod:`~sarl_cli.policy.engine.isolation`). Envs are a pool of at most
:data:`EVAL_ENVS`, reset for each episode, so a group of many robot seeds does not hold one
pybullet client per episode; the episodes beyond the pool run in further waves. With
``eval_epsilon`` > 0 each episode draws its random actions from a generator seeded by its start
seed, so an evaluation's outcome does not depend on the pool or on which seeds share it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from sarl_cli.actions import ActionSpace
from sarl_cli.policy.engine.env_actions import env_action
from sarl_cli.repr.latent_cache import LatentCache

#: Most eval envs a group keeps (a robot env holds a pybullet client of about 30 MB).
EVAL_ENVS = 32
#: An evaluation reports what it has played (``on_status``) every this many env steps.
STATUS_EVERY = 500
#: The fields of an evaluation record that the evaluation itself measures (the record also
#: carries the update metrics since the previous one).
EVAL_FIELDS = ("env_step", "mean_length", "success_rate", "mean_return", "mean_excess_steps")


def start_seed(seed: int, episode: int) -> int:
    """The reset seed of evaluation episode ``episode`` of policy seed ``seed``."""
    return 1_000_003 * (seed + 1) + episode


class GroupEvaluator:
    """Greedy episodes of every seed of a group, from fixed starts.

    Args:
        make_env: builds one env (called at most :data:`EVAL_ENVS` times, on first use).
        cache: the group's latent cache.
        seeds: the group's seeds, in member order.
        episodes: episodes per seed and evaluation.
        device: where the agent's networks live.
        action_space: the env's actions, for ``epsilon``'s random ones.
        epsilon: probability of a uniformly random action per step (0: greedy).
    """

    def __init__(
        self,
        make_env: Callable[[], gym.Env],
        cache: LatentCache,
        seeds: list[int],
        episodes: int,
        device: torch.device,
        action_space: ActionSpace | None = None,
        epsilon: float = 0.0,
    ) -> None:
        if epsilon and action_space is None:
            raise ValueError("an ε-greedy evaluation needs the env's action space")
        self.make_env, self.cache, self.seeds = make_env, cache, seeds
        self.episodes, self.device = episodes, device
        self.action_space, self.epsilon = action_space, epsilon
        self.envs: list[gym.Env] = []
        #: Hears what an evaluation has played while it runs, then None when it is done.
        self.on_status: Callable[[str | None], None] | None = None
        self._playing = ""

    def __call__(self, agent, step: int) -> list[dict[str, float]]:
        """One record per seed (``env_step``, ``mean_length``, ``success_rate`` where the env
        reports ``is_success``, ``mean_return``, ``mean_excess_steps`` where it knows its
        shortest paths)."""
        shape = (len(self.seeds), self.episodes)
        latents = np.zeros((*shape, self.cache.representation.latent_dim), np.float32)
        outcome = _Outcome(shape)
        episodes = [(i, k) for i in range(shape[0]) for k in range(shape[1])]
        pool = min(EVAL_ENVS, len(episodes))
        while len(self.envs) < pool:
            self.envs.append(self.make_env())
        self._playing = f"evaluating {len(episodes)} episodes at env step {step}"
        for start in range(0, len(episodes), pool):
            self._rollout(agent, episodes[start : start + pool], latents, outcome)
        if self.on_status:
            self.on_status(None)
        return [outcome.record(i, step) for i in range(shape[0])]

    def _rollout(self, agent, wave: list[tuple[int, int]], latents, outcome) -> None:
        """Play the episodes ``wave`` (seed index, episode) to their ends, in lockstep."""
        frames, states, rngs = [], [], []
        for env, (i, k) in zip(self.envs, wave, strict=False):
            obs, info = env.reset(seed=start_seed(self.seeds[i], k))
            frames.append(obs)
            states.append(info.get("state"))
            rngs.append(np.random.default_rng(start_seed(self.seeds[i], k)))
            outcome.start(i, k, getattr(env.unwrapped, "shortest_path_length", lambda: None)())
        playing = list(range(len(wave)))
        while playing:
            if self.on_status and outcome.steps % STATUS_EVERY < len(playing):
                done, steps = outcome.finished, outcome.steps
                self.on_status(f"{self._playing}: {done} done, {steps:,} env steps")
            self._encode(playing, wave, frames, states, latents)
            inputs = torch.from_numpy(latents).to(self.device)
            # Every row of every seed, finished or not: a seed's forward keeps one shape.
            actions = agent.env_actions(inputs, agent.greedy(inputs)).cpu().numpy()
            still = []
            for slot in playing:
                i, k = wave[slot]
                action = actions[i, k]
                if self.epsilon and rngs[slot].random() < self.epsilon:
                    action = self.action_space.sample(rngs[slot], 1)[0]
                step = self.envs[slot].step(env_action(action))
                obs, reward, terminated, truncated, info = step
                outcome.step(i, k, float(reward), info.get("is_success"))
                if terminated or truncated:
                    outcome.finished += 1
                    continue
                frames[slot], states[slot] = obs, info.get("state")
                still.append(slot)
            playing = still

    def _encode(self, slots, wave, frames, states, latents) -> None:
        rows = [wave[slot] for slot in slots]
        encoded = self.cache.encode([frames[s] for s in slots], [states[s] for s in slots])
        for (i, k), latent in zip(rows, encoded, strict=True):
            latents[i, k] = latent

    def close(self) -> None:
        for env in self.envs:
            env.close()
        self.envs = []


class _Outcome:
    """Per-episode lengths, returns, success and shortest paths of one evaluation."""

    def __init__(self, shape: tuple[int, int]) -> None:
        self.length = np.zeros(shape, np.int64)
        self.returns = np.zeros(shape, np.float64)
        self.success: list[list[Any]] = [[None] * shape[1] for _ in range(shape[0])]
        self.shortest: list[list[Any]] = [[None] * shape[1] for _ in range(shape[0])]
        self.steps = self.finished = 0  # env steps played, episodes ended (for on_status)

    def start(self, i: int, k: int, shortest: int | None) -> None:
        self.shortest[i][k] = shortest

    def step(self, i: int, k: int, reward: float, success) -> None:
        self.returns[i, k] += reward
        self.length[i, k] += 1
        self.steps += 1
        self.success[i][k] = success  # None: the env does not say

    def record(self, i: int, step: int) -> dict[str, float]:
        result = {"env_step": step, "mean_length": float(np.mean(self.length[i]))}
        if all(s is not None for s in self.success[i]):  # envs without is_success have none
            result["success_rate"] = float(np.mean(self.success[i]))
        result["mean_return"] = float(np.mean(self.returns[i]))
        if all(s is not None for s in self.shortest[i]):
            excess = self.length[i] - np.asarray(self.shortest[i])
            result["mean_excess_steps"] = float(np.mean(excess))
        return result
