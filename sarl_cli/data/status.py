"""Whether a dataset store is complete and of the recipe asked for: the rule the reproduction
asks before it collects again."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from sarl_cli.data.load import read_metadata
from sarl_cli.errors import SarlError


def dataset_up_to_date(
    path: Path, env_id: str, samples: int, seed: int = 0, frames: dict[str, Any] | None = None
) -> bool:
    """A complete store of this recipe (a half-written or foreign one reads as not made);
    ``frames`` are the frames-recipe attributes it must also record (``pixels``,
    ``obs_size``, ``frame_stack``, ``action_repeat``), where the recipe sets them."""
    try:
        meta = read_metadata(path)
    except SarlError:
        return False
    recipe = (meta["env_id"], meta["n_transitions"], meta["seed"]) == (env_id, samples, seed)
    return recipe and all(meta.get(key) == value for key, value in (frames or {}).items())
