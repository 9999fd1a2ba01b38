"""Minibatches for stage 2, with distinct-frame dedup, shared by training and held-out evaluation.

A dataset is held on the training device as a :class:`FrameTable` of distinct frames plus
per-transition frame ids; minibatches are drawn from RAM as indices into it. With ``dedup`` a
batch carries each distinct frame once (see :func:`make_batch`), which is exact: the encoder is
applied per frame, so gathering its outputs gives the same losses and gradients as encoding
every transition's frames, at a fraction of the cost on grid mazes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from sarl_cli.actions import ActionSpace
from sarl_cli.data import Dataset
from sarl_cli.data.frames import FrameTable
from sarl_cli.errors import SarlError
from sarl_cli.methods import Batch


@dataclass
class TrainingData:
    """A dataset on the training device: frame table, actions, rewards and the split."""

    frames: torch.Tensor  # (U, H, W, C) uint8 on the device
    obs_id: np.ndarray  # (N,) int64 frame ids into frames
    next_obs_id: np.ndarray  # (N,) int64 frame ids into frames
    action: np.ndarray  # (N,) int64 indices, or (N, d) float32 vectors for a box
    reward: np.ndarray
    train: np.ndarray  # transition ids of the training split
    test: np.ndarray  # transition ids of the held-out split (whole episodes)
    action_space: ActionSpace

    @classmethod
    def build(cls, dataset: Dataset, eval_fraction: float, seed: int, device) -> TrainingData:
        table = FrameTable.from_arrays(dataset["obs"], dataset["next_obs"])
        train, test = split_by_episode(dataset["episode"], eval_fraction, seed)
        action_space = dataset.action_space
        return cls(
            torch.from_numpy(table.frames).to(device),
            table.obs_id,
            table.next_obs_id,
            dataset["action"].astype(action_space.dtype),
            dataset["reward"].astype(np.float32),
            train,
            test,
            action_space,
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
    """The minibatch of transitions ``idx``; negatives are a random permutation of next frames,
    marked invalid where the negative's frame is the positive's own next frame (by frame id in
    the dataset's table of distinct frames, so equal frames count as one).

    With ``dedup`` the batch's frames are the distinct frames it uses; without, every
    transition brings its own two frames (the naive path, for benchmarks and tests).
    """
    device = data.frames.device
    n = len(idx)
    perm = torch.randperm(n, generator=generator)
    next_frame = data.next_obs_id[idx]
    negative_valid = torch.from_numpy(next_frame[perm.numpy()] != next_frame).to(device)
    if dedup:
        ids, inverse = np.unique(
            np.concatenate([data.obs_id[idx], data.next_obs_id[idx]]), return_inverse=True
        )
        frames = data.frames[torch.from_numpy(ids).to(device)]
        positions = torch.from_numpy(inverse).to(device)
        obs_id, next_obs_id = positions[:n], positions[n:]
    else:
        ids = np.concatenate([data.obs_id[idx], data.next_obs_id[idx]])
        frames = data.frames[torch.from_numpy(ids).to(device)]
        obs_id = torch.arange(n, device=device)
        next_obs_id = obs_id + n
    return Batch(
        frames=frames,
        obs_id=obs_id,
        next_obs_id=next_obs_id,
        negative_id=next_obs_id[perm.to(device)],
        negative_valid=negative_valid,
        action=torch.from_numpy(data.action[idx]).to(device),
        reward=torch.from_numpy(data.reward[idx]).to(device),
    )
