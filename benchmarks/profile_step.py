"""Where one ``fit-repr`` training step spends its time: ``torch.profiler`` over a few steps.

Prints the top ops by self CPU time (forward ops and their ``autograd::engine`` backward
counterparts appear separately), for one case of :mod:`repr_limit`:

    python benchmarks/profile_step.py --env robot3 --method sarl --bf16 --steps 4
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import torch
from repr_limit import ENVS, Case, load_training_data
from torch.profiler import ProfilerActivity, profile


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="robot3", choices=sorted(ENVS))
    parser.add_argument("--method", default="sarl")
    parser.add_argument("--bf16", action="store_true")
    parser.add_argument("--steps", type=int, default=4)
    parser.add_argument("--rows", type=int, default=25)
    parser.add_argument("--transitions", type=int, default=3000)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        data = load_training_data(args.env, args.transitions, Path(tmp), torch.device("cpu"))
    case = Case(data, args.method, args.bf16, 256)
    case.step()
    with profile(activities=[ProfilerActivity.CPU]) as prof:
        for _ in range(args.steps):
            case.step()
    print(prof.key_averages().table(sort_by="self_cpu_time_total", row_limit=args.rows))


if __name__ == "__main__":
    main()
