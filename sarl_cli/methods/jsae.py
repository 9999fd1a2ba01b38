"""``jsae``: an adaptation of joint state-action embeddings (Pritz et al. 2020).

State encoder φ_e and a state-independent action embedding ψ(a) with decoder δ_d; a joint
model J(s̄, ψ(a)) (the same residual MLP as T̄) predicts the next latent, and a pixel decoder
turns it into the next frame. Loss: next-frame reconstruction (binary cross-entropy per pixel)
+ L_δ. There is no reward model, and no term ties J's prediction to φ_e(o') directly.

Each distinct (frame, action) pair of a batch is decoded once; as with frames, this is exact.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from sarl_cli.methods.base import Batch, RepresentationMethod, total
from sarl_cli.methods.losses import action_loss
from sarl_cli.methods.nets import (
    ActionDecoder,
    ActionEncoder,
    PixelDecoder,
    TransitionModel,
    to_input,
)
from sarl_cli.methods.registry import register


@register
class JointStateActionEmbedding(RepresentationMethod):
    name = "jsae"
    summary = "φ_e + ψ(a) + δ_d, next-frame decoder; reconstruction + L_δ (Pritz et al.)"
    has_action_encoder = True

    def __init__(self, config, obs_shape, n_actions):
        super().__init__(config, obs_shape, n_actions)
        c = config
        self.action_encoder = ActionEncoder(c.latent_dim, n_actions, c.action_dim, False)
        self.action_decoder = ActionDecoder(c.action_dim, n_actions)
        self.transition = TransitionModel(c.latent_dim, c.action_dim)
        self.pixel_decoder = PixelDecoder(c.latent_dim, self.obs_shape)

    def losses(self, batch: Batch) -> dict[str, torch.Tensor]:
        cfg = self.config
        latents = self.encode(batch.frames)
        # One prediction per distinct (frame, action) pair, gathered back per transition.
        pairs, inverse = torch.unique(
            batch.obs_id * self.n_actions + batch.action, return_inverse=True
        )
        pair_obs, pair_action = pairs // self.n_actions, pairs % self.n_actions
        x = self.latent_action(latents[pair_obs], pair_action)
        predicted = self.transition(latents[pair_obs], x)
        logits = self.pixel_decoder(predicted)[inverse]
        target = to_input(batch.frames[batch.next_obs_id])
        terms = {
            "reconstruction": (
                cfg.w_reconstruction,
                F.binary_cross_entropy_with_logits(logits, target),
            ),
            "action": (cfg.w_action, action_loss(self.decode_actions(x)[inverse], batch.action)),
        }
        terms.update(self.anti_collapse_terms(batch, latents))
        return total(terms)

    def anti_collapse_terms(self, batch: Batch, latents: torch.Tensor) -> dict:
        """Extra terms on the frames' latents (none in ``jsae``; ``jsae-c`` adds L_c)."""
        return {}
