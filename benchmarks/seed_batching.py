"""Total env steps/s of 10 policy seeds: the batched seed engine against the per-seed loop.

The per-seed loop is the code of an older commit (``--baseline``, default the last one before
the batched engine), checked out in a temporary git worktree; both run as the same
``sarl fit-policy --seeds 10 --workers 1`` command in a fresh process, on the same
representation, with the same settings, one after the other and alternating over
``--repeats``. For each env (maze14 and robot3) and algorithm (td3 and dqn) it prints the
median total env steps/s of both and their ratio in two phases: ``train`` (``--steps`` per
seed, no evaluation) and ``eval`` (the random start steps, then one greedy evaluation of
``--eval-episodes`` per seed, whose episodes are the same in both engines: each seed's
initial weights are drawn alike). With ``--previous COMMIT`` a third engine, an earlier
batched one, runs beside them, with the working tree's rate over it (what a change to the
engine cost or gained). Beside ``train`` it prints stable-baselines3's rate on the same latent
env (one SB3 run; 10 seeds would run one after another at that rate), and at the end the CPU
and the host's stolen CPU share. Needs git and ``pip install stable-baselines3``.

    python benchmarks/seed_batching.py --steps 1200 --repeats 1 [--previous cc0a770]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import torch

import sarl_cli
from sarl_cli.policy.config import PolicyConfig

sys.path.insert(0, str(Path(__file__).parent))
from machine import cpu_times, describe  # noqa: E402
from policy_throughput import sb3_run  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
#: The last commit whose fit-policy ran every seed as its own loop.
PER_SEED_COMMIT = "b9f0ee5"
ENVS = {"maze14": "sarl/Maze14-v0", "robot3": "sarl/Robot3-v0"}


def representation(env: str, baseline: Path, folder: Path) -> Path:
    """A small sarl representation of ``env`` (its quality does not matter for speed), made by
    the baseline's code so that both engines can read it."""
    data, out = folder / f"{env}.zarr", folder / f"{env}.pt"
    commands = [
        ["collect", "--env", env, "--samples", "2000", "--out", str(data)],
        ["fit-repr", "--data", str(data), "--method", "sarl", "--epochs", "1", "--out", str(out)],
    ]
    for command in commands:
        subprocess.run(
            [sys.executable, "-m", "sarl_cli", *command],
            check=True, env={**os.environ, "PYTHONPATH": str(baseline)}, cwd=folder,
            stdout=subprocess.DEVNULL,
        )  # fmt: skip
    return out


def fit_policy_seconds(tree: Path, repr_path: Path, algo: str, phase: str, args, out: Path):
    """Wall seconds of one ``sarl fit-policy`` of the seeds, run from the sources in ``tree``
    (on ``PYTHONPATH``, from a folder without sources of its own), and the env steps it took.

    ``train``: ``--steps`` steps per seed and one evaluation at the last step, which both
    engines run (the current one evaluates at a run's last step whatever ``--eval-every``
    says) and whose env steps are counted. ``eval``: the start steps only
    (random actions, one update) and then one greedy evaluation of ``eval_episodes`` per
    seed, from policies that both engines initialise alike (each seed's weights are drawn
    under ``torch.manual_seed(seed)``), so both play the same episodes.
    """
    steps = args.steps if phase == "train" else args.start_steps
    every = steps  # one evaluation, at the end, in either phase
    command = [
        sys.executable, "-m", "sarl_cli", "fit-policy", "--repr", str(repr_path),
        "--algo", algo, "--seeds", str(args.seeds), "--workers", "1", "--steps", str(steps),
        "--eval-every", str(every), "--set", f"start_steps={args.start_steps}",
        "--set", f"eval_episodes={args.eval_episodes}", "--out", str(out),
    ]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(tree)}
    start = time.perf_counter()
    done = subprocess.run(command, env=env, cwd=out.parent, capture_output=True, text=True)
    seconds = time.perf_counter() - start
    if done.returncode:
        raise SystemExit(f"fit-policy from {tree} failed:\n{done.stderr[-2000:]}")
    return seconds, args.seeds * steps + eval_steps(out, args.eval_episodes)


def eval_steps(out: Path, episodes: int) -> int:
    """Env steps the run's greedy evaluations took (mean length x episodes, every seed)."""
    total = 0
    for evals in out.glob("seed-*/evals.jsonl"):
        for line in evals.read_text().splitlines():
            total += round(json.loads(line)["mean_length"] * episodes)
    return total


def sb3_seconds_per_step(repr_path: Path, algo: str, args) -> float:
    """Seconds per env step of one stable-baselines3 run with the same settings."""
    rep = sarl_cli.load_representation(repr_path)
    cfg = PolicyConfig(algo=algo, steps=args.steps, start_steps=args.start_steps)
    _, seconds = sb3_run(algo, rep, cfg, 0)
    return seconds / args.steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=1200, help="env steps per seed (train)")
    parser.add_argument("--start-steps", type=int, default=200)
    parser.add_argument("--eval-episodes", type=int, default=10)
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--repeats", type=int, default=1, help="alternating runs per engine")
    parser.add_argument("--baseline", default=PER_SEED_COMMIT, help="commit of the per-seed loop")
    parser.add_argument("--previous", help="commit of an earlier batched engine to run beside")
    parser.add_argument("--envs", nargs="+", default=list(ENVS), choices=list(ENVS))
    args = parser.parse_args()
    torch.set_num_threads(1)
    since = cpu_times()
    print(
        f"{args.seeds} seeds, --workers 1, median of {args.repeats}; train: {args.steps} "
        f"steps per seed, no evaluation; eval: {args.eval_episodes} greedy episodes per seed"
    )
    previous = f" {'previous':>9s} {'vs prev':>7s}" if args.previous else ""
    print(f"{'env':7s} {'algo':4s} {'phase':5s} {'per-seed':>9s} {'batched':>9s} {'ratio':>6s}"
          f"{previous} {'sb3':>7s} {'vs sb3':>7s}   (total env steps/s)")  # fmt: skip
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        baseline = tmp / "per-seed"
        trees = {"per-seed": (baseline, args.baseline)}
        if args.previous:
            trees["previous"] = (tmp / "previous", args.previous)
        for tree, commit in trees.values():
            subprocess.run(
                ["git", "-C", str(ROOT), "worktree", "add", "--detach", str(tree), commit],
                check=True, capture_output=True,
            )  # fmt: skip
        engines = {name: tree for name, (tree, _) in trees.items()} | {"batched": ROOT}
        try:
            for env in args.envs:
                repr_path = representation(env, baseline, tmp)
                for algo in ("td3", "dqn"):
                    # SB3 runs its seeds one after another: its total rate is one run's
                    sb3 = 1.0 / sb3_seconds_per_step(repr_path, algo, args)
                    for phase in ("train", "eval"):
                        rates: dict[str, list[float]] = {name: [] for name in engines}
                        for r in range(args.repeats):  # alternating, so slow drifts hit all
                            for name, tree in engines.items():
                                out = tmp / f"{env}-{algo}-{phase}-{name}-{r}"
                                seconds, steps = fit_policy_seconds(
                                    tree, repr_path, algo, phase, args, out
                                )
                                rates[name].append(steps / seconds)
                        rate = {name: statistics.median(v) for name, v in rates.items()}
                        ratio = rate["batched"] / rate["per-seed"]
                        versus = f"{rate['batched'] / sb3:6.2f}x" if phase == "train" else ""
                        shown = f"{sb3:7.0f}" if phase == "train" else ""
                        earlier = ""
                        if "previous" in rate:
                            gain = rate["batched"] / rate["previous"]
                            earlier = f" {rate['previous']:9.0f} {gain:6.2f}x"
                        print(
                            f"{env:7s} {algo:4s} {phase:5s} {rate['per-seed']:9.0f} "
                            f"{rate['batched']:9.0f} {ratio:5.2f}x{earlier} {shown:>7s} "
                            f"{versus:>7s}",
                            flush=True,
                        )
        finally:
            for tree, _ in trees.values():
                subprocess.run(
                    ["git", "-C", str(ROOT), "worktree", "remove", "--force", str(tree)],
                    check=False, capture_output=True,
                )  # fmt: skip
    print(describe(since))


if __name__ == "__main__":
    main()
