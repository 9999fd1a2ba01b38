"""``jsae-c``: ``jsae`` plus a contrastive hinge L_c that acts on the state encoder.

The paper adds L_c to JSAE for its stated purpose, "preventing the trivial embedding in which
all states are mapped to the zero vector". Put on J's predicted next latent against φ_e of a
negative (the form L_c takes in ``sarl``), the hinge does nothing here: no JSAE loss ties that
prediction to φ_e(o'), so it is met by moving the prediction away from every encoding, and the
term reads 0 from the first step. This module therefore puts the hinge between encodings:

    L_c = mean max(0, ε − ‖φ_e(o'_n) − φ_e(o')‖)

over the batch's next frames o' and negatives o'_n (next frames of other transitions, leaving
out any negative that is the same frame as o'). It pushes distinct frames at least ε apart in
latent space, which is exactly "no collapse to one vector", and it costs no extra encoder pass.
"""

from __future__ import annotations

import torch

from sarl_cli.methods.base import Batch
from sarl_cli.methods.jsae import JointStateActionEmbedding
from sarl_cli.methods.losses import contrastive_loss
from sarl_cli.methods.registry import register


@register
class JointStateActionEmbeddingContrastive(JointStateActionEmbedding):
    name = "jsae-c"
    summary = "jsae + L_c between encodings of distinct frames (no collapse)"

    def anti_collapse_terms(self, batch: Batch, latents: torch.Tensor) -> dict:
        cfg = self.config
        hinge = contrastive_loss(
            latents[batch.negative_id],
            latents[batch.next_obs_id],
            cfg.hinge,
            cfg.squared,
            batch.negative_valid,
        )
        return {"contrastive": (cfg.w_contrastive, hinge)}
