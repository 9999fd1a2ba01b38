"""``--action-repeat N``: each action the agent picks is held for N env steps.

DMC's pixel protocol (PlaNet, CURL, DrQ) repeats every action 2 to 8 times: an agent step is
then N physics control steps, rendered once, its reward the sum of theirs. Budgets and curves
still count env steps, as the field does (``fit-policy --steps 100000`` with N = 8 is 12,500
agent steps). An episode that ends inside a repeat ends there.
"""

from __future__ import annotations

import gymnasium as gym

#: The field's repeat per DMC domain (PlaNet's, used by CURL and DrQ), the default of
#: ``--action-repeat`` for ``dm_control/<domain>-...`` ids.
DMC_ACTION_REPEAT = {
    "cartpole": 8,
    "reacher": 4,
    "finger": 2,
    "cheetah": 4,
    "walker": 2,
    "ball_in_cup": 4,
}


class ActionRepeat(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Hold each action for ``repeat`` steps of ``env``, summing their rewards; the last
    step's observation and info are returned.

    Args:
        env: any env.
        repeat: env steps per agent step (1 leaves the env as it is).
    """

    def __init__(self, env: gym.Env, repeat: int) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, repeat=repeat)
        gym.Wrapper.__init__(self, env)
        self.repeat = repeat

    def step(self, action):
        total = 0.0
        for _ in range(self.repeat):
            obs, reward, terminated, truncated, info = self.env.step(action)
            total += float(reward)
            if terminated or truncated:
                break
        return obs, total, terminated, truncated, info


def default_repeat(env_id: str) -> int:
    """The field's repeat for a DMC id (``dm_control/cartpole-swingup-v0``: 8), else 1."""
    from sarl_cli.envs.dmc import is_dmc

    if not is_dmc(env_id):
        return 1
    domain = env_id.rpartition("dm_control/")[2].split("-")[0]
    return DMC_ACTION_REPEAT.get(domain, 1)
