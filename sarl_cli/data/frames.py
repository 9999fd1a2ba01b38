"""Distinct frames of a dataset: one table of frames plus per-transition indices into it.

Grid datasets repeat the same few frames thousands of times (``maze6`` has 36), and ``next_obs``
repeats ``obs`` one row on. Indexing a table of distinct frames keeps RAM small and lets
training encode each distinct frame of a minibatch once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class FrameTable:
    """``frames[obs_id[i]]`` and ``frames[next_obs_id[i]]`` are transition i's two frames."""

    frames: np.ndarray  # (U, H, W, C) uint8, distinct
    obs_id: np.ndarray  # (N,) int64 frame ids into frames
    next_obs_id: np.ndarray  # (N,) int64 frame ids into frames

    @classmethod
    def from_arrays(cls, obs: np.ndarray, next_obs: np.ndarray) -> FrameTable:
        frames, (obs_ids, next_ids) = distinct_frames(obs, next_obs)
        return cls(frames, obs_ids, next_ids)


def distinct_frames(*arrays: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
    """The distinct frames of ``arrays`` (by exact bytes, first-seen order) and, per array,
    each frame's index into them."""
    index: dict[bytes, int] = {}
    rows: list[np.ndarray] = []
    all_ids = []
    for frames in arrays:
        ids = np.empty(len(frames), dtype=np.int64)
        for i, frame in enumerate(frames):
            key = frame.tobytes()
            found = index.get(key)
            if found is None:
                found = index[key] = len(rows)
                rows.append(frame)
            ids[i] = found
        all_ids.append(ids)
    return np.stack(rows), all_ids
