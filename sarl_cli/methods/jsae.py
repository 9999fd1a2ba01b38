"""``jsae``: an adaptation of joint state-action embeddings (Pritz et al. 2020).

State encoder φ_e and a state-independent action embedding ψ(a) with decoder δ_d; a joint
model J(s̄, ψ(a)) (the same residual MLP as T̄) predicts the next latent, and a pixel decoder
turns it into the next frame. Loss: next-frame reconstruction (binary cross-entropy per pixel)
+ L_δ. There is no reward model, and no term ties J's prediction to φ_e(o') directly.

Each distinct (frame, action) pair of a batch is decoded once; as with frames, this is exact
(a box's continuous actions make every transition its own pair).
The reconstruction loss is computed on the pairs too: binary cross-entropy with logits,
softplus(l) − l·y, is linear in its target y, so the mean over a pair's transitions of
BCE(l, y_t) is BCE(l, mean_t y_t), and the batch mean is the pairs' mean weighted by their
transition counts (:func:`pair_reconstruction_loss`). Equal to the per-transition loss up to
float rounding (tested), without gathering a decoded frame per transition.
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
)
from sarl_cli.methods.registry import register


@register
class JointStateActionEmbedding(RepresentationMethod):
    name = "jsae"
    summary = "φ_e + ψ(a) + δ_d, next-frame decoder; reconstruction + L_δ (Pritz et al.)"
    has_action_encoder = True

    def __init__(self, config, obs_shape, action_space):
        super().__init__(config, obs_shape, action_space)
        c, a = config, self.action_space.dim
        self.action_encoder = ActionEncoder(c.latent_dim, a, c.action_dim, False)
        self.action_decoder = ActionDecoder(c.action_dim, a)
        self.transition = TransitionModel(c.latent_dim, c.action_dim)
        self.pixel_decoder = PixelDecoder(c.latent_dim, self.obs_shape)

    def losses(self, batch: Batch) -> dict[str, torch.Tensor]:
        cfg = self.config
        latents = self.encode(batch.frames)
        # One prediction per distinct (frame, action) pair, gathered back per transition.
        pair_obs, pair_action, inverse, counts = self.distinct_pairs(batch)
        x = self.latent_action(latents[pair_obs], pair_action)
        predicted = self.transition(latents[pair_obs], x)
        logits = self.pixel_decoder(predicted)
        decoded = self.decode_actions(x)[inverse]
        terms = {
            "reconstruction": (
                cfg.w_reconstruction,
                pair_reconstruction_loss(logits, batch, inverse, counts),
            ),
            "action": (cfg.w_action, action_loss(decoded, batch.action, self.action_space)),
        }
        terms.update(self.anti_collapse_terms(batch, latents))
        return total(terms)

    def distinct_pairs(
        self, batch: Batch
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """The batch's distinct (frame, action) pairs: each pair's frame id and action, each
        transition's pair (``inverse``) and the transitions per pair (``counts``).

        A box's actions are real vectors drawn uniformly, so no two transitions share one:
        every transition is its own pair (and the losses are the per-transition ones).
        """
        if not self.action_space.is_discrete:
            rows = torch.arange(len(batch.obs_id), device=batch.obs_id.device)
            return batch.obs_id, batch.action, rows, torch.ones_like(rows)
        k = self.n_actions
        pairs, inverse, counts = torch.unique(
            batch.obs_id * k + batch.action, return_inverse=True, return_counts=True
        )
        return pairs // k, pairs % k, inverse, counts

    def anti_collapse_terms(self, batch: Batch, latents: torch.Tensor) -> dict:
        """Extra terms on the frames' latents (none in ``jsae``; ``jsae-c`` adds L_c)."""
        return {}


def pair_reconstruction_loss(
    logits: torch.Tensor, batch: Batch, inverse: torch.Tensor, counts: torch.Tensor
) -> torch.Tensor:
    """Mean per-pixel BCE of each transition's next frame against its pair's decoded logits.

    Args:
        logits: (P, C, H, W) decoded logits, one per distinct (frame, action) pair.
        batch: the minibatch (its next frames are the targets).
        inverse: (B,) each transition's pair.
        counts: (P,) transitions per pair.
    """
    next_frames = batch.frames[batch.next_obs_id].float()  # (B, H, W, C), exact in fp32
    sums = torch.zeros((len(counts), *next_frames.shape[1:]), device=logits.device)
    mean_target = sums.index_add_(0, inverse, next_frames).div_(counts[:, None, None, None] * 255.0)
    pixels = F.binary_cross_entropy_with_logits(
        logits, mean_target.permute(0, 3, 1, 2), reduction="none"
    )
    return (pixels.mean(dim=(1, 2, 3)) * counts).sum() / len(inverse)
