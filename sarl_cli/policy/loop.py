"""One seed of latent policy learning: act, store, update, evaluate, log, checkpoint.

Logs are JSON lines in the seed's folder (:mod:`~sarl_cli.policy.run_folder`):
``episodes.jsonl`` (episode, env_step, length, return, success) and ``evals.jsonl`` (greedy
evaluations from fixed start seeds, with the update metrics since the previous one, such as
``critic_loss``, averaged over every :data:`METRICS_EVERY`-th update). Both are appended only
when a resumable checkpoint is written, at an episode boundary, so ``--resume`` restarts from
exactly the logged state: the RNG states and metric sums in the checkpoint replay the same
future, and no logged line is lost or repeated.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch

import sarl_cli  # noqa: F401  (registers the envs in worker processes)
from sarl_cli.atomic import OWN_FILE, write_bytes_atomic
from sarl_cli.checkpoint import load_checkpoint, save_checkpoint, under_prefix, with_prefix
from sarl_cli.envs.third_party import ObsSpec, make_env
from sarl_cli.errors import SarlError, WriteError
from sarl_cli.policy.config import PolicyConfig
from sarl_cli.policy.latent_env import LatentCache, LatentObservation
from sarl_cli.policy.registry import ALGORITHMS
from sarl_cli.policy.replay import ReplayBuffer
from sarl_cli.policy.run_folder import CHECKPOINT, EPISODES, EVALS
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


def make_agent(config: PolicyConfig, rep: Representation, n_actions: int, device):
    """The registered agent of ``config.algo``, built on ``rep``."""
    return ALGORITHMS[config.algo].load().build(config, rep, n_actions, device)


def evaluate(agent, env: gym.Env, config: PolicyConfig, step: int) -> dict[str, float]:
    """Greedy episodes from fixed start seeds (the same starts at every evaluation)."""
    lengths, returns, successes, excess = [], [], [], []
    for k in range(config.eval_episodes):
        latent, _ = env.reset(seed=1_000_003 * (config.seed + 1) + k)
        shortest = getattr(env.unwrapped, "shortest_path_length", lambda: None)()
        total, length, done, success = 0.0, 0, False, False
        while not done:
            _, action = agent.act(latent, explore=False, rng=None)
            latent, reward, terminated, truncated, info = env.step(action)
            total += float(reward)
            length += 1
            done = terminated or truncated
            success = info.get("is_success")  # None: the env does not say
        lengths.append(length)
        returns.append(total)
        successes.append(success)
        if shortest is not None:
            excess.append(length - shortest)
    result = {"env_step": step, "mean_length": float(np.mean(lengths))}
    if all(s is not None for s in successes):  # envs without info["is_success"] have none
        result["success_rate"] = float(np.mean(successes))
    result["mean_return"] = float(np.mean(returns))
    if excess:
        result["mean_excess_steps"] = float(np.mean(excess))
    return result


class MetricMeans:
    """Sums of the agents' update metrics since the last evaluation.

    Kept as tensors and added in place, so no update waits for a device sync; the means are
    read once per evaluation. The sums are part of a resumable checkpoint.
    """

    def __init__(self) -> None:
        self.sums: dict[str, torch.Tensor] = {}
        self.counts: dict[str, int] = {}

    def add(self, metrics: dict[str, torch.Tensor]) -> None:
        for name, value in metrics.items():
            if name in self.sums:
                self.sums[name].add_(value.detach())
            else:
                self.sums[name] = value.detach().float().clone()
            self.counts[name] = self.counts.get(name, 0) + 1

    def pop(self) -> dict[str, float]:
        """The means since the last call, then start afresh."""
        means = {name: float(total) / self.counts[name] for name, total in self.sums.items()}
        self.sums, self.counts = {}, {}
        return means

    def state_dict(self) -> dict[str, torch.Tensor]:
        state = with_prefix("sum", {k: v.cpu() for k, v in self.sums.items()})
        return state | with_prefix("count", {k: torch.tensor(n) for k, n in self.counts.items()})

    def load_state_dict(self, state: dict[str, torch.Tensor], device) -> None:
        self.sums = {k: v.to(device) for k, v in under_prefix("sum", state).items()}
        self.counts = {k: int(v) for k, v in under_prefix("count", state).items()}


class _Logs:
    """Episode and eval records, held until the next checkpoint writes them."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self.pending: dict[str, list[dict]] = {EPISODES: [], EVALS: []}
        self.written = {EPISODES: 0, EVALS: 0}

    def add(self, name: str, record: dict) -> None:
        self.pending[name].append(record)

    def flush(self) -> None:
        for name, records in self.pending.items():
            try:
                with open(self.folder / name, "a") as fh:
                    fh.writelines(json.dumps(r) + "\n" for r in records)
            except OSError as exc:  # lines past the checkpoint's count are dropped on resume
                raise WriteError(f"cannot write {self.folder / name}: {exc.strerror}") from None
            self.written[name] += len(records)
            records.clear()

    def truncate_to(self, counts: dict[str, int]) -> None:
        """Drop lines written after the checkpoint being resumed (a crash between the two), or
        every line when a seed starts afresh."""
        for name, count in counts.items():
            path = self.folder / name
            lines = path.read_text().splitlines(keepends=True) if path.exists() else []
            if len(lines) < count:
                raise SarlError(f"{path} has {len(lines)} records, the checkpoint expects {count}")
            if len(lines) > count:
                write_bytes_atomic(path, "".join(lines[:count]).encode(), True, OWN_FILE)
            self.written[name] = count


def run_seed(
    job: SeedJob,
    on_progress: Callable[[int], None] | None = None,
    on_eval: Callable[[dict[str, Any]], None] | None = None,
) -> dict[str, Any]:
    """Train one seed to ``job.config.steps`` env steps; returns the final checkpoint metadata.

    ``on_progress(count)`` hears of every 100 env steps, ``on_eval(record)`` of every greedy
    evaluation (as logged to ``evals.jsonl``). Runs on one torch thread (the networks are
    small), so a seed gives the same numbers in this process, in a worker process or in a Ray
    task.
    """
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        run = SeedRun(job)
        if run.plans:
            return run.plan(on_eval)
        if job.resume and (run.folder / CHECKPOINT).exists():
            run.resume()
        else:
            run.logs.truncate_to({EPISODES: 0, EVALS: 0})
        return run.train(on_progress, on_eval)
    finally:
        torch.set_num_threads(threads)


class SeedRun:
    """One seed's training state: built from a job, optionally resumed, then trained."""

    def __init__(self, job: SeedJob) -> None:
        cfg = self.config = job.config
        self.job = job
        self.folder = Path(job.out_dir)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.device = torch.device(job.device)
        self.rep = load_representation(job.repr_path, self.device)
        cache = LatentCache(self.rep)
        obs = ObsSpec.from_attrs(job.env_obs)
        self.env = LatentObservation(make_env(job.env_id, job.env_kwargs, obs), cache)
        self.eval_env = LatentObservation(make_env(job.env_id, job.env_kwargs, obs), cache)
        self.n_actions = int(self.env.action_space.n)
        torch.manual_seed(cfg.seed)  # before the agent, so its initial weights follow the seed
        self.agent = make_agent(cfg, self.rep, self.n_actions, self.device)
        action_shape, action_dtype = self.agent.replay_action
        self.plans = getattr(self.agent, "plans", False)  # learns from no env interaction
        capacity = 0 if self.plans else min(cfg.buffer_size, cfg.steps)
        self.replay = ReplayBuffer(capacity, self.rep.latent_dim, action_shape, action_dtype)
        self.metrics = MetricMeans()
        self.logs = _Logs(self.folder)
        self.rng = np.random.default_rng(cfg.seed)
        self.step, self.episode, self.last_eval = 0, 0, None
        self.latent, _ = self.env.reset(seed=cfg.seed)
        self.on_eval: Callable[[dict[str, Any]], None] | None = None
        self.plan_dataset: dict[str, str] | None = None  # set by plan()

    def resume(self) -> None:
        """Continue from the seed's checkpoint: weights, replay, RNGs, metric sums and logs."""
        path = self.folder / CHECKPOINT
        meta, state = load_checkpoint(path, "policy")
        if meta["config"] != self.config.to_dict():
            raise SarlError(f"{path} was written with other settings; use --force")
        progress = meta["progress"]
        self.step, self.episode = progress["env_step"], progress["episodes"]
        self.last_eval = meta.get("last_eval")
        self.agent.load_state_dict(under_prefix("agent", state))
        self.replay.load_state_dict(under_prefix("replay", state))
        self.metrics.load_state_dict(under_prefix("metrics", state), self.device)
        self.rng.bit_generator.state = meta["rng"]["numpy"]
        self.env.unwrapped.np_random.bit_generator.state = meta["rng"]["env"]
        torch.set_rng_state(state["torch_rng"])
        if "cuda_rng" in state:
            torch.cuda.set_rng_state(state["cuda_rng"], self.device)
        lines = {EPISODES: progress["episode_lines"], EVALS: progress["eval_lines"]}
        self.logs.truncate_to(lines)
        self.latent, _ = self.env.reset()

    def plan(self, on_eval=None) -> dict[str, Any]:
        """Solve a planning agent from the representation's dataset, evaluate it at 0 env
        steps from the usual fixed starts, and save it."""
        from sarl_cli.data import load_dataset

        recorded = self.rep.metadata["inputs"]["dataset"]
        path = self.job.data_path or recorded["path"]
        dataset = load_dataset(path)
        if self.job.data_path is None and dataset.meta["fingerprint"] != recorded["fingerprint"]:
            raise SarlError(
                f"{path} is not the dataset the representation learned (it changed since; "
                "pass --data to plan from another dataset of the same env)"
            )
        self.plan_dataset = {"path": str(path), "fingerprint": dataset.meta["fingerprint"]}
        self.logs.truncate_to({EPISODES: 0, EVALS: 0})
        stats = self.agent.solve(dataset)
        self.last_eval = evaluate(self.agent, self.eval_env, self.config, 0) | stats
        self.logs.add(EVALS, self.last_eval)
        if on_eval:
            on_eval(self.last_eval)
        return self.save(complete=True)

    def train(self, on_progress=None, on_eval=None) -> dict[str, Any]:
        """Step the env to ``config.steps``; returns the final checkpoint's metadata."""
        cfg = self.config
        self.on_eval = on_eval
        next_checkpoint = (self.step // cfg.checkpoint_every + 1) * cfg.checkpoint_every
        ep_return, ep_length = 0.0, 0
        while self.step < cfg.steps:
            reward, done, info = self._env_step()
            ep_return += reward
            ep_length += 1
            if on_progress and self.step % 100 == 0:
                on_progress(100)
            if done:
                self.logs.add(EPISODES, self._episode_record(ep_length, ep_return, info))
                self.episode += 1
                ep_return, ep_length = 0.0, 0
                if self.step >= next_checkpoint and self.step < cfg.steps:
                    self.save(complete=False)  # before the reset: a resume redraws this start
                    next_checkpoint += cfg.checkpoint_every
                self.latent, _ = self.env.reset()
        if on_progress and self.step % 100:
            on_progress(self.step % 100)
        return self.save(complete=True)

    def _env_step(self) -> tuple[float, bool, dict]:
        """Act, store, update, and evaluate when due; returns (reward, episode over, info)."""
        cfg = self.config
        if self.step < cfg.start_steps:
            stored, action = self.agent.random_action(self.latent, self.rng)
        else:
            stored, action = self.agent.act(self.latent, explore=True, rng=self.rng)
        next_latent, reward, terminated, truncated, info = self.env.step(action)
        self.replay.add(self.latent, stored, reward, next_latent, terminated)
        self.latent = next_latent
        self.step += 1
        if self.step >= cfg.start_steps and self.replay.size >= cfg.batch_size:
            metrics = self.agent.update(self.replay.sample(cfg.batch_size, self.rng, self.device))
            if self.step % METRICS_EVERY == 0:
                self.metrics.add(metrics)
        if self.step % cfg.eval_every == 0:
            self.last_eval = evaluate(self.agent, self.eval_env, cfg, self.step)
            self.last_eval.update(self.metrics.pop())
            self.logs.add(EVALS, self.last_eval)
            if self.on_eval:
                self.on_eval(self.last_eval)
        return float(reward), terminated or truncated, info

    def _episode_record(self, length: int, total: float, info: dict) -> dict[str, Any]:
        return {
            "episode": self.episode,
            "env_step": self.step,
            "length": length,
            "return": total,
            # a crash terminates, unsuccessfully; None where the env has no is_success
            "success": info.get("is_success"),
        }

    def save(self, complete: bool) -> dict[str, Any]:
        """Flush the logs and write the resumable checkpoint (one line on a write failure)."""
        try:
            self.logs.flush()
            return save_checkpoint(
                self.folder / CHECKPOINT, "policy", self._state(), self._metadata(complete), True
            )
        except WriteError as exc:
            raise WriteError(
                f"{exc}; seed {self.config.seed}'s last checkpoint, if any, is intact: "
                "`--resume` continues from it once the disk has room"
            ) from None

    def _state(self) -> dict[str, torch.Tensor]:
        state = with_prefix("agent", self.agent.state_dict())
        state |= with_prefix("replay", self.replay.state_dict())
        state |= with_prefix("metrics", self.metrics.state_dict())
        state["torch_rng"] = torch.get_rng_state()
        if self.device.type == "cuda":  # TD3's target noise draws from the device's generator
            state["cuda_rng"] = torch.cuda.get_rng_state(self.device)
        return state

    def _metadata(self, complete: bool) -> dict[str, Any]:
        cfg, job = self.config, self.job
        return {
            "algo": cfg.algo,
            "config": cfg.to_dict(),
            "env_id": job.env_id,
            "env_kwargs": job.env_kwargs,
            "env_obs": job.env_obs,
            "seed": cfg.seed,
            "n_actions": self.n_actions,
            "latent_dim": self.rep.latent_dim,
            "action_dim": self.agent.action_dim,
            "inputs": {
                "representation": {
                    "path": job.repr_path,
                    "sha256": job.repr_sha256,
                    "method": self.rep.method,
                    "dataset_fingerprint": self.rep.metadata["inputs"]["dataset"]["fingerprint"],
                },
                **({"plan_dataset": self.plan_dataset} if self.plan_dataset else {}),
            },
            "progress": {
                "env_step": self.step,
                "episodes": self.episode,
                "episode_lines": self.logs.written[EPISODES],
                "eval_lines": self.logs.written[EVALS],
                "complete": complete,
            },
            "last_eval": self.last_eval,
            "rng": {
                "numpy": self.rng.bit_generator.state,
                "env": self.env.unwrapped.np_random.bit_generator.state,
            },
        }
