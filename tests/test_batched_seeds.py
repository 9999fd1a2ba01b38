"""The batched seed engine: a seed's logs are its seed's alone, whatever group it runs in.

The env has a distractor, which multiplies its distinct frames (81 on this 3x3 maze against
9 without), so early in the run the seeds' frames miss the latent cache side by side and share
encoder calls: the case where batching could leak one seed's numbers into another's.
"""

from __future__ import annotations

import json

import pytest

from sarl_cli.checkpoint import file_sha256
from sarl_cli.policy.config import PolicyConfig
from sarl_cli.policy.engine.backends import run_group
from sarl_cli.policy.engine.job import SeedJob
from sarl_cli.policy.registry import ALGORITHMS, DISCRETE, RL_LOOP
from sarl_cli.policy.stage import fit_policies, seed_groups

#: The algorithms that learn from env interaction on discrete actions (box actions:
#: test_continuous_policy.py).
LEARNERS = [name for name, e in ALGORITHMS.items() if DISCRETE in e.actions and e.runner == RL_LOOP]
#: The default suite runs these end to end with TD3 (DQN's members are held to their seeds by
#: test_seed_isolation.py, and its resume by test_policy.py); ``pytest -m slow`` runs all.
END_TO_END = [
    name if name == "td3" else pytest.param(name, marks=pytest.mark.slow) for name in LEARNERS
]
ENV = ("sarl/Maze-v0", {"size": 3, "n_distractors": 1})
LOGS = ("episodes.jsonl", "evals.jsonl")


def settings(algo: str, **overrides) -> PolicyConfig:
    values = {"steps": 200, "start_steps": 100, "eval_every": 100, "checkpoint_every": 200}
    return PolicyConfig(algo=algo, eval_episodes=3, **{**values, **overrides})


def logs(folder) -> dict[str, bytes]:
    return {name: (folder / name).read_bytes() for name in LOGS}


def run(paths, algo, seeds, out, workers=1):
    repr_path = paths[ALGORITHMS[algo].default_method]
    fit_policies(settings(algo), seeds, repr_path, *ENV, out, workers=workers)
    return {seed: logs(out / f"seed-{seed}") for seed in seeds}


@pytest.mark.parametrize("algo", END_TO_END)
def test_a_seed_logs_the_same_alone_among_eight_and_in_a_worker(algo, tiny_policy_setup, tmp_path):
    """Three separate runs of seed 3 (alone, among eight, in a worker beside seed 2) write
    byte-identical logs, so a run is also deterministic run to run."""
    alone = run(tiny_policy_setup, algo, [3], tmp_path / "alone")[3]
    among = run(tiny_policy_setup, algo, list(range(8)), tmp_path / "among")
    worker = run(tiny_policy_setup, algo, [2, 3], tmp_path / "worker", workers=2)[3]
    assert among[3] == alone
    assert worker == alone
    # the seeds do differ from each other: the comparison is not between empty logs
    assert len({among[s]["episodes.jsonl"] for s in range(8)}) == 8
    evals = [json.loads(line) for line in alone["evals.jsonl"].splitlines()]
    assert [e["env_step"] for e in evals] == [100, 200]


def jobs(paths, algo, seeds, out, resume=False):
    repr_path = paths[ALGORITHMS[algo].default_method]
    sha = file_sha256(repr_path)
    return [
        SeedJob(
            settings(algo, seed=seed, steps=450, checkpoint_every=150),
            *ENV,
            str(repr_path),
            sha,
            str(out / f"seed-{seed}"),
            resume,
        )
        for seed in seeds
    ]


@pytest.mark.slow  # the default run resumes killed groups in test_continuous_policy.py
@pytest.mark.parametrize("algo", END_TO_END)
def test_a_killed_group_resumes_every_seed_to_the_uninterrupted_logs(
    algo, tiny_policy_setup, tmp_path
):
    """Checkpoints fall at a common step, mid-episode for most seeds: a resume replays each
    open episode and continues as if never stopped."""
    seeds = [0, 1, 2]
    run_group(jobs(tiny_policy_setup, algo, seeds, tmp_path / "full"))
    seen = [0]

    def interrupt(count):
        seen[0] += count
        if seen[0] >= 3 * 400:
            raise KeyboardInterrupt

    cut = tmp_path / "cut"
    with pytest.raises(KeyboardInterrupt):
        run_group(jobs(tiny_policy_setup, algo, seeds, cut), interrupt)
    for seed in seeds:
        assert (cut / f"seed-{seed}" / "episodes.jsonl").read_bytes()
    metas = run_group(jobs(tiny_policy_setup, algo, seeds, cut, resume=True))
    assert all(meta["progress"]["complete"] for meta in metas)
    for seed in seeds:
        assert logs(cut / f"seed-{seed}") == logs(tmp_path / "full" / f"seed-{seed}")


def test_groups_split_seeds_evenly(tiny_policy_setup, tmp_path):
    fresh = jobs(tiny_policy_setup, "dqn", list(range(5)), tmp_path)
    sizes = [[job.config.seed for job in group] for group in seed_groups(fresh, 2)]
    assert sizes == [[0, 1, 2], [3, 4]]
    assert len(seed_groups(fresh, 8)) == 5 and len(seed_groups(fresh, 1)) == 1
