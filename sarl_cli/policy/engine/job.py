"""One seed's run, as plain data: what the stage hands a backend, and a backend a runner."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from sarl_cli.policy.config import PolicyConfig


@dataclass(frozen=True)
class SeedJob:
    """Everything one seed's run needs; plain data, so it travels to processes and Ray tasks."""

    config: PolicyConfig
    env_id: str
    env_kwargs: dict[str, Any]
    repr_path: str
    repr_sha256: str
    out_dir: str
    resume: bool = False
    device: str = "cpu"
    #: The dataset's frames recipe (wrappers, pixels, obs_size); empty for a plain env.
    env_obs: dict[str, Any] = field(default_factory=dict)
    data_path: str | None = None  # plan: the prototypes' dataset (default: the repr's own)
    tensorboard: bool = False  # also write the logged records as TensorBoard events
