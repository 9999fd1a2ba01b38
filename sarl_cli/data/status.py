"""Whether a dataset store is complete and of the recipe asked for: the rule the reproduction
asks before it collects again."""

from __future__ import annotations

from pathlib import Path

from sarl_cli.data.load import read_metadata
from sarl_cli.errors import SarlError


def dataset_up_to_date(path: Path, env_id: str, samples: int, seed: int = 0) -> bool:
    """A complete store of this recipe (a half-written or foreign one reads as not made)."""
    try:
        meta = read_metadata(path)
    except SarlError:
        return False
    return (meta["env_id"], meta["n_transitions"], meta["seed"]) == (env_id, samples, seed)
