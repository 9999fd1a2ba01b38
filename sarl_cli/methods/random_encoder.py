"""``random``: a frozen, randomly initialised φ_e of the paper's architecture (a reference).

The encoder keeps PyTorch's default initialisation under ``--set seed=…`` and is never
trained; what a policy learns on it is what pixels give through an untrained network of the
same shape (the SRL benchmarks' random-features baseline).
"""

from __future__ import annotations

from sarl_cli.methods.reference import ReferenceMethod
from sarl_cli.methods.registry import register


@register
class RandomEncoder(ReferenceMethod):
    name = "random"
    summary = "frozen randomly initialised φ_e of the paper's architecture (reference)"
