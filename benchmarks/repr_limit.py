"""How far ``sarl fit-repr``'s training step is from this machine's matmul limit.

For each case it times full training steps (make_batch, forward, backward, fused Adam: what
``train_representation`` runs) and prints samples/s (frames encoded per second, and
transitions per second), the achieved GFLOP/s of the whole step (FLOPs counted by
``torch.utils.flop_counter`` on one step: convolutions and matmuls, forward and backward) and
that as a share of the matmul GFLOP/s of the same precision. The matmul rate is measured in
the same run, right before each case's steps, and the step and matmul timings alternate, so a
load change on a shared machine moves both.

Cases: robot3 frames (48×48, never repeat) fp32 and bf16; maze5-distractors frames bf16;
``jsae-c`` on maze6 fp32 and bf16; ``sarl`` on maze6 (dedup path) for reference. Frames come
from a small dataset each env collects into a temp folder. Last, the step-time ratio of
``jsae-c`` to ``sarl`` on maze6 over alternating steps (issue #12's target: at most 2×).

    python benchmarks/repr_limit.py --steps 6
    python benchmarks/repr_limit.py --steps 6 --device cuda   # bf16 cases use CUDA autocast
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
from machine import conditions, cpu_times  # noqa: E402  (beside this script)
from torch.utils.flop_counter import FlopCounterMode

from sarl_cli.data import load_dataset
from sarl_cli.data.collect import CollectConfig, collect
from sarl_cli.envs import resolve_env
from sarl_cli.methods import ReprConfig
from sarl_cli.repr.batching import TrainingData, make_batch
from sarl_cli.repr.train import build_model
from sarl_cli.torch_utils import autocast

#: env presets and their overrides: the distractor maze with its three moving distractors
ENVS = {"robot3": {}, "maze5-distractors": {"n_distractors": 3}, "maze6": {}}
#: (label, env preset, method, bf16)
CASES = (
    ("robot3 sarl fp32", "robot3", "sarl", False),
    ("robot3 sarl bf16", "robot3", "sarl", True),
    ("maze5-distr3 sarl bf16", "maze5-distractors", "sarl", True),
    ("maze6 jsae-c fp32", "maze6", "jsae-c", False),
    ("maze6 jsae-c bf16", "maze6", "jsae-c", True),
    ("maze6 sarl fp32", "maze6", "sarl", False),
)


def synchronize(device: torch.device) -> None:
    """Wait for queued GPU work, so wall-clock timings cover it (a no-op on CPU)."""
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def matmul_seconds(dtype: torch.dtype, device: torch.device, n: int = 2048, reps: int = 6):
    """Seconds of one n×n×n matmul of ``dtype`` (mean of ``reps``)."""
    a = torch.rand(n, n, device=device).to(dtype)
    a @ a
    synchronize(device)
    start = time.perf_counter()
    for _ in range(reps):
        a @ a
    synchronize(device)
    return (time.perf_counter() - start) / reps


def load_training_data(env: str, transitions: int, tmp: Path, device: torch.device) -> TrainingData:
    path = tmp / f"{env}.zarr"
    collect(resolve_env(env, ENVS[env]), CollectConfig(transitions, seed=0), path)
    return TrainingData.build(load_dataset(path), 0.1, seed=0, device=device)


class Case:
    """One method/precision/dataset: a model, its optimiser and a stream of batches."""

    def __init__(self, data: TrainingData, method: str, bf16: bool, batch_size: int):
        torch.manual_seed(0)
        self.config = ReprConfig(method=method, bf16=bf16, batch_size=batch_size)
        self.data = data
        self.device = data.frames.device
        shape = tuple(data.frames.shape[1:])
        n_actions = int(data.action.max()) + 1
        self.model = build_model(self.config, shape, n_actions, self.device)
        self.optimizer = torch.optim.Adam(self.model.parameters(), lr=self.config.lr, fused=True)
        self.generator = torch.Generator().manual_seed(0)
        self.rng = np.random.default_rng(0)

    def step(self) -> int:
        """One training step; returns the number of frames the batch encoded."""
        idx = self.rng.choice(self.data.train, self.config.batch_size, replace=False)
        batch = make_batch(self.data, idx, self.generator, self.config.dedup_frames)
        with autocast(self.device, self.config.bf16):
            losses = self.model.losses(batch)
        self.optimizer.zero_grad(set_to_none=True)
        losses["total"].backward()
        self.optimizer.step()
        synchronize(self.device)
        return len(batch.frames)

    def flops(self, repeats: int = 3) -> float:
        """Mean FLOPs of one training step (batches differ in their distinct frames)."""
        counts = []
        for _ in range(repeats):
            with FlopCounterMode(display=False) as counter:
                self.step()
            counts.append(counter.get_total_flops())
        return float(np.mean(counts))


def measure(case: Case, steps: int) -> dict[str, float]:
    dtype = torch.bfloat16 if case.config.bf16 else torch.float32
    case.step()  # warm-up: oneDNN builds its primitives on first use
    flops = case.flops()
    step_s, matmul_s, frames = [], [], []
    for _ in range(steps):
        matmul_s.append(matmul_seconds(dtype, case.device))
        start = time.perf_counter()
        frames.append(case.step())
        step_s.append(time.perf_counter() - start)
    seconds = statistics.median(step_s)
    achieved = flops / seconds / 1e9
    peak = 2 * 2048**3 / statistics.median(matmul_s) / 1e9
    return {
        "frames": float(np.mean(frames)),
        "frames_s": float(np.mean(frames)) / seconds,
        "trans_s": case.config.batch_size / seconds,
        "step_ms": 1e3 * seconds,
        "gflop": flops / 1e9,
        "gflops": achieved,
        "peak": peak,
        "share": 100 * achieved / peak,
    }


def paired_ratio(slow: Case, fast: Case, steps: int) -> tuple[float, float, float]:
    """Median, min and max over alternating steps of ``slow``'s step time over ``fast``'s: a
    ratio a load change moves little, since both sides of each pair run back to back."""
    slow.step(), fast.step()
    ratios = []
    for _ in range(steps):
        start = time.perf_counter()
        slow.step()
        middle = time.perf_counter()
        fast.step()
        ratios.append((middle - start) / (time.perf_counter() - middle))
    return statistics.median(ratios), min(ratios), max(ratios)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=6, help="timed steps per case")
    parser.add_argument("--batch-size", type=int, default=256)
    parser.add_argument("--transitions", type=int, default=3000, help="collected per env")
    parser.add_argument("--only", nargs="*", help="case labels (substrings) to run")
    parser.add_argument("--device", default="cpu", help="cpu or cuda")
    parser.add_argument(
        "--ratio-steps", type=int, default=8, help="alternating jsae-c/sarl pairs (0: skip)"
    )
    args = parser.parse_args()
    started = cpu_times()
    device = torch.device(args.device)
    if device.type == "cuda" and not torch.cuda.is_available():
        raise SystemExit("repr_limit: --device cuda, but torch sees no CUDA device")
    cases = [c for c in CASES if not args.only or any(o in c[0] for o in args.only)]
    data: dict[str, TrainingData] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for env in dict.fromkeys(env for _, env, _, _ in cases):
            data[env] = load_training_data(env, args.transitions, Path(tmp), device)
    print(
        f"{device}, batch {args.batch_size}, {torch.get_num_threads()} threads, "
        f"torch {torch.__version__}, {conditions(None)}"
    )
    print(
        f"{'case':22s} {'frames':>6s} {'frames/s':>8s} {'trans/s':>8s} {'ms/step':>8s} "
        f"{'GFLOP/step':>10s} {'GFLOP/s':>8s} {'matmul':>7s} {'% matmul':>8s}"
    )
    for label, env, method, bf16 in cases:
        r = measure(Case(data[env], method, bf16, args.batch_size), args.steps)
        print(
            f"{label:22s} {r['frames']:6.0f} {r['frames_s']:8.1f} {r['trans_s']:8.1f} "
            f"{r['step_ms']:8.0f} {r['gflop']:10.1f} {r['gflops']:8.0f} {r['peak']:7.0f} "
            f"{r['share']:7.0f}%",
            flush=True,
        )
    print(
        "frames: distinct frames encoded per step; GFLOP/step: conv + matmul FLOPs of forward "
        "and backward (FlopCounterMode); matmul: 2048² GFLOP/s of the same precision, same run"
    )
    print(f"during the run: {conditions(started)}")
    if "maze6" in data and args.ratio_steps:
        for bf16 in (False, True):
            jsae, sarl = (Case(data["maze6"], m, bf16, args.batch_size) for m in ("jsae-c", "sarl"))
            median, low, high = paired_ratio(jsae, sarl, args.ratio_steps)
            print(
                f"maze6 jsae-c / sarl step time, {'bf16' if bf16 else 'fp32'}, "
                f"{args.ratio_steps} alternating pairs: median {median:.2f}x "
                f"[{low:.2f}-{high:.2f}]",
                flush=True,
            )


if __name__ == "__main__":
    main()
