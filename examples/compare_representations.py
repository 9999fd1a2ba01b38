"""Train every representation method on one dataset and print their held-out metrics as a table.

Collects the dataset first if it does not exist. The table has the held-out metrics of the
reports' "Representations" sections, one row per method and seed, on one dataset.

    python examples/compare_representations.py --env maze6 --samples 5000 --epochs 100
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from sarl_cli.checkpoint import load_checkpoint
from sarl_cli.data.collect import CollectConfig, collect
from sarl_cli.envs import resolve_env
from sarl_cli.methods import METHODS, ReprConfig
from sarl_cli.precision import PRECISIONS
from sarl_cli.repr.stage import fit_representation
from sarl_cli.torch_utils import resolve_device

COLUMNS = (
    "hits_at_1",
    "mrr",
    "probe_r2",
    "knn_cell_accuracy",
    "action_accuracy",
    "loss_transition",
    "loss_reward",
    "loss_contrastive",
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="maze6")
    parser.add_argument("--samples", type=int, default=5000)
    parser.add_argument("--data-seed", type=int, default=0)
    parser.add_argument("--epochs", type=int, default=100)
    parser.add_argument("--methods", nargs="+", default=list(METHODS))
    parser.add_argument("--seeds", type=int, nargs="+", default=[0])
    parser.add_argument("--precision", choices=PRECISIONS, default="auto")
    parser.add_argument("--threads", type=int, default=None)
    parser.add_argument("--device", default="auto")
    parser.add_argument("--out-dir", type=Path, default=Path("runs/compare"))
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    data = args.out_dir / f"{args.env}-{args.samples}-d{args.data_seed}.zarr"
    if not data.exists():
        collect(resolve_env(args.env), CollectConfig(args.samples, args.data_seed), data)
    rows = []
    for method in args.methods:
        for seed in args.seeds:
            out = args.out_dir / f"{args.env}-{args.samples}-{method}-s{seed}-e{args.epochs}.pt"
            if out.exists():
                meta, _ = load_checkpoint(out, "representation")
            else:
                config = ReprConfig(  # one fixed schedule for every method: no early stopping
                    method=method, epochs=args.epochs, seed=seed, precision=args.precision
                ).replace(patience=0)
                meta = fit_representation(
                    data, config, resolve_device(args.device), out, False
                ).metadata
            rows.append((method, seed, meta["metrics"], meta["train_seconds"]))
            print(json.dumps({"method": method, "seed": seed, **meta["metrics"]}), flush=True)
    print(f"\n{args.env}, {args.samples} transitions, {args.epochs} epochs, held-out split\n")
    print("| method | seed | " + " | ".join(COLUMNS) + " | train s |")
    print("|---" * (len(COLUMNS) + 3) + "|")
    for method, seed, metrics, seconds in rows:
        cells = [f"{metrics[c]:.3f}" if c in metrics else "–" for c in COLUMNS]
        print(f"| {method} | {seed} | " + " | ".join(cells) + f" | {seconds:.0f} |")


if __name__ == "__main__":
    main()
