"""``jsae-c``: ``jsae`` plus the contrastive hinge L_c on the joint model's predicted next
latent, against the next latents of other transitions (the paper's §5.3)."""

from __future__ import annotations

from sarl_cli.methods.jsae import JointStateActionEmbedding
from sarl_cli.methods.registry import register


@register
class JointStateActionEmbeddingContrastive(JointStateActionEmbedding):
    name = "jsae-c"
    summary = "jsae + L_c on the predicted next latent"
    contrastive = True
