"""Representation methods: the registry, one module per method, shared nets and losses.

Importing this package registers every method; tests iterate over :data:`METHODS`.
"""

from sarl_cli.methods import (  # noqa: F401  (registers them)
    d_mdp,
    jsae,
    jsae_c,
    mdp_h,
    oracle,
    random_encoder,
    sarl,
)
from sarl_cli.methods.base import Batch, RepresentationMethod
from sarl_cli.methods.registry import METHODS, get_method
from sarl_cli.repr_config import ReprConfig

__all__ = ["METHODS", "Batch", "ReprConfig", "RepresentationMethod", "get_method"]
