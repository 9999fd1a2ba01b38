"""``sarl fit-policy --algo sb3:NAME``: any stable-baselines3 algorithm on the latent MDP, in
sarl's run folder, read by sarl's plots and policy API unchanged."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from cli_helpers import assert_one_line_error, invoke

import sarl_cli
from sarl_cli.errors import UsageError
from sarl_cli.policy import registry
from sarl_cli.policy.engine.evaluation import EVAL_FIELDS, GroupEvaluator
from sarl_cli.policy.run_folder import CHECKPOINT, EPISODES, EVALS
from sarl_cli.repr.latent_cache import LatentCache

pytest.importorskip("stable_baselines3")

STEPS, EVAL_EVERY = 500, 200  # evaluated at 200, 400 and the last step
PPO_SETTINGS = ("--set", "n_steps=128", "--set", "batch_size=32")


@pytest.fixture(scope="module")
def ppo_run(tiny_policy_setup, tmp_path_factory):
    out = tmp_path_factory.mktemp("sb3") / "ppo"
    result = invoke(
        "fit-policy", "--algo", "sb3:PPO", "--repr", tiny_policy_setup["sarl"], "--seeds", 2,
        "--steps", STEPS, "--eval-every", EVAL_EVERY, "--out", out, "--quiet", *PPO_SETTINGS,
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    return out


def records(path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines()]


def test_an_sb3_run_writes_sarls_seed_folders(ppo_run):
    for seed in (0, 1):
        folder = ppo_run / f"seed-{seed}"
        meta = json.loads((folder / "checkpoint.pt.json").read_text())
        assert meta["algo"] == "sb3:PPO" and meta["progress"]["env_step"] == STEPS  # exactly
        assert meta["progress"]["complete"] and meta["sb3"]["class"].endswith(".PPO")
        assert meta["config"]["sb3_kwargs"] == {"n_steps": 128, "batch_size": 32}
        assert meta["action_dim"] == 5 and meta["inputs"]["representation"]["method"] == "sarl"
        evals = records(folder / EVALS)
        assert [e["env_step"] for e in evals] == [200, 400, 500]
        assert all(set(EVAL_FIELDS) <= set(e) for e in evals)
        assert "value_loss" in evals[-1]  # SB3's training metrics beside the evaluation
        episodes = records(folder / EPISODES)
        ends = [e["env_step"] for e in episodes]
        assert ends == sorted(ends) and ends[-1] <= STEPS
        assert sum(e["length"] for e in episodes) == ends[-1]  # every step of every episode
        assert meta["progress"]["episode_lines"] == len(episodes)


def test_a_loaded_sb3_policy_repeats_its_last_evaluation(ppo_run):
    """load_policy rebuilds the SB3 networks from weights alone; from the same fixed starts
    they act as the trained model did at its last evaluation."""
    policy = sarl_cli.load_policy(ppo_run / "seed-1" / CHECKPOINT)
    meta = policy.metadata
    make = lambda: sarl_cli.make_env(policy.representation).env  # noqa: E731  (frames)
    cache = LatentCache(policy.representation)
    episodes = meta["config"]["eval_episodes"]
    evaluator = GroupEvaluator(make, cache, [1], episodes, torch.device("cpu"))
    again = evaluator(policy.agent, STEPS)[0]
    evaluator.close()
    assert {k: again[k] for k in again} == {k: meta["last_eval"][k] for k in again}


def test_the_greedy_actions_are_sb3s_deterministic_predictions(ppo_run):
    from stable_baselines3 import PPO

    policy = sarl_cli.load_policy(ppo_run / "seed-0" / CHECKPOINT)
    env = sarl_cli.make_env(policy.representation, latent_actions=True)
    model = PPO("MlpPolicy", env, n_steps=128, batch_size=32)
    model.policy.load_state_dict(policy.agent.policies[0].state_dict())
    latents = np.stack([env.reset(seed=s)[0] for s in range(6)])
    ours = policy.agent.greedy(torch.from_numpy(latents)[None])[0].numpy()
    np.testing.assert_array_equal(ours, model.predict(latents, deterministic=True)[0])


def test_plot_curves_draws_an_sb3_run_beside_dqn(ppo_run, tiny_policy_setup, tmp_path):
    dqn = tmp_path / "dqn"
    result = invoke(
        "fit-policy", "--algo", "dqn", "--repr", tiny_policy_setup["mdp-h"], "--seeds", 2,
        "--steps", STEPS, "--eval-every", EVAL_EVERY, "--out", dqn, "--quiet",
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    out = tmp_path / "curves"
    result = invoke("plot", "curves", ppo_run, dqn, "--out", out)
    assert result.exit_code == 0, result.output
    inputs = json.loads(next(out.glob("curves*.json")).read_text())
    assert len(inputs["runs"]) == 2 and any(p.suffix == ".png" for p in out.iterdir())


def test_sb3_dqn_takes_env_actions_on_mdp_h(tiny_policy_setup, tmp_path):
    result = invoke(
        "fit-policy", "--algo", "sb3:DQN", "--repr", tiny_policy_setup["mdp-h"], "--seed", 3,
        "--steps", 300, "--eval-every", 300, "--out", tmp_path / "dqn", "--quiet",
        "--set", "learning_starts=50", "--tensorboard",
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    meta = json.loads((tmp_path / "dqn" / "seed-3" / "checkpoint.pt.json").read_text())
    assert meta["action_dim"] is None and meta["progress"]["env_step"] == 300
    assert any((tmp_path / "dqn" / "tensorboard" / "seed-3").iterdir())
    policy = sarl_cli.load_policy(tmp_path / "dqn" / "seed-3" / CHECKPOINT)
    obs, _ = sarl_cli.make_env(policy.representation).env.reset(seed=0)
    assert policy.act(obs) in range(4)


def test_sb3_settings_and_refusals(tiny_policy_setup, ppo_run, tmp_path):
    sarl_repr, mdp_h = tiny_policy_setup["sarl"], tiny_policy_setup["mdp-h"]
    base = ("fit-policy", "--repr", sarl_repr, "--steps", 200, "--quiet", "--out", tmp_path / "r")
    unknown = invoke(*base, "--algo", "sb3:PPO", "--set", "exploration_noise=0.1")
    assert_one_line_error(unknown, "sb3:PPO has no setting 'exploration_noise'")
    assert "n_steps" in unknown.output and "eval_every" in unknown.output
    assert_one_line_error(invoke(*base, "--algo", "sb3:PPX"), "no SB3 algorithm 'PPX'")
    no_actions = ("fit-policy", "--repr", mdp_h, "--algo", "sb3:SAC", "--out", tmp_path / "s")
    assert_one_line_error(invoke(*no_actions), "the mdp-h representation has none")
    assert not (tmp_path / "s").exists()
    # a finished run is kept by --resume; an unfinished SB3 seed cannot resume
    kept = invoke(
        "fit-policy", "--algo", "sb3:PPO", "--repr", sarl_repr, "--seeds", 2, "--steps", STEPS,
        "--eval-every", EVAL_EVERY, "--out", ppo_run, "--quiet", "--resume", *PPO_SETTINGS,
    )  # fmt: skip
    assert kept.exit_code == 0, kept.output
    partial = tmp_path / "partial" / "seed-0"
    partial.mkdir(parents=True)
    (partial / EPISODES).write_text("")
    refused = invoke(*base[:-1], partial.parent, "--algo", "sb3:PPO", "--resume")
    assert_one_line_error(refused, "SB3 runs cannot resume")


def test_without_stable_baselines3_the_flag_fails_before_any_work(monkeypatch):
    monkeypatch.setattr(registry, "find_spec", lambda name: None)
    with pytest.raises(UsageError, match=r"pip install 'sarl\[sb3\]'"):
        registry.algorithm("sb3:PPO")
    result = invoke("fit-policy", "--algo", "sb3:PPO", "--repr", "missing.pt")
    assert_one_line_error(result, "needs stable-baselines3")


def test_sb3_actions_env_gives_ppo_the_envs_own_actions(tiny_policy_setup, tmp_path):
    """The control of the latent action space: PPO on sarl's states, the K env actions."""
    result = invoke(
        "fit-policy", "--algo", "sb3:PPO", "--repr", tiny_policy_setup["sarl"], "--seed", 1,
        "--steps", 256, "--eval-every", 256, "--out", tmp_path / "p", "--quiet",
        "--set", "sb3_actions=env", *PPO_SETTINGS,
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    policy = sarl_cli.load_policy(tmp_path / "p" / "seed-1" / CHECKPOINT)
    assert policy.metadata["action_dim"] is None
    assert policy.metadata["config"]["sb3_actions"] == "env"
    latents = torch.zeros(1, 5, policy.representation.latent_dim)
    greedy = policy.agent.greedy(latents)
    assert greedy.dtype == torch.int64 and set(greedy.flatten().tolist()) <= set(range(4))
    bad = invoke("fit-policy", "--algo", "sb3:PPO", "--set", "sb3_actions=both")
    assert_one_line_error(bad, "unknown sb3_actions 'both'")
