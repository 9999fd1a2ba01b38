"""The reference representations (oracle, random) through fit-repr, fit-policy and the APIs,
and TD3's nearest-code decoding of latent actions."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch
from typer.testing import CliRunner

import sarl_cli
from sarl_cli.checkpoint import file_sha256
from sarl_cli.cli import app
from sarl_cli.errors import SarlError
from sarl_cli.methods import METHODS
from sarl_cli.policy.config import PolicyConfig
from sarl_cli.policy.engine.backends import run_seed
from sarl_cli.policy.engine.job import SeedJob
from sarl_cli.policy.registry import make_agent
from sarl_cli.repr.latent_decoding import NearestCode, action_codes, nearest_code
from sarl_cli.repr.stage import fit_representation
from sarl_cli.repr_config import REFERENCE_METHODS, ReprConfig

ENV = ("sarl/Maze-v0", {"size": 3})


@pytest.fixture(scope="module")
def references(tiny_policy_setup, tmp_path_factory):
    """oracle and random checkpoints on the tiny maze dataset of the policy tests."""
    data = tiny_policy_setup["sarl"].parent / "d.zarr"
    folder = tmp_path_factory.mktemp("references")
    paths = {"data": data}
    for method in REFERENCE_METHODS:
        run = fit_representation(
            data, ReprConfig(method=method), torch.device("cpu"), folder / f"{method}.pt", False
        )
        paths[method] = run.path
    return paths


def policy_job(repr_path, folder, algo, steps=1500, **settings):
    config = PolicyConfig(algo=algo, steps=steps, start_steps=300, eval_every=500, **settings)
    return SeedJob(config, *ENV, str(repr_path), file_sha256(repr_path), str(folder))


def test_references_are_registered_and_untrained():
    for name in REFERENCE_METHODS:
        assert name in METHODS and not METHODS[name].trainable


def test_oracle_is_the_scaled_ground_truth_state(references):
    rep = sarl_cli.load_representation(references["oracle"])
    meta = rep.metadata
    assert meta["latent_dim"] == 2 and meta["config"]["epochs"] == 0 and meta["history"] == []
    metrics = meta["metrics"]
    assert metrics["probe_r2"] == pytest.approx(1.0) and metrics["knn_cell_accuracy"] == 1.0
    assert not any(name.startswith("loss_") for name in metrics)
    # cells 0, 1, 2 of the 3x3 maze map to -1, 0, 1 on each axis
    states = np.array([[0, 0], [1, 2], [2, 1]], np.float32)
    np.testing.assert_allclose(rep.encode(None, state=states), [[-1, -1], [0, 1], [1, 0]])
    np.testing.assert_allclose(rep.encode(None, state=states[1]), [0, 1])
    with pytest.raises(SarlError, match="ground-truth state, not pixels: pass state="):
        rep.encode(np.zeros((1, 50, 50, 3), np.uint8))
    with pytest.raises(SarlError, match=r"state= must be \(B, state_dim\)"):
        rep.encode(None, state=np.zeros((4, 3), np.float32))


def test_references_have_a_fixed_latent_action_space(references):
    for method in REFERENCE_METHODS:
        rep = sarl_cli.load_representation(references[method])
        metrics = rep.metadata["metrics"]
        assert rep.metadata["action_dim"] == 4  # K, the env's number of actions
        assert metrics["action_accuracy"] == 1.0
        assert metrics["decoder_min_share"] == pytest.approx(0.25, abs=0.03)
        codes = rep.encode_actions(np.zeros((4, rep.latent_dim)), np.arange(4))
        np.testing.assert_array_equal(codes, 2 * np.eye(4) - 1)
        np.testing.assert_array_equal(rep.decode_actions(codes), np.arange(4))


def test_random_is_a_frozen_seeded_pixel_encoder(references, tmp_path):
    rep = sarl_cli.load_representation(references["random"])
    assert rep.latent_dim == ReprConfig().latent_dim and not rep.reads_state
    env = gym.make(*ENV[:1], **ENV[1])
    frames = np.stack([env.reset(seed=s)[0] for s in range(6)])
    z = rep.encode(frames)
    assert z.shape == (6, rep.latent_dim) and np.unique(z.round(6), axis=0).shape[0] > 1
    again = fit_representation(
        references["data"],
        ReprConfig(method="random"),
        torch.device("cpu"),
        tmp_path / "r.pt",
        False,
    )
    np.testing.assert_array_equal(sarl_cli.load_representation(again.path).encode(frames), z)
    other = fit_representation(
        references["data"],
        ReprConfig(method="random", seed=1),
        torch.device("cpu"),
        tmp_path / "r1.pt",
        False,
    )
    assert not np.allclose(sarl_cli.load_representation(other.path).encode(frames), z)


def test_oracle_dqn_learns_the_tiny_maze_and_acts_from_the_state(references, tmp_path):
    meta = run_seed(policy_job(references["oracle"], tmp_path, "dqn"))
    assert meta["last_eval"]["success_rate"] == 1.0
    assert meta["last_eval"]["mean_excess_steps"] <= 0.5
    policy = sarl_cli.load_policy(tmp_path / "checkpoint.pt")
    env = gym.make(ENV[0], **ENV[1])
    for start in range(5):
        obs, info = env.reset(seed=start)
        for _ in range(env.unwrapped.shortest_path_length()):
            obs, _, terminated, _, info = env.step(policy.act(obs, state=info["state"]))
        assert terminated
    with pytest.raises(SarlError, match="pass state="):
        policy.act(obs)


@pytest.mark.parametrize("method", REFERENCE_METHODS)
def test_td3_runs_on_the_fixed_action_space(method, references, tmp_path):
    meta = run_seed(policy_job(references[method], tmp_path, "td3", steps=600))
    assert meta["progress"]["env_step"] == 600 and 0 <= meta["last_eval"]["success_rate"] <= 1


def test_plan_refuses_a_reference(references, tmp_path):
    with pytest.raises(SarlError, match="latent transition and reward model"):
        run_seed(policy_job(references["oracle"], tmp_path, "plan"))


def test_cli_fit_repr_and_plot_a_reference(references, tmp_path):
    runner = CliRunner()
    out = tmp_path / "oracle.pt"
    args = ["fit-repr", "--method", "oracle", "--data", str(references["data"]), "--out", str(out)]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    assert "probe_r2" in result.output
    figures = tmp_path / "figures"
    result = runner.invoke(app, ["plot", "pca", str(out), "--out", str(figures)])
    assert result.exit_code == 0, result.output
    assert list(figures.glob("*.png"))
    result = runner.invoke(app, ["plot", "transitions", str(out), "--out", str(figures)])
    assert result.exit_code == 1 and "no latent transition model" in result.output


def test_nearest_code_decodes_each_actions_own_code_and_the_nearest_otherwise(
    tiny_policy_setup,
):
    rep = sarl_cli.load_representation(tiny_policy_setup["sarl"])
    env = gym.make(ENV[0], **ENV[1])
    frames = np.stack([env.reset(seed=s)[0] for s in range(8)])
    latents = torch.from_numpy(rep.encode(frames))
    codes = action_codes(rep.model, latents)  # (8, K, dim ā)
    assert codes.shape == (8, 4, rep.model.config.action_dim)
    for a in range(4):  # ā = ψ_e(s̄, a) acts as a in every state
        assert (nearest_code(codes, codes[:, a]) == a).all()
    nearest = PolicyConfig(algo="td3", latent_action_decoding="nearest-code")
    agent = make_agent(nearest, rep, rep.action_space, "cpu", [0])
    latent_actions = torch.rand(8, codes.shape[-1]) * 2 - 1
    brute = torch.cdist(latent_actions[:, None], codes).squeeze(1).argmin(-1)
    # the agent's tensors carry a leading seed axis (one seed here)
    assert torch.equal(agent.env_actions(latents[None], latent_actions[None])[0], brute)
    paper = make_agent(PolicyConfig(algo="td3"), rep, rep.action_space, "cpu", [0])
    decoded = rep.model.decode_actions(latent_actions).argmax(-1)
    assert torch.equal(paper.env_actions(latents[None], latent_actions[None])[0], decoded)
    many = torch.rand(1, 4096, codes.shape[-1]) * 2 - 1
    same_state = latents[None, :1].expand(1, 4096, -1)
    shares = np.bincount(agent.env_actions(same_state, many)[0].numpy(), minlength=4)
    assert (shares > 0).all()  # every action owns a cell of the box in this state


def test_nearest_code_policy_trains_and_reloads(tiny_policy_setup, tmp_path):
    job = policy_job(
        tiny_policy_setup["sarl"], tmp_path, "td3", steps=600, latent_action_decoding="nearest-code"
    )
    run_seed(job)
    policy = sarl_cli.load_policy(tmp_path / "checkpoint.pt")
    assert isinstance(policy.agent.decode, NearestCode)
    assert policy.act(np.zeros((2, 50, 50, 3), np.uint8)).shape == (2,)
    with pytest.raises(SarlError, match="latent_action_decoding"):
        PolicyConfig(latent_action_decoding="nearest").validate()


def test_oracle_on_a_pixel_rendered_third_party_env(tmp_path):
    """On CartPole --pixels the oracle's state is the env's own observation vector, through
    fit-repr, fit-policy (the recorded recipe rebuilds the env) and Policy.act."""
    runner = CliRunner()
    data, rep_path, out = tmp_path / "cart.zarr", tmp_path / "oracle.pt", tmp_path / "pol"
    args = ["collect", "--env", "CartPole-v1", "--pixels", "--obs-size", "30x45"]
    result = runner.invoke(app, [*args, "--samples", "300", "--out", str(data)])
    assert result.exit_code == 0, result.output
    args = ["fit-repr", "--method", "oracle", "--data", str(data), "--out", str(rep_path)]
    assert runner.invoke(app, args).exit_code == 0
    rep = sarl_cli.load_representation(rep_path)
    assert rep.latent_dim == 4 and rep.metadata["metrics"]["probe_r2"] == pytest.approx(1.0)
    args = ["fit-policy", "--algo", "dqn", "--repr", str(rep_path), "--steps", "300"]
    result = runner.invoke(app, [*args, "--eval-every", "300", "--out", str(out)])
    assert result.exit_code == 0, result.output
    policy = sarl_cli.load_policy(out / "seed-0" / "checkpoint.pt")
    env = gym.make("CartPole-v1")
    obs, _ = env.reset(seed=0)
    assert policy.act(None, state=obs) in (0, 1)
