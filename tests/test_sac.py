"""``--algo sac``: soft actor-critic on latent states, in latent actions or the env's box.

The engine's guarantees (seed isolation, resume, checkpoints, TensorBoard) are tested for
every registered learner by test_policy.py, test_batched_seeds.py, test_seed_isolation.py and
test_continuous_policy.py; this file tests what is SAC's own: its log-likelihood, its
temperature, and that it learns.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from test_continuous_policy import POINT, POINT_BOX, point, settings  # noqa: F401

import sarl_cli
from sarl_cli.checkpoint import load_checkpoint
from sarl_cli.policy.agents.sac import SAC, SACMember, squashed_sample
from sarl_cli.policy.config import PolicyConfig
from sarl_cli.policy.engine.backends import run_group
from sarl_cli.policy.engine.job import SeedJob
from sarl_cli.policy.registry import make_agent
from sarl_cli.policy.stage import fit_policies
from sarl_cli.repr.latent_decoding import BoxScaling

CPU = torch.device("cpu")


def read_jsonl(path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines()]


def test_the_squashed_log_likelihood_is_the_tanh_gaussians():
    """log π(tanh u) from the stable formula equals torch's TanhTransform of the Gaussian."""
    torch.manual_seed(0)
    mean, log_std, noise = torch.randn(3, 256, 4).unbind(0)
    log_std = log_std.clamp(-2, 1)
    action, log_pi = squashed_sample(mean, log_std, noise)
    base = torch.distributions.Normal(mean, log_std.exp())
    squashed = torch.distributions.TransformedDistribution(
        base, [torch.distributions.TanhTransform()]
    )
    u = mean + log_std.exp() * noise
    assert torch.equal(action, torch.tanh(u))
    expected = squashed.log_prob(torch.tanh(u).clamp(-1 + 1e-6, 1 - 1e-6)).sum(-1)
    interior = u.abs().amax(-1) < 3  # where the float32 tanh is not saturated
    torch.testing.assert_close(log_pi[interior], expected[interior], rtol=1e-4, atol=1e-4)


def batch(latent_dim: int, action_dim: int, size: int = 64) -> dict[str, torch.Tensor]:
    generator = torch.Generator().manual_seed(1)
    return {
        "latent": torch.randn(size, latent_dim, generator=generator),
        "action": torch.rand(size, action_dim, generator=generator) * 2 - 1,
        "reward": torch.randn(size, generator=generator),
        "next_latent": torch.randn(size, latent_dim, generator=generator),
        "terminal": torch.zeros(size),
    }


def test_the_temperature_follows_the_entropy_target():
    """α grows while the policy's entropy is below −dim ā and shrinks while it is above."""
    config = PolicyConfig(algo="sac", hidden=32, lr=1e-2)
    member = SACMember(config, latent_dim=3, action_dim=2, device=CPU, seed=0)
    data = batch(3, 2)
    start = member.temperature.log_alpha.item()
    above = member.update(data)  # a fresh policy is broad: entropy above the target
    assert above["entropy"] > member.target_entropy
    assert member.temperature.log_alpha.item() < start
    member.target_entropy = 10.0  # an entropy no squashed Gaussian in [-1, 1]^2 can reach
    before = member.temperature.log_alpha.item()
    for _ in range(5):
        member.update(data)
    assert member.temperature.log_alpha.item() > before
    assert {"critic_loss", "actor_loss", "alpha", "entropy", "q_mean"} <= set(above)


def test_sac_acts_in_latent_actions_or_the_envs_box(point):  # noqa: F811
    sarl = make_agent(settings("sac"), sarl_cli.load_representation(point["sarl"]), POINT_BOX,
                      CPU, [0])  # fmt: skip
    assert isinstance(sarl, SAC) and not isinstance(sarl.decode, BoxScaling)
    assert sarl.action_dim == sarl_cli.load_representation(point["sarl"]).model.config.action_dim
    raw = make_agent(settings("sac"), sarl_cli.load_representation(point["mdp-h"]), POINT_BOX,
                     CPU, [0])  # fmt: skip
    assert isinstance(raw.decode, BoxScaling) and raw.action_dim == 2


@pytest.mark.slow  # the box path runs by default in test_continuous_policy.py, end to end
def test_sac_reaches_the_goal_of_a_box_env(point, tmp_path):  # noqa: F811
    """SAC on the oracle's states, in the env's box rescaled (no action encoder needed for
    ``mdp-h``; the oracle's latent actions are the box itself), reaches PointGoal's centre
    (random actions: success 0.32 in 20.4 steps)."""
    config = settings("sac", steps=1500, start_steps=300, eval_every=300, eval_episodes=20)
    run = fit_policies(config, [0], point["oracle"], out=tmp_path / "sac").metas[0]
    evals = read_jsonl(tmp_path / "sac" / "seed-0" / "evals.jsonl")
    assert evals[0]["success_rate"] < 0.9, evals
    assert run["last_eval"]["success_rate"] >= 0.95 and run["last_eval"]["mean_length"] <= 5
    assert all(np.isfinite(e["alpha"]) and e["alpha"] > 0 for e in evals[1:])
    meta, state = load_checkpoint(tmp_path / "sac" / "seed-0" / "checkpoint.pt", "policy")
    assert meta["algo"] == "sac" and "agent.temperature.log_alpha" in state
    policy = sarl_cli.load_policy(tmp_path / "sac" / "seed-0" / "checkpoint.pt")
    action = policy.act(np.zeros((12, 12, 3), np.uint8), state=np.array([0.2, -0.3]))
    assert action.shape == (2,) and POINT_BOX.contains(action[None])


def test_sac_learns_the_tiny_maze_in_latent_actions(tiny_policy_setup, tmp_path):
    """On the 3x3 maze, through sarl's latent actions decoded by argmax δ_d, as TD3 acts: the
    best of two seeds reaches the goal from every evaluation start, near the shortest path."""
    path = tiny_policy_setup["sarl"]
    sha = sarl_cli.checkpoint.file_sha256(path)
    config = PolicyConfig(algo="sac", steps=1500, start_steps=300, eval_every=500)
    jobs = [
        SeedJob(
            config.replace(seed=s),
            "sarl/Maze-v0",
            {"size": 3},
            str(path),
            sha,
            str(tmp_path / f"seed-{s}"),
        )  # fmt: skip
        for s in range(2)
    ]
    finals = [meta["last_eval"] for meta in run_group(jobs)]
    best = max(finals, key=lambda f: (f["success_rate"], -f["mean_excess_steps"]))
    assert best["success_rate"] == 1.0 and best["mean_excess_steps"] <= 1.0, finals


#: The continuous scale's robot-continuous sizes (its one sarl fit, then SAC on it), with six
#: of its ten policy seeds.
ROBOT_SAMPLES, ROBOT_EPOCHS, ROBOT_SAC_STEPS, ROBOT_SAC_SEEDS = 10_000, 20, 30_000, 6


@pytest.mark.slow  # about an hour on 2 cores: the 20-epoch fit is 40 minutes of it
def test_sac_learns_robot_continuous_from_a_fixed_sarl_representation(tmp_path):
    """SAC on sarl's latent states of the robot's 48x48 camera, acting through sarl's latent
    actions of (v, ω), improves on its first evaluation: its mean return over the last three
    evaluations rises by at least 1 and it reaches the goal from some starts. On the 2-core
    Zen 3 these sizes gave a rise of 2.5 and a success of 0.31 (seeds 0-5; the ten seeds of the
    same run: 2.15 and 0.27; the first evaluation's success 0.06)."""
    from test_robot_stages import invoke

    data = tmp_path / "datasets" / "robot-continuous.zarr"
    rep = tmp_path / "runs" / "repr" / "robot-continuous-sarl-s0.pt"
    out = tmp_path / "runs" / "policy" / "robot-continuous-sac-sarl"
    invoke("collect", "--env", "robot-continuous", "--samples", str(ROBOT_SAMPLES),
           "--out", str(data))  # fmt: skip
    invoke("fit-repr", "--method", "sarl", "--data", str(data), "--epochs", str(ROBOT_EPOCHS),
           "--patience", "0", "--seed", "0", "--out", str(rep))  # fmt: skip
    invoke("fit-policy", "--algo", "sac", "--repr", str(rep), "--env", "robot-continuous",
           "--steps", str(ROBOT_SAC_STEPS), "--seeds", str(ROBOT_SAC_SEEDS),
           "--eval-every", str(ROBOT_SAC_STEPS // 10), "--set", "eval_episodes=5",
           "--workers", "2", "--out", str(out))  # fmt: skip
    runs = [read_jsonl(out / f"seed-{s}" / "evals.jsonl") for s in range(ROBOT_SAC_SEEDS)]
    assert all(len(evals) == 10 for evals in runs)
    assert all(np.isfinite(e["alpha"]) and e["alpha"] > 0 for evals in runs for e in evals)
    first = np.mean([evals[0]["mean_return"] for evals in runs])
    last = np.mean([e["mean_return"] for evals in runs for e in evals[-3:]])
    success = np.mean([e["success_rate"] for evals in runs for e in evals[-3:]])
    assert last - first >= 1.0, (first, last)
    assert success >= 0.1, success
