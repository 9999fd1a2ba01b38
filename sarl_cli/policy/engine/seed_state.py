"""What each seed of a group keeps of its own: its logs, update-metric sums, generators, env
and open episode (the parts of a seed group that are per seed)."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from sarl_cli.atomic import OWN_FILE, write_bytes_atomic
from sarl_cli.checkpoint import under_prefix, with_prefix
from sarl_cli.errors import SarlError, WriteError
from sarl_cli.policy.engine.env_actions import recorded, replayed
from sarl_cli.policy.engine.evaluation import EVAL_FIELDS
from sarl_cli.policy.engine.generators import generator_state, restore_env_generator
from sarl_cli.policy.engine.job import SeedJob
from sarl_cli.policy.run_folder import EPISODES, EVALS
from sarl_cli.tensorboard import RunWriter, event_folder, open_writer


class MetricMeans:
    """Sums of the agents' update metrics since the last evaluation, one entry per seed.

    Kept as (S,) tensors and added in place, so no update waits for a device sync; the means
    are read once per evaluation. Each seed's sums are part of its resumable checkpoint.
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

    def pop(self, seeds: int) -> list[dict[str, float]]:
        """Each seed's means since the last call, then start afresh."""
        sums = {name: total.cpu().tolist() for name, total in self.sums.items()}
        means = [{n: sums[n][i] / self.counts[n] for n in sums} for i in range(seeds)]
        self.sums, self.counts = {}, {}
        return means

    def seed_state_dict(self, index: int) -> dict[str, torch.Tensor]:
        state = with_prefix("sum", {k: v[index].cpu() for k, v in self.sums.items()})
        return state | with_prefix("count", {k: torch.tensor(n) for k, n in self.counts.items()})

    def load_seed_state_dicts(self, states: list[dict[str, torch.Tensor]], device) -> None:
        sums = [under_prefix("sum", state) for state in states]
        self.sums = {k: torch.stack([s[k] for s in sums]).to(device) for k in sums[0]}
        self.counts = {k: int(v) for k, v in under_prefix("count", states[0]).items()}


class SeedLogs:
    """Episode and eval records, held until the next checkpoint writes them; with a
    TensorBoard ``writer``, each record also becomes events when it is written (so the
    events are exactly the logged records, resumes included)."""

    def __init__(self, folder: Path, writer: RunWriter | None = None) -> None:
        self.folder, self.writer = folder, writer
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
            self._events(name, records)
            records.clear()

    def _events(self, name: str, records: list[dict]) -> None:
        """``episode/…`` scalars of episode records, ``eval/…`` (greedy evaluation) and
        ``train/…`` (update metrics, plan statistics) of evaluation records, at env_step."""
        if self.writer is None:
            return
        for record in records:
            step = record["env_step"]
            if name == EPISODES:
                self.writer.scalars(step, "episode", {k: record[k] for k in ("return", "length")})
                continue
            self.writer.scalars(step, "eval", {k: record[k] for k in record if k in EVAL_FIELDS})
            others = {k: v for k, v in record.items() if k not in EVAL_FIELDS}
            self.writer.scalars(step, "train", others)

    def replay_events(self) -> None:
        """Events of the records already on disk (a resumed seed's, up to its checkpoint)."""
        for name in (EPISODES, EVALS):
            path = self.folder / name
            if path.exists():
                self._events(name, [json.loads(line) for line in path.read_text().splitlines()])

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


class SeedState:
    """One seed's own part of a group: its folder, logs, generators, env and open episode."""

    def __init__(self, job: SeedJob, make: Callable[[], gym.Env]) -> None:
        self.job, self.seed = job, job.config.seed
        self.folder = Path(job.out_dir)
        self.folder.mkdir(parents=True, exist_ok=True)
        writer = None
        if job.tensorboard:  # <run>/tensorboard/seed-<k>/, beside the seed folders
            writer = open_writer(event_folder(self.folder), job.config.to_dict())
        self.logs = SeedLogs(self.folder, writer)
        self.rng = np.random.default_rng(self.seed)
        self.env = make()
        self.episode, self.last_eval = 0, None
        self.ep_return, self.ep_length = 0.0, 0
        self.started: dict[str, Any] = {}  # how the open episode began
        self.actions: list[int | np.ndarray] = []  # the env actions of the open episode
        #: Each time ``--resume --steps`` raised the seed's budget: {from_step, to_step}.
        self.extensions: list[dict[str, int]] = []

    def reset(self, seed: int | None = None) -> tuple[np.ndarray, dict]:
        """Begin an episode, remembering how (its reset seed, or the generator state before
        it), so a resume can replay it."""
        if seed is None:
            self.started = {"rng": generator_state(self.env.unwrapped.np_random)}
        else:
            self.started = {"seed": seed}
        self.actions, self.ep_return, self.ep_length = [], 0.0, 0
        return self.env.reset(seed=seed)

    def open_episode(self) -> dict[str, Any]:
        """How the open episode began, its env actions so far (losslessly, as JSON) and its
        return: what a checkpoint records for :meth:`replay_episode`."""
        actions = [recorded(action) for action in self.actions]
        return {"started": self.started, "actions": actions, "return": self.ep_return}

    def replay_episode(self, started: dict[str, Any], actions: list) -> tuple[np.ndarray, dict]:
        """Rebuild an open episode from a checkpoint: the same reset, then its actions (as
        :meth:`open_episode` recorded them)."""
        if "rng" in started:
            restore_env_generator(self.env.unwrapped, started["rng"])
        obs, info = self.env.reset(seed=started.get("seed"))
        self.started = started
        self.actions = [replayed(action) for action in actions]
        for action in self.actions:
            obs, _, _, _, info = self.env.step(action)
        return obs, info

    def step(self, action: int | np.ndarray):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.actions.append(action)
        self.ep_return += float(reward)
        self.ep_length += 1
        return obs, reward, terminated, truncated, info

    def episode_record(self, step: int, info: dict) -> dict[str, Any]:
        record = {
            "episode": self.episode,
            "env_step": step,
            "length": self.ep_length,
            "return": self.ep_return,
            # a crash terminates, unsuccessfully; None where the env has no is_success
            "success": info.get("is_success"),
        }
        self.episode += 1
        return record
