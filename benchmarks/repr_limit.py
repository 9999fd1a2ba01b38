"""How far ``sarl fit-repr``'s training step is from this machine's matmul limit, eager and
compiled, in fp32 and (where the device computes it natively) bf16.

For each case it times full training steps (make_batch, forward, backward, fused Adam: what
``train_representation`` runs) eagerly and through ``torch.compile`` (what ``fit-repr
--compile`` runs), alternating the two step by step with a 2048² matmul of the same
precision, so a load change on a shared machine moves all three. Per case and mode it prints
samples/s (distinct frames encoded per second, and transitions per second), the achieved
GFLOP/s of the whole step (FLOPs counted by ``torch.utils.flop_counter`` on eager steps:
convolutions and matmuls, forward and backward), that as a share of the matmul rate measured
in the same run, and for the compiled step its compile time (a cold TorchInductor cache: a
temporary one, unless ``--warm-cache``), its speedup over eager, and whether that speedup pays
the compile time back within the first epoch of the env's default-size dataset. All variants
of a case take their steps in turn, so the bf16/fp32 and compiled/eager ratios are paired.

Cases (issue #25): robot3 frames (48×48, never repeat), maze5-distractors frames (3 moving
distractors), ``jsae-c`` on maze6 (repeating frames, the pixel decoder). bf16 runs where
:mod:`sarl_cli.precision` finds it native (``--precision auto``'s rule), or everywhere with
``--all-precisions``. The machine's CPU model and capability open the output.

    python benchmarks/repr_limit.py --steps 5
    python benchmarks/repr_limit.py --steps 5 --only robot3 --no-compile
    python benchmarks/repr_limit.py --steps 5 --device cuda   # bf16 cases use CUDA autocast
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import torch
from machine import cpu_times, describe  # noqa: E402  (beside this script)
from torch.utils.flop_counter import FlopCounterMode

from sarl_cli.data import load_dataset
from sarl_cli.data.collect import CollectConfig, collect
from sarl_cli.envs import resolve_env
from sarl_cli.methods import ReprConfig
from sarl_cli.precision import probe_hardware, resolve_precision
from sarl_cli.repr.batching import TrainingData, make_batch
from sarl_cli.repr.compiled import LossFunction
from sarl_cli.repr.train import build_model

#: env presets and their overrides: the distractor maze with its three moving distractors
ENVS = {"robot3": {}, "maze5-distractors": {"n_distractors": 3}, "maze6": {}}
#: (label, env preset, method)
CASES = (
    ("robot3 sarl", "robot3", "sarl"),
    ("maze5-distr3 sarl", "maze5-distractors", "sarl"),
    ("maze6 jsae-c", "maze6", "jsae-c"),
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


def default_steps_per_epoch(env: str, batch_size: int) -> int:
    """Training steps in one epoch of ``env``'s default-size dataset (90% of it trains)."""
    samples = resolve_env(env, ENVS[env]).preset.default_samples
    return math.ceil(0.9 * samples / batch_size)


class Case:
    """One method/precision/dataset: a model, its optimiser and a stream of batches; with
    ``compile`` its losses go through the :class:`LossFunction` that ``fit-repr --compile``
    uses."""

    def __init__(
        self, data: TrainingData, method: str, precision: str, batch_size: int, compile=False
    ):
        torch.manual_seed(0)
        self.config = ReprConfig(method=method, precision=precision, batch_size=batch_size)
        self.data = data
        self.device = data.frames.device
        self.precision = resolve_precision(precision, self.device)
        shape = tuple(data.frames.shape[1:])
        n_actions = int(data.action.max()) + 1
        self.model = build_model(self.config, shape, n_actions, self.device)
        self.optimizer = torch.optim.Adam(self.model.parameters(), lr=self.config.lr, fused=True)
        self.losses = LossFunction(self.model, compile, print)
        self.generator = torch.Generator().manual_seed(0)
        self.rng = np.random.default_rng(0)

    def step(self) -> int:
        """One training step; returns the number of frames the batch encoded."""
        idx = self.rng.choice(self.data.train, self.config.batch_size, replace=False)
        batch = make_batch(self.data, idx, self.generator, self.config.dedup_frames)

        def backward(losses: dict[str, torch.Tensor]) -> None:
            self.optimizer.zero_grad(set_to_none=True)
            losses["total"].backward()

        self.losses(batch, backward, self.precision.autocast)
        self.optimizer.step()
        synchronize(self.device)
        return len(batch.frames)

    def flops(self, repeats: int = 3) -> float:
        """Mean FLOPs of one (eager) training step (batches differ in their distinct frames)."""
        counts = []
        for _ in range(repeats):
            with FlopCounterMode(display=False) as counter:
                self.step()
            counts.append(counter.get_total_flops())
        return float(np.mean(counts))


Variant = tuple[str, str]  # (precision, mode)


def measure(cases: dict[Variant, Case], steps: int) -> dict[Variant, dict[str, float]]:
    """Steps of every variant of one case in turn, each after a matmul of its precision, so
    the ratios between variants (compiled/eager, bf16/fp32) are taken step by step."""
    results: dict[Variant, dict[str, float]] = {}
    for variant, case in cases.items():
        start = time.perf_counter()
        case.step()  # eager: oneDNN builds its primitives; compiled: compilation
        results[variant] = {"first_s": time.perf_counter() - start}
    eager = {precision: case for (precision, mode), case in cases.items() if mode == "eager"}
    flops = eager["fp32"].flops()
    step_s: dict[Variant, list[float]] = {variant: [] for variant in cases}
    frames: dict[Variant, list[int]] = {variant: [] for variant in cases}
    matmul_s: dict[str, list[float]] = {precision: [] for precision in eager}
    for _ in range(steps):
        for (precision, mode), case in cases.items():
            dtype = torch.bfloat16 if case.precision.bf16 else torch.float32
            matmul_s[precision].append(matmul_seconds(dtype, case.device))
            start = time.perf_counter()
            frames[precision, mode].append(case.step())
            step_s[precision, mode].append(time.perf_counter() - start)
    for (precision, mode), case in cases.items():
        seconds = statistics.median(step_s[precision, mode])
        peak = 2 * 2048**3 / statistics.median(matmul_s[precision]) / 1e9
        achieved = flops / seconds / 1e9
        results[precision, mode] |= {
            "frames": float(np.mean(frames[precision, mode])),
            "frames_s": float(np.mean(frames[precision, mode])) / seconds,
            "trans_s": case.config.batch_size / seconds,
            "step_s": seconds,
            "gflop": flops / 1e9,
            "gflops": achieved,
            "peak": peak,
            "share": 100 * achieved / peak,
            "compile_s": case.losses.compile_seconds,
            "compiled": case.losses.compiled,
            # per pair of steps, so a drift of the machine's speed cancels
            "vs_eager": paired(step_s[precision, "eager"], step_s[precision, mode]),
            "vs_fp32": paired(step_s["fp32", mode], step_s[precision, mode]),
        }
    return results


def paired(base: list[float], other: list[float]) -> float:
    """Median over steps taken in turn of ``base``'s step time over ``other``'s."""
    return statistics.median(b / o for b, o in zip(base, other, strict=True))


def payback(speedup: float, compiled: dict, steps_per_epoch: int) -> str:
    """Training steps until the compiled step's saving (at its median ``speedup`` over eager)
    repays its compile time, against one epoch of the default-size dataset."""
    if not compiled["compiled"]:
        return "failed (eager)"
    saving = compiled["step_s"] * (speedup - 1)
    if saving <= 0:
        return f"never (epoch {steps_per_epoch})"
    steps = math.ceil(compiled["compile_s"] / saving)
    verdict = "yes" if steps <= steps_per_epoch else "no"
    return f"{verdict}: {steps} / {steps_per_epoch}"


HEADER = (
    f"{'case':22s} {'prec':4s} {'mode':8s} {'frames':>6s} {'frames/s':>8s} {'trans/s':>8s} "
    f"{'ms/step':>8s} {'GFLOP/st':>8s} {'GFLOP/s':>7s} {'matmul':>6s} {'%mm':>4s} "
    f"{'vs fp32':>7s} {'compile':>7s} {'speedup':>7s}  payback in epoch 1"
)


def row(label: str, precision: str, mode: str, r: dict, extra: str = "") -> str:
    return (
        f"{label:22s} {precision:4s} {mode:8s} {r['frames']:6.0f} {r['frames_s']:8.1f} "
        f"{r['trans_s']:8.1f} {1e3 * r['step_s']:8.0f} {r['gflop']:8.1f} {r['gflops']:7.0f} "
        f"{r['peak']:6.0f} {r['share']:3.0f}%{extra}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=5, help="timed steps per case and mode")
    parser.add_argument("--batch-size", type=int, default=256)
    parser.add_argument("--transitions", type=int, default=2000, help="collected per env")
    parser.add_argument("--only", nargs="*", help="case labels (substrings) to run")
    parser.add_argument("--device", default="cpu", help="cpu or cuda")
    parser.add_argument("--no-compile", action="store_true", help="eager steps only")
    parser.add_argument(
        "--all-precisions", action="store_true", help="bf16 also where it is emulated"
    )
    parser.add_argument(
        "--warm-cache",
        action="store_true",
        help="compile with the user's TorchInductor cache (default: an empty one, the cost a "
        "first fit-repr --compile on this machine pays)",
    )
    args = parser.parse_args()
    started = cpu_times()
    device = torch.device(args.device)
    if device.type == "cuda" and not torch.cuda.is_available():
        raise SystemExit("repr_limit: --device cuda, but torch sees no CUDA device")
    hardware = probe_hardware(device)
    precisions = ["fp32"] + (["bf16"] if hardware.native_bf16 or args.all_precisions else [])
    cases = [c for c in CASES if not args.only or any(o in c[0] for o in args.only)]
    with tempfile.TemporaryDirectory() as tmp:
        if not args.warm_cache:
            os.environ["TORCHINDUCTOR_CACHE_DIR"] = str(Path(tmp) / "inductor")
        data = {
            env: load_training_data(env, args.transitions, Path(tmp), device) for _, env, _ in cases
        }
        print(
            f"{hardware.describe()}, {device}, batch {args.batch_size}, "
            f"{torch.get_num_threads()} threads, torch {torch.__version__}; bf16 "
            f"{'native' if hardware.native_bf16 else 'emulated'}"
        )
        print(HEADER)
        for label, env, method in cases:
            modes = ["eager"] + ([] if args.no_compile else ["compiled"])
            built = {
                (p, m): Case(data[env], method, p, args.batch_size, m == "compiled")
                for p in precisions
                for m in modes
            }
            for (precision, mode), r in measure(built, args.steps).items():
                extra = f" {r['vs_fp32']:6.2f}x"
                if mode == "compiled":
                    epoch = payback(r["vs_eager"], r, default_steps_per_epoch(env, args.batch_size))
                    extra += f" {r['compile_s']:6.0f}s {r['vs_eager']:6.2f}x  {epoch}"
                print(row(label, precision, mode, r, extra), flush=True)
    print(
        "frames: distinct frames encoded per step; GFLOP/st: conv + matmul FLOPs of forward "
        "and backward (FlopCounterMode); matmul: 2048² GFLOP/s of the same precision, same run; "
        "vs fp32: the same mode's fp32 step time over this one's; compile: seconds of the "
        "compiled case's first step; speedup: eager step time over compiled (both: medians "
        "over steps taken in turn); payback: steps until the speedup repays the compile time "
        "/ steps in one epoch of the env's default-size dataset"
    )
    print(describe(started))


if __name__ == "__main__":
    main()
