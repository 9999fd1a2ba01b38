"""Whether a representation checkpoint is finished on its inputs as they are now: the one rule
that the reproduction asks before it refits (and that anyone scripting sarl can ask)."""

from __future__ import annotations

import json
from pathlib import Path

from sarl_cli.checkpoint import sidecar_path
from sarl_cli.data import load_dataset
from sarl_cli.errors import SarlError
from sarl_cli.repr.stage import configure_for
from sarl_cli.repr_config import ReprConfig


def representation_up_to_date(path: Path, config: ReprConfig, dataset: Path) -> bool:
    """A checkpoint trained with exactly ``config`` on ``dataset`` as it is now: the same
    fingerprint, and the config as the method configures it on that data (the references fix
    their latent size, action size and epochs from it). False, never an error, for a missing,
    half-written or older-format checkpoint or store."""
    sidecar = sidecar_path(path)
    if not (path.exists() and sidecar.exists()):
        return False
    try:
        meta = json.loads(sidecar.read_text())
        data = load_dataset(dataset)
        configured, _ = configure_for(config, data, dataset)
        trained = ReprConfig.from_checkpoint(meta["config"])  # a newer setting at its default
        recorded = meta["inputs"]["dataset"]["fingerprint"]
    except (SarlError, OSError, KeyError, ValueError, TypeError):  # TypeError: a retired setting
        return False
    inputs = (trained.what_it_computes(), recorded)
    return inputs == (configured.what_it_computes(), data.meta["fingerprint"])
