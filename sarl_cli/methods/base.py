"""What every representation method provides, and the minibatch it learns from.

A method is an ``nn.Module`` that owns its networks and its loss: :meth:`losses` maps a
:class:`Batch` to a dict of its unweighted loss terms plus their weighted sum ``total``. The
training loop, evaluation, checkpoints and plots only use the interface below, so a new method
is one new file.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import torch
import torch.nn.functional as F
from torch import nn

from sarl_cli.actions import ActionSpace
from sarl_cli.methods.nets import ENCODERS
from sarl_cli.repr_config import ReprConfig


@dataclass
class Batch:
    """A minibatch as indices into a small table of distinct frames.

    ``frames`` holds each frame the batch needs once; ``obs_id``, ``next_obs_id`` and
    ``negative_id`` index it per transition, so a method encodes ``frames`` once and gathers
    latents (exactly the same losses and gradients as encoding every transition's frames).

    A negative is the next frame of another transition; ``negative_valid`` is False where that
    frame equals the positive's own next frame (the paper's negative is "not a successor of
    o"), and L_c leaves those rows out.
    """

    frames: torch.Tensor  # (U, H, W, C) uint8
    obs_id: torch.Tensor  # (B,) long, index into frames
    next_obs_id: torch.Tensor  # (B,) long, index into frames
    negative_id: torch.Tensor  # (B,) long: next frames of other transitions (a permutation)
    negative_valid: torch.Tensor  # (B,) bool: the negative's frame differs from the positive's
    action: torch.Tensor  # (B,) long indices, or (B, d) float vectors for a box
    reward: torch.Tensor  # (B,) float


class RepresentationMethod(nn.Module):
    """Base class: a state encoder φ_e, an action representation and a latent model.

    Subclasses set the class attributes, build their modules in ``__init__`` and implement
    :meth:`losses`.

    Args:
        config: hyperparameters (latent sizes, loss weights, hinge, distance).
        obs_shape: (H, W, C) of the frames.
        action_space: the dataset's env actions: K discrete ones (an int K is short for
            ``ActionSpace.discrete(K)``, as callers from before continuous actions pass it),
            or a box of d floats. ``n_actions`` is K, or 0 for a box.
    """

    name: ClassVar[str]
    summary: ClassVar[str]
    #: True when the method has ψ_e and δ_d (latent actions the policy stage can act in).
    has_action_encoder: ClassVar[bool] = False
    #: False for reference representations, which are built from the dataset, not trained.
    trainable: ClassVar[bool] = True
    #: True when φ_e reads the env's ground-truth state (its probe features) instead of pixels.
    reads_state: ClassVar[bool] = False

    def __init__(
        self,
        config: ReprConfig,
        obs_shape: tuple[int, int, int],
        action_space: ActionSpace | int,
    ):
        super().__init__()
        self.config = config
        self.obs_shape = tuple(obs_shape)
        if not isinstance(action_space, ActionSpace):
            action_space = ActionSpace.discrete(int(action_space))
        self.action_space = action_space
        self.n_actions = action_space.n
        if not self.reads_state:
            self.encoder = ENCODERS[config.encoder](self.obs_shape, config.latent_dim)

    @classmethod
    def configure(cls, config: ReprConfig, state_dim: int, action_space: ActionSpace) -> ReprConfig:
        """The config this method runs with on a dataset (sizes fixed by the data, if any)."""
        return config

    @property
    def transition_input_dim(self) -> int:
        """Size of ``x`` fed to T̄ and R̄: ā's size, or the size of :meth:`action_input`."""
        return self.config.action_dim if self.has_action_encoder else self.action_space.dim

    def encode(self, frames: torch.Tensor) -> torch.Tensor:
        """uint8 (B, H, W, C) -> latent states (B, latent_dim)."""
        return self.encoder(frames)

    @torch.no_grad()
    def encode_many(self, frames: torch.Tensor, batch_size: int = 512) -> torch.Tensor:
        """float32 latents of any number of frames, in batches (512 is fastest on small CPUs)."""
        if len(frames) == 0:
            return torch.zeros(0, self.config.latent_dim, device=frames.device)
        parts = [self.encode(frames[i : i + batch_size]) for i in range(0, len(frames), batch_size)]
        return torch.cat(parts).float()

    def action_input(self, actions: torch.Tensor) -> torch.Tensor:
        """Env actions as a network input: one-hot (B, K) for discrete actions (the paper),
        the raw action vectors (B, d) for a box (its footnote). The one place that decides."""
        if self.action_space.is_discrete:
            return F.one_hot(actions, self.n_actions).float()
        return actions.float()

    def latent_action(self, latent: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """The ``x`` that T̄ and R̄ take for env ``actions`` in latent states ``latent``:
        ψ_e(s̄, a) for methods with an action encoder, else :meth:`action_input`."""
        if self.has_action_encoder:
            return self.action_encoder(latent, self.action_input(actions))
        return self.action_input(actions)

    def predict_next(self, latent: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
        """T̄(s̄, x), the predicted next latent state."""
        return self.transition(latent, x)

    def decode_actions(self, latent_action: torch.Tensor) -> torch.Tensor:
        """δ_d(ā): K action logits, or for a box the d action components it regresses (not
        clipped; :meth:`Representation.decode_actions` clips them into the box). Methods with
        an action encoder only."""
        if not self.has_action_encoder:
            raise NotImplementedError(f"method {self.name} has no action decoder")
        return self.action_decoder(latent_action)

    def losses(self, batch: Batch) -> dict[str, torch.Tensor]:
        """Unweighted loss terms of ``batch`` (named as in the paper) and the weighted ``total``."""
        raise NotImplementedError

    def encode_batch(self, batch: Batch) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Latents of the batch's observations, next observations and negatives."""
        latents = self.encode(batch.frames)
        return latents[batch.obs_id], latents[batch.next_obs_id], latents[batch.negative_id]


def total(terms: dict[str, tuple[float, torch.Tensor]]) -> dict[str, torch.Tensor]:
    """``{name: (weight, loss)}`` -> unweighted terms for logging, plus the weighted ``total``."""
    out = {name: loss for name, (_, loss) in terms.items()}
    out["total"] = sum(weight * loss for weight, loss in terms.values())
    return out


def homomorphism_terms(
    model: RepresentationMethod,
    batch: Batch,
    latents: tuple[torch.Tensor, torch.Tensor, torch.Tensor],
    x: torch.Tensor,
    contrastive: bool,
) -> dict[str, tuple[float, torch.Tensor]]:
    """The MDP-homomorphism terms L_T, L_R (and L_c) for transition input ``x``."""
    from sarl_cli.methods.losses import contrastive_loss, reward_loss, transition_loss

    cfg = model.config
    latent, next_latent, negative = latents
    predicted = model.transition(latent, x)
    terms = {
        "transition": (cfg.w_transition, transition_loss(next_latent, predicted, cfg.squared)),
        "reward": (cfg.w_reward, reward_loss(batch.reward, model.reward(latent, x))),
    }
    if contrastive:
        hinge = contrastive_loss(negative, predicted, cfg.hinge, cfg.squared, batch.negative_valid)
        terms["contrastive"] = (cfg.w_contrastive, hinge)
    return terms
