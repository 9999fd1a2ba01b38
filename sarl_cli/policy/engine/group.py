"""What every runner of a seed group shares: the frozen representation and its latent cache,
each seed's state and env, the agent (a member per seed), the evaluator, and the seed files.

The RL loop (:mod:`sarl_cli.policy.engine.loop`) trains such a group; the runners beside it
(:mod:`sarl_cli.policy.runners`) solve or train it otherwise, and all of them evaluate and
save it the same way.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
import torch

import sarl_cli.envs  # noqa: F401  (registers the envs in worker processes)
from sarl_cli.actions import ActionSpace
from sarl_cli.envs.third_party import ObsSpec, make_env
from sarl_cli.policy.engine.evaluation import GroupEvaluator
from sarl_cli.policy.engine.job import SeedJob
from sarl_cli.policy.engine.seed_files import save_seed, seed_metadata
from sarl_cli.policy.engine.seed_state import SeedState
from sarl_cli.policy.registry import make_agent
from sarl_cli.repr.api import load_representation
from sarl_cli.repr.latent_cache import LatentCache


class SeedGroup:
    """The seeds of ``jobs`` (which differ in their seed only) set up to run together: built
    from the jobs, evaluated from each seed's fixed starts, saved seed by seed."""

    def __init__(self, jobs: list[SeedJob]) -> None:
        first = jobs[0]
        cfg = self.config = first.config
        self.jobs, self.seeds = jobs, [job.config.seed for job in jobs]
        self.device = torch.device(first.device)
        self.rep = load_representation(first.repr_path, self.device, cfg.encoder_precision)
        self.cache = LatentCache(self.rep)
        spec = ObsSpec.from_attrs(first.env_obs)
        #: Env steps per agent step (``--action-repeat``): the step count is in env steps.
        self.repeat = spec.action_repeat

        def make() -> gym.Env:
            return make_env(first.env_id, first.env_kwargs, spec)

        self.members = [SeedState(job, make) for job in jobs]
        self.action_space = ActionSpace.from_gym(self.members[0].env.action_space, first.env_id)
        self.agent = make_agent(cfg, self.rep, self.action_space, self.device, self.seeds)
        self.evaluate = GroupEvaluator(
            make,
            self.cache,
            self.seeds,
            cfg.eval_episodes,
            self.device,
            self.action_space,
            cfg.eval_epsilon,
        )
        self.step = 0
        #: What the seeds read besides the representation (planning: its dataset), recorded
        #: among each checkpoint's inputs.
        self.inputs: dict[str, Any] = {}

    def close(self) -> None:
        self.evaluate.close()
        for member in self.members:
            member.env.close()
            if member.logs.writer is not None:
                member.logs.writer.close()

    def encode(self, frames: list[np.ndarray], infos: list[dict]) -> np.ndarray:
        """The latents of one frame per seed (with the env's ``state`` where it reports one)."""
        return self.cache.encode(frames, [info.get("state") for info in infos])

    def save(
        self,
        complete: bool,
        state: Callable[[int], dict[str, torch.Tensor]],
        extra: Callable[[SeedState], dict[str, Any]] = lambda member: {},
    ) -> list[dict[str, Any]]:
        """Flush every seed's logs and write its checkpoint: ``state(index)`` its tensors,
        ``extra(member)`` what the runner adds to the metadata (one line on a write failure)."""
        return [
            save_seed(member, state(index), lambda m=member: self._metadata(m, complete, extra))
            for index, member in enumerate(self.members)
        ]

    def _metadata(self, member: SeedState, complete: bool, extra) -> dict[str, Any]:
        meta = seed_metadata(
            member,
            self.rep,
            self.action_space,
            self.agent.action_dim,
            self.step,
            complete,
            self.inputs,
        )
        return meta | extra(member)
