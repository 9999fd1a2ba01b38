"""Policy checkpoints written by hand, for the tests of what reads their metadata only."""

from __future__ import annotations

from pathlib import Path

from sarl_cli.checkpoint import save_checkpoint


def write_policy_checkpoint(path: Path, meta: dict) -> None:
    """A policy checkpoint with no weights whose metadata is ``meta`` over placeholder values
    for the other required fields (a deep merge of ``inputs`` and ``progress``)."""
    config = meta["config"]
    full = {
        "algo": config.get("algo", "dqn"),
        "env_id": "sarl/Maze-v0",
        "env_kwargs": {},
        "seed": config.get("seed", 0),
        "n_actions": 4,
        "latent_dim": 2,
        "rng": {},
        **meta,
        "inputs": {
            "representation": {
                "path": "r.pt",
                "method": "mdp-h",
                **meta["inputs"]["representation"],
            }
        },
        "progress": {
            "env_step": 0,
            "episodes": 0,
            "episode_lines": 0,
            "eval_lines": 0,
            **meta["progress"],
        },
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    save_checkpoint(path, "policy", {}, full, True)
