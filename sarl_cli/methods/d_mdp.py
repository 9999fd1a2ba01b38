"""``d-mdp``: an adaptation of DeepMDP (Gelada et al. 2019), as in the paper's §5.3.

State encoder φ_e with the true action as the input of T̄ and R̄ (one-hot, or a box's raw
action vector); loss L_T + L_R, no contrastive term (so it may collapse where rewards say
little).
"""

from __future__ import annotations

import torch

from sarl_cli.methods.base import Batch, RepresentationMethod, homomorphism_terms, total
from sarl_cli.methods.nets import RewardModel, TransitionModel
from sarl_cli.methods.registry import register


@register
class DeepMDP(RepresentationMethod):
    name = "d-mdp"
    summary = "φ_e, one-hot a; L_T + L_R (DeepMDP)"
    contrastive = False

    def __init__(self, config, obs_shape, action_space):
        super().__init__(config, obs_shape, action_space)
        self.transition = TransitionModel(config.latent_dim, self.transition_input_dim)
        self.reward = RewardModel(config.latent_dim, self.transition_input_dim)

    def losses(self, batch: Batch) -> dict[str, torch.Tensor]:
        latents = self.encode_batch(batch)
        x = self.action_input(batch.action)
        return total(homomorphism_terms(self, batch, latents, x, contrastive=self.contrastive))
