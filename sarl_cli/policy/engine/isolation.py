"""How a group of seeds keeps every seed's numbers its own, and the record a policy checkpoint
keeps of it.

The guarantee, "a seed computes alone what it computes among others", holds by the calls the
engine makes, not by any kernel's behaviour: every computation on a seed's numbers is a call
whose operands are that seed's alone, shaped, strided and aligned as when the seed runs alone
(:func:`~sarl_cli.policy.agents.seed_parts`), on one torch thread. A CPU's BLAS and oneDNN may
pick kernels, blockings and vector tails by shape and instruction set, and they do: AMX,
AVX-512 and AVX2 machines round batched calls differently. A seed's calls are the same calls in
every group, so on any one machine they round alike. Across machines nothing is promised:
another CPU may take other kernels, and a seed's numbers may differ there in the last bits.
"""

from __future__ import annotations

import functools
import os
import re
from typing import Any

import torch

from sarl_cli.precision import probe_hardware

#: Which calls each kind of computation of a group makes, as the record names them.
CALLS = {
    "encoder": "one frame per call (the latent cache encodes each missing frame alone)",
    "networks": "one seed per call: actor, critics and Q-networks, forward and backward",
    "action decoding": "one seed per call: argmax δ_d, nearest code, box decoding",
    "optimizer": "one seed per call: fused Adam step and target averaging",
    "plan": "one seed per call: the kernel-weighted Q of the prototypes",
}

#: The environment variables that move torch, oneDNN and MKL onto other kernels; a record
#: names those that were set.
KERNEL_SETTINGS = (
    "ATEN_CPU_CAPABILITY",
    "ONEDNN_MAX_CPU_ISA",
    "DNNL_MAX_CPU_ISA",
    "MKL_ENABLE_INSTRUCTIONS",
    "MKL_CBWR",
    "MKL_DEBUG_CPU_TYPE",
    "OMP_NUM_THREADS",
    "MKL_NUM_THREADS",
)


@functools.cache
def library_versions() -> dict[str, str]:
    """The BLAS and oneDNN versions torch was built with (from its build configuration)."""
    config = torch.__config__.show()
    found = {"torch": torch.__version__}
    for name, pattern in (
        ("mkl", r"Math Kernel Library Version ([^\s]+)"),
        ("onednn", r"MKL-DNN (v[\d.]+)"),
    ):
        match = re.search(pattern, config)
        if match:
            found[name] = match.group(1)
    return found


def numerics_record(device: Any) -> dict[str, Any]:
    """What a policy run's numbers were computed on, and how its seeds were kept apart: the
    device and CPU, ATen's vector capability, the library versions, torch's thread count, the
    kernel settings in the environment, and :data:`CALLS`."""
    hardware = probe_hardware(device)
    return {
        "device": hardware.device,
        "processor": hardware.name,
        "capability": hardware.capability,
        "aten_cpu_capability": torch.backends.cpu.get_cpu_capability(),
        "libraries": library_versions(),
        "torch_threads": torch.get_num_threads(),
        "kernel_settings": {k: os.environ[k] for k in KERNEL_SETTINGS if k in os.environ},
        "seed_isolation": CALLS,
    }
