"""A learned representation's latent MDP as gymnasium wrappers, for any RL library.

:func:`make_env` rebuilds the env a representation was trained on, exactly as every sarl stage
does (preset or gymnasium id, env kwargs, the dataset's recorded wrappers, ``--pixels``,
``--obs-size`` and ``--frame-stack``), and shows it through the representation:

- :class:`LatentObservation`: observations are φ_e(o) (φ of ``info["state"]`` for the
  ``oracle``), float32 vectors; ``info`` keeps the env's ground truth;
- :class:`LatentActions`: actions are latent actions ā ∈ [−1, 1]^dim ā, which δ_d decodes
  to env actions as ``fit-policy --algo td3`` does (argmax δ_d(ā), or the nearest code, for
  discrete actions; δ_d(ā) clipped into the box for continuous ones).

A latent is :meth:`~sarl_cli.repr.api.Representation.encode` of the frame, bit for bit (cached
by frame, as in ``fit-policy``: on a maze each distinct frame is encoded once), so a policy
trained here sees the numbers a sarl policy sees. The encoder is frozen (as
stable-baselines3's maintainers advise for a frozen feature extractor, a wrapper saves its
computation from the learner's graph); to train it further, use
:class:`sarl_cli.sb3.SarlExtractor`.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

from sarl_cli.errors import UsageError

if TYPE_CHECKING:
    from sarl_cli.repr.api import Representation

#: How latent actions become discrete env actions (``fit-policy``'s latent_action_decoding).
DECODINGS = ("decoder", "nearest-code")


class LatentObservation(gym.ObservationWrapper, gym.utils.RecordConstructorArgs):
    """``obs`` -> φ_e(obs), a float32 ``Box(-inf, inf, (latent_dim,))``; for a representation
    that reads the ground-truth state (the ``oracle``), φ of ``info["state"]``.

    Args:
        env: an env whose observations are the frames ``representation`` was trained on.
        representation: a loaded :class:`~sarl_cli.repr.api.Representation`.
    """

    def __init__(self, env: gym.Env, representation: Representation) -> None:
        from sarl_cli.policy.latent_env import LatentCache

        gym.utils.RecordConstructorArgs.__init__(self, representation=representation)
        gym.ObservationWrapper.__init__(self, env)
        self.representation = representation
        self.cache = LatentCache(representation)  # exact: frozen encoder, frames of states
        dim = representation.latent_dim
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (dim,), np.float32)
        #: The latent of the latest observation (what nearest-code decoding acts in).
        self.latent: np.ndarray | None = None

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        return self._latent(obs, info), info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return self._latent(obs, info), reward, terminated, truncated, info

    def observation(self, observation):
        return self._latent(observation, {})

    def _latent(self, obs, info: dict) -> np.ndarray:
        self.latent = self.cache(np.asarray(obs), info.get("state"))
        return self.latent


class LatentActions(gym.ActionWrapper, gym.utils.RecordConstructorArgs):
    """Latent actions ā in ``Box(-1, 1, (action_dim,))`` -> env actions, through the
    representation's frozen δ_d.

    Args:
        env: a :class:`LatentObservation` env (or one that wraps it).
        representation: the representation whose action decoder decodes; it must have one
            (sarl, jsae, jsae-c, oracle, random).
        decoding: ``decoder`` (argmax δ_d(ā) for discrete actions, δ_d(ā) clipped into a box)
            or ``nearest-code`` (the discrete action whose code ψ_e(s̄, a) lies nearest ā in
            the current latent state).
    """

    def __init__(
        self, env: gym.Env, representation: Representation, decoding: str = "decoder"
    ) -> None:
        gym.utils.RecordConstructorArgs.__init__(
            self, representation=representation, decoding=decoding
        )
        gym.ActionWrapper.__init__(self, env)
        if not representation.has_action_encoder:
            raise UsageError(
                f"the {representation.method} representation has no latent actions "
                "(use sarl, jsae, jsae-c, oracle or random)"
            )
        if decoding not in DECODINGS:
            raise UsageError(f"decoding must be one of {', '.join(DECODINGS)}, got {decoding!r}")
        if decoding == "nearest-code" and not representation.action_space.is_discrete:
            raise UsageError("nearest-code decoding picks among discrete actions; this is a box")
        self.representation, self.decoding = representation, decoding
        self.latents, self.nearest = None, None
        if decoding == "nearest-code":
            from sarl_cli.policy.latent_decoding import NearestCode

            self.latents, self.nearest = _latent_source(env), NearestCode(representation.model)
        dim = representation.model.config.action_dim
        self.action_space = gym.spaces.Box(-1.0, 1.0, (dim,), np.float32)

    def action(self, action):
        latent_action = np.clip(np.asarray(action, np.float32), -1.0, 1.0)[None]
        rep = self.representation
        if self.nearest is not None:
            import torch

            latent = torch.from_numpy(self.latents.latent[None])
            chosen = self.nearest(latent, torch.from_numpy(latent_action))[0].item()
        else:
            chosen = rep.decode_actions(latent_action)[0]
        return int(chosen) if rep.action_space.is_discrete else chosen


def _latent_source(env: gym.Env) -> LatentObservation:
    """The :class:`LatentObservation` ``env`` is or wraps (nearest-code decoding needs the
    current latent state)."""
    while isinstance(env, gym.Wrapper):
        if isinstance(env, LatentObservation):
            return env
        env = env.env
    raise UsageError("nearest-code decoding needs a LatentObservation env beneath it")


def make_env(
    representation: str | Path | Representation,
    latent_actions: bool = False,
    decoding: str = "decoder",
    **env_kwargs: Any,
) -> gym.Env:
    """The env ``representation`` was trained on, seen through it: latent observations and,
    with ``latent_actions``, latent actions (:class:`LatentActions`).

    Args:
        representation: a representation checkpoint's path, or a loaded one.
        latent_actions: act with latent actions ā decoded by δ_d, else with env actions.
        decoding: how a latent action becomes a discrete env action (see
            :class:`LatentActions`).
        env_kwargs: env arguments over the recorded ones; only ``n_distractors`` may differ
            (the paper evaluates with distractors the representation never saw).
    """
    from sarl_cli.envs.third_party import ObsSpec
    from sarl_cli.envs.third_party import make_env as make_frames_env
    from sarl_cli.policy.stage import check_env_matches
    from sarl_cli.repr.api import Representation, load_representation

    rep = (
        representation
        if isinstance(representation, Representation)
        else load_representation(representation)
    )
    meta = rep.metadata
    kwargs = {**meta["env_kwargs"], **env_kwargs}
    check_env_matches(meta, meta["env_id"], kwargs)
    env = make_frames_env(meta["env_id"], kwargs, ObsSpec.from_attrs(meta.get("env_obs", {})))
    env = LatentObservation(env, rep)
    return LatentActions(env, rep, decoding) if latent_actions else env


def greedy_success(predict, env: gym.Env, episodes: int = 20, max_steps: int = 10_000) -> float:
    """The share of ``episodes`` episodes, from the reset seeds 0, 1, ..., that reach the goal
    (the env's ``info["is_success"]``, else termination) when ``predict(obs)`` picks every
    action: e.g. ``lambda obs: model.predict(obs, deterministic=True)[0]`` for an SB3 model."""
    reached = 0
    for seed in range(episodes):
        obs, _ = env.reset(seed=seed)
        for _ in range(max_steps):
            obs, _, terminated, truncated, info = env.step(predict(obs))
            if terminated or truncated:
                reached += bool(info.get("is_success", terminated))
                break
    return reached / episodes
