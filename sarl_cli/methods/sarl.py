"""``sarl``: the paper's method (Botteghi et al. 2021).

State encoder φ_e, state-dependent action encoder ψ_e(s̄, a) with decoder δ_d, latent
transition T̄(s̄, ā) and reward R̄(s̄, ā); loss L_T + L_R + L_c + L_δ.
"""

from __future__ import annotations

import torch

from sarl_cli.methods.base import Batch, RepresentationMethod, homomorphism_terms, total
from sarl_cli.methods.losses import action_loss
from sarl_cli.methods.nets import ActionDecoder, ActionEncoder, RewardModel, TransitionModel
from sarl_cli.methods.registry import register


@register
class Sarl(RepresentationMethod):
    name = "sarl"
    summary = "φ_e + ψ_e(s̄,a) + δ_d; L_T + L_R + L_c + L_δ (the paper's method)"
    has_action_encoder = True

    def __init__(self, config, obs_shape, action_space):
        super().__init__(config, obs_shape, action_space)
        c, a = config, self.action_space.dim
        self.action_encoder = ActionEncoder(c.latent_dim, a, c.action_dim, True)
        self.action_decoder = ActionDecoder(c.action_dim, a)
        self.transition = TransitionModel(c.latent_dim, c.action_dim)
        self.reward = RewardModel(c.latent_dim, c.action_dim)

    def losses(self, batch: Batch) -> dict[str, torch.Tensor]:
        latents = self.encode_batch(batch)
        x = self.latent_action(latents[0], batch.action)
        terms = homomorphism_terms(self, batch, latents, x, contrastive=True)
        loss = action_loss(self.decode_actions(x), batch.action, self.action_space)
        terms["action"] = (self.config.w_action, loss)
        return total(terms)
