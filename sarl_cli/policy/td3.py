"""TD3 in the latent action space (Fujimoto et al. 2018; the paper's §2.3 and §4.4).

The actor maps s̄ to ā ∈ [−1, 1]^dim ā; the env receives argmax δ_d(ā), with δ_d the frozen
action decoder of the representation, so the policy is learned on latent actions only.

:meth:`TD3.reference_update` is the textbook update, written with autograd as in Fujimoto's
``TD3.py``: read it for the maths. :meth:`TD3.update`, the one training runs, is a checked
optimisation of it: the same gradients as explicit matrix products (:mod:`explicit_mlp`), and a
test holds the two to the same weights, targets and optimizer moments over ten updates.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from functools import partial
from typing import TYPE_CHECKING

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from sarl_cli.errors import SarlError
from sarl_cli.policy.agents import (
    FusedAdamStep,
    NumpyMLP,
    SoftUpdate,
    load_parts,
    save_parts,
    soft_update_params,
)
from sarl_cli.policy.config import PolicyConfig
from sarl_cli.policy.explicit_mlp import EnsembleLinear, ExplicitMLP
from sarl_cli.torch_utils import mlp

if TYPE_CHECKING:
    from sarl_cli.repr.api import Representation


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


class TwinCritic(nn.Module):
    """Q₁(s̄, ā) and Q₂(s̄, ā), each 2×hidden ReLU, evaluated together."""

    def __init__(self, latent_dim: int, action_dim: int, hidden: int) -> None:
        super().__init__()
        self.net = nn.Sequential(
            EnsembleLinear(2, latent_dim + action_dim, hidden),
            nn.ReLU(),
            EnsembleLinear(2, hidden, hidden),
            nn.ReLU(),
            EnsembleLinear(2, hidden, 1),
        )

    def forward(self, latent: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """(2, B): row 0 is Q₁, row 1 is Q₂."""
        return self.net(_twice(latent, action)).squeeze(-1)


class TD3:
    """Twin critics, delayed actor updates, target policy smoothing.

    Args:
        config: hyperparameters.
        latent_dim: size of s̄.
        action_dim: size of ā.
        decoder: the frozen action decoder δ_d, (B, dim ā) latent actions -> (B, K) logits.
        device: where the networks live.
        codes: with ``latent_action_decoding=nearest-code``, the frozen ψ_e as a map from
            latent states (B, dim s̄) to every action's code (B, K, dim ā); ā then acts as the
            action whose code is nearest, instead of argmax δ_d(ā).
    """

    def __init__(
        self,
        config: PolicyConfig,
        latent_dim: int,
        action_dim: int,
        decoder: nn.Module,
        device,
        codes: Callable[[torch.Tensor], torch.Tensor] | None = None,
    ):
        self.config, self.decoder, self.device, self.codes = config, decoder, device, codes
        self.action_dim = action_dim
        self.actor = nn.Sequential(mlp(latent_dim, action_dim, (config.hidden,) * 2), nn.Tanh())
        self.critic = TwinCritic(latent_dim, action_dim, config.hidden)
        self.actor.to(device)
        self.critic.to(device)
        self.actor_target = copy.deepcopy(self.actor).requires_grad_(False)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        # Fused Adam: one kernel per step instead of ~10 per tensor (3x faster on small nets).
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=config.lr, fused=True)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=config.lr, fused=True)
        self.critic_step = FusedAdamStep(self.critic_opt)
        self.actor_step = FusedAdamStep(self.actor_opt)
        self.sync_critic = SoftUpdate(self.critic_target, self.critic)
        self.sync_actor = SoftUpdate(self.actor_target, self.actor)
        # The same networks, differentiated by hand (see explicit_mlp); Q₁ alone for the actor.
        self.actor_net = ExplicitMLP(self.actor[0])
        self.actor_target_net = ExplicitMLP(self.actor_target[0])
        self.critic_net = ExplicitMLP(self.critic.net)
        self.critic_target_net = ExplicitMLP(self.critic_target.net)
        self.q1_net = ExplicitMLP(self.critic.net, member=0)
        on_cpu = torch.device(device).type == "cpu"
        self.numpy_actor = (NumpyMLP(self.actor), NumpyMLP(decoder)) if on_cpu else None
        self.updates = 0

    @classmethod
    def build(cls, config: PolicyConfig, rep: Representation, n_actions: int, device) -> TD3:
        """A TD3 agent acting through ``rep``'s latent actions (refused if it has none)."""
        if not rep.has_action_encoder:
            raise SarlError(
                f"td3 acts in a latent action space; the {rep.method} representation has none "
                "(use sarl, jsae, jsae-c, oracle or random, or --algo dqn)"
            )
        action_dim = rep.model.config.action_dim
        codes = None
        if config.latent_action_decoding == "nearest-code":
            codes = partial(action_codes, rep.model)
        return cls(config, rep.latent_dim, action_dim, rep.model.action_decoder, device, codes)

    @property
    def replay_action(self) -> tuple[tuple[int, ...], type]:
        """Shape and dtype of the action a replay buffer stores: the latent action ā."""
        return (self.action_dim,), np.float32

    def env_actions(self, latents: torch.Tensor, greedy: torch.Tensor) -> torch.Tensor:
        """The env actions of :meth:`greedy`'s latent actions in latent states ``latents``."""
        if self.codes is None:
            return self.decode(greedy)
        with torch.no_grad():
            return nearest_code(self.codes(latents), greedy)

    @torch.no_grad()
    def greedy(self, latents: torch.Tensor) -> torch.Tensor:
        return self.actor(latents)

    @torch.no_grad()
    def decode(self, latent_actions: torch.Tensor) -> torch.Tensor:
        """argmax δ_d(ā): env action indices."""
        return self.decoder(latent_actions).argmax(-1)

    def _env_action(self, latent: np.ndarray, action: np.ndarray) -> int:
        if self.codes is None and self.numpy_actor is not None:
            return int(self.numpy_actor[1](action).argmax())
        latents = torch.from_numpy(latent[None]).to(self.device)
        return int(self.env_actions(latents, torch.from_numpy(action[None]).to(self.device))[0])

    def random_action(self, latent: np.ndarray, rng: np.random.Generator):
        """A uniformly random latent action (the start-steps phase)."""
        action = rng.uniform(-1.0, 1.0, self.action_dim).astype(np.float32)
        return action, self._env_action(latent, action)

    def act(self, latent: np.ndarray, explore: bool, rng: np.random.Generator):
        """π̄(s̄), plus N(0, σ) exploration noise when ``explore``, clipped to [−1, 1]."""
        if self.numpy_actor is not None:
            action = self.numpy_actor[0](latent).astype(np.float32)
        else:
            action = self.greedy(torch.from_numpy(latent[None]).to(self.device))[0].cpu().numpy()
        if explore:
            noise = rng.normal(0.0, self.config.exploration_noise, self.action_dim)
            action = np.clip(action + noise, -1.0, 1.0).astype(np.float32)
        return action, self._env_action(latent, action)

    def reference_update(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """The textbook TD3 update with autograd and Adam (the paper's; :meth:`update`'s oracle).

        The optional ``preact_penalty`` adds λ·mean(pre-tanh²) to the actor loss (0 = TD3).
        """
        cfg = self.config
        s, a, r, s2 = batch["latent"], batch["action"], batch["reward"], batch["next_latent"]
        with torch.no_grad():
            # Select the target policy's action and add clipped noise (target smoothing).
            noise = (torch.randn_like(a) * cfg.target_noise).clamp(-cfg.noise_clip, cfg.noise_clip)
            a2 = (self.actor_target(s2) + noise).clamp(-1.0, 1.0)
            # The target Q: the smaller of the two target critics (clipped double Q).
            target_q = self.critic_target(s2, a2).min(dim=0).values
            target_q = r + (1.0 - batch["terminal"]) * cfg.gamma * target_q
        # Current Q estimates, and the critic loss: both critics regress on the target.
        current_q1, current_q2 = self.critic(s, a)
        critic_loss = F.mse_loss(current_q1, target_q) + F.mse_loss(current_q2, target_q)
        self.critic_opt.zero_grad()
        critic_loss.backward()
        self.critic_opt.step()
        self.updates += 1
        q_mean = (current_q1 + current_q2).detach().mean() / 2
        metrics = {"critic_loss": critic_loss.detach(), "q_mean": q_mean}
        # Delayed policy updates: the actor maximises Q₁, then the targets follow.
        if self.updates % cfg.policy_delay == 0:
            pre_tanh = self.actor[0](s)
            actor_loss = -self.critic(s, torch.tanh(pre_tanh))[0].mean()
            actor_loss = actor_loss + cfg.preact_penalty * pre_tanh.square().mean()
            self.actor_opt.zero_grad()
            actor_loss.backward()
            self.actor_opt.step()
            soft_update_params(self.critic, self.critic_target, cfg.tau)
            soft_update_params(self.actor, self.actor_target, cfg.tau)
            metrics["actor_loss"] = actor_loss.detach()
        return metrics

    def update(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """:meth:`reference_update`, with the gradients written out by hand (same numbers)."""
        cfg = self.config
        s, a, r = batch["latent"], batch["action"], batch["reward"]
        s2, terminal = batch["next_latent"], batch["terminal"]
        # Target policy smoothing: clipped noise on the target actor's action.
        noise = torch.randn_like(a).mul_(cfg.target_noise).clamp_(-cfg.noise_clip, cfg.noise_clip)
        a2 = self.actor_target_net.forward(s2)[0].tanh_().add_(noise).clamp_(-1.0, 1.0)
        # Clipped double Q-learning: bootstrap from the smaller target critic.
        q_next = self.critic_target_net.forward(_twice(s2, a2))[0].amin(dim=(0, 2))
        target = torch.addcmul(r, 1.0 - terminal, q_next, value=cfg.gamma)  # y = r + γ(1−d)Q′
        # Both critics regress on the same target: the loss is the sum of the two MSEs,
        # whose gradient with respect to each Qᵢ is 2(Qᵢ − y)/B.
        q, inputs = self.critic_net.forward(_twice(s, a))
        error = q - target[:, None]  # (2, B, 1)
        self.critic_net.backward(inputs, error.mul(2.0 / len(r)))
        self.critic_step.step()
        self.updates += 1
        metrics = {"critic_loss": error.square().mean() * 2, "q_mean": q.mean()}
        # Delayed policy updates: the actor and the targets move every policy_delay steps.
        if self.updates % cfg.policy_delay == 0:
            metrics["actor_loss"] = self._update_actor(s)
            self.sync_critic(cfg.tau)
            self.sync_actor(cfg.tau)
        return metrics

    def _update_actor(self, s: torch.Tensor) -> torch.Tensor:
        """Maximise Q₁(s̄, π̄(s̄)): the gradient reaches the actor through ā, not the critic."""
        pre_tanh, actor_inputs = self.actor_net.forward(s)
        action = torch.tanh(pre_tanh)
        q1, q1_inputs = self.q1_net.forward(torch.cat([s, action], dim=-1))
        loss = -q1.mean()
        grad_q1 = torch.full_like(q1, -1.0 / len(q1))
        grad_input = self.q1_net.backward(q1_inputs, grad_q1, weight_grads=False, input_grad=True)
        # through the tanh: grad · (1 − tanh²), in one op
        grad_pre = torch.ops.aten.tanh_backward(grad_input[:, s.shape[1] :], action)
        if self.config.preact_penalty:  # optional: keep the actor out of tanh's flat tails
            weight = self.config.preact_penalty
            loss = loss + weight * pre_tanh.square().mean()
            grad_pre.add_(pre_tanh, alpha=2.0 * weight / pre_tanh.numel())
        self.actor_net.backward(actor_inputs, grad_pre)
        self.actor_step.step()
        return loss

    def _parts(self):
        modules = {
            n: getattr(self, n) for n in ("actor", "critic", "actor_target", "critic_target")
        }
        return modules, {"actor_opt": self.actor_opt, "critic_opt": self.critic_opt}

    def state_dict(self) -> dict[str, torch.Tensor]:
        return save_parts(*self._parts(), self.updates)

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        self.updates = load_parts(state, *self._parts())


def _twice(latent: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
    """[s̄, ā] as the (2, B, in) input of both twin critics (a view, not a copy)."""
    inputs = torch.cat([latent, action], dim=-1)
    return inputs.expand(2, *inputs.shape)
