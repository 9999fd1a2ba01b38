"""The public API of a trained representation: ``sarl_cli.load_representation(path)``.

Encoders and latent models work on numpy in, numpy out, in inference mode, so downstream code
(policies, plots, notebooks) never touches the training machinery.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch

from sarl_cli.checkpoint import CheckpointError, load_checkpoint
from sarl_cli.errors import SarlError
from sarl_cli.methods import ReprConfig, RepresentationMethod, get_method


class Representation:
    """A frozen state (and action) representation loaded from a checkpoint.

    Attributes:
        metadata: the checkpoint's metadata (method, config, env, dataset fingerprint, metrics).
        model: the underlying :class:`RepresentationMethod`, in eval mode.
    """

    def __init__(self, model: RepresentationMethod, metadata: dict[str, Any]) -> None:
        self.model = model.eval()
        self.metadata = metadata
        self.device = next(model.parameters()).device

    @property
    def method(self) -> str:
        return self.model.name

    @property
    def latent_dim(self) -> int:
        return self.model.config.latent_dim

    @property
    def has_action_encoder(self) -> bool:
        return self.model.has_action_encoder

    def _tensor(self, array: np.ndarray, dtype=None) -> torch.Tensor:
        return torch.as_tensor(np.asarray(array), dtype=dtype, device=self.device)

    def __repr__(self) -> str:
        action = f", action_dim={self.model.config.action_dim}" if self.has_action_encoder else ""
        return (
            f"Representation(method={self.method!r}, env={self.metadata['env_id']!r}, "
            f"latent_dim={self.latent_dim}{action}, device={str(self.device)!r})"
        )

    def encode(self, obs: np.ndarray) -> np.ndarray:
        """uint8 observations (B, H, W, C) -> latent states (B, latent_dim) float32; one frame
        (H, W, C) -> one latent (latent_dim,)."""
        obs = np.asarray(obs)
        if obs.ndim == len(self.model.obs_shape):
            return self.encode_tensor(obs[None])[0].cpu().numpy()
        return self.encode_tensor(obs).cpu().numpy()

    @torch.no_grad()
    def encode_tensor(self, obs: np.ndarray) -> torch.Tensor:
        """As :meth:`encode`, but the latents stay a tensor on the model's device."""
        obs = np.asarray(obs)
        if obs.dtype != np.uint8 or obs.shape[1:] != self.model.obs_shape:
            expected = ", ".join(map(str, self.model.obs_shape))
            raise SarlError(
                f"encode expects uint8 (B, {expected}) frames, got {obs.dtype} {obs.shape}"
            )
        return self.model.encode_many(self._tensor(obs))

    def _require_action_encoder(self) -> None:
        if not self.has_action_encoder:
            raise SarlError(f"method {self.method} has no action encoder (no latent actions)")

    @torch.no_grad()
    def encode_actions(self, latents: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """ψ_e(s̄, a): latent actions (B, action_dim) for env actions in latent states."""
        self._require_action_encoder()
        z, a = self._tensor(latents, torch.float32), self._tensor(actions, torch.long)
        return self.model.latent_action(z, a).float().cpu().numpy()

    @torch.no_grad()
    def decode_actions(self, latent_actions: np.ndarray) -> np.ndarray:
        """argmax δ_d(ā): the env action (B,) int64 each latent action decodes to."""
        self._require_action_encoder()
        logits = self.model.decode_actions(self._tensor(latent_actions, torch.float32))
        return logits.argmax(-1).cpu().numpy()

    @torch.no_grad()
    def transition_delta(self, latents: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """ΔT(s̄, x) for env actions (x = ψ_e(s̄, a), or the one-hot action)."""
        z, a = self._tensor(latents, torch.float32), self._tensor(actions, torch.long)
        x = self.model.latent_action(z, a)
        return (self.model.predict_next(z, x) - z).float().cpu().numpy()


def load_representation(path: str | Path, device: str | torch.device = "cpu") -> Representation:
    """Load a representation checkpoint written by ``sarl fit-repr``."""
    meta, state_dict = load_checkpoint(path, "representation")
    try:
        config = ReprConfig(**meta["config"])
        model = get_method(config.method)(config, tuple(meta["obs_shape"]), int(meta["n_actions"]))
        model.load_state_dict(state_dict)
    except (KeyError, TypeError, RuntimeError, SarlError) as exc:
        raise CheckpointError(f"{path} does not match its method's networks: {exc}") from None
    return Representation(model.to(device), meta)
