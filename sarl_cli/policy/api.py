"""The public API of a trained policy: ``sarl_cli.load_policy(path)``."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch

from sarl_cli.actions import ActionSpace
from sarl_cli.checkpoint import (
    CheckpointError,
    action_space_of,
    file_sha256,
    load_checkpoint,
    under_prefix,
)
from sarl_cli.policy.config import PolicyConfig
from sarl_cli.policy.engine.env_actions import env_action
from sarl_cli.policy.registry import make_agent
from sarl_cli.repr.api import Representation, load_representation


class Policy:
    """A greedy latent policy with its frozen representation.

    Attributes:
        metadata: the policy checkpoint's metadata (algo, config, env, inputs, progress).
        representation: the :class:`Representation` it acts through.
        agent: the TD3, DQN or plan agent, of one member (its tensors have a seed axis of 1).
    """

    def __init__(self, agent, representation: Representation, metadata: dict[str, Any]) -> None:
        self.agent, self.representation, self.metadata = agent, representation, metadata

    def __repr__(self) -> str:
        meta = self.metadata
        return (
            f"Policy(algo={meta['algo']!r}, env={meta['env_id']!r}, seed={meta['seed']}, "
            f"env_steps={meta['progress']['env_step']}, representation={self.representation!r})"
        )

    @property
    def action_space(self) -> ActionSpace:
        """The env actions it takes: K discrete ones, or a box."""
        return action_space_of(self.metadata)

    @torch.no_grad()
    def act(self, obs: np.ndarray | None, state: np.ndarray | None = None) -> np.ndarray | int:
        """uint8 observations (B, H, W, C) -> greedy env actions: (B,) int64 indices, or for a
        box (B, d) float32 vectors inside it; one frame (H, W, C) -> one action (an int, or a
        (d,) vector).

        ``state`` (the env's ``info["state"]``) is required when the representation reads the
        ground-truth state (the ``oracle``), and ignored otherwise; see
        :meth:`Representation.encode`.
        """
        rep = self.representation
        latents = rep.encode(obs, state)
        single = latents.ndim == 1
        latents = torch.as_tensor(latents[None] if single else latents, device=rep.device)
        latents = latents[None]  # the agent's seed axis: this policy is one seed
        actions = self.agent.env_actions(latents, self.agent.greedy(latents))[0].cpu().numpy()
        return env_action(actions[0]) if single else actions


def restore_agent(meta: dict, state: dict, rep: Representation, device):
    """The agent a policy checkpoint holds, with its weights (a checkpoint from before box
    actions records only ``n_actions``: K discrete ones)."""
    config = PolicyConfig.from_checkpoint(meta["config"])
    agent = make_agent(config, rep, action_space_of(meta), device, [config.seed])
    agent.load_member_state_dicts([under_prefix("agent", state)])
    return agent


def load_policy(
    path: str | Path, representation: str | Path | None = None, device: str = "cpu"
) -> Policy:
    """Load a policy checkpoint and the representation it was trained on.

    ``representation`` overrides the recorded path (e.g. after moving files); its contents must
    still match the recorded SHA-256.
    """
    meta, state = load_checkpoint(path, "policy")
    try:
        recorded = meta["inputs"]["representation"]
        repr_path = Path(representation or recorded["path"])
    except (KeyError, TypeError):
        raise CheckpointError(f"{path} does not record its representation") from None
    if not repr_path.is_file():
        raise CheckpointError(f"the policy's representation {repr_path} is missing")
    if file_sha256(repr_path) != recorded["sha256"]:
        raise CheckpointError(f"{repr_path} is not the representation this policy was trained on")
    rep = load_representation(repr_path, device)
    try:
        agent = restore_agent(meta, state, rep, torch.device(device))
    except (KeyError, TypeError, ValueError, RuntimeError) as exc:
        raise CheckpointError(f"{path} does not match its algorithm's networks: {exc}") from None
    return Policy(agent, rep, meta)
