"""The latent MDP for other RL libraries: ``sarl_cli.make_env`` and ``sarl_cli.wrappers``.

Its latents are ``Representation.encode`` of the env's own frames, bit for bit, on a sarl maze
and on a third-party env with recorded wrappers and stacked frames; its latent actions decode
as fit-policy's TD3 decodes them; it passes gymnasium's env checker.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch
from cli_helpers import invoke
from gymnasium.utils.env_checker import check_env

import sarl_cli
from sarl_cli.envs.third_party import ObsSpec
from sarl_cli.envs.third_party import make_env as make_frames_env
from sarl_cli.errors import UsageError
from sarl_cli.methods import ReprConfig
from sarl_cli.repr.latent_decoding import NearestCode
from sarl_cli.repr.stage import fit_representation
from sarl_cli.wrappers import LatentActions, LatentObservation, greedy_success


def frames_env(rep):
    """The env of ``rep`` as every stage builds it, without the representation."""
    meta = rep.metadata
    return make_frames_env(meta["env_id"], meta["env_kwargs"], ObsSpec.from_attrs(meta["env_obs"]))


def assert_latents_are_encodings(env, rep, steps: int = 12) -> None:
    """Step ``env`` and a plain copy of its env alike: every latent is encode of the frame."""
    raw = frames_env(rep)
    latent, info = env.reset(seed=7)
    frame, raw_info = raw.reset(seed=7)
    raw.action_space.seed(0)
    for _ in range(steps):
        assert latent.dtype == np.float32 and env.observation_space.contains(latent)
        assert np.array_equal(latent, rep.encode(frame))
        assert np.array_equal(info.get("state"), raw_info.get("state"))
        action = raw.action_space.sample()
        latent, _, terminated, truncated, info = env.step(action)
        frame, _, raw_done, raw_cut, raw_info = raw.step(action)
        assert (terminated, truncated) == (raw_done, raw_cut)
        if terminated or truncated:
            latent, info = env.reset(seed=8)
            frame, raw_info = raw.reset(seed=8)


def test_make_env_shows_the_maze_through_its_representation(tiny_policy_setup):
    rep = sarl_cli.load_representation(tiny_policy_setup["sarl"])
    env = sarl_cli.make_env(tiny_policy_setup["sarl"])
    check_env(env.unwrapped)
    check_env(env, skip_render_check=True)
    assert env.observation_space == gym.spaces.Box(-np.inf, np.inf, (rep.latent_dim,), np.float32)
    assert env.action_space == gym.spaces.Discrete(4)
    assert_latents_are_encodings(env, rep)
    with_distractors = sarl_cli.make_env(rep, n_distractors=2)  # the paper's unseen distractors
    assert with_distractors.unwrapped.config.n_distractors == 2
    assert len(with_distractors.reset(seed=0)[1]["state"]) == 2 + 2 * 2  # agent, 2 circles
    with pytest.raises(UsageError, match="differ from the representation"):
        sarl_cli.make_env(rep, size=5)


def test_a_representations_arrays_own_their_memory(tiny_policy_setup):
    """Latents, latent actions, decoded actions and ΔT are numpy arrays of their own, not views
    of torch tensors: keeping many views (the latent cache on the robot, whose frames all
    miss) kept their tensors, which pinned 3.4 MB of freed heap each on a 2-core EPYC."""
    rep = sarl_cli.load_representation(tiny_policy_setup["sarl"])
    frames = np.random.default_rng(0).integers(0, 256, (3, *rep.model.obs_shape), np.uint8)
    latents = rep.encode(frames)
    actions = np.array([0, 1, 2])
    latent_actions = rep.encode_actions(latents, actions)
    decoded, delta = rep.decode_actions(latent_actions), rep.transition_delta(latents, actions)
    for array in (latents, rep.encode(frames[0]), latent_actions, decoded, delta):
        assert array.base is None and array.flags.owndata


@pytest.mark.parametrize("decoding", ["decoder", "nearest-code"])
def test_latent_actions_decode_as_fit_policy_decodes_them(tiny_policy_setup, decoding):
    rep = sarl_cli.load_representation(tiny_policy_setup["sarl"])
    env = sarl_cli.make_env(rep, latent_actions=True, decoding=decoding)
    check_env(env, skip_render_check=True)
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (rep.model.config.action_dim,))
    latent, _ = env.reset(seed=1)
    for code in np.random.default_rng(2).uniform(-1, 1, (20, env.action_space.shape[0])):
        code = code.astype(np.float32)
        if decoding == "decoder":
            expected = int(rep.decode_actions(code[None])[0])
        else:
            nearest = NearestCode(rep.model)
            expected = int(nearest(torch.from_numpy(latent[None]), torch.from_numpy(code[None])))
        assert env.action(code) == expected
        latent, _, terminated, truncated, _ = env.step(code)
        if terminated or truncated:
            latent, _ = env.reset()


def test_the_oracle_encodes_the_ground_truth_state(tiny_maze_store, tmp_path):
    run = fit_representation(
        tiny_maze_store, ReprConfig(method="oracle"), torch.device("cpu"), tmp_path / "o.pt", False
    )
    rep = sarl_cli.load_representation(run.path)
    env = sarl_cli.make_env(rep, latent_actions=True)
    check_env(env, skip_render_check=True)
    latent, info = env.reset(seed=3)
    assert np.array_equal(latent, rep.encode(None, state=info["state"]))


def test_a_third_party_env_keeps_its_wrappers_and_stacked_frames(tmp_path):
    """MountainCarContinuous from pixels, resized and two frames stacked, as collected."""
    store = tmp_path / "mc.zarr"
    args = ["--env", "MountainCarContinuous-v0", "--pixels", "--obs-size", "24", "--frame-stack"]
    result = invoke("collect", *args, 2, "--samples", 64, "--out", store)
    assert result.exit_code == 0, result.output
    run = fit_representation(
        store, ReprConfig(method="random"), torch.device("cpu"), tmp_path / "r.pt", False
    )
    rep = sarl_cli.load_representation(run.path)
    env = sarl_cli.make_env(rep, latent_actions=True)
    assert isinstance(env, LatentActions) and isinstance(env.env, LatentObservation)
    check_env(env, skip_render_check=True)
    assert_latents_are_encodings(env.env, rep, steps=6)
    with pytest.raises(UsageError, match="picks among discrete actions"):
        sarl_cli.make_env(rep, latent_actions=True, decoding="nearest-code")


def test_a_representation_without_latent_actions_refuses_them(tiny_policy_setup):
    with pytest.raises(UsageError, match="has no latent actions"):
        sarl_cli.make_env(tiny_policy_setup["mdp-h"], latent_actions=True)
    env = sarl_cli.make_env(tiny_policy_setup["mdp-h"])  # latent states with env actions
    check_env(env, skip_render_check=True)


def test_sb3_ppo_learns_the_tiny_maze_in_the_latent_mdp(tiny_policy_setup):
    """The paper's "any policy gradient algorithm": SB3's PPO, untouched, on sarl's latent
    states (env actions), reaches the goal of the 3x3 maze from 20 fixed starts."""
    from stable_baselines3 import PPO

    env = sarl_cli.make_env(tiny_policy_setup["sarl"])
    torch.manual_seed(0)
    # At lr 1e-3 every one of 18 seeds learned it on an AVX2 EPYC; at 3e-3 some collapse, and
    # which ones depends on the CPU's kernels.
    model = PPO("MlpPolicy", env, n_steps=256, batch_size=64, learning_rate=1e-3, seed=0)
    model.learn(6_000)
    evaluation = sarl_cli.make_env(tiny_policy_setup["sarl"])
    predict = lambda obs: model.predict(obs, deterministic=True)[0]  # noqa: E731
    assert greedy_success(predict, evaluation, episodes=20, max_steps=50) >= 0.9


@pytest.mark.parametrize("freeze", [True, False])
def test_the_sb3_extractor_gives_encodes_latents(tiny_policy_setup, freeze):
    from stable_baselines3 import PPO

    from sarl_cli.sb3 import SarlExtractor

    rep = sarl_cli.load_representation(tiny_policy_setup["sarl"])
    env = frames_env(rep)
    kwargs = {"representation": rep, "freeze": freeze}
    model = PPO(
        "CnnPolicy",
        env,
        n_steps=64,
        batch_size=32,
        policy_kwargs={
            "features_extractor_class": SarlExtractor,
            "features_extractor_kwargs": kwargs,
        },
    )
    extractor = model.policy.features_extractor
    frames = np.stack([env.reset(seed=s)[0] for s in range(5)])
    observation = torch.as_tensor(frames).permute(0, 3, 1, 2).float() / 255.0  # SB3's input
    features = extractor(observation).detach().numpy()
    if freeze:
        assert np.array_equal(features, rep.encode(frames))
        assert not any(p.requires_grad for p in extractor.parameters())
    else:
        np.testing.assert_allclose(features, rep.encode(frames), rtol=1e-4, atol=1e-5)
        assert all(p.requires_grad for p in extractor.parameters())
        extractor(observation).sum().backward()
        assert all(p.grad is not None for p in extractor.parameters())  # the copy trains
        assert all(p.grad is None for p in rep.model.encoder.parameters())  # not the original


@pytest.mark.parametrize("decoding", ["decoder", "nearest-code"])
def test_a_vector_env_encodes_and_decodes_as_its_envs_one_by_one(tiny_policy_setup, decoding):
    """make_vector_env encodes all its envs' frames in one call a step and decodes all their
    latent actions in one; each env's latents and env actions are the single env's."""
    rep = sarl_cli.load_representation(tiny_policy_setup["sarl"])
    vector = sarl_cli.make_vector_env(rep, 4, latent_actions=True, decoding=decoding)
    singles = [sarl_cli.make_env(rep, latent_actions=True, decoding=decoding) for _ in range(4)]
    assert vector.single_observation_space == singles[0].observation_space
    assert vector.single_action_space == singles[0].action_space
    latents, _ = vector.reset(seed=3)  # env i is reset with seed 3 + i
    alone = [env.reset(seed=3 + i)[0] for i, env in enumerate(singles)]
    rng = np.random.default_rng(0)
    ended = np.zeros(4, bool)
    for _ in range(40):
        assert np.array_equal(latents, np.stack(alone))
        actions = rng.uniform(-1, 1, (4, rep.model.config.action_dim)).astype(np.float32)
        latents, rewards, terminated, truncated, _ = vector.step(actions)
        # gymnasium's next-step autoreset: an env that ended resets on the next step instead
        outcomes = [
            (env.reset()[0], 0.0) if done else env.step(action)[:2]
            for env, action, done in zip(singles, actions, ended, strict=True)
        ]
        alone = [latent for latent, _ in outcomes]
        assert np.array_equal(rewards, [reward for _, reward in outcomes])
        ended = terminated | truncated
