"""The public API of a trained representation: ``sarl_cli.load_representation(path)``.

Encoders and latent models work on numpy in, numpy out, in inference mode, so downstream code
(policies, plots, notebooks) never touches the training machinery.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch

from sarl_cli.actions import ActionSpace
from sarl_cli.checkpoint import CheckpointError, action_space_of, load_checkpoint
from sarl_cli.envs.registry import probe_targets
from sarl_cli.errors import SarlError, UsageError
from sarl_cli.methods import ReprConfig, RepresentationMethod, get_method
from sarl_cli.methods.nets import to_input
from sarl_cli.precision import Precision, resolve_encoder_precision
from sarl_cli.repr.row_blocks import BLOCK_ROWS, RowBlocks

#: Env kwargs a policy may change from those its representation was trained with.
FREE_KWARGS = {"n_distractors"}


class Representation:
    """A frozen state (and action) representation loaded from a checkpoint.

    Attributes:
        metadata: the checkpoint's metadata (method, config, env, dataset fingerprint, metrics).
        model: the underlying ``RepresentationMethod``, in eval mode, its parameters
            out of autograd: it is not to be trained further.
            [encode][sarl_cli.repr.api.Representation.encode] gives a frame the same bits
            whatever frames share its call (the policy engine's seeds rely on it); a batch of
            ``model`` itself need not.
        precision: what φ_e encodes in (``sarl_cli.precision.resolve_encoder_precision``
            of the ``precision`` asked for: ``fp32``, ``bf16`` or ``auto``). In bf16 the
            encoder's weights are held in bf16 and run under bf16 autocast; latents are
            float32 either way, and every other network stays fp32.
    """

    def __init__(
        self,
        model: RepresentationMethod,
        metadata: dict[str, Any],
        precision: str | Precision = "fp32",
    ) -> None:
        self.model = model.eval().requires_grad_(False)
        self._head: RowBlocks | None = None  # the encoder's linear head, built on first use
        self.metadata = metadata
        self.device = next(iter(model.state_dict().values())).device
        if not isinstance(precision, Precision):
            precision = resolve_encoder_precision(precision, self.device)
        self.precision = precision
        if precision.bf16 and not model.reads_state:
            model.encoder.to(torch.bfloat16)  # cast once, not on every call under autocast

    @property
    def method(self) -> str:
        return self.model.name

    @property
    def latent_dim(self) -> int:
        """Dimension of the latent state s̄."""
        return self.model.config.latent_dim

    @property
    def action_dim(self) -> int | None:
        """Dimension of the latent action ā, or None for a representation without latent
        actions ([has_action_encoder][sarl_cli.repr.api.Representation.has_action_encoder]
        False: mdp-h and d-mdp)."""
        return self.model.config.action_dim if self.has_action_encoder else None

    @property
    def has_action_encoder(self) -> bool:
        return self.model.has_action_encoder

    @property
    def action_space(self) -> ActionSpace:
        """The env actions the representation was trained on (K discrete ones, or a box)."""
        return self.model.action_space

    def _tensor(self, array: np.ndarray, dtype=None) -> torch.Tensor:
        array = np.asarray(array)
        if not array.flags.writeable:  # an env's read-only frame: torch shares only writable
            array = array.copy()
        return torch.as_tensor(array, dtype=dtype, device=self.device)

    def __repr__(self) -> str:
        action = f", action_dim={self.action_dim}" if self.has_action_encoder else ""
        return (
            f"Representation(method={self.method!r}, env={self.metadata['env_id']!r}, "
            f"latent_dim={self.latent_dim}{action}, device={str(self.device)!r})"
        )

    @property
    def reads_state(self) -> bool:
        """True for the ``oracle``: it encodes the env's ground-truth state, not pixels."""
        return self.model.reads_state

    def encode(self, obs: np.ndarray | None, state: np.ndarray | None = None) -> np.ndarray:
        """uint8 observations (B, H, W, C) -> latent states (B, latent_dim) float32; one frame
        (H, W, C) -> one latent (latent_dim,).

        ``state`` is the env's ground-truth state (``info["state"]``, or a dataset's ``state``
        array), (B, state_dim) or (state_dim,): required by a representation that
        [reads_state][sarl_cli.repr.api.Representation.reads_state], which then ignores
        ``obs``; ignored by every other one.
        """
        single = np.ndim(state if self.reads_state else obs) == self._single_ndim
        if single:
            obs = None if obs is None else np.asarray(obs)[None]
            state = None if state is None else np.asarray(state)[None]
        latents = self.encode_tensor(obs, state)
        return owned(latents[0] if single else latents)

    @property
    def _single_ndim(self) -> int:
        return 1 if self.reads_state else len(self.model.obs_shape)

    def _frames(self, obs: np.ndarray) -> torch.Tensor:
        """uint8 (B, H, W, C) frames as a tensor, or one line saying what was passed."""
        obs = np.asarray(obs)
        if obs.dtype != np.uint8 or obs.shape[1:] != self.model.obs_shape:
            expected = ", ".join(map(str, self.model.obs_shape))
            raise SarlError(
                f"encode expects uint8 (B, {expected}) frames, got {obs.dtype} {obs.shape}"
            )
        return self._tensor(obs)

    @torch.no_grad()
    def encode_tensor(
        self, obs: np.ndarray | None, state: np.ndarray | None = None
    ) -> torch.Tensor:
        """As [encode][sarl_cli.repr.api.Representation.encode] on a batch, but the latents
        stay a tensor on the model's device."""
        if self.reads_state:
            return self.model.encode_state(self._tensor(self._state_features(state)))
        return self._encode_frames(self._frames(obs))

    def _encode_frames(self, frames: torch.Tensor) -> torch.Tensor:
        """φ_e of uint8 frames, each frame's latent the same bits whichever frames share the
        call, on any CPU: its convolutions run in a call of their own, and the linear head
        in fixed 16-row blocks (:mod:`~sarl_cli.repr.row_blocks`). So a policy seed's latents
        do not depend on the seeds encoded beside it, and a frame encodes alike in a batch,
        alone, through a wrapper or in a dataset's PCA."""
        if len(frames) == 0:
            return torch.zeros(0, self.latent_dim, device=frames.device)
        encoder = getattr(self.model, "encoder", None)
        if not (hasattr(encoder, "convs") and hasattr(encoder, "head")):  # not sarl's φ_e
            with self.precision.autocast():  # so no split is known: one frame per call
                parts = [self.model.encode_many(frames[i : i + 1]) for i in range(len(frames))]
                return torch.cat(parts)
        if self._head is None:
            self._head = RowBlocks(encoder.head)
        latents = []
        with self.precision.autocast():
            for start in range(0, len(frames), BLOCK_ROWS):
                block = frames[start : start + BLOCK_ROWS]
                maps = [encoder.convs(to_input(block[i : i + 1])) for i in range(len(block))]
                latents.append(self._head(torch.cat(maps)).float())
        return torch.cat(latents)

    def _state_features(self, state: np.ndarray | None) -> np.ndarray:
        """The probe features the oracle was calibrated on, from raw env states."""
        env_id = self.metadata["env_id"]
        if state is None:
            raise SarlError(
                f"the {self.method} representation encodes the env's ground-truth state, not "
                "pixels: pass state= (the env's info['state'], or the dataset's 'state' array)"
            )
        state = np.asarray(state, dtype=np.float32)
        try:
            features = probe_targets(env_id, state) if state.ndim == 2 else None
        except IndexError:  # too few columns for the env's feature map
            features = None
        if features is None or features.shape[1] != self.latent_dim:
            raise SarlError(
                f"state= must be (B, state_dim) ground-truth states of {env_id}, got shape "
                f"{state.shape}"
            )
        return features

    def _require_action_encoder(self) -> None:
        if not self.has_action_encoder:
            raise SarlError(f"method {self.method} has no action encoder (no latent actions)")

    def _actions(self, actions: np.ndarray) -> torch.Tensor:
        """Env actions as the model takes them: (B,) integer indices for discrete actions,
        (B, d) real vectors for a box; anything else is one line saying what was expected."""
        space, actions = self.action_space, np.asarray(actions)
        if space.is_discrete:
            fits = actions.ndim == 1 and np.issubdtype(actions.dtype, np.integer)
            expected = "(B,) integer indices"
        else:
            real = np.issubdtype(actions.dtype, np.floating)
            fits = real and actions.ndim == 2 and actions.shape[1] == space.dim
            expected = f"(B, {space.dim}) floats"
        if not fits:
            raise SarlError(
                f"the {self.method} representation was trained on {space.describe()}: actions "
                f"must be {expected}, got {actions.dtype} {actions.shape}"
            )
        return self._tensor(actions, torch.long if space.is_discrete else torch.float32)

    @torch.no_grad()
    def encode_actions(self, latents: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """ψ_e(s̄, a): latent actions (B, action_dim) float32 for env actions in latent
        states; ``actions`` are (B,) indices, or (B, d) floats for a box."""
        self._require_action_encoder()
        z = self._tensor(latents, torch.float32)
        return owned(self.model.latent_action(z, self._actions(actions)).float())

    @torch.no_grad()
    def decode_actions(self, latent_actions: np.ndarray) -> np.ndarray:
        """The env action each latent action ā decodes to: argmax δ_d(ā) as (B,) int64 for
        discrete actions; for a box δ_d(ā) clipped into it, (B, d) float32 (the env action
        TD3 sends, the paper's footnote)."""
        self._require_action_encoder()
        decoded = self.model.decode_actions(self._tensor(latent_actions, torch.float32))
        if self.action_space.is_discrete:
            return owned(decoded.argmax(-1))
        return self.action_space.clip(owned(decoded.float()))

    @torch.no_grad()
    def transition_delta(self, latents: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """ΔT(s̄, x) for env actions (x = ψ_e(s̄, a), or the action itself: one-hot, or a
        box's raw vector); ``actions`` as in
        [encode_actions][sarl_cli.repr.api.Representation.encode_actions]."""
        if not hasattr(self.model, "transition"):
            raise SarlError(f"the {self.method} representation has no latent transition model")
        z = self._tensor(latents, torch.float32)
        x = self.model.latent_action(z, self._actions(actions))
        return owned((self.model.predict_next(z, x) - z).float())


def owned(tensor: torch.Tensor) -> np.ndarray:
    """``tensor`` as a numpy array that owns its memory, not a view of the tensor: a kept
    view keeps the tensor, and a kept small tensor pinned megabytes of the encoder's freed
    temporaries in glibc's heap (3.4 MB per one-frame encode on a 2-core EPYC), so a caller
    keeping many results (a latent cache of robot frames: 11 GB per worker) ran out of
    memory."""
    return tensor.cpu().numpy().copy()


def load_representation(
    path: str | Path, device: str | torch.device = "cpu", precision: str = "fp32"
) -> Representation:
    """Load a representation checkpoint written by ``sarl fit-repr``; its encoder computes in
    ``precision`` (``fp32``, ``bf16`` or ``auto``, see
    [Representation][sarl_cli.repr.api.Representation])."""
    meta, state_dict = load_checkpoint(path, "representation")
    try:
        config = ReprConfig.from_checkpoint(meta["config"])
        model = get_method(config.method)(config, tuple(meta["obs_shape"]), action_space_of(meta))
        model.load_state_dict(state_dict)
    except (KeyError, TypeError, RuntimeError, SarlError) as exc:
        raise CheckpointError(f"{path} does not match its method's networks: {exc}") from None
    return Representation(model.to(device), meta, precision)


def check_env_matches(repr_meta: dict, env_id: str, env_kwargs: dict) -> None:
    """Refuse an env other than the representation's (the distractor count may differ)."""
    if repr_meta["env_id"] != env_id:
        raise UsageError(
            f"the representation was trained on {repr_meta['env_id']}, not {env_id}; "
            "train one on this env with `sarl fit-repr`"
        )
    trained = {k: v for k, v in repr_meta["env_kwargs"].items() if k not in FREE_KWARGS}
    asked = {k: v for k, v in env_kwargs.items() if k not in FREE_KWARGS}
    if trained != asked:
        raise UsageError(f"env kwargs {asked} differ from the representation's {trained}")
