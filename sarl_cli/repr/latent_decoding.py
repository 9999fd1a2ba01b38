"""How the TD3 actor's output ā ∈ [−1, 1]^dim ā becomes the action an env takes.

TD3 (:mod:`~sarl_cli.policy.agents.td3`) learns the same way whatever its actions mean; only this
map differs between its uses, so each is a small callable ``decode(latents, ā)``, from latent
states (N, dim s̄) and actor outputs (N, dim ā) to env actions: (N,) int64 indices, or (N, d)
float32 vectors inside the env's box.

- :class:`ArgmaxDecoder`: argmax δ_d(ā), the paper's, for K discrete actions;
- :class:`NearestCode`: the action whose code ψ_e(s̄, a) lies nearest ā (discrete, beyond the
  paper);
- :class:`BoxDecoder`: δ_d(ā) clipped into the box, the paper's footnote for continuous
  actions (:meth:`Representation.decode_actions`);
- :class:`BoxScaling`: ā is the env action itself, the box rescaled to [−1, 1]^d (``td3-raw``,
  TD3 without an action representation).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol

import torch
from torch import nn

from sarl_cli.actions import ActionSpace
from sarl_cli.errors import SarlError
from sarl_cli.methods.reference import BoxActionDecode

if TYPE_CHECKING:
    from sarl_cli.repr.api import Representation


class LatentDecoding(Protocol):
    def __call__(self, latents: torch.Tensor, latent_actions: torch.Tensor) -> torch.Tensor:
        """Env actions (N,) or (N, d) for actor outputs (N, dim ā) in latent states (N, ·)."""


@torch.no_grad()
def action_codes(model, latents: torch.Tensor) -> torch.Tensor:
    """ψ_e(s̄, a) of every env action a in each latent state: (B, dim s̄) -> (B, K, dim ā)."""
    batch, k = len(latents), model.n_actions
    actions = torch.arange(k, device=latents.device).repeat(batch)
    codes = model.latent_action(latents.float().repeat_interleave(k, 0), actions)
    return codes.float().view(batch, k, -1)


def nearest_code(codes: torch.Tensor, latent_actions: torch.Tensor) -> torch.Tensor:
    """(B,) the action whose code (B, K, dim ā) lies nearest each latent action (B, dim ā)."""
    return (codes - latent_actions[:, None, :]).pow(2).sum(-1).argmin(-1)


class ArgmaxDecoder:
    """argmax δ_d(ā): the env action whose logit the frozen decoder ranks first."""

    def __init__(self, decoder: nn.Module) -> None:
        self.decoder = decoder

    def __call__(self, latents: torch.Tensor, latent_actions: torch.Tensor) -> torch.Tensor:
        return self.decoder(latent_actions).argmax(-1)


class NearestCode:
    """The action a whose code ψ_e(s̄, a) lies nearest ā: K state-dependent cells that all
    exist, where argmax δ_d may leave an action no region of the box."""

    def __init__(self, model) -> None:
        self.model = model

    def __call__(self, latents: torch.Tensor, latent_actions: torch.Tensor) -> torch.Tensor:
        return nearest_code(action_codes(self.model, latents), latent_actions)


class BoxDecoder:
    """δ_d(ā) clipped into the box, through :meth:`Representation.decode_actions` (the one
    place that clips a decoded action)."""

    def __init__(self, rep: Representation) -> None:
        self.rep = rep

    def __call__(self, latents: torch.Tensor, latent_actions: torch.Tensor) -> torch.Tensor:
        decoded = self.rep.decode_actions(latent_actions.cpu().numpy())
        return torch.from_numpy(decoded).to(latent_actions.device)


class BoxScaling:
    """low + (ā + 1)/2 · (high − low), clipped into the box: [−1, 1]^d onto the env's own
    actions. The map is the references' affine box code (:class:`BoxActionDecode`), so TD3 on
    the ``oracle`` acts exactly as ``td3-raw`` does; the clip only catches rounding."""

    def __init__(self, space: ActionSpace, device) -> None:
        self.space, self.scale = space, BoxActionDecode(space).to(device)

    def __call__(self, latents: torch.Tensor, latent_actions: torch.Tensor) -> torch.Tensor:
        scaled = self.scale(latent_actions).cpu().numpy()
        return torch.from_numpy(self.space.clip(scaled)).to(latent_actions.device)


def decoding_for(rep: Representation, how: str) -> LatentDecoding:
    """How ā becomes an env action of ``rep``'s actions: ``how`` is ``decoder`` (argmax δ_d, or
    δ_d clipped into a box) or ``nearest-code`` (discrete actions only: one line otherwise)."""
    if not rep.action_space.is_discrete:
        if how == "nearest-code":
            raise SarlError(
                "latent_action_decoding nearest-code picks among K discrete actions; "
                f"{rep.action_space.describe()} has no finite set of codes (use decoder)"
            )
        return BoxDecoder(rep)
    if how == "nearest-code":
        return NearestCode(rep.model)
    return ArgmaxDecoder(rep.model.action_decoder)
