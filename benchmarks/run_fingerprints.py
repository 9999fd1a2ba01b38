"""Fingerprint policy run folders, so two versions of the code can be held to the same runs.

A refactor of the policy engine must change no run's numbers. This script trains small runs
of every registered algorithm on a 3x3 maze (and td3 and td3-raw on a box env), then prints,
per seed file, the SHA-256 of what the run computed: the log lines (without the fields that
time the run), every checkpoint tensor, and the checkpoint metadata without the fields that
name the code (its version and module digests) or the machine. Run it once from each
checkout on the same inputs and diff the outputs:

    python benchmarks/run_fingerprints.py --work /tmp/fp --make-inputs   # once, any checkout
    PYTHONPATH=OLD python benchmarks/run_fingerprints.py --work /tmp/fp --runs-dir old > old.txt
    PYTHONPATH=NEW python benchmarks/run_fingerprints.py --work /tmp/fp --runs-dir new > new.txt
    diff old.txt new.txt

The inputs (datasets and representations) are made once, so both runs read the same bytes.
Bits are compared on one machine: they depend on the CPU's kernels, never across CPUs.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import shutil
import subprocess
import sys
from pathlib import Path

import torch

#: Metadata fields that name the code or the machine, not what the run computed.
UNCOMPARED = {"code", "sarl_version", "created", "numerics", "provenance", "machine"}
#: Logged fields that time a run (wall seconds differ run to run on any code).
TIMINGS = {"plan_seconds"}

#: (run name, fit-policy arguments after --repr); the representation is named in each.
RUNS = {
    "maze-td3": ("maze-sarl", ["--algo", "td3", "--steps", "600", "--eval-every", "200"]),
    "maze-dqn": ("maze-mdp-h", ["--algo", "dqn", "--steps", "600", "--eval-every", "200"]),
    "maze-plan": ("maze-sarl", ["--algo", "plan"]),
    "box-td3": ("box-sarl", ["--algo", "td3", "--steps", "400", "--eval-every", "200"]),
    "box-td3-raw": ("box-mdp-h", ["--algo", "td3-raw", "--steps", "400", "--eval-every", "200"]),
    "maze-sb3-dqn": ("maze-mdp-h", ["--algo", "sb3:DQN", "--steps", "400", "--eval-every", "200"]),
}
ENVS = {
    "maze": ["--env", "sarl/Maze-v0", "--env-kwarg", "size=3"],
    "box": ["--env", "robot-continuous"],
}
COMMON = ["--seeds", "2", "--device", "cpu", "--quiet"]
#: Resumable checkpoints mid-run too, for sarl's own learners (SB3 writes one at the end).
MIDWAY = ["--set", "checkpoint_every=200"]


def sarl(*args: str) -> None:
    subprocess.run([sys.executable, "-m", "sarl_cli", *args], check=True)


def make_inputs(work: Path) -> None:
    """The datasets and representations every fingerprinted run reads."""
    for env, env_args in ENVS.items():
        data = work / f"{env}.zarr"
        sarl("collect", *env_args, "--samples", "600", "--out", str(data), "--force")
        for method in ("sarl", "mdp-h"):
            out = work / f"{env}-{method}.pt"
            sarl("fit-repr", "--method", method, "--data", str(data), "--epochs", "5",
                 "--device", "cpu", "--out", str(out), "--force")  # fmt: skip


def digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()[:16]


def checkpoint_lines(path: Path) -> list[str]:
    saved = torch.load(path, weights_only=True)
    lines = [f"  {name} {digest(t.numpy().tobytes())}"
             for name, t in sorted(saved["state_dict"].items())]  # fmt: skip
    kept = {k: v for k, v in saved["metadata"].items() if k not in UNCOMPARED}
    if kept.get("last_eval"):
        kept["last_eval"] = untimed(kept["last_eval"])
    lines.append(f"  metadata {digest(json.dumps(kept, sort_keys=True).encode())}")
    return lines


def untimed(record: dict) -> dict:
    return {k: v for k, v in record.items() if k not in TIMINGS}


def log_digest(path: Path) -> str:
    records = [untimed(json.loads(line)) for line in path.read_text().splitlines()]
    return digest("\n".join(json.dumps(r) for r in records).encode())


def fingerprint(run: Path) -> list[str]:
    lines = []
    for path in sorted(run.rglob("*")):
        if not path.is_file() or path.name.endswith(".json") or "tensorboard" in path.parts:
            continue
        name = path.relative_to(run)
        if path.suffix == ".pt":
            lines += [f"{name}", *checkpoint_lines(path)]
        else:
            lines.append(f"{name} {log_digest(path)}")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--work", type=Path, required=True, help="folder of inputs and runs")
    parser.add_argument("--make-inputs", action="store_true", help="collect and fit the inputs")
    parser.add_argument("--runs", default=",".join(RUNS), help="comma-separated run names")
    parser.add_argument("--runs-dir", default="runs", help="run folders go to WORK/RUNS_DIR")
    args = parser.parse_args()
    if args.make_inputs:
        make_inputs(args.work)
    for name in args.runs.split(","):
        rep, options = RUNS[name]
        out = args.work / args.runs_dir / name
        shutil.rmtree(out, ignore_errors=True)
        env = ENVS[rep.split("-")[0]]
        midway = [] if "sb3" in name else MIDWAY
        sarl("fit-policy", "--repr", str(args.work / f"{rep}.pt"), *env, *options, *COMMON,
             *midway, "--out", str(out))  # fmt: skip
        print(f"# {name}")
        print("\n".join(fingerprint(out)), flush=True)


if __name__ == "__main__":
    main()
