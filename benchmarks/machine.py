"""Which machine a benchmark ran on (CPU model, vector capability, native bf16, threads), and
what else it was doing: load averages, and the share of CPU time the hypervisor stole.

Every script in ``benchmarks/`` prints :func:`describe` ``(started)`` at the end of its run,
so figures from different machines are never compared unknowingly.

On a shared VM the host can take a large share of the CPU from the guest (35-45% was seen
on the 2-core development machine), which no load average shows and which slows every
timing in a run alike; ratios within one run survive it, absolute rates do not.
"""

from __future__ import annotations

import os
from pathlib import Path


def cpu_times() -> list[int] | None:
    """The aggregate ``cpu`` line of ``/proc/stat`` (jiffies), or None off Linux."""
    stat = Path("/proc/stat")
    if not stat.exists():
        return None
    return [int(x) for x in stat.read_text().splitlines()[0].split()[1:]]


def conditions(since: list[int] | None) -> str:
    """``load a/b/c (1/5/15 min)``, plus the stolen share of CPU time since ``since``."""
    load = "/".join(f"{x:.2f}" for x in os.getloadavg())
    now = cpu_times()
    if since is None or now is None or len(now) < 8:
        return f"load {load} (1/5/15 min)"
    delta = [b - a for a, b in zip(since, now, strict=False)]
    stolen = 100 * delta[7] / max(sum(delta[:8]), 1)  # the 8th field is steal
    return f"load {load} (1/5/15 min), host steal {stolen:.0f}% of CPU time"


def cpu_line() -> str:
    """``Intel(R) Xeon(R) Processor, AVX512 with AMX-BF16, 2 cores, 2 torch threads``: the
    CPU as :mod:`sarl_cli.precision` probes it (what ``--precision auto`` decides on)."""
    import torch

    from sarl_cli.precision import cpu_features, cpu_model

    return (
        f"{cpu_model()}, {cpu_features().describe()}, {os.cpu_count()} cores, "
        f"{torch.get_num_threads()} torch threads"
    )


def describe(since: list[int] | None) -> str:
    """``machine: <cpu_line>; <conditions(since)>``, the line each benchmark ends with."""
    return f"machine: {cpu_line()}; {conditions(since)}"
