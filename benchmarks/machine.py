"""What else the machine was doing during a benchmark: load averages, and the share of CPU time
the hypervisor stole.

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
