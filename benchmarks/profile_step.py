"""Where one ``fit-repr`` training step spends its time: ``torch.profiler`` over a few steps.

Prints the top ops by self CPU time (forward ops and their ``autograd::engine`` backward
counterparts appear separately), for one case of :mod:`repr_limit`:

    python benchmarks/profile_step.py --env robot3 --method sarl --precision bf16 --steps 4
    python benchmarks/profile_step.py --env robot3 --precision bf16 --compile
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import torch
from machine import cpu_times, describe  # noqa: E402  (beside this script)
from repr_limit import ENVS, Case, load_training_data
from torch.profiler import ProfilerActivity, profile

from sarl_cli.precision import PRECISIONS


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="robot3", choices=sorted(ENVS))
    parser.add_argument("--method", default="sarl")
    parser.add_argument("--precision", choices=PRECISIONS, default="fp32")
    parser.add_argument("--compile", action="store_true", help="the fit-repr --compile step")
    parser.add_argument("--steps", type=int, default=4)
    parser.add_argument("--rows", type=int, default=25)
    parser.add_argument("--transitions", type=int, default=3000)
    args = parser.parse_args()
    started = cpu_times()
    with tempfile.TemporaryDirectory() as tmp:
        data = load_training_data(args.env, args.transitions, Path(tmp), torch.device("cpu"))
    case = Case(data, args.method, args.precision, 256, args.compile)
    case.step()
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        for _ in range(args.steps):
            case.step()
    print(prof.key_averages().table(sort_by="self_cpu_time_total", row_limit=args.rows))
    print(describe(started))


if __name__ == "__main__":
    main()
