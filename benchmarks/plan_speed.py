"""How long ``sarl fit-policy --algo plan`` takes (target: <= 30 s on maze14 on 2 CPU cores,
prototype encoding included), beside how long the representation took to train.

It collects the preset's default dataset, fits a ``sarl`` representation for ``--epochs`` (the
planning cost does not depend on how well it learned; its success does, and is printed too),
then plans ``--repeats`` times and prints the medians of the planning step itself (distinct
frames, prototype encoding, abstract MDP, value iteration) and of the whole plan seed (with the
dataset and representation loads, the env and the greedy evaluation).

    python benchmarks/plan_speed.py --env maze14 --epochs 2 --repeats 3
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import torch
from machine import cpu_times, describe  # noqa: E402  (beside this script)

from sarl_cli.checkpoint import file_sha256
from sarl_cli.data.collect import CollectConfig, collect
from sarl_cli.envs import resolve_env
from sarl_cli.policy.config import PolicyConfig
from sarl_cli.policy.engine.backends import run_seed
from sarl_cli.policy.engine.job import SeedJob
from sarl_cli.repr.stage import fit_representation
from sarl_cli.repr_config import ReprConfig


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="maze14", help="preset to plan on")
    parser.add_argument("--epochs", type=int, default=2, help="sarl training epochs")
    parser.add_argument("--repeats", type=int, default=3, help="planning runs (median)")
    args = parser.parse_args()
    started = cpu_times()
    env = resolve_env(args.env)
    with tempfile.TemporaryDirectory() as folder:
        tmp = Path(folder)
        samples = env.preset.recipe_samples
        collect(env, CollectConfig(n_samples=samples), tmp / "d.zarr")
        started = time.perf_counter()
        config = ReprConfig(method="sarl", epochs=args.epochs)
        ckpt = fit_representation(tmp / "d.zarr", config, torch.device("cpu"), tmp / "r.pt", False)
        train_seconds = time.perf_counter() - started
        walls, stats = [], []
        for repeat in range(args.repeats):
            job = SeedJob(
                PolicyConfig(algo="plan"),
                env.env_id,
                env.kwargs,
                str(ckpt.path),
                file_sha256(ckpt.path),
                str(tmp / f"plan-{repeat}"),
            )
            started = time.perf_counter()
            meta = run_seed(job)
            walls.append(time.perf_counter() - started)
            stats.append(meta["last_eval"])
    print(
        f"{args.env}: {samples} transitions, sarl trained {args.epochs} epochs "
        f"in {train_seconds:.0f} s, {torch.get_num_threads()} torch threads"
    )
    print(
        f"prototypes {stats[0]['plan_prototypes']}, value iterations "
        f"{stats[0]['plan_iterations']}, actions {env.kwargs.get('n_actions')}"
    )
    print(
        f"planning (frames + encoding + abstract MDP + solve), median of {args.repeats}: "
        f"{statistics.median(s['plan_seconds'] for s in stats):.2f} s"
    )
    print(
        f"whole plan seed (+ representation load, env build, evaluation): "
        f"{statistics.median(walls):.2f} s"
    )
    print(
        f"greedy success {stats[0]['success_rate']:.2f}, mean excess steps "
        f"{stats[0].get('mean_excess_steps', float('nan')):.2f} (quality depends on training)"
    )
    print(describe(started))


if __name__ == "__main__":
    main()
