"""Any stable-baselines3 algorithm as a sarl policy (``--algo sb3:NAME``, the ``sb3`` extra).

An SB3 algorithm is found by its class name (``sb3:PPO``, ``sb3:SAC``; sb3-contrib's too when
it is installed) and trained on the representation's latent MDP
(:mod:`~sarl_cli.policy.runners.sb3`): latent observations, and latent actions ā ∈ [−1, 1]^dim ā
decoded by δ_d for every algorithm but the ones that pick discrete actions themselves (DQN,
QR-DQN), which take the env's actions; ``sb3_actions=env`` gives any algorithm the env's own
actions instead (PPO on the K discrete actions: the control that tells the latent action
space from the algorithm). :class:`SB3Agent` is the trained policies seen as a
sarl :class:`~sarl_cli.policy.agents.Agent`, so sarl's evaluation, ``load_policy`` and the run
folder treat them as they treat TD3 or DQN. Its checkpoint state is the SB3 policy's
``state_dict`` (tensors only, loadable with ``weights_only=True``).

The algorithm's own hyperparameters are its keyword arguments under SB3's names, with SB3's
defaults (``PolicyConfig.sb3_kwargs``); of sarl's settings only :data:`RUN_SETTINGS` apply.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import torch

from sarl_cli.actions import ActionSpace
from sarl_cli.errors import SarlError, UsageError
from sarl_cli.policy.agents.protocol import per_seed
from sarl_cli.policy.sb3_settings import algorithm_class, algorithm_kwargs, takes_env_actions
from sarl_cli.repr.latent_decoding import decoding_for


def latent_spaces(config, rep, action_space: ActionSpace) -> tuple[gym.Space, gym.Space]:
    """The observation and action spaces ``config.algo`` learns in: latents, and latent
    actions in [−1, 1]^dim ā (refused for a representation without them) or the env's own."""
    observation = gym.spaces.Box(-np.inf, np.inf, (rep.latent_dim,), np.float32)
    if takes_env_actions(config):
        return observation, action_space.to_gym()
    if not rep.has_action_encoder:
        raise SarlError(
            f"{config.algo} acts in a latent action space; the {rep.method} representation "
            "has none (use sarl, jsae, jsae-c, oracle or random, or --set sb3_actions=env)"
        )
    dim = rep.model.config.action_dim
    return observation, gym.spaces.Box(-1.0, 1.0, (dim,), np.float32)


def new_model(config, env: gym.Env, device, **overrides: Any):
    """``config.algo``'s SB3 model on ``env`` (an MLP policy), seeded with ``config.seed``."""
    cls = algorithm_class(config.algo)
    kwargs = {**config.sb3_kwargs, **overrides}
    try:
        return cls("MlpPolicy", env, seed=config.seed, device=device, verbose=0, **kwargs)
    except (TypeError, ValueError, AssertionError) as exc:
        raise UsageError(f"{config.algo} refused its settings {kwargs}: {exc}") from None


class _SpacesOnly(gym.Env):
    """An env of two spaces and no dynamics: what an SB3 model needs to build its policy
    networks when only the weights are loaded (``load_policy``)."""

    def __init__(self, observation_space: gym.Space, action_space: gym.Space) -> None:
        self.observation_space, self.action_space = observation_space, action_space

    def reset(self, *, seed=None, options=None):
        raise SarlError("a loaded SB3 policy acts through Policy.act; it has no env to reset")

    def step(self, action):
        raise SarlError("a loaded SB3 policy acts through Policy.act; it has no env to step")


class SB3Agent:
    """Trained SB3 policies, one per seed, seen as a sarl agent (greedy actions, env actions,
    checkpoint state); SB3 itself trains them (:mod:`~sarl_cli.policy.runners.sb3`).

    Args:
        policies: each seed's SB3 policy (``model.policy``).
        decode: how a latent action becomes an env action
            (:func:`~sarl_cli.repr.latent_decoding.decoding_for`); None for an algorithm that picks
            env actions.
        device: where the latents arrive.

    A policy whose actions are a box has its greedy actions clipped into it, as SB3's
    ``predict`` does (its bounds kept as tensors on the policy's device).
    """

    def __init__(self, policies: list, decode, device) -> None:
        self.policies, self.decode, self.device = policies, decode, device
        space = policies[0].action_space
        self.box = isinstance(space, gym.spaces.Box)
        self.bounds = (
            [
                tuple(torch.as_tensor(b, device=p.device) for b in (space.low, space.high))
                for p in policies
            ]
            if self.box
            else None
        )
        self.action_dim = None if decode is None else space.shape[0]
        self.replay_action = ((), np.int64) if decode is None else ((self.action_dim,), np.float32)

    @classmethod
    def wrap(cls, config, rep, policies: list, device) -> SB3Agent:
        """The agent of SB3 policies trained on ``rep``'s latent MDP under ``config``."""
        if takes_env_actions(config):
            return cls(policies, None, device)
        return cls(policies, decoding_for(rep, config.latent_action_decoding), device)

    @classmethod
    def build(cls, config, rep, action_space: ActionSpace, device, seeds: list[int]) -> SB3Agent:
        """Untrained policies of ``config.algo``'s networks, one per seed (``load_policy`` then
        loads their weights)."""
        spaces = _SpacesOnly(*latent_spaces(config, rep, action_space))
        params = algorithm_kwargs(config.algo)
        small = {"buffer_size": 1} if "buffer_size" in params else {}  # no replay to fill
        models = [new_model(config.replace(seed=seed), spaces, device, **small) for seed in seeds]
        return cls.wrap(config, rep, [model.policy for model in models], device)

    @torch.no_grad()
    def greedy(self, latents: torch.Tensor) -> torch.Tensor:
        """Each seed's deterministic action (SB3's ``predict(deterministic=True)``)."""

        def act(index: int, rows: torch.Tensor) -> torch.Tensor:
            policy = self.policies[index]
            actions = policy._predict(rows.to(policy.device), deterministic=True)
            if self.box:
                low, high = self.bounds[index]
                actions = torch.minimum(torch.maximum(actions, low), high)
            return actions.to(rows.device)

        return per_seed(range(len(self.policies)), act, latents)

    @torch.no_grad()
    def env_actions(self, latents: torch.Tensor, greedy: torch.Tensor) -> torch.Tensor:
        if self.decode is None:
            return greedy if self.box else greedy.long()
        return per_seed(self.policies, lambda _, s, a: self.decode(s, a), latents, greedy)

    def member_state_dict(self, index: int) -> dict[str, torch.Tensor]:
        state = self.policies[index].state_dict()
        return {name: tensor.detach().cpu() for name, tensor in state.items()}

    def load_member_state_dicts(self, states: list[dict[str, torch.Tensor]]) -> None:
        for policy, state in zip(self.policies, states, strict=True):
            policy.load_state_dict(state)
