"""One seed of latent policy learning: act, store, update, evaluate, log, checkpoint.

Logs are JSON lines in the seed's folder: ``episodes.jsonl`` (episode, env_step, length,
return, success) and ``evals.jsonl`` (greedy evaluations from fixed start seeds). Both are
appended only when a resumable checkpoint is written, at an episode boundary, so
``--resume`` restarts from exactly the logged state: the RNG states in the checkpoint replay
the same future, and no logged episode is lost or repeated.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch

import sarl_cli  # noqa: F401  (registers the envs in worker processes)
from sarl_cli.atomic import OWN_FILE, write_bytes_atomic
from sarl_cli.checkpoint import load_checkpoint, save_checkpoint
from sarl_cli.errors import SarlError, WriteError
from sarl_cli.policy.config import PolicyConfig
from sarl_cli.policy.dqn import DQN
from sarl_cli.policy.latent_env import LatentCache, LatentObservation
from sarl_cli.policy.replay import ReplayBuffer
from sarl_cli.policy.run_folder import CHECKPOINT, EPISODES, EVALS
from sarl_cli.policy.td3 import TD3
from sarl_cli.representation import Representation, load_representation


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


def make_agent(config: PolicyConfig, rep: Representation, n_actions: int, device):
    if config.algo == "dqn":
        return DQN(config, rep.latent_dim, n_actions, device)
    if not rep.has_action_encoder:
        raise SarlError(
            f"td3 acts in a latent action space; the {rep.method} representation has none "
            "(use sarl, jsae or jsae-c, or --algo dqn)"
        )
    action_dim = rep.model.config.action_dim
    return TD3(config, rep.latent_dim, action_dim, rep.model.action_decoder, device)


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
            success = info["is_success"]
        lengths.append(length)
        returns.append(total)
        successes.append(success)
        if shortest is not None:
            excess.append(length - shortest)
    result = {
        "env_step": step,
        "mean_length": float(np.mean(lengths)),
        "success_rate": float(np.mean(successes)),
        "mean_return": float(np.mean(returns)),
    }
    if excess:
        result["mean_excess_steps"] = float(np.mean(excess))
    return result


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


def run_seed(job: SeedJob, on_progress: Callable[[int], None] | None = None) -> dict[str, Any]:
    """Train one seed to ``job.config.steps`` env steps; returns the final checkpoint metadata.

    Runs on one torch thread (the networks are small), so a seed gives the same numbers in
    this process, in a worker process or in a Ray task.
    """
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        return _run_seed(job, on_progress)
    finally:
        torch.set_num_threads(threads)


def _run_seed(job: SeedJob, on_progress: Callable[[int], None] | None) -> dict[str, Any]:
    cfg = job.config
    folder = Path(job.out_dir)
    folder.mkdir(parents=True, exist_ok=True)
    device = torch.device(job.device)
    rep = load_representation(job.repr_path, device)
    cache = LatentCache(rep)
    env = LatentObservation(gym.make(job.env_id, **job.env_kwargs), cache)
    eval_env = LatentObservation(gym.make(job.env_id, **job.env_kwargs), cache)
    n_actions = int(env.action_space.n)
    torch.manual_seed(cfg.seed)  # before the agent, so its initial weights follow the seed
    agent = make_agent(cfg, rep, n_actions, device)
    continuous = isinstance(agent, TD3)
    replay = ReplayBuffer(
        min(cfg.buffer_size, cfg.steps),
        rep.latent_dim,
        (agent.action_dim,) if continuous else (),
        np.float32 if continuous else np.int64,
    )
    logs = _Logs(folder)
    rng = np.random.default_rng(cfg.seed)
    step, episode, last_eval = 0, 0, None
    latent, _ = env.reset(seed=cfg.seed)
    if job.resume and (folder / CHECKPOINT).exists():
        meta, state = load_checkpoint(folder / CHECKPOINT, "policy")
        if meta["config"] != cfg.to_dict():
            raise SarlError(f"{folder / CHECKPOINT} was written with other settings; use --force")
        progress = meta["progress"]
        step, episode, last_eval = progress["env_step"], progress["episodes"], meta.get("last_eval")
        agent.load_state_dict({k[6:]: v for k, v in state.items() if k.startswith("agent.")})
        replay.load_state_dict({k[7:]: v for k, v in state.items() if k.startswith("replay.")})
        rng.bit_generator.state = meta["rng"]["numpy"]
        env.unwrapped.np_random.bit_generator.state = meta["rng"]["env"]
        torch.set_rng_state(state["torch_rng"])
        if "cuda_rng" in state:
            torch.cuda.set_rng_state(state["cuda_rng"], device)
        logs.truncate_to({EPISODES: progress["episode_lines"], EVALS: progress["eval_lines"]})
        latent, _ = env.reset()
    else:
        logs.truncate_to({EPISODES: 0, EVALS: 0})
    next_checkpoint = (step // cfg.checkpoint_every + 1) * cfg.checkpoint_every
    ep_return, ep_length = 0.0, 0

    def save(complete: bool) -> dict[str, Any]:
        try:
            return _save(complete)
        except WriteError as exc:
            raise WriteError(
                f"{exc}; seed {cfg.seed}'s last checkpoint, if any, is intact: `--resume` "
                "continues from it once the disk has room"
            ) from None

    def _save(complete: bool) -> dict[str, Any]:
        logs.flush()
        state = {f"agent.{k}": v for k, v in agent.state_dict().items()}
        state.update({f"replay.{k}": v for k, v in replay.state_dict().items()})
        state["torch_rng"] = torch.get_rng_state()
        if device.type == "cuda":  # TD3's target noise draws from the device's generator
            state["cuda_rng"] = torch.cuda.get_rng_state(device)
        meta = {
            "algo": cfg.algo,
            "config": cfg.to_dict(),
            "env_id": job.env_id,
            "env_kwargs": job.env_kwargs,
            "seed": cfg.seed,
            "n_actions": n_actions,
            "latent_dim": rep.latent_dim,
            "action_dim": agent.action_dim if continuous else None,
            "inputs": {
                "representation": {
                    "path": job.repr_path,
                    "sha256": job.repr_sha256,
                    "method": rep.method,
                    "dataset_fingerprint": rep.metadata["inputs"]["dataset"]["fingerprint"],
                }
            },
            "progress": {
                "env_step": step,
                "episodes": episode,
                "episode_lines": logs.written[EPISODES],
                "eval_lines": logs.written[EVALS],
                "complete": complete,
            },
            "last_eval": last_eval,
            "rng": {
                "numpy": rng.bit_generator.state,
                "env": env.unwrapped.np_random.bit_generator.state,
            },
        }
        return save_checkpoint(folder / CHECKPOINT, "policy", state, meta, force=True)

    while step < cfg.steps:
        if step < cfg.start_steps:
            stored, action = agent.random_action(rng)
        else:
            stored, action = agent.act(latent, explore=True, rng=rng)
        next_latent, reward, terminated, truncated, info = env.step(action)
        replay.add(latent, stored, reward, next_latent, terminated)
        latent = next_latent
        step += 1
        ep_return += float(reward)
        ep_length += 1
        if step >= cfg.start_steps and replay.size >= cfg.batch_size:
            agent.update(replay.sample(cfg.batch_size, rng, device))
        if step % cfg.eval_every == 0:
            last_eval = evaluate(agent, eval_env, cfg, step)
            logs.add(EVALS, last_eval)
        if on_progress and step % 100 == 0:
            on_progress(100)
        if terminated or truncated:
            logs.add(
                EPISODES,
                {
                    "episode": episode,
                    "env_step": step,
                    "length": ep_length,
                    "return": ep_return,
                    "success": info["is_success"],  # a crash terminates, unsuccessfully
                },
            )
            episode += 1
            ep_return, ep_length = 0.0, 0
            if step >= next_checkpoint and step < cfg.steps:
                save(complete=False)  # before the reset, so a resume redraws the same start
                next_checkpoint += cfg.checkpoint_every
            latent, _ = env.reset()
    if on_progress and step % 100:
        on_progress(step % 100)
    return save(complete=True)
