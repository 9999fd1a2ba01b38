"""Latent states of frames, cached (the public wrappers: :mod:`sarl_cli.wrappers`).

The encoder is frozen and frames are deterministic functions of the state, so latents are
cached by frame bytes: on a grid maze every distinct frame is encoded once per run, which
makes the encoder's cost vanish from the loop (on the robot the cache simply misses). A
frame's latent from :meth:`~sarl_cli.repr.api.Representation.encode` is the same bits
whichever frames (of which seeds) missed the cache beside it, on any CPU.
"""

from __future__ import annotations

from collections import OrderedDict

import numpy as np

from sarl_cli.repr.api import Representation


class LatentCache:
    """frame bytes -> latent, least-recently-used, bounded to about ``max_bytes`` of frames.

    A representation that reads the ground-truth state (the ``oracle``) is not cached: its
    encoding is one affine map of the state.
    """

    def __init__(self, representation: Representation, max_bytes: int = 128 * 2**20) -> None:
        self.representation = representation
        self.max_bytes = max_bytes
        self._latents: OrderedDict[bytes, np.ndarray] = OrderedDict()
        self.hits = self.misses = 0

    def __call__(self, frame: np.ndarray, state: np.ndarray | None = None) -> np.ndarray:
        """One frame (H, W, C) -> its latent (dim s̄,)."""
        return self.encode(frame[None], None if state is None else np.asarray(state)[None])[0]

    def encode(self, frames, states=None) -> np.ndarray:
        """Frames (N, H, W, C) -> latents (N, dim s̄), the ones not cached in one encoder call.

        ``states`` are the frames' ground-truth states (``info["state"]``, an entry None where
        the env gives none), which only a representation that reads the state uses (its
        encoding, one affine map of a state, is not cached, but also taken one at a time).
        """
        encode = self.representation.encode
        if self.representation.reads_state:
            if states is None or any(s is None for s in states):
                return encode(None, state=None)  # refused in one line: the env gives no state
            return np.stack([encode(None, state=state) for state in states])
        if len(frames) == 0:
            return np.zeros((0, self.representation.latent_dim), np.float32)
        keys = [frame.tobytes() for frame in frames]
        latents: list[np.ndarray | None] = [self._latents.get(key) for key in keys]
        missing = [i for i, latent in enumerate(latents) if latent is None]
        if missing:
            encoded = encode(np.stack([frames[i] for i in missing]))
            for i, latent in zip(missing, encoded, strict=True):
                latents[i] = self._latents[keys[i]] = latent
        self.misses += len(missing)
        self.hits += len(keys) - len(missing)
        for key in keys:
            self._latents.move_to_end(key)
        while self._latents and len(self._latents) * len(keys[0]) > self.max_bytes:
            self._latents.popitem(last=False)
        return np.stack(latents)
