"""Stage 2, ``sarl fit-repr``: the training loop, generic over every registered method.

Minibatches are drawn from RAM as indices into a :class:`FrameTable`; with ``dedup_frames`` a
batch carries each distinct frame once (see :func:`make_batch`), which is exact: the encoder is
applied per frame, so gathering its outputs gives the same losses and gradients as encoding
every transition's frames, at a fraction of the cost on grid mazes.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import torch

from sarl_cli.data import Dataset
from sarl_cli.data.frames import FrameTable
from sarl_cli.errors import SarlError
from sarl_cli.methods import Batch, ReprConfig, RepresentationMethod, get_method
from sarl_cli.torch_utils import autocast, seed_everything


@dataclass
class TrainingData:
    """A dataset on the training device: frame table, actions, rewards and the split."""

    frames: torch.Tensor  # (U, H, W, C) uint8 on the device
    obs: np.ndarray  # (N,) frame ids
    next_obs: np.ndarray
    action: np.ndarray
    reward: np.ndarray
    train: np.ndarray  # transition ids of the training split
    test: np.ndarray  # transition ids of the held-out split (whole episodes)

    @classmethod
    def build(cls, dataset: Dataset, eval_fraction: float, seed: int, device) -> TrainingData:
        table = FrameTable.from_arrays(dataset["obs"], dataset["next_obs"])
        train, test = split_by_episode(dataset["episode"], eval_fraction, seed)
        return cls(
            torch.from_numpy(table.frames).to(device),
            table.obs,
            table.next_obs,
            dataset["action"].astype(np.int64),
            dataset["reward"].astype(np.float32),
            train,
            test,
        )


def split_by_episode(episode: np.ndarray, fraction: float, seed: int):
    """Hold out ``fraction`` of the episodes (at least one; at least one stays for training)."""
    ids = np.unique(episode)
    if len(ids) < 2:
        raise SarlError("the dataset has a single episode; a held-out split needs two or more")
    n_test = min(len(ids) - 1, max(1, round(fraction * len(ids))))
    held_out = np.random.default_rng(seed).permutation(ids)[:n_test]
    is_test = np.isin(episode, held_out)
    return np.flatnonzero(~is_test), np.flatnonzero(is_test)


def make_batch(
    data: TrainingData, idx: np.ndarray, generator: torch.Generator, dedup: bool = True
) -> Batch:
    """The minibatch of transitions ``idx``; negatives are a random permutation of next frames.

    With ``dedup`` the batch's frames are the distinct frames it uses; without, every
    transition brings its own two frames (the naive path, for benchmarks and tests).
    """
    device = data.frames.device
    n = len(idx)
    perm = torch.randperm(n, generator=generator)
    if dedup:
        ids, inverse = np.unique(
            np.concatenate([data.obs[idx], data.next_obs[idx]]), return_inverse=True
        )
        frames = data.frames[torch.from_numpy(ids).to(device)]
        positions = torch.from_numpy(inverse).to(device)
        obs, next_obs = positions[:n], positions[n:]
    else:
        ids = np.concatenate([data.obs[idx], data.next_obs[idx]])
        frames = data.frames[torch.from_numpy(ids).to(device)]
        obs = torch.arange(n, device=device)
        next_obs = obs + n
    return Batch(
        frames=frames,
        obs=obs,
        next_obs=next_obs,
        negative=next_obs[perm.to(device)],
        action=torch.from_numpy(data.action[idx]).to(device),
        reward=torch.from_numpy(data.reward[idx]).to(device),
    )


def build_model(config: ReprConfig, obs_shape, n_actions: int, device) -> RepresentationMethod:
    model = get_method(config.method)(config, tuple(obs_shape), n_actions)
    return model.to(device=device, memory_format=torch.channels_last)


@dataclass
class TrainResult:
    model: RepresentationMethod
    data: TrainingData
    history: list[dict[str, float]] = field(default_factory=list)


def check_finite(losses: dict[str, torch.Tensor], epoch: int, step: int) -> None:
    bad = [name for name, value in losses.items() if not torch.isfinite(value).all()]
    if bad:
        raise SarlError(
            f"non-finite {bad[0]} loss at epoch {epoch + 1}, step {step + 1}; "
            "try a lower --lr (training stopped, nothing written)"
        )


def train_representation(
    dataset: Dataset,
    config: ReprConfig,
    device: torch.device,
    on_step: Callable[[int, dict[str, float]], None] | None = None,
    on_epoch: Callable[[int, dict[str, float]], None] | None = None,
    on_start: Callable[[int], None] | None = None,
) -> TrainResult:
    """Fit ``config.method`` on ``dataset``; returns the model, data and per-epoch mean losses.

    ``on_start(steps_per_epoch)``, ``on_step(epoch, losses)`` and ``on_epoch(epoch,
    mean_losses)`` report progress.
    """
    config.validate()
    generator = seed_everything(config.seed)
    data = TrainingData.build(dataset, config.eval_fraction, config.seed, device)
    meta = dataset.meta
    model = build_model(config, meta["obs_shape"], int(meta["n_actions"]), device)
    # Fused Adam: the same update in one kernel (on the encoder's 7.9M-weight FC layer, 4 ms
    # instead of 34 ms per step on the 2-core development CPU).
    optimizer = torch.optim.Adam(model.parameters(), lr=config.lr, fused=True)
    rng = np.random.default_rng(config.seed)
    steps_per_epoch = math.ceil(len(data.train) / config.batch_size)
    result = TrainResult(model, data)
    if on_start:
        on_start(steps_per_epoch)
    model.train()
    for epoch in range(config.epochs):
        order = rng.permutation(data.train)
        sums: dict[str, float] = {}
        for step in range(steps_per_epoch):
            idx = order[step * config.batch_size : (step + 1) * config.batch_size]
            batch = make_batch(data, idx, generator, config.dedup_frames)
            with autocast(device, config.bf16):
                losses = model.losses(batch)
            check_finite(losses, epoch, step)
            optimizer.zero_grad(set_to_none=True)
            losses["total"].backward()
            optimizer.step()
            values = {name: float(value.detach()) for name, value in losses.items()}
            for name, value in values.items():
                sums[name] = sums.get(name, 0.0) + value
            if on_step:
                on_step(epoch, values)
        means = {name: total / steps_per_epoch for name, total in sums.items()}
        result.history.append(means)
        if on_epoch:
            on_epoch(epoch, means)
    model.eval()
    return result
