"""A seed folder's checkpoint, as every runner writes it: the RL loop, planning and SB3.

The folder's layout is :mod:`sarl_cli.policy.run_folder`'s; this module writes a seed's
checkpoint into it, with the metadata every reader of a policy (``load_policy``, ``plot
curves``, the resume status, the reproduction's records) relies on.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import torch

from sarl_cli.actions import ActionSpace
from sarl_cli.checkpoint import save_checkpoint
from sarl_cli.errors import WriteError
from sarl_cli.policy.engine.generators import generator_state
from sarl_cli.policy.engine.isolation import numerics_record
from sarl_cli.policy.engine.seed_state import SeedState
from sarl_cli.policy.run_folder import CHECKPOINT, EPISODES, EVALS
from sarl_cli.repr.api import Representation


def save_seed(
    member: SeedState, state: dict[str, torch.Tensor], metadata: Callable[[], dict[str, Any]]
) -> dict[str, Any]:
    """Flush a seed's logs, then write its checkpoint with ``metadata()`` (which counts the
    lines just flushed); one line on a write failure."""
    try:
        member.logs.flush()
        return save_checkpoint(member.folder / CHECKPOINT, "policy", state, metadata(), True)
    except WriteError as exc:
        raise WriteError(
            f"{exc}; seed {member.seed}'s last checkpoint, if any, is intact: "
            "`--resume` continues from it once the disk has room"
        ) from None


def seed_metadata(
    member: SeedState,
    rep: Representation,
    action_space: ActionSpace,
    action_dim: int | None,
    step: int,
    complete: bool,
    inputs: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """A seed's policy checkpoint metadata: its settings, env, spaces, inputs (the
    representation's path and hash, and ``inputs``), progress, last evaluation, numerics and
    generator states."""
    cfg, job = member.job.config, member.job
    return {
        "algo": cfg.algo,
        "config": cfg.to_dict(),
        "env_id": job.env_id,
        "env_kwargs": job.env_kwargs,
        "env_obs": job.env_obs,
        "seed": member.seed,
        "n_actions": action_space.n,
        "action_space": action_space.to_attr(),
        "latent_dim": rep.latent_dim,
        "action_dim": action_dim,
        "inputs": {
            "representation": {
                "path": job.repr_path,
                "sha256": job.repr_sha256,
                "method": rep.method,
                "dataset_fingerprint": rep.metadata["inputs"]["dataset"]["fingerprint"],
            },
            **(inputs or {}),
        },
        "progress": {
            "env_step": step,
            "episodes": member.episode,
            "episode_lines": member.logs.written[EPISODES],
            "eval_lines": member.logs.written[EVALS],
            "complete": complete,
        },
        "last_eval": member.last_eval,
        "numerics": numerics_record(rep.device),
        "rng": {
            "numpy": member.rng.bit_generator.state,
            "env": generator_state(member.env.unwrapped.np_random),
        },
    }
