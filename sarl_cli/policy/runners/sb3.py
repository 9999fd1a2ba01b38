"""One seed of ``--algo sb3:NAME``: an SB3 model trained on the latent MDP, written as a sarl
seed folder.

The model learns on the env rebuilt from the dataset's recipe and seen through the
representation (:mod:`sarl_cli.wrappers`); SB3 runs its own loop, and sarl keeps its books
beside it: each episode's record (:class:`_Recorded`), a greedy evaluation every
``eval_every`` env steps and at the last step, from the fixed starts every sarl algorithm uses
(:class:`~sarl_cli.policy.engine.evaluation.GroupEvaluator`), with SB3's latest ``train/`` values
as its update metrics, and at the end the checkpoint, provenance and TensorBoard events that
``plot curves``, ``load_policy`` and the reports read. Training stops at exactly ``steps``
env steps. A run cannot resume (SB3 does not save a rollout in progress); the stage refuses
``--resume`` of an unfinished SB3 seed in one line.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import torch
from stable_baselines3 import __version__ as sb3_version
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import Logger

from sarl_cli.actions import ActionSpace
from sarl_cli.checkpoint import with_prefix
from sarl_cli.envs.third_party import ObsSpec, make_env
from sarl_cli.policy.agents.sb3 import SB3Agent, new_model
from sarl_cli.policy.config import PolicyConfig
from sarl_cli.policy.engine.env_actions import env_action
from sarl_cli.policy.engine.evaluation import GroupEvaluator
from sarl_cli.policy.engine.job import SeedJob
from sarl_cli.policy.engine.seed_files import save_seed, seed_metadata
from sarl_cli.policy.engine.seed_state import SeedState
from sarl_cli.policy.run_folder import EPISODES, EVALS
from sarl_cli.policy.sb3_settings import algorithm_class, takes_env_actions
from sarl_cli.repr.api import load_representation
from sarl_cli.wrappers import LatentActions, LatentObservation

#: How often (env steps) the callback reports progress.
PROGRESS_EVERY = 100


class _Recorded(gym.Wrapper):
    """A seed's env with sarl's episode records: every step goes through its
    :class:`~sarl_cli.policy.engine.seed_state.SeedState`, and each episode's end is logged."""

    def __init__(self, member: SeedState, repeat: int) -> None:
        super().__init__(member.env)
        self.member, self.env_step, self.repeat = member, 0, repeat

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        return self.member.reset(seed=seed)

    def step(self, action):
        outcome = self.member.step(env_action(action))
        self.env_step += self.repeat
        if outcome[2] or outcome[3]:
            record = self.member.episode_record(self.env_step, outcome[4])
            self.member.logs.add(EPISODES, record)
        return outcome


class _Books(BaseCallback):
    """Stops SB3 at ``config.steps`` env steps; evaluates where ``config.evaluates_at``,
    reports progress (SB3 counts agent steps, each ``repeat`` env steps)."""

    def __init__(self, config: PolicyConfig, repeat: int, evaluate, on_progress) -> None:
        super().__init__()
        self.config, self.repeat = config, repeat
        self.evaluate, self.on_progress = evaluate, on_progress

    def _on_step(self) -> bool:
        step = self.num_timesteps * self.repeat
        if self.on_progress and self.num_timesteps % PROGRESS_EVERY == 0:
            self.on_progress(PROGRESS_EVERY * self.repeat)
        if self.config.evaluates_at(step):
            self.evaluate(step, train_metrics(self.model.logger))
        return step < self.config.steps


def train_metrics(logger: Logger) -> dict[str, float]:
    """SB3's latest ``train/…`` values (its losses, entropy, learning rate), named without the
    prefix."""
    values = logger.name_to_value.items()
    return {
        key.removeprefix("train/"): float(value)
        for key, value in values
        if key.startswith("train/") and isinstance(value, int | float)
    }


def run_sb3_group(
    jobs: list[SeedJob],
    on_progress: Callable[[int], None] | None = None,
    on_eval: Callable[[int, dict[str, Any]], None] | None = None,
    on_status: Callable[[str | None], None] | None = None,
) -> list[dict[str, Any]]:
    """The runner of ``--algo sb3:NAME``: SB3 trains one model per seed, so a group's seeds
    run one after another."""
    return [run_sb3_seed(job, on_progress, on_eval, on_status) for job in jobs]


def run_sb3_seed(
    job: SeedJob,
    on_progress: Callable[[int], None] | None = None,
    on_eval: Callable[[int, dict[str, Any]], None] | None = None,
    on_status: Callable[[str | None], None] | None = None,
) -> dict[str, Any]:
    """Train one seed's SB3 model to ``steps`` env steps and write its seed folder; returns the
    checkpoint's metadata."""
    cfg, device = job.config, torch.device(job.device)
    rep = load_representation(job.repr_path, device, cfg.encoder_precision)
    spec = ObsSpec.from_attrs(job.env_obs)

    def make() -> gym.Env:
        return make_env(job.env_id, job.env_kwargs, spec)

    member = SeedState(job, make)
    member.logs.truncate_to({EPISODES: 0, EVALS: 0})
    action_space = ActionSpace.from_gym(member.env.action_space, job.env_id)
    repeat = spec.action_repeat
    latent = LatentObservation(_Recorded(member, repeat), rep)
    env = latent
    if not takes_env_actions(cfg):
        env = LatentActions(latent, rep, cfg.latent_action_decoding)
    model = new_model(cfg, env, device)
    model.set_logger(Logger(None, []))  # values kept for the evaluations, written nowhere
    agent = SB3Agent.wrap(cfg, rep, [model.policy], device)
    evaluator = GroupEvaluator(
        make, latent.cache, [member.seed], cfg.eval_episodes, device, action_space, cfg.eval_epsilon
    )
    evaluator.on_status = on_status

    def evaluate(step: int, metrics: dict[str, float]) -> None:
        member.last_eval = evaluator(agent, step)[0] | metrics
        member.logs.add(EVALS, member.last_eval)
        if on_eval:
            on_eval(member.seed, member.last_eval)

    books = _Books(cfg, repeat, evaluate, on_progress)
    try:
        model.learn(cfg.steps // repeat, callback=books, log_interval=None)
        if on_progress and model.num_timesteps % PROGRESS_EVERY:
            on_progress(model.num_timesteps % PROGRESS_EVERY * repeat)
        cls = algorithm_class(cfg.algo)
        sb3 = {"version": sb3_version, "class": f"{cls.__module__}.{cls.__name__}"}

        def metadata() -> dict[str, Any]:
            step = model.num_timesteps * repeat
            return seed_metadata(member, rep, action_space, agent.action_dim, step, True) | {
                "sb3": sb3
            }

        return save_seed(member, with_prefix("agent", agent.member_state_dict(0)), metadata)
    finally:
        evaluator.close()
        env.close()
        if member.logs.writer is not None:
            member.logs.writer.close()
