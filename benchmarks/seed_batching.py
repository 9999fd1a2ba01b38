"""Total env steps/s of 10 policy seeds: the batched seed engine against the per-seed loop.

The per-seed loop is the code of an older commit (``--baseline``, default the last one before
the batched engine), checked out in a temporary git worktree; both run as the same
``sarl fit-policy --seeds 10 --workers 1`` command in a fresh process, on the same
representation, with the same settings, one after the other and alternating over
``--repeats``. For each env (maze14 and robot3) and algorithm (td3 and dqn) it prints the
median total env steps/s of both, their ratio, and stable-baselines3's rate per seed-step on
the same latent env (one SB3 run timed, times the 10 seeds it would need to run one after
another), with the CPU and the host's stolen CPU share. Needs git and
``pip install stable-baselines3``.

    python benchmarks/seed_batching.py --steps 1200 --repeats 1
"""

from __future__ import annotations

import argparse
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


def fit_policy_seconds(tree: Path, repr_path: Path, algo: str, args, out: Path) -> float:
    """Wall seconds of one ``sarl fit-policy`` of 10 seeds run from the sources in ``tree``
    (on ``PYTHONPATH``, from a folder without sources of its own)."""
    command = [
        sys.executable, "-m", "sarl_cli", "fit-policy", "--repr", str(repr_path),
        "--algo", algo, "--seeds", str(args.seeds), "--workers", "1", "--steps", str(args.steps),
        "--eval-every", str(args.steps), "--set", f"start_steps={args.start_steps}",
        "--out", str(out),
    ]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(tree)}
    start = time.perf_counter()
    done = subprocess.run(command, env=env, cwd=out.parent, capture_output=True, text=True)
    seconds = time.perf_counter() - start
    if done.returncode:
        raise SystemExit(f"fit-policy from {tree} failed:\n{done.stderr[-2000:]}")
    return seconds


def sb3_seconds_per_step(env_id: str, repr_path: Path, algo: str, args) -> float:
    """Seconds per env step of one stable-baselines3 run with the same settings."""
    rep = sarl_cli.load_representation(repr_path)
    cfg = PolicyConfig(algo=algo, steps=args.steps, start_steps=args.start_steps)
    _, seconds = sb3_run(algo, rep, cfg, 0, env_id)
    return seconds / args.steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=1200, help="env steps per seed")
    parser.add_argument("--start-steps", type=int, default=200)
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--repeats", type=int, default=1, help="alternating runs per engine")
    parser.add_argument("--baseline", default=PER_SEED_COMMIT, help="commit of the per-seed loop")
    parser.add_argument("--envs", nargs="+", default=list(ENVS), choices=list(ENVS))
    args = parser.parse_args()
    torch.set_num_threads(1)
    since = cpu_times()
    total = args.seeds * args.steps
    print(f"{args.seeds} seeds x {args.steps} env steps, --workers 1, median of {args.repeats}")
    print(f"{'env':7s} {'algo':4s} {'per-seed':>10s} {'batched':>10s} {'ratio':>6s} "
          f"{'sb3':>10s} {'vs sb3':>7s}   (total env steps/s)")  # fmt: skip
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        baseline = tmp / "per-seed"
        subprocess.run(
            ["git", "-C", str(ROOT), "worktree", "add", "--detach", str(baseline), args.baseline],
            check=True, capture_output=True,
        )  # fmt: skip
        try:
            for env in args.envs:
                repr_path = representation(env, baseline, tmp)
                for algo in ("td3", "dqn"):
                    times: dict[str, list[float]] = {"per-seed": [], "batched": []}
                    for r in range(args.repeats):
                        for name, tree in (("per-seed", baseline), ("batched", ROOT)):
                            out = tmp / f"{env}-{algo}-{name}-{r}"
                            times[name].append(fit_policy_seconds(tree, repr_path, algo, args, out))
                    rate = {k: total / statistics.median(v) for k, v in times.items()}
                    # SB3 runs its seeds one after another: its total rate is one run's
                    sb3_rate = 1.0 / sb3_seconds_per_step(ENVS[env], repr_path, algo, args)
                    print(
                        f"{env:7s} {algo:4s} {rate['per-seed']:10.0f} {rate['batched']:10.0f} "
                        f"{rate['batched'] / rate['per-seed']:5.2f}x {sb3_rate:10.0f} "
                        f"{rate['batched'] / sb3_rate:6.2f}x",
                        flush=True,
                    )
        finally:
            subprocess.run(
                ["git", "-C", str(ROOT), "worktree", "remove", "--force", str(baseline)],
                check=False, capture_output=True,
            )  # fmt: skip
    print(describe(since))


if __name__ == "__main__":
    main()
