"""Latent TD3 and DQN: learning on a tiny maze, resume, the loading API and the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

import sarl_cli
from sarl_cli.checkpoint import file_sha256
from sarl_cli.cli import app
from sarl_cli.errors import SarlError, UsageError
from sarl_cli.policy.config import PolicyConfig
from sarl_cli.policy.engine.backends import run_group, run_seed
from sarl_cli.policy.engine.job import SeedJob
from sarl_cli.policy.engine.replay import ReplayBuffer
from sarl_cli.policy.registry import ALGORITHMS, DISCRETE, RL_LOOP
from sarl_cli.repr.api import check_env_matches

runner = CliRunner()
#: The algorithms that learn from env interaction on discrete actions (a latent plan does
#: not: see test_plan.py; box actions: test_continuous_policy.py).
LEARNERS = [name for name, e in ALGORITHMS.items() if DISCRETE in e.actions and e.runner == RL_LOOP]
ENV = ("sarl/Maze-v0", {"size": 3})


def job(paths, tmp_path, algo="td3", steps=1500, resume=False, **settings):
    repr_path = paths[ALGORITHMS[algo].default_method]
    settings = {"start_steps": 300, "eval_every": 500, **settings}
    config = PolicyConfig(algo=algo, steps=steps, **settings)
    return SeedJob(config, *ENV, str(repr_path), file_sha256(repr_path), str(tmp_path), resume)


def read_jsonl(path):
    return [json.loads(line) for line in path.read_text().splitlines()]


def test_dqn_learns_a_tiny_maze(tiny_policy_setup, tmp_path):
    meta = run_seed(job(tiny_policy_setup, tmp_path, "dqn"))
    final = meta["last_eval"]
    assert final["success_rate"] == 1.0
    assert final["mean_excess_steps"] <= 1.0
    episodes = read_jsonl(tmp_path / "episodes.jsonl")
    assert [e["episode"] for e in episodes] == list(range(len(episodes)))
    assert all(e["env_step"] <= 1500 and e["length"] >= 1 for e in episodes)
    evals = read_jsonl(tmp_path / "evals.jsonl")
    assert [e["env_step"] for e in evals] == [500, 1000, 1500]
    # exploration is seeded: a shorter run of the same seed logs the same first episodes
    again = tmp_path / "again"
    run_seed(job(tiny_policy_setup, again, "dqn", steps=600))
    shorter = read_jsonl(again / "episodes.jsonl")
    assert shorter == episodes[: len(shorter)]


def test_td3_best_of_four_seeds_learns_a_tiny_maze(tiny_policy_setup, tmp_path):
    """Latent TD3 can stall when its tanh actor saturates in one decoded action's region, so
    (as the paper's best-of-N protocol does) at least one of four seeds must learn. The four
    train as one group (a seed's numbers are its own in any group)."""
    jobs = [job(tiny_policy_setup, tmp_path / f"seed-{s}", "td3", seed=s) for s in range(4)]
    finals = [meta["last_eval"] for meta in run_group(jobs)]
    for seed in range(4):
        policy = sarl_cli.load_policy(tmp_path / f"seed-{seed}" / "checkpoint.pt")
        actions = policy.act(np.zeros((3, 50, 50, 3), np.uint8))
        assert actions.shape == (3,) and set(actions) <= {0, 1, 2, 3}
    best = max(finals, key=lambda f: (f["success_rate"], -f["mean_excess_steps"]))
    assert best["success_rate"] == 1.0 and best["mean_excess_steps"] <= 1.0, finals


#: SAC's resume runs by default on a box (test_continuous_policy.py); here with ``-m slow``.
RESUMED = [pytest.param(n, marks=pytest.mark.slow) if n == "sac" else n for n in LEARNERS]


@pytest.mark.parametrize("algo", RESUMED)
def test_resume_continues_without_losing_or_repeating_episodes(algo, tiny_policy_setup, tmp_path):
    full = tmp_path / "full"
    run_seed(job(tiny_policy_setup, full, algo, steps=800, checkpoint_every=200))
    cut = tmp_path / "cut"
    seen = [0]

    def interrupt(k):
        seen[0] += k
        if seen[0] >= 500:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_seed(job(tiny_policy_setup, cut, algo, steps=800, checkpoint_every=200), interrupt)
    logged = read_jsonl(cut / "episodes.jsonl")
    assert 0 < len(logged) < len(read_jsonl(full / "episodes.jsonl"))
    meta = run_seed(job(tiny_policy_setup, cut, algo, steps=800, checkpoint_every=200, resume=True))
    assert meta["progress"]["complete"]
    assert read_jsonl(cut / "episodes.jsonl") == read_jsonl(full / "episodes.jsonl")
    assert read_jsonl(cut / "evals.jsonl") == read_jsonl(full / "evals.jsonl")


@pytest.mark.parametrize("algo", LEARNERS)
def test_evaluations_log_the_mean_update_metrics(algo, tiny_policy_setup, tmp_path):
    seed_dir = tmp_path / "run" / "seed-0"
    run_seed(job(tiny_policy_setup, seed_dir, algo, steps=700, eval_every=250))
    evals = read_jsonl(seed_dir / "evals.jsonl")
    assert [e["env_step"] for e in evals] == [250, 500, 700]  # and the final policy's
    assert "q_mean" not in evals[0]  # no update before start_steps (300) have passed
    # regression losses are >= 0; an actor loss is -Q (SAC's minus α·entropy), whose sign
    # follows the rewards
    losses = {
        "td3": ("critic_loss", "actor_loss"),
        "sac": ("critic_loss", "actor_loss", "alpha", "entropy"),
        "dqn": ("q_loss",),
    }[algo]
    for record in evals[1:]:
        assert all(np.isfinite(record[k]) for k in losses) and record[losses[0]] >= 0
        assert np.isfinite(record["q_mean"])
    figures = tmp_path / "figs"
    args = ["plot", "curves", str(tmp_path / "run"), "--out", str(figures), "--metric"]
    result = runner.invoke(app, [*args, losses[0]])
    assert result.exit_code == 0, result.output
    note = json.loads((figures / f"curves-Maze-v0-{losses[0]}.json").read_text())
    assert note["metric"] == losses[0] and note["y"] == losses[0].replace("_", " ")
    missing = runner.invoke(app, [*args, "no_such_metric"])
    assert missing.exit_code != 0 and "no_such_metric" in missing.output


def test_worker_seeds_report_progress_while_they_run(tiny_policy_setup, tmp_path, recorder):
    """Seeds in worker processes move the bar every 100 steps, not once per finished seed,
    and each of their evaluations reaches the display as a line."""
    from sarl_cli.policy import stage

    config = PolicyConfig(algo="dqn", steps=600, start_steps=100, eval_every=300)
    run = stage.fit_policies(
        config,
        [0, 1],
        tiny_policy_setup["mdp-h"],
        out=tmp_path / "run",
        workers=2,
        progress=recorder,
    )
    assert recorder.calls["start"] == [("dqn on Maze-v0", 1200)]
    assert sum(recorder.calls["advance"]) == 1200 and set(recorder.calls["advance"]) == {100}
    evals = sorted(line.split()[:4] for line in recorder.calls["log"])
    assert evals == [["seed", s, "step", n] for s in "01" for n in ("300", "600")]
    assert sorted(m["seed"] for m in run.metas) == [0, 1]


def test_a_fresh_start_discards_stale_logs(tiny_policy_setup, tmp_path):
    (tmp_path / "episodes.jsonl").write_text('{"episode": 99}\n')
    run_seed(job(tiny_policy_setup, tmp_path, "dqn", steps=300))
    assert read_jsonl(tmp_path / "episodes.jsonl")[0]["episode"] == 0


def test_load_policy_acts_greedily_to_the_goal(tiny_policy_setup, tmp_path):
    run_seed(job(tiny_policy_setup, tmp_path, "dqn"))
    policy = sarl_cli.load_policy(tmp_path / "checkpoint.pt")
    assert policy.metadata["algo"] == "dqn" and policy.metadata["kind"] == "policy"
    import gymnasium as gym

    env = gym.make(ENV[0], **ENV[1])
    for start in range(5):
        obs, _ = env.reset(seed=start)
        shortest = env.unwrapped.shortest_path_length()
        for _ in range(shortest + 1):
            action = policy.act(obs[None])
            assert action.shape == (1,) and action.dtype == np.int64
            obs, _, terminated, _, _ = env.step(int(action[0]))
            if terminated:
                break
        assert terminated


def test_load_policy_checks_its_representation(tiny_policy_setup, tmp_path):
    run_seed(job(tiny_policy_setup, tmp_path, "dqn", steps=400))
    with pytest.raises(SarlError, match="not the representation"):
        sarl_cli.load_policy(tmp_path / "checkpoint.pt", representation=tiny_policy_setup["sarl"])
    with pytest.raises(SarlError, match="policy checkpoint, not a representation"):
        sarl_cli.load_representation(tmp_path / "checkpoint.pt")


def test_td3_needs_latent_actions(tiny_policy_setup, tmp_path):
    bad = job(tiny_policy_setup, tmp_path, "td3")
    bad = SeedJob(bad.config, *ENV, str(tiny_policy_setup["mdp-h"]), "x", str(tmp_path))
    with pytest.raises(SarlError, match="latent action space"):
        run_seed(bad)


def test_env_must_match_the_representation():
    meta = {"env_id": "sarl/Maze5Distractors-v0", "env_kwargs": {"size": 5, "n_distractors": 0}}
    check_env_matches(meta, "sarl/Maze5Distractors-v0", {"size": 5, "n_distractors": 3})
    with pytest.raises(UsageError, match="trained on"):
        check_env_matches(meta, "sarl/Maze6-v0", {"size": 6})
    with pytest.raises(UsageError, match="differ"):
        check_env_matches(meta, "sarl/Maze5Distractors-v0", {"size": 6})


def test_replay_buffer_ring_and_state():
    """One ring per seed, filled together; seed i's rows come from its own store only."""
    buffer = ReplayBuffer(2, 4, 2, (), np.int64)
    for i in range(6):  # seed 1 stores 100 + what seed 0 stores
        actions = np.array([i, 100 + i])
        buffer.add(
            np.stack([np.full(2, a) for a in actions]),
            actions,
            actions,
            actions[:, None] + np.ones(2),
            [i == 5] * 2,
        )
    assert buffer.size == 4 and sorted(buffer.action[0].tolist()) == [2, 3, 4, 5]
    rngs = [np.random.default_rng(0), np.random.default_rng(1)]
    batch = buffer.sample(32, rngs, "cpu")
    assert batch["latent"].shape == (2, 32, 2) and batch["action"].dtype == torch.int64
    # every sampled row is one stored transition of its own seed, its fields kept together
    i = batch["action"].float()
    assert torch.all(i[0] < 100) and torch.all(i[1] >= 100)
    assert torch.equal(batch["latent"][..., 0], i) and torch.equal(batch["reward"], i)
    assert torch.equal(batch["next_latent"][..., 1], i + 1)
    assert torch.equal(batch["terminal"], (i % 100 == 5).float())
    # each seed's draws are its generator's alone: the same as sampling its store by itself
    alone = ReplayBuffer(1, 4, 2, (), np.int64)
    alone.load_seed_state_dict(0, buffer.seed_state_dict(1))
    again = alone.sample(32, [np.random.default_rng(1)], "cpu")
    assert torch.equal(again["action"][0], batch["action"][1])
    state = buffer.seed_state_dict(1)
    assert state["action"].dtype == torch.int64 and state["latent"].shape == (4, 2)
    copy = ReplayBuffer(2, 4, 2, (), np.int64)
    copy.load_seed_state_dict(1, state)
    np.testing.assert_array_equal(copy.action[1], buffer.action[1])
    assert (copy.size, copy.position) == (buffer.size, buffer.position)
    continuous = ReplayBuffer(1, 8, 3, (2,), np.float32)
    continuous.add(np.ones((1, 3)), np.array([[0.5, -0.5]]), [-1.0], np.zeros((1, 3)), [False])
    batch = continuous.sample(4, [np.random.default_rng(0)], "cpu")
    assert batch["action"].shape == (1, 4, 2) and torch.all(
        batch["action"] == torch.tensor([0.5, -0.5])
    )


def _cli(*args):
    return runner.invoke(app, ["fit-policy", *args])


def test_cli_seeds_in_worker_processes_and_resume(tiny_policy_setup, tmp_path):
    out = tmp_path / "run"
    args = [
        "--algo",
        "dqn",
        "--repr",
        str(tiny_policy_setup["mdp-h"]),
        "--steps",
        "400",
        "--set",
        "start_steps=100",
        "--eval-every",
        "200",
        "--out",
        str(out),
        "--device",
        "cpu",
    ]
    result = _cli(*args, "--seeds", "2", "--workers", "2")
    assert result.exit_code == 0, result.output
    for seed in (0, 1):
        assert (out / f"seed-{seed}" / "checkpoint.pt").exists()
        assert len(read_jsonl(out / f"seed-{seed}" / "evals.jsonl")) == 2
    again = _cli(*args, "--seeds", "2")
    assert again.exit_code != 0 and "--resume" in again.output and "Traceback" not in again.output
    resumed = _cli(*args, "--seeds", "3", "--resume")  # seeds 0, 1 complete: only 2 runs
    assert resumed.exit_code == 0, resumed.output
    assert (out / "seed-2" / "checkpoint.pt").exists()
    finished = _cli(*args, "--seeds", "3", "--resume", "--workers", "2")  # nothing left to run
    assert finished.exit_code == 0, finished.output
    fewer = _cli(*[a if a != "400" else "300" for a in args], "--seeds", "1", "--resume")
    assert fewer.exit_code != 0 and "trained for 400 env steps" in fewer.output
    moved = [
        a if a != str(tiny_policy_setup["mdp-h"]) else str(tiny_policy_setup["sarl"]) for a in args
    ]
    refused = _cli(*moved, "--seeds", "1", "--resume")
    assert refused.exit_code != 0 and "another representation" in refused.output


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["--algo", "ppo"], "unknown algo"),
        (["--seeds", "2", "--seed", "1"], "give one of --seeds K, --seed S and --seed-list"),
        (["--env", "maze6"], "trained on"),
        (["--backend", "spark"], "--backend"),
        (["--set", "epsilon=2.0"], "epsilon"),
        (["--set", "eval_epsilon=-0.1"], "eval_epsilon must lie in [0, 1]"),
    ],
)
def test_cli_bad_input(args, fragment, tiny_policy_setup, tmp_path):
    base = [
        "--repr",
        str(tiny_policy_setup["sarl"]),
        "--steps",
        "100",
        "--out",
        str(tmp_path / "o"),
    ]
    result = _cli(*base, *args)
    assert result.exit_code != 0 and "Traceback" not in result.output
    assert fragment in result.output, result.output


def test_cli_unwritable_output_is_one_line(tiny_policy_setup, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    result = _cli("--repr", str(tiny_policy_setup["sarl"]), "--out", str(blocker / "run"))
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert result.exit_code != 0 and len(lines) == 1, result.output
    assert "cannot create output folder" in lines[0] and blocker.read_text() == "not a folder"


def test_cli_garbage_checkpoint(tmp_path):
    garbage = tmp_path / "g.pt"
    garbage.write_bytes(b"\x00" * 64)
    result = _cli("--repr", str(garbage))
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert result.exit_code != 0 and len(lines) == 1 and "not a readable" in lines[0]


def test_fused_adam_step_matches_torch_adam_bitwise():
    from sarl_cli.policy.agents.protocol import FusedAdamStep

    torch.manual_seed(0)
    nets = [torch.nn.Linear(6, 4), torch.nn.Linear(6, 4)]
    nets[1].load_state_dict(nets[0].state_dict())
    opts = [torch.optim.Adam(n.parameters(), lr=1e-2, fused=True) for n in nets]
    fast = FusedAdamStep(opts[1])
    x = torch.randn(16, 6)
    for _ in range(5):
        for net, opt, step in zip(nets, opts, (opts[0].step, fast.step), strict=True):
            opt.zero_grad()
            net(x).pow(2).mean().backward()
            step()
    for a, b in zip(nets[0].parameters(), nets[1].parameters(), strict=True):
        assert torch.equal(a, b)
    assert fast.fast and int(opts[1].state[nets[1].weight]["step"]) == 5


def test_preact_penalty_pulls_the_actor_out_of_tanh_saturation():
    """With a flat critic the actor loss is the penalty alone, so saturated pre-tanh outputs
    shrink; without the penalty the actor does not move."""
    from sarl_cli.policy.agents.td3 import TD3
    from sarl_cli.repr.latent_decoding import ArgmaxDecoder

    def pre_tanh_size(penalty: float) -> tuple[float, float]:
        torch.manual_seed(0)
        config = PolicyConfig(policy_delay=1, preact_penalty=penalty)
        decode = ArgmaxDecoder(torch.nn.Linear(2, 3))
        agent = TD3(config, 4, 2, decode, torch.device("cpu"), [0])
        (member,) = agent.members
        with torch.no_grad():
            member.actor[0][-1].bias.fill_(4.0)  # tanh(4) = 0.9993: a saturated corner
            for p in member.critic.parameters():
                p.zero_()
        s = torch.randn(1, 64, 4)
        batch = {
            "latent": s,
            "action": torch.rand(1, 64, 2) * 2 - 1,
            "reward": torch.zeros(1, 64),
            "next_latent": s,
            "terminal": torch.zeros(1, 64),
        }
        before = member.actor[0](s).abs().mean().item()
        for _ in range(50):
            agent.update(batch)
        return before, member.actor[0](s).abs().mean().item()

    before, after = pre_tanh_size(0.1)
    assert after < 0.5 * before
    before, after = pre_tanh_size(0.0)
    assert after == pytest.approx(before, rel=1e-6)


def test_a_setting_added_since_a_checkpoint_counts_at_its_default():
    from sarl_cli.policy.config import recorded_settings

    today = PolicyConfig(algo="dqn", steps=600).to_dict()
    older = {k: v for k, v in today.items() if k != "encoder_precision"}
    assert recorded_settings(older) == today
    assert recorded_settings({**today, "gone_setting": 1}) is None


@pytest.mark.parametrize("double_q, expected", [(False, [5.0, 4.0]), (True, [1.0, 4.0])])
def test_double_q_values_the_online_networks_choice_with_the_target_network(double_q, expected):
    """The paper's DQN bootstraps from max_a' Q⁻(s̄', a'); Double DQN takes Q⁻ at the online
    network's argmax, so where the two networks disagree it does not pick the noisiest value."""
    from sarl_cli.policy.agents.dqn import DQN

    agent = DQN(PolicyConfig(algo="dqn", double_q=double_q), 2, 3, torch.device("cpu"), [0])
    target = torch.tensor([[1.0, 5.0, 2.0], [0.0, 4.0, 3.0]])
    online = torch.tensor([[3.0, 0.0, 1.0], [0.0, 9.0, 1.0]])
    value = agent.members[0].next_value(lambda _: target, lambda _: online, torch.zeros(2, 2))
    assert value.tolist() == expected


def test_greedy_actions_replays_the_runs_own_evaluation(tiny_policy_setup, tmp_path):
    """Replaying the evaluation's fixed starts: a learnt tiny-maze DQN reaches the goal from
    each, with the same mean length as its own final evaluation."""
    from sarl_cli.policy.replay_evaluation import TAIL, greedy_episodes

    meta = run_seed(job(tiny_policy_setup, tmp_path, "dqn"))
    played = greedy_episodes(tmp_path / "checkpoint.pt", PolicyConfig().eval_episodes)
    assert all(e["success"] for e in played)
    assert all(sum(e["counts"].values()) == e["length"] for e in played)
    assert all(e["tail"] for e in played) and max(len(e["tail"]) for e in played) <= TAIL
    mean_length = np.mean([e["length"] for e in played])
    assert mean_length == pytest.approx(meta["last_eval"]["mean_length"])


def test_an_epsilon_greedy_evaluation_is_replayed_exactly(tiny_policy_setup, tmp_path):
    """`eval_epsilon` evaluates with seeded random actions: a replay at the same ε plays the
    run's own final evaluation again, and ε = 1 acts uniformly at random."""
    from sarl_cli.policy.replay_evaluation import greedy_episodes

    meta = run_seed(job(tiny_policy_setup, tmp_path, "dqn", steps=1000, eval_epsilon=0.5))
    checkpoint, episodes = tmp_path / "checkpoint.pt", PolicyConfig().eval_episodes
    played = greedy_episodes(checkpoint, episodes, epsilon=0.5)
    mean_length = np.mean([e["length"] for e in played])
    assert mean_length == pytest.approx(meta["last_eval"]["mean_length"])
    assert played != greedy_episodes(checkpoint, episodes)  # the random actions change episodes
    uniform = greedy_episodes(checkpoint, 3, epsilon=1.0)
    assert len({a for e in uniform for a in e["counts"]}) == 4  # every action of the maze
