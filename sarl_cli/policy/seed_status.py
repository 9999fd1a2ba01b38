"""Whether a policy seed folder is new, complete, resumable or stale for a run's inputs: the one
rule that ``fit-policy --resume`` and the reproduction both ask.

A seed's checkpoint records the settings, representation and env it was trained with.
``fit-policy --resume`` reads them from the ``.pt`` itself, which it then resumes from; the
reproduction's status of a whole group (:func:`group_status`) reads them from the sidecars,
written with each checkpoint and all a records folder keeps. Against the inputs of a run:

- **complete**: finished on the same representation and env, and with the same settings up to
  :data:`EXECUTION_SETTINGS`, which say how a run computes, not what (a finished bf16-encoder
  policy is kept by a run that asks for fp32, as a finished run on another device is);
- **resumable**: unfinished, with exactly the same settings (an execution setting too: a
  resume replays the open episode and must reach the recorded latent), and recording its open
  episode; a folder with logs but no checkpoint yet is resumable from its start;
- **extendable**: finished or not, recording its open episode, with the same settings but a
  larger ``steps``: ``--resume`` trains it on from its checkpoint to the bits of a run
  trained to the larger count in one go;
- **stale**: anything else, with the reason in words.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sarl_cli.checkpoint import load_checkpoint, load_sidecar, sidecar_path
from sarl_cli.policy.config import PolicyConfig, changed_settings, extends
from sarl_cli.policy.run_folder import CHECKPOINT, seed_folder

#: Settings of how a run computes, not what: never a reason to redo a finished seed.
EXECUTION_SETTINGS = ("encoder_precision",)
NEW, COMPLETE, RESUMABLE, EXTENDABLE, STALE = (
    "new",
    "complete",
    "resumable",
    "extendable",
    "stale",
)


@dataclass(frozen=True)
class SeedStatus:
    """A seed folder's :data:`NEW`, :data:`COMPLETE`, :data:`RESUMABLE`, :data:`EXTENDABLE` or
    :data:`STALE`, and for a stale one, why (``"trained with other settings (tau)"``)."""

    state: str
    reason: str = ""


@dataclass(frozen=True)
class EnvRecipe:
    """The env a policy runs in: id, kwargs and the dataset's frames recipe."""

    env_id: str
    env_kwargs: dict[str, Any]
    env_obs: dict[str, Any]


def seed_status(
    folder: Path, config: PolicyConfig, repr_sha: str, env: EnvRecipe | None = None
) -> SeedStatus:
    """The status of the seed folder ``folder`` for a run of ``config`` (its seed included) on
    the representation whose SHA-256 is ``repr_sha`` and, where given, ``env``, read from the
    checkpoint a resume would start from."""
    path = Path(folder) / CHECKPOINT
    if not path.exists():
        return _unstarted(Path(folder))
    return status_of(load_checkpoint(path, "policy")[0], config, repr_sha, env)


def _unstarted(folder: Path) -> SeedStatus:
    started = folder.exists() and any(folder.iterdir())
    return SeedStatus(RESUMABLE if started else NEW)


def status_of(
    meta: dict, config: PolicyConfig, repr_sha: str, env: EnvRecipe | None = None
) -> SeedStatus:
    """:func:`seed_status` of a seed whose checkpoint metadata is ``meta``."""
    if meta["inputs"]["representation"]["sha256"] != repr_sha:
        return SeedStatus(STALE, "trained on another representation")
    if env is not None:
        recorded = EnvRecipe(meta["env_id"], meta["env_kwargs"], meta.get("env_obs", {}))
        if recorded != env:
            return SeedStatus(STALE, "trained on another env or env kwargs")
    changed = changed_settings(meta["config"], config)
    if changed is None:
        return SeedStatus(STALE, "trained with settings that no longer exist")
    complete = meta["progress"]["complete"]
    if complete and set(changed) <= set(EXECUTION_SETTINGS):
        return SeedStatus(COMPLETE)
    if changed == ["steps"] and complete and config.steps < meta["config"]["steps"]:
        trained = meta["config"]["steps"]
        return SeedStatus(
            STALE, f"trained for {trained} env steps; --resume trains on to more, never fewer"
        )
    if changed and not extends(meta["config"], config):
        return SeedStatus(STALE, f"trained with other settings ({', '.join(changed)})")
    if "open_episode" not in meta:
        return SeedStatus(STALE, "written by an older sarl, which recorded no open episode")
    return SeedStatus(EXTENDABLE if changed else RESUMABLE)


def sidecar_status(folder: Path, config: PolicyConfig, repr_sha: str) -> SeedStatus:
    """:func:`seed_status` from the seed's checkpoint sidecar (no tensors read)."""
    path = Path(folder) / CHECKPOINT
    if not sidecar_path(path).exists():
        return _unstarted(Path(folder))
    return status_of(load_sidecar(path, "policy"), config, repr_sha)


#: A run folder's seeds, taken together: all complete, some to resume, or some to redo.
DONE, RESUME, RESTART = "done", "resume", "restart"


def group_status(folder: Path, seeds: int | list[int], config: PolicyConfig, repr_sha: str) -> str:
    """:data:`DONE` when every seed of ``folder`` (0..seeds-1, or those listed) finished on
    these inputs; :data:`RESTART` when any is stale for them (``fit-policy --force``); else
    :data:`RESUME` (``--resume``)."""
    listed = range(seeds) if isinstance(seeds, int) else seeds
    states = [
        sidecar_status(seed_folder(folder, seed), config.replace(seed=seed), repr_sha).state
        for seed in listed
    ]
    if STALE in states:
        return RESTART
    return DONE if all(state == COMPLETE for state in states) else RESUME
