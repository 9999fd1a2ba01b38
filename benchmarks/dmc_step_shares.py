"""Where one seed-step of latent TD3 on a DMC task from pixels spends its time: rendering the
frame, the rest of the env step (physics over the action repeat), the frozen encoder, acting,
the TD3 update, and the rest (replay, bookkeeping).

Collects a small dataset and fits a one-epoch sarl representation with the strided encoder
(the shares do not depend on how good it is), then runs fit-policy's own training loop
(:class:`sarl_cli.policy.engine.loop.LearningGroup`, one seed) with a timer on each part:
first until the replay holds a batch (untimed), then ``--steps`` timed agent steps, each
updating TD3 once. No evaluation runs in the timed window. Needs the ``dmc`` extra.

    python benchmarks/dmc_step_shares.py --task cartpole-swingup --repeat 8 --steps 300
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

from machine import cpu_times, describe  # noqa: E402  (beside this script)

from sarl_cli.checkpoint import file_sha256
from sarl_cli.policy.config import PolicyConfig
from sarl_cli.policy.engine.job import SeedJob
from sarl_cli.policy.engine.loop import LearningGroup
from sarl_cli.repr.api import load_representation

PARTS = ("render", "physics", "encoder", "act", "update")


def sarl(*args: str) -> None:
    subprocess.run([sys.executable, "-m", "sarl_cli", *args, "--quiet"], check=True)


def timed(spent: dict[str, float], part: str, function):
    def wrapper(*args, **kwargs):
        started = time.perf_counter()
        try:
            return function(*args, **kwargs)
        finally:
            spent[part] += time.perf_counter() - started

    return wrapper


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="cartpole-swingup", help="a dm_control task, domain-task")
    parser.add_argument("--repeat", type=int, default=8, help="the action repeat (cartpole: 8)")
    parser.add_argument("--size", type=int, default=84, help="frame size")
    parser.add_argument("--steps", type=int, default=300, help="timed agent steps")
    parser.add_argument("--samples", type=int, default=400, help="dataset transitions")
    parser.add_argument("--profile", action="store_true", help="also cProfile the timed steps")
    args = parser.parse_args()
    started = cpu_times()
    env_id = f"dm_control/{args.task}-v0"
    with tempfile.TemporaryDirectory() as tmp:
        data, rep_path = Path(tmp) / "d.zarr", Path(tmp) / "r.pt"
        sarl("collect", "--env", env_id, "--pixels", "--obs-size", str(args.size),
             "--frame-stack", "3", "--action-repeat", str(args.repeat),
             "--samples", str(args.samples), "--out", str(data))  # fmt: skip
        sarl("fit-repr", "--method", "sarl", "--data", str(data), "--epochs", "1",
             "--set", "encoder=strided", "--device", "cpu", "--out", str(rep_path))  # fmt: skip
        rep = load_representation(rep_path)
        warm = PolicyConfig().batch_size  # agent steps until the replay holds a batch
        total = warm + args.steps
        config = PolicyConfig(algo="td3").replace(
            steps=(total + 1) * args.repeat,  # one past the window: no last-step evaluation
            start_steps=warm * args.repeat,
            eval_every=2 * total * args.repeat,  # none in the timed window
            eval_episodes=1,
            checkpoint_every=total * args.repeat,
        )
        job = SeedJob(
            config, env_id, rep.metadata["env_kwargs"], str(rep_path), file_sha256(rep_path),
            str(Path(tmp) / "seed"), env_obs=rep.metadata.get("env_obs", {}),
        )  # fmt: skip
        group = LearningGroup([job])
        spent: dict[str, float] = defaultdict(float)
        (member,) = group.members
        member.env.unwrapped.render = timed(spent, "render", member.env.unwrapped.render)
        member.step = timed(spent, "env step", member.step)
        group.encode = timed(spent, "encoder", group.encode)
        group.agent.act = timed(spent, "act", group.agent.act)
        group.agent.update = timed(spent, "update", group.agent.update)
        group.start()
        for _ in range(warm):
            group._group_step(None)
        spent.clear()
        profiler = cProfile.Profile() if args.profile else None
        clock = time.perf_counter()
        if profiler:
            profiler.enable()
        for _ in range(args.steps):
            group._group_step(None)
        wall = time.perf_counter() - clock
        if profiler:
            profiler.disable()
            pstats.Stats(profiler).sort_stats("tottime").print_stats(20)
        group.close()
    # a step's render happens inside its env step (and a reset's outside it, also "render")
    spent["physics"] = spent.pop("env step") - spent["render"]
    spent["rest"] = wall - sum(spent[p] for p in PARTS)
    frames = f"{args.size}x{args.size} frames, 3 stacked, action repeat {args.repeat}"
    window = f"{args.steps} timed agent steps ({args.steps * args.repeat} env steps), one seed"
    print(f"{env_id}, {frames}: {window}")
    print(f"{'part':<10} {'share':>7} {'ms per agent step':>18}")
    for part in (*PARTS, "rest"):
        share, ms = spent[part] / wall, 1000 * spent[part] / args.steps
        print(f"{part:<10} {share:>7.1%} {ms:>18.2f}")
    print(f"{'total':<10} {1:>7.0%} {1000 * wall / args.steps:>18.2f}")
    print(describe(started))


if __name__ == "__main__":
    main()
