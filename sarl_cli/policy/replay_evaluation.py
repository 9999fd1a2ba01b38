"""Replay a policy checkpoint from its own evaluations' fixed starts, episode by episode: each
episode's outcome, its action counts and the actions it ends on (a looping greedy policy shows
its loop there). ``examples/greedy_actions.py`` prints it as tables."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np

from sarl_cli.envs.third_party import ObsSpec, make_env
from sarl_cli.errors import UsageError
from sarl_cli.policy.api import load_policy
from sarl_cli.policy.engine.evaluation import start_seed

TAIL = 12  # last actions shown per episode


def greedy_episodes(checkpoint: Path, episodes: int, epsilon: float = 0.0) -> list[dict]:
    """Per episode from the evaluation's starts: length, return, success, action counts and
    the last :data:`TAIL` actions; with ``epsilon``, a uniform random action replaces the
    greedy one with that probability, drawn as the run's own evaluations draw them
    (``eval_epsilon``: a generator per episode, seeded by its start), so a run evaluated at
    that ε is replayed exactly."""
    policy = load_policy(checkpoint)
    if not policy.action_space.is_discrete:
        raise UsageError(f"{checkpoint} acts in a box of continuous actions: nothing to count")
    meta = policy.metadata
    env = make_env(meta["env_id"], meta["env_kwargs"], ObsSpec.from_attrs(meta["env_obs"]))
    played = []
    for episode in range(episodes):
        start = start_seed(meta["seed"], episode)
        obs, info = env.reset(seed=start)
        rng = np.random.default_rng(start)
        actions, total, done = [], 0.0, False
        while not done:
            action = policy.act(obs, info.get("state"))
            if epsilon and rng.random() < epsilon:
                action = int(policy.action_space.sample(rng, 1)[0])
            obs, reward, terminated, truncated, info = env.step(action)
            actions.append(int(action))
            total, done = total + float(reward), terminated or truncated
        played.append(
            {
                "length": len(actions),
                "return": total,
                "success": bool(info.get("is_success", False)),
                "counts": Counter(actions),
                "tail": actions[-TAIL:],
            }
        )
    env.close()
    return played
