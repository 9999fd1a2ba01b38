"""Policies on a box of continuous actions (issue #26): td3 through δ_d, td3-raw, refusals.

Most tests run on ``sarl_test_envs:PointGoal-v0``: a dot in a 12x12 frame that must reach the
centre, moved by actions of the box [-1, 1] x [-2, 2] (unequal bounds, so a policy that
ignores the scaling shows), with ``info["state"]`` for the oracle. Every network is small and
on one thread, so each test takes seconds.
"""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest
import torch
from cli_helpers import assert_one_line_error, invoke
from typer.testing import CliRunner

import sarl_cli
from sarl_cli.actions import ActionSpace
from sarl_cli.checkpoint import file_sha256, load_checkpoint
from sarl_cli.cli import app
from sarl_cli.data.collect import CollectConfig, collect
from sarl_cli.envs import resolve_env
from sarl_cli.errors import SarlError, UsageError
from sarl_cli.methods import ReprConfig
from sarl_cli.policy.config import PolicyConfig
from sarl_cli.policy.engine.backends import run_group
from sarl_cli.policy.engine.env_actions import env_action, recorded, replayed
from sarl_cli.policy.engine.job import SeedJob
from sarl_cli.policy.registry import ALGORITHMS, BOX, DISCRETE, make_agent
from sarl_cli.policy.stage import check_actions, check_plan_dataset, fit_policies
from sarl_cli.repr.latent_decoding import BoxDecoder, BoxScaling
from sarl_cli.repr.stage import fit_representation

POINT = "sarl_test_envs:PointGoal-v0"
LEGACY = "sarl_test_envs:LegacyRandomPointGoal-v0"
POINT_BOX = ActionSpace.box([-1.0, -2.0], [1.0, 2.0])
CPU = torch.device("cpu")
LOGS = ("episodes.jsonl", "evals.jsonl")
runner = CliRunner()


@pytest.fixture(autouse=True, scope="module")
def one_thread():
    """Tiny networks: one thread is several times faster than two on a loaded 2-core CPU."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture(scope="module")
def point(tmp_path_factory):
    """PointGoal: 800 random transitions, and the oracle, sarl and mdp-h representations on
    them (2 epochs: enough to act with, not to act well)."""
    folder = tmp_path_factory.mktemp("point")
    collect(resolve_env(POINT), CollectConfig(n_samples=800, seed=0, n_envs=1), folder / "d.zarr")
    paths = {"data": folder / "d.zarr"}
    for method in ("oracle", "sarl", "mdp-h"):
        config = ReprConfig(method=method, epochs=2, precision="fp32", patience=0)
        run = fit_representation(folder / "d.zarr", config, CPU, folder / f"{method}.pt", False)
        paths[method] = run.path
    return paths


def settings(algo: str, **overrides) -> PolicyConfig:
    values = dict(steps=400, start_steps=100, eval_every=200, eval_episodes=5, hidden=64)
    return PolicyConfig(algo=algo, **{**values, **overrides})


def logs(folder) -> dict[str, bytes]:
    return {name: (folder / name).read_bytes() for name in LOGS}


def read_jsonl(path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines()]


# -- the registry and its refusals --------------------------------------------------------


def test_the_registry_says_which_actions_each_algorithm_takes():
    assert ALGORITHMS["td3"].actions == ALGORITHMS["sac"].actions == (DISCRETE, BOX)
    assert ALGORITHMS["td3-raw"].actions == (BOX,)
    assert ALGORITHMS["td3-raw"].default_method == "mdp-h"
    assert ALGORITHMS["dqn"].actions == ALGORITHMS["plan"].actions == (DISCRETE,)
    for name in ("dqn", "plan"):
        with pytest.raises(UsageError) as refused:
            ALGORITHMS[name].check_actions(POINT_BOX, "PointGoal-v0")
        message = str(refused.value)
        assert "\n" not in message and "[-2, 2]" in message and "td3, sac, td3-raw" in message
    with pytest.raises(UsageError, match=r"4 discrete actions \(use --algo td3, sac, dqn, plan\)"):
        ALGORITHMS["td3-raw"].check_actions(ActionSpace.discrete(4), "sarl/Maze-v0")
    ALGORITHMS["td3"].check_actions(POINT_BOX, "PointGoal-v0")  # both kinds: no refusal


def test_td3_raw_is_td3_with_other_actions_not_a_copy():
    """Only how td3-raw is built differs: its updates, acting and checkpoints are TD3's."""
    from sarl_cli.policy.agents.td3 import TD3
    from sarl_cli.policy.agents.td3_raw import TD3Raw

    assert issubclass(TD3Raw, TD3)
    overridden = {name for name in vars(TD3Raw) if not name.startswith("__")}
    assert overridden == {"build"}


def test_fit_policy_help_explains_td3_raw():
    result = runner.invoke(app, ["fit-policy", "--help"], terminal_width=200)
    text = " ".join(result.output.split())
    assert result.exit_code == 0
    assert "td3-raw (box actions): TD3 on latent states acting in the env's own box" in text
    assert "td3 (discrete or box actions): TD3 on latent actions" in text
    assert "dqn (discrete actions): DQN on env actions" in text
    assert "mdp-h (td3-raw)" in text  # its default representation


def test_a_representation_trained_on_other_actions_is_refused():
    rep = type("Rep", (), {"action_space": ActionSpace.box([-1.0], [1.0])})()
    with pytest.raises(UsageError, match="trained on a box of 1 floats.*has a box of 2"):
        check_actions("td3", rep, POINT_BOX, "PointGoal-v0")
    check_actions("td3-raw", rep, rep.action_space, "x")  # the same box: accepted


def test_a_plan_dataset_of_other_actions_is_refused(point):
    """A planner's --data must hold the env's actions: a box store's float actions would be
    truncated into indices silently."""
    from sarl_cli.data import read_metadata

    data = point["data"]
    env_id = read_metadata(data)["env_id"]
    with pytest.raises(UsageError, match="holds a box of 2 floats.*not the env's 4 discrete"):
        check_plan_dataset(data, True, "plan", env_id, ActionSpace.discrete(4))
    check_plan_dataset(data, True, "plan", env_id, POINT_BOX)


def test_td3_on_a_box_needs_latent_actions_and_the_decoder(point):
    mdp_h = sarl_cli.load_representation(point["mdp-h"])
    with pytest.raises(SarlError, match="has none .*--algo td3-raw"):
        make_agent(settings("td3"), mdp_h, POINT_BOX, CPU, [0])
    sarl = sarl_cli.load_representation(point["sarl"])
    nearest = settings("td3", latent_action_decoding="nearest-code")
    with pytest.raises(SarlError, match="no finite set of codes"):
        make_agent(nearest, sarl, POINT_BOX, CPU, [0])
    with pytest.raises(SarlError, match="td3-raw has no latent actions"):
        make_agent(
            settings("td3-raw", latent_action_decoding="nearest-code"), sarl, POINT_BOX, CPU, [0]
        )


# -- actions: decoded into the box, recorded losslessly -----------------------------------


def test_box_scaling_maps_the_unit_box_onto_the_env_box_and_never_leaves_it():
    scale = BoxScaling(POINT_BOX, CPU)
    unit = torch.tensor([[-1.0, -1.0], [1.0, 1.0], [0.0, 0.5], [7.0, -3.0]])
    actions = scale(torch.zeros(4, 3), unit)
    assert actions.dtype == torch.float32 and actions.shape == (4, 2)
    expected = [[-1.0, -2.0], [1.0, 2.0], [0.0, 1.0], [1.0, -2.0]]  # the last one clipped
    assert actions.tolist() == expected
    many = torch.rand(4096, 2) * 2 - 1
    assert POINT_BOX.contains(scale(torch.zeros(4096, 3), many).numpy())


@pytest.mark.parametrize(
    "algo, method",
    [("td3", "sarl"), ("td3-raw", "mdp-h"), ("td3", "oracle"), ("sac", "sarl"), ("sac", "mdp-h")],
)
def test_env_actions_of_a_box_lie_in_it(algo, method, point):
    """Whatever the actor outputs, the env gets float32 (S, B, d) actions inside its box."""
    rep = sarl_cli.load_representation(point[method])
    agent = make_agent(settings(algo), rep, POINT_BOX, CPU, [0, 1])
    latents = torch.randn(2, 500, rep.latent_dim)
    latent_actions = torch.rand(2, 500, agent.action_dim) * 6 - 3  # well beyond [-1, 1]
    actions = agent.env_actions(latents, latent_actions)
    assert actions.shape == (2, 500, 2) and actions.dtype == torch.float32
    assert POINT_BOX.contains(actions.reshape(-1, 2).numpy())
    assert actions.reshape(-1, 2).std(0).min() > 0.1  # not one corner: the map is used
    if method == "sarl":  # the representation's δ_d, clipped: Representation.decode_actions
        assert isinstance(agent.decode, BoxDecoder)
        flat = latent_actions.reshape(-1, agent.action_dim).numpy()
        np.testing.assert_array_equal(actions.reshape(-1, 2).numpy(), rep.decode_actions(flat))
    stored, sent = agent.act(latents[:, 0], "explore", [np.random.default_rng(s) for s in (0, 1)])
    assert stored.shape == (2, agent.action_dim) and np.abs(stored).max() <= 1.0
    assert sent.shape == (2, 2) and POINT_BOX.contains(sent)


def test_recorded_actions_replay_bit_for_bit_through_json():
    """The float32 actions of an open episode survive the checkpoint's JSON exactly, the
    awkward ones too (no float32 equals 0.1; the neighbours of 1; the smallest subnormal)."""
    awkward = np.array(
        [0.1, 1 / 3, np.nextafter(1, 0), np.nextafter(-1, 0), 1e-45, -0.0, 2.0], np.float32
    )
    rows = [env_action(awkward[i : i + 2]) for i in range(len(awkward) - 1)]
    text = json.dumps([recorded(row) for row in rows])
    back = [replayed(record) for record in json.loads(text)]
    for row, again in zip(rows, back, strict=True):
        assert again.dtype == np.float32 and again.tobytes() == row.tobytes()
    assert env_action(np.int64(3)) == 3 and isinstance(env_action(np.int64(3)), int)
    assert replayed(json.loads(json.dumps(recorded(3)))) == 3


# -- learning learns (issue item 8) ---------------------------------------------------------


def test_td3_raw_and_td3_on_the_oracle_reach_the_goal(point, tmp_path):
    """TD3 on the oracle's states goes straight to the goal within 1200 env steps (random
    actions: success 0.32 in 20.4 steps on average, measured over 500 episodes). On a box
    the oracle's latent action is the env's box rescaled, so td3 on it is td3-raw: the same
    episodes, bit for bit."""
    raw = fit_policies(
        settings("td3-raw", steps=1200, start_steps=300, eval_every=300, eval_episodes=20),
        [0],
        point["oracle"],
        out=tmp_path / "raw",
    ).metas[0]
    evals = read_jsonl(tmp_path / "raw" / "seed-0" / "evals.jsonl")
    first, final = evals[0], raw["last_eval"]
    assert first["success_rate"] < 0.9 and first["mean_length"] > 5, evals
    assert final["success_rate"] >= 0.95 and final["mean_length"] <= 4, evals
    assert raw["action_space"] == POINT_BOX.to_attr() and raw["n_actions"] == 0
    short = settings("td3", steps=600, start_steps=300, eval_every=300, eval_episodes=20)
    fit_policies(short, [0], point["oracle"], out=tmp_path / "td3")
    latent = read_jsonl(tmp_path / "td3" / "seed-0" / "episodes.jsonl")
    assert latent == read_jsonl(tmp_path / "raw" / "seed-0" / "episodes.jsonl")[: len(latent)]
    # the saved policy acts the same through the public API, inside the box
    policy = sarl_cli.load_policy(tmp_path / "raw" / "seed-0" / "checkpoint.pt")
    assert policy.action_space == POINT_BOX
    env = gym.make(POINT)
    successes = 0
    for start in range(10):
        obs, info = env.reset(seed=start)
        for _ in range(25):
            action = policy.act(obs, state=info["state"])
            assert action.shape == (2,) and action.dtype == np.float32
            assert POINT_BOX.contains(action[None])
            obs, _, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                break
        successes += info["is_success"]
    assert successes >= 9
    batch = policy.act(np.zeros((3, 12, 12, 3), np.uint8), state=np.full((3, 2), 0.2))
    assert batch.shape == (3, 2) and batch.dtype == np.float32


# -- the batched engine on box actions ------------------------------------------------------


def jobs(path, algo, seeds, out, resume=False, env=POINT, **overrides):
    config = settings(algo, steps=600, checkpoint_every=200, **overrides)
    sha = file_sha256(path)
    return [
        SeedJob(
            config.replace(seed=seed), env, {}, str(path), sha, str(out / f"seed-{seed}"), resume
        )
        for seed in seeds
    ]


@pytest.mark.parametrize("algo, method", [("td3", "sarl"), ("td3-raw", "oracle"), ("sac", "mdp-h")])
def test_a_box_seed_logs_the_same_alone_and_among_others(algo, method, point, tmp_path):
    run_group(jobs(point[method], algo, [1], tmp_path / "alone"))
    run_group(jobs(point[method], algo, [0, 1, 2], tmp_path / "among"))
    alone = logs(tmp_path / "alone" / "seed-1")
    assert logs(tmp_path / "among" / "seed-1") == alone
    assert logs(tmp_path / "among" / "seed-0") != alone  # the seeds do differ


@pytest.mark.parametrize(
    "algo, method, env",
    # td3-raw on the oracle runs on the legacy-generator env (the same path, plus its RNG);
    # td3 on sarl replays the same float actions as sac on sarl, and td3's own state resumes
    # in test_policy.py, so it runs with ``-m slow``
    [
        pytest.param("td3", "sarl", POINT, marks=pytest.mark.slow),
        ("td3-raw", "oracle", LEGACY),
        ("sac", "sarl", POINT),
    ],
)
def test_a_killed_box_run_resumes_to_the_uninterrupted_logs(algo, method, env, point, tmp_path):
    """Checkpoints fall mid-episode: the resume replays the recorded float actions, reaches
    the recorded latent (the oracle's is the env's exact state) and goes on identically; also
    for an env whose generator is a legacy RandomState (dm_control's), recorded as JSON."""
    seeds = [0, 1]
    run_group(jobs(point[method], algo, seeds, tmp_path / "full", env=env))
    seen = [0]

    def interrupt(count):
        seen[0] += count
        if seen[0] >= 2 * 500:
            raise KeyboardInterrupt

    cut = tmp_path / "cut"
    with pytest.raises(KeyboardInterrupt):
        run_group(jobs(point[method], algo, seeds, cut, env=env), interrupt)
    metas = [load_checkpoint(cut / f"seed-{s}" / "checkpoint.pt", "policy")[0] for s in seeds]
    assert {m["progress"]["env_step"] for m in metas} == {400}
    assert all(("legacy" in m["rng"]["env"]) == (env == LEGACY) for m in metas)
    open_actions = [a for m in metas for a in m["open_episode"]["actions"]]
    assert open_actions and all(len(a) == 2 and POINT_BOX.contains([a]) for a in open_actions)
    run_group(jobs(point[method], algo, seeds, cut, resume=True, env=env))
    for seed in seeds:
        assert logs(cut / f"seed-{seed}") == logs(tmp_path / "full" / f"seed-{seed}")


# -- the CLI end to end on the continuous envs ----------------------------------------

E2E_ENVS = {
    "mountain-car": [
        "--env",
        "MountainCarContinuous-v0",
        "--pixels",
        "--obs-size",
        "16",
        "--frame-stack",
        "2",
        "--env-kwarg",
        "max_episode_steps=40",
    ],
    "robot": ["--env", "robot-continuous", "--obs-size", "16", "--n-envs", "4"],
}


def _one_line_refusal(result, out, fragment: str) -> None:
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert result.exit_code != 0 and len(lines) == 1, result.output
    assert fragment in lines[0] and "Traceback" not in result.output
    assert not out.exists()


@pytest.mark.parametrize("env", sorted(E2E_ENVS))
def test_collect_fit_repr_and_td3_td3_raw_and_sac_on_a_box_env(env, tmp_path):
    """Every stage as a user types it, tiny: collect, fit-repr, fit-policy td3, td3-raw and
    sac, load_policy; dqn and plan refuse the env in one line and write nothing."""
    data, rep = tmp_path / "d.zarr", tmp_path / "sarl.pt"
    collected = runner.invoke(
        app, ["collect", *E2E_ENVS[env], "--samples", "200", "--out", str(data)]
    )
    assert collected.exit_code == 0, collected.output
    args = ["fit-repr", "--data", str(data), "--epochs", "1", "--precision", "fp32"]
    assert runner.invoke(app, [*args, "--device", "cpu", "--out", str(rep)]).exit_code == 0
    space = sarl_cli.load_representation(rep).action_space
    policy_args = ["fit-policy", "--repr", str(rep), "--steps", "200", "--eval-every", "200"]
    policy_args += ["--set", "start_steps=100", "--set", "eval_episodes=1", "--set", "hidden=32"]
    policy_args += ["--device", "cpu", "--quiet"]
    shape = (1, 16, 16, 6 if env == "mountain-car" else 3)
    for algo in ("td3", "td3-raw", "sac"):
        out = tmp_path / algo
        result = runner.invoke(app, [*policy_args, "--algo", algo, "--out", str(out)])
        assert result.exit_code == 0, result.output
        episodes = read_jsonl(out / "seed-0" / "evals.jsonl")
        assert [e["env_step"] for e in episodes] == [200]
        policy = sarl_cli.load_policy(out / "seed-0" / "checkpoint.pt")
        action = policy.act(np.zeros(shape, np.uint8))
        assert action.shape == (1, space.dim) and space.contains(action)
    for algo in ("dqn", "plan"):
        out = tmp_path / algo
        result = runner.invoke(app, [*policy_args, "--algo", algo, "--out", str(out)])
        _one_line_refusal(result, out, f"--algo {algo} takes discrete actions")


def test_td3_raw_refuses_a_discrete_env_in_one_line(tmp_path):
    data, rep, out = tmp_path / "d.zarr", tmp_path / "oracle.pt", tmp_path / "run"
    collect(resolve_env("sarl/Maze-v0", {"size": 3}), CollectConfig(n_samples=64), data)
    fit_representation(data, ReprConfig(method="oracle"), CPU, rep, False)
    args = ["fit-policy", "--algo", "td3-raw", "--repr", str(rep), "--out", str(out)]
    _one_line_refusal(runner.invoke(app, args), out, "--algo td3-raw takes box actions")


def test_an_action_repeat_holds_actions_and_counts_env_steps(tmp_path):
    """``--action-repeat 2``: each agent step is two env steps with their rewards summed, and
    fit-policy's budget, evaluations and episode records count env steps."""
    data = tmp_path / "r2.zarr"
    collect = invoke(
        "collect", "--env", POINT, "--action-repeat", 2, "--samples", 200, "--n-envs", 1,
        "--out", data,
    )  # fmt: skip
    assert collect.exit_code == 0, collect.output
    from sarl_cli.data import load_dataset

    dataset = load_dataset(data)
    assert dataset.meta["action_repeat"] == 2
    lengths = np.bincount(dataset["episode"])[:-1]  # the last episode may be cut by the budget
    # 25 env steps a PointGoal episode: at most 13 agent steps, and truncated ones end at 13
    assert lengths.max() <= 13 and dataset["truncated"].any()
    fit = invoke("fit-repr", "--data", data, "--method", "oracle", "--out", tmp_path / "o.pt")
    assert fit.exit_code == 0, fit.output
    base = ("fit-policy", "--algo", "td3-raw", "--repr", tmp_path / "o.pt", "--quiet")
    odd = invoke(*base, "--steps", 301, "--out", tmp_path / "odd")
    assert_one_line_error(odd, "steps counts env steps and must be a multiple of 2, got 301")
    run = invoke(*base, "--steps", 300, "--eval-every", 100, "--set", "start_steps=100",
                 "--set", "eval_episodes=2", "--out", tmp_path / "p")  # fmt: skip
    assert run.exit_code == 0, run.output
    evals = read_jsonl(tmp_path / "p" / "seed-0" / "evals.jsonl")
    assert [e["env_step"] for e in evals] == [100, 200, 300]
    episodes = read_jsonl(tmp_path / "p" / "seed-0" / "episodes.jsonl")
    assert all(e["env_step"] % 2 == 0 for e in episodes) and episodes[-1]["env_step"] <= 300
    assert all(e["length"] <= 13 for e in episodes)  # lengths count agent steps
