"""A learned representation's latent MDP as gymnasium wrappers, for any RL library.

:func:`make_env` rebuilds the env a representation was trained on, exactly as every sarl stage
does (preset or gymnasium id, env kwargs, the dataset's recorded wrappers, ``--pixels``,
``--obs-size`` and ``--frame-stack``), and shows it through the representation:

- :class:`LatentObservation`: observations are φ_e(o) (φ of ``info["state"]`` for the
  ``oracle``), float32 vectors; ``info`` keeps the env's ground truth;
- :class:`LatentActions`: actions are latent actions ā ∈ [−1, 1]^dim ā, which δ_d decodes
  to env actions as ``fit-policy --algo td3`` does (argmax δ_d(ā), or the nearest code, for
  discrete actions; δ_d(ā) clipped into the box for continuous ones);
- :func:`make_vector_env`, :class:`VectorLatentObservation` and :class:`VectorLatentActions`:
  the same for a gymnasium vector env, every env's frames encoded in one call a step.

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
        representation: a loaded [Representation][sarl_cli.repr.api.Representation].
    """

    def __init__(self, env: gym.Env, representation: Representation) -> None:
        from sarl_cli.repr.latent_cache import LatentCache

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


class _Decoder:
    """Latent actions (N, dim ā) in latent states (N, dim s̄) -> N env actions, as
    ``fit-policy --algo td3`` decodes them; checks that the representation can."""

    def __init__(self, representation: Representation, decoding: str) -> None:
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
        self.nearest = None
        if decoding == "nearest-code":
            from sarl_cli.repr.latent_decoding import NearestCode

            self.nearest = NearestCode(representation.model)
        dim = representation.model.config.action_dim
        self.space = gym.spaces.Box(-1.0, 1.0, (dim,), np.float32)

    def __call__(self, latents: np.ndarray | None, actions) -> np.ndarray:
        latent_actions = np.clip(np.asarray(actions, np.float32), -1.0, 1.0)
        if self.nearest is None:
            return self.representation.decode_actions(latent_actions)
        import torch

        chosen = self.nearest(torch.from_numpy(latents), torch.from_numpy(latent_actions))
        return chosen.numpy()


class LatentActions(gym.ActionWrapper, gym.utils.RecordConstructorArgs):
    """Latent actions ā in ``Box(-1, 1, (action_dim,))`` -> env actions, through the
    representation's frozen δ_d.

    Args:
        env: a [LatentObservation][sarl_cli.wrappers.LatentObservation] env (or one that wraps it).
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
        self.decode = _Decoder(representation, decoding)
        self.latents = _latent_source(env) if decoding == "nearest-code" else None
        self.action_space = self.decode.space

    def action(self, action):
        latent = None if self.latents is None else self.latents.latent[None]
        chosen = self.decode(latent, np.asarray(action)[None])[0]
        return int(chosen) if self.decode.representation.action_space.is_discrete else chosen


class VectorLatentObservation(gym.vector.VectorObservationWrapper):
    """A vector env's frames -> latents, all its envs' frames in one encoder call a step
    ([LatentObservation][sarl_cli.wrappers.LatentObservation]'s latents, bit for bit, as
    ``encode`` gives a frame the same bits in any batch); ``infos`` keep the ground truth.

    Args:
        env: a vector env of the frames ``representation`` was trained on.
        representation: a loaded [Representation][sarl_cli.repr.api.Representation].
    """

    def __init__(self, env: gym.vector.VectorEnv, representation: Representation) -> None:
        from sarl_cli.repr.latent_cache import LatentCache

        super().__init__(env)
        self.representation, self.cache = representation, LatentCache(representation)
        dim = representation.latent_dim
        self.single_observation_space = gym.spaces.Box(-np.inf, np.inf, (dim,), np.float32)
        self.observation_space = gym.vector.utils.batch_space(
            self.single_observation_space, env.num_envs
        )
        #: The latents of the latest observations (what nearest-code decoding acts in).
        self.latents: np.ndarray | None = None

    def reset(self, *, seed=None, options=None):
        obs, infos = self.env.reset(seed=seed, options=options)
        return self._latents(obs, infos), infos

    def step(self, actions):
        obs, rewards, terminations, truncations, infos = self.env.step(actions)
        return self._latents(obs, infos), rewards, terminations, truncations, infos

    def observations(self, observations):
        return self._latents(observations, {})

    def _latents(self, obs, infos: dict) -> np.ndarray:
        states = infos.get("state") if self.representation.reads_state else None
        states = None if states is None else list(states)
        self.latents = self.cache.encode(np.asarray(obs), states)
        return self.latents


class VectorLatentActions(gym.vector.VectorActionWrapper):
    """[LatentActions][sarl_cli.wrappers.LatentActions] for a vector env: every env's latent
    action decoded in one call a step.

    Args:
        env: a [VectorLatentObservation][sarl_cli.wrappers.VectorLatentObservation] env (or
            one that wraps it).
        representation: as for [LatentActions][sarl_cli.wrappers.LatentActions].
        decoding: as for [LatentActions][sarl_cli.wrappers.LatentActions].
    """

    def __init__(
        self, env: gym.vector.VectorEnv, representation: Representation, decoding: str = "decoder"
    ) -> None:
        super().__init__(env)
        self.decode = _Decoder(representation, decoding)
        self.source = _latent_source(env, VectorLatentObservation)
        self.single_action_space = self.decode.space
        self.action_space = gym.vector.utils.batch_space(self.decode.space, env.num_envs)

    def actions(self, actions):
        chosen = self.decode(self.source.latents, actions)
        return chosen.astype(np.int64) if chosen.ndim == 1 else chosen


def _latent_source(env, kind: type = None):
    """The :class:`LatentObservation` (or ``kind``) ``env`` is or wraps (nearest-code
    decoding needs the current latent state)."""
    kind = kind or LatentObservation
    while isinstance(env, gym.Wrapper | gym.vector.VectorWrapper):
        if isinstance(env, kind):
            return env
        env = env.env
    raise UsageError(f"nearest-code decoding needs a {kind.__name__} env beneath it")


def make_env(
    representation: str | Path | Representation,
    latent_actions: bool = False,
    decoding: str = "decoder",
    **env_kwargs: Any,
) -> gym.Env:
    """The env ``representation`` was trained on, seen through it: latent observations and,
    with ``latent_actions``, latent actions ([LatentActions][sarl_cli.wrappers.LatentActions]).

    Args:
        representation: a representation checkpoint's path, or a loaded one.
        latent_actions: act with latent actions ā decoded by δ_d, else with env actions.
        decoding: how a latent action becomes a discrete env action (see
            [LatentActions][sarl_cli.wrappers.LatentActions]).
        env_kwargs: env arguments over the recorded ones; only ``n_distractors`` may differ
            (the paper evaluates with distractors the representation never saw).
    """
    rep, make_frames = _recipe(representation, env_kwargs)
    env = LatentObservation(make_frames(), rep)
    return LatentActions(env, rep, decoding) if latent_actions else env


def make_vector_env(
    representation: str | Path | Representation,
    num_envs: int,
    latent_actions: bool = False,
    decoding: str = "decoder",
    **env_kwargs: Any,
) -> gym.vector.VectorEnv:
    """[make_env][sarl_cli.wrappers.make_env] as a gymnasium ``SyncVectorEnv`` of
    ``num_envs`` envs, whose frames are encoded together, in one call a step
    ([VectorLatentObservation][sarl_cli.wrappers.VectorLatentObservation]), and whose latent
    actions are decoded together ([VectorLatentActions][sarl_cli.wrappers.VectorLatentActions]).
    """
    rep, make_frames = _recipe(representation, env_kwargs)
    env = VectorLatentObservation(gym.vector.SyncVectorEnv([make_frames] * num_envs), rep)
    return VectorLatentActions(env, rep, decoding) if latent_actions else env


def _recipe(representation, env_kwargs: dict[str, Any]):
    """The loaded representation, and a function that builds its env's frames env from the
    recorded recipe (with ``env_kwargs`` over the recorded kwargs, checked)."""
    from sarl_cli.envs.third_party import ObsSpec
    from sarl_cli.envs.third_party import make_env as make_frames_env
    from sarl_cli.repr.api import Representation, check_env_matches, load_representation

    rep = (
        representation
        if isinstance(representation, Representation)
        else load_representation(representation)
    )
    meta = rep.metadata
    kwargs = {**meta["env_kwargs"], **env_kwargs}
    check_env_matches(meta, meta["env_id"], kwargs)
    spec = ObsSpec.from_attrs(meta.get("env_obs", {}))
    return rep, lambda: make_frames_env(meta["env_id"], kwargs, spec)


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
