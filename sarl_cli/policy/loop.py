"""Latent policy learning for a group of seeds, as one batched computation: act, store,
update, evaluate, log, checkpoint.

The S seeds of a group step S envs in lockstep (each resets on its own when its episode
ends), share one latent cache, one replay store, one loop of Python and one evaluation
rollout (:mod:`~sarl_cli.policy.evaluation`). A seed's numbers depend on its seed alone: each
draws from its own generators, and every computation on its numbers is a call of its own
(:mod:`~sarl_cli.policy.isolation`), so tests hold a seed run alone, among others and in a
worker process to identical logs. One seed is a group of one: there is no other loop.

Logs are JSON lines in each seed's folder (:mod:`~sarl_cli.policy.run_folder`):
``episodes.jsonl`` (episode, env_step, length, return, success) and ``evals.jsonl`` (greedy
evaluations from fixed start seeds, with the update metrics since the previous one, such as
``critic_loss``, averaged over every :data:`METRICS_EVERY`-th update). Both are appended only
when a resumable checkpoint is written, every ``checkpoint_every`` steps, at the same step for
every seed of the group. An episode in progress is recorded as how it started (the env's
generator state before its reset) and the env actions since, so ``--resume`` replays it to the
same state, checks that the replayed frame encodes to the recorded latent, and goes on with
the same future: no logged line is lost or repeated.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
import torch

import sarl_cli  # noqa: F401  (registers the envs in worker processes)
from sarl_cli.actions import ActionSpace
from sarl_cli.checkpoint import load_checkpoint, save_checkpoint, under_prefix, with_prefix
from sarl_cli.envs.third_party import ObsSpec, make_env
from sarl_cli.errors import SarlError, WriteError
from sarl_cli.policy.config import PolicyConfig, recorded_settings
from sarl_cli.policy.env_actions import env_action
from sarl_cli.policy.evaluation import GroupEvaluator
from sarl_cli.policy.generators import generator_state, restore_env_generator
from sarl_cli.policy.isolation import numerics_record
from sarl_cli.policy.latent_env import LatentCache
from sarl_cli.policy.registry import algorithm, is_sb3
from sarl_cli.policy.replay import ReplayBuffer
from sarl_cli.policy.run_folder import CHECKPOINT, EPISODES, EVALS
from sarl_cli.policy.seed_state import MetricMeans, SeedState
from sarl_cli.repr.api import Representation, load_representation

#: Update metrics are averaged over every METRICS_EVERY-th update: a sample that keeps their
#: bookkeeping off the hot path (adding them at every update cost TD3 about 4%). A prime, so
#: the sample does not alias with TD3's delayed actor updates (unless the delay is a multiple).
METRICS_EVERY = 7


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


def make_agent(config: PolicyConfig, rep: Representation, action_space: ActionSpace, device, seeds):
    """The registered agent of ``config.algo``, built on ``rep`` to act in the env's
    ``action_space`` (one line if the algorithm cannot take those actions), a member per
    seed."""
    entry = algorithm(config.algo)
    entry.check_actions(action_space, rep.metadata["env_id"])
    return entry.load().build(config, rep, action_space, device, list(seeds))


def run_group(
    jobs: list[SeedJob],
    on_progress: Callable[[int], None] | None = None,
    on_eval: Callable[[int, dict[str, Any]], None] | None = None,
    on_status: Callable[[str | None], None] | None = None,
) -> list[dict[str, Any]]:
    """Train the seeds of ``jobs`` together to ``config.steps`` env steps each; returns every
    seed's final checkpoint metadata, in job order.

    The jobs differ in their seed only, and all start from the same step (0, or the step of
    their checkpoints when resumed). ``on_progress(count)`` hears of env steps (all seeds'
    together, every 100 group steps), ``on_eval(seed, record)`` of every greedy evaluation
    (as logged to ``evals.jsonl``), ``on_status(text)`` of what an evaluation has played while
    it runs (None once it is done). Runs on one torch thread (the networks are small), so a
    seed gives the same numbers in this process, in a worker process or in a Ray task.
    """
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        if is_sb3(jobs[0].config.algo):  # SB3 runs its own loop, one model per seed
            from sarl_cli.policy.sb3_run import run_sb3_seed

            return [run_sb3_seed(job, on_progress, on_eval, on_status) for job in jobs]
        group = SeedGroup(jobs)
        group.evaluate.on_status = on_status
        try:
            if group.plans:
                return group.plan(on_eval)
            group.start()
            return group.train(on_progress, on_eval)
        finally:
            group.close()
    finally:
        torch.set_num_threads(threads)


def run_seed(
    job: SeedJob,
    on_progress: Callable[[int], None] | None = None,
    on_eval: Callable[[dict[str, Any]], None] | None = None,
) -> dict[str, Any]:
    """One seed: :func:`run_group` of a group of one."""
    relay = None if on_eval is None else (lambda seed, record: on_eval(record))
    return run_group([job], on_progress, relay)[0]


class SeedGroup:
    """The training state of a group of seeds: built from jobs, optionally resumed, trained."""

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
        self.plans = getattr(self.agent, "plans", False)  # learns from no env interaction
        action_shape, action_dtype = self.agent.replay_action
        capacity = 0 if self.plans else min(cfg.buffer_size, cfg.steps // self.repeat)
        self.replay = ReplayBuffer(
            len(jobs), capacity, self.rep.latent_dim, action_shape, action_dtype
        )
        self.evaluate = GroupEvaluator(
            make,
            self.cache,
            self.seeds,
            cfg.eval_episodes,
            self.device,
            self.action_space,
            cfg.eval_epsilon,
        )
        self.metrics = MetricMeans()
        self.rngs = [member.rng for member in self.members]
        self.step = 0
        self.latents = np.zeros((len(jobs), self.rep.latent_dim), np.float32)
        self.plan_dataset: dict[str, str] | None = None  # set by plan()

    def close(self) -> None:
        self.evaluate.close()
        for member in self.members:
            member.env.close()
            if member.logs.writer is not None:
                member.logs.writer.close()

    # -- starting -------------------------------------------------------------------------

    def start(self) -> None:
        """Resume the group from its seeds' checkpoints, or start every seed afresh."""
        resumed = [m.job.resume and (m.folder / CHECKPOINT).exists() for m in self.members]
        if any(resumed) and not all(resumed):
            raise SarlError("a group resumes all of its seeds or none (stage groups them so)")
        if all(resumed):
            self._resume()
            return
        for member in self.members:
            member.logs.truncate_to({EPISODES: 0, EVALS: 0})
        frames = [member.reset(seed=member.seed) for member in self.members]
        self.latents = self._encode([obs for obs, _ in frames], [info for _, info in frames])

    def _resume(self) -> None:
        """Continue from the checkpoints: weights, replay, RNGs, metric sums, open episodes."""
        metas, states = [], []
        for member in self.members:
            path = member.folder / CHECKPOINT
            meta, state = load_checkpoint(path, "policy")
            if recorded_settings(meta["config"]) != member.job.config.to_dict():
                raise SarlError(f"{path} was written with other settings; use --force")
            if "open_episode" not in meta:
                raise SarlError(f"{path} was written by an older sarl; restart it with --force")
            metas.append(meta)
            states.append(state)
        steps = {meta["progress"]["env_step"] for meta in metas}
        if len(steps) != 1:
            raise SarlError(f"the seeds of one group were checkpointed at steps {sorted(steps)}")
        self.step = steps.pop()
        self.agent.load_member_state_dicts([under_prefix("agent", s) for s in states])
        metrics = [under_prefix("metrics", s) for s in states]
        self.metrics.load_seed_state_dicts(metrics, self.device)
        for index, member in enumerate(self.members):
            self.replay.load_seed_state_dict(index, under_prefix("replay", states[index]))
            self._resume_member(index, member, metas[index], states[index])

    def _resume_member(self, index: int, member: SeedState, meta: dict, state: dict) -> None:
        progress, episode = meta["progress"], meta["open_episode"]
        member.episode, member.last_eval = progress["episodes"], meta.get("last_eval")
        member.rng.bit_generator.state = meta["rng"]["numpy"]
        obs, info = member.replay(episode["started"], episode["actions"])
        member.ep_return, member.ep_length = episode["return"], len(episode["actions"])
        restore_env_generator(member.env.unwrapped, meta["rng"]["env"])
        latent = self._encode([obs], [info])[0]
        if not np.array_equal(latent, state["latent"].numpy()):
            raise SarlError(
                f"seed {member.seed} cannot resume: its env did not replay the open episode to "
                "the checkpointed frame (not deterministic given its seed); use --force"
            )
        self.latents[index] = latent
        lines = {EPISODES: progress["episode_lines"], EVALS: progress["eval_lines"]}
        member.logs.truncate_to(lines)
        member.logs.replay_events()  # a fresh event file holds the whole logged history

    def _encode(self, frames: list[np.ndarray], infos: list[dict]) -> np.ndarray:
        return self.cache.encode(frames, [info.get("state") for info in infos])

    # -- planning -------------------------------------------------------------------------

    def plan(self, on_eval=None) -> list[dict[str, Any]]:
        """Solve the planning agent once for every seed (its abstract MDP depends on the
        representation and dataset only), evaluate it at 0 env steps from each seed's usual
        fixed starts, and save each seed."""
        from sarl_cli.data import load_dataset

        job = self.jobs[0]
        recorded = self.rep.metadata["inputs"]["dataset"]
        path = job.data_path or recorded["path"]
        dataset = load_dataset(path)
        if job.data_path is None and dataset.meta["fingerprint"] != recorded["fingerprint"]:
            raise SarlError(
                f"{path} is not the dataset the representation learned (it changed since; "
                "pass --data to plan from another dataset of the same env)"
            )
        self.plan_dataset = {"path": str(path), "fingerprint": dataset.meta["fingerprint"]}
        stats = self.agent.solve(dataset)
        for member, record in zip(self.members, self.evaluate(self.agent, 0), strict=True):
            member.logs.truncate_to({EPISODES: 0, EVALS: 0})
            member.last_eval = record | stats
            member.logs.add(EVALS, member.last_eval)
            if on_eval:
                on_eval(member.seed, member.last_eval)
        return self.save(complete=True)

    # -- training -------------------------------------------------------------------------

    def train(self, on_progress=None, on_eval=None) -> list[dict[str, Any]]:
        """Step every seed's env to ``config.steps``; returns the final checkpoints' metadata."""
        cfg = self.config
        reported = self.step
        while self.step < cfg.steps:
            self._group_step(on_eval)
            if on_progress and self.step - reported >= 100:
                on_progress(len(self.members) * (self.step - reported))
                reported = self.step
            if self.step % cfg.checkpoint_every == 0 and self.step < cfg.steps:
                self.save(complete=False)
        if on_progress and self.step > reported:
            on_progress(len(self.members) * (self.step - reported))
        return self.save(complete=True)

    def _group_step(self, on_eval) -> None:
        """Act, store and update for every seed, evaluate when due, then end the episodes
        that ended (each seed's env resets on its own)."""
        cfg = self.config
        mode = "random" if self.step < cfg.start_steps else "explore"
        latents = torch.from_numpy(self.latents).to(self.device)
        stored, actions = self.agent.act(latents, mode, self.rngs)
        outcomes = [m.step(env_action(a)) for m, a in zip(self.members, actions, strict=True)]
        next_latents = self._encode([o[0] for o in outcomes], [o[4] for o in outcomes])
        rewards = np.array([o[1] for o in outcomes], np.float32)
        terminated = np.array([o[2] for o in outcomes], np.float32)
        self.replay.add(self.latents, stored, rewards, next_latents, terminated)
        self.latents = next_latents
        self.step += self.repeat
        if self.step >= cfg.start_steps and self.replay.size >= cfg.batch_size:
            metrics = self.agent.update(self.replay.sample(cfg.batch_size, self.rngs, self.device))
            if (self.step // self.repeat) % METRICS_EVERY == 0:
                self.metrics.add(metrics)
        if self.step % cfg.eval_every == 0:
            self._evaluate(on_eval)
        ended = [i for i, o in enumerate(outcomes) if o[2] or o[3]]
        for i in ended:
            member = self.members[i]
            member.logs.add(EPISODES, member.episode_record(self.step, outcomes[i][4]))
        if ended:
            starts = [self.members[i].reset() for i in ended]
            self.latents[ended] = self._encode([o for o, _ in starts], [i for _, i in starts])

    def _evaluate(self, on_eval) -> None:
        records = self.evaluate(self.agent, self.step)
        for member, record, means in zip(
            self.members, records, self.metrics.pop(len(self.members)), strict=True
        ):
            member.last_eval = record | means
            member.logs.add(EVALS, member.last_eval)
            if on_eval:
                on_eval(member.seed, member.last_eval)

    # -- saving ---------------------------------------------------------------------------

    def save(self, complete: bool) -> list[dict[str, Any]]:
        """Flush every seed's logs and write its checkpoint (one line on a write failure)."""
        return [
            save_seed(member, self._state(index), lambda m=member: self._metadata(m, complete))
            for index, member in enumerate(self.members)
        ]

    def _state(self, index: int) -> dict[str, torch.Tensor]:
        state = with_prefix("agent", self.agent.member_state_dict(index))
        if not self.plans:
            state |= with_prefix("replay", self.replay.seed_state_dict(index))
            state |= with_prefix("metrics", self.metrics.seed_state_dict(index))
            state["latent"] = torch.from_numpy(self.latents[index].copy())
        return state

    def _metadata(self, member: SeedState, complete: bool) -> dict[str, Any]:
        plan = {"plan_dataset": self.plan_dataset} if self.plan_dataset else {}
        meta = seed_metadata(
            member, self.rep, self.action_space, self.agent.action_dim, self.step, complete, plan
        )
        if not self.plans:
            meta["open_episode"] = member.open_episode()
        return meta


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
