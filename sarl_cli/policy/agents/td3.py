"""TD3 in the latent action space (Fujimoto et al. 2018; the paper's §2.3 and §4.3).

The actor maps s̄ to ā ∈ [−1, 1]^dim ā; the env receives what the frozen action decoder δ_d of
the representation makes of it (:mod:`~sarl_cli.repr.latent_decoding`): argmax δ_d(ā) for
discrete actions, δ_d(ā) clipped into the env's box for continuous ones. The policy is learned
on latent actions only; ``td3-raw`` (:mod:`~sarl_cli.policy.agents.td3_raw`) is this same TD3 with ā
mapped affinely onto the env's box instead.

One :class:`TD3` holds a :class:`TD3Member` per seed of a group, each with networks and
optimizers of its own, updated in calls of its own: a seed computes the same bits whatever
group it is in (:mod:`~sarl_cli.policy.agents.protocol`).
"""

from __future__ import annotations

import copy
from typing import TYPE_CHECKING

import numpy as np
import torch
from torch import nn

from sarl_cli.actions import ActionSpace
from sarl_cli.errors import SarlError
from sarl_cli.policy.agents.networks import TwinCritic
from sarl_cli.policy.agents.protocol import (
    DecodedActions,
    FusedAdamStep,
    SoftUpdate,
    load_member_state,
    member_state,
    noise_generator,
    per_seed,
    seeded,
)
from sarl_cli.policy.config import PolicyConfig
from sarl_cli.torch_utils import mlp

if TYPE_CHECKING:
    from sarl_cli.repr.api import Representation


class TD3Member:
    """One seed's TD3: twin critics, delayed actor updates, target policy smoothing.

    Batches are (B, ...) transitions of this seed alone. The update is Fujimoto's ``TD3.py``
    with autograd, one comment per step of the paper; its two losses are methods of their own
    (:meth:`critic_loss`, :meth:`actor_loss`), the parts ``torch.compile`` would take
    (``benchmarks/compiled_update.py``).
    """

    def __init__(
        self, config: PolicyConfig, latent_dim: int, action_dim: int, device, seed: int
    ) -> None:
        self.config, self.action_dim = config, action_dim
        hidden = (config.hidden,) * 2
        # Actor and critics are each drawn from the seed, as in every sarl release.
        self.actor = seeded(
            lambda: nn.Sequential(mlp(latent_dim, action_dim, hidden), nn.Tanh()), seed
        ).to(device)
        self.critic = seeded(lambda: TwinCritic(latent_dim, action_dim, config.hidden), seed)
        self.critic = self.critic.to(device)
        self.actor_target = copy.deepcopy(self.actor).requires_grad_(False)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.noise = noise_generator(seed, device)
        # Fused Adam: one kernel per step instead of ~10 per tensor (3x faster on small nets).
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=config.lr, fused=True)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=config.lr, fused=True)
        self.critic_step = FusedAdamStep(self.critic_opt)
        self.actor_step = FusedAdamStep(self.actor_opt)
        self.actor_params = list(self.actor.parameters())
        self.sync_critic = SoftUpdate(self.critic_target, self.critic)
        self.sync_actor = SoftUpdate(self.actor_target, self.actor)
        self.updates = 0

    def _target_noise(self, like: torch.Tensor) -> torch.Tensor:
        """Target smoothing noise shaped like the actions ``like``, from this seed's generator."""
        noise = torch.randn(like.shape, generator=self.noise, device=like.device)
        return noise.mul_(self.config.target_noise)

    def critic_loss(
        self, batch: dict[str, torch.Tensor], noise: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Σᵢ mean (Qᵢ(s̄, ā) − y)² and the current Q estimates (2, B)."""
        cfg = self.config
        s, a, r, s2 = batch["latent"], batch["action"], batch["reward"], batch["next_latent"]
        with torch.no_grad():
            # Select the target policy's action and add clipped noise (target smoothing).
            noise = noise.clamp(-cfg.noise_clip, cfg.noise_clip)
            a2 = (self.actor_target(s2) + noise).clamp(-1.0, 1.0)
            # The target Q: the smaller of the two target critics (clipped double Q).
            target_q = self.critic_target(s2, a2).min(dim=0).values
            target_q = r + (1.0 - batch["terminal"]) * cfg.gamma * target_q
        # Current Q estimates, and the critic loss: both critics regress on the target.
        current_q = self.critic(s, a)
        return (current_q - target_q).square().mean(dim=1).sum(), current_q

    def actor_loss(self, s: torch.Tensor) -> torch.Tensor:
        """−mean Q₁(s̄, π̄(s̄)); the optional ``preact_penalty`` adds λ·mean(pre-tanh²)."""
        pre_tanh = self.actor[0](s)
        loss = -self.critic.q1(s, torch.tanh(pre_tanh)).mean()
        return loss + self.config.preact_penalty * pre_tanh.square().mean()

    def update(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """One TD3 update: the critics every call, the actor and targets every
        ``policy_delay`` calls."""
        cfg = self.config
        critic_loss, current_q = self.critic_loss(batch, self._target_noise(batch["action"]))
        self.critic_opt.zero_grad()
        critic_loss.backward()
        self.critic_step.step()
        self.updates += 1
        metrics = {"critic_loss": critic_loss.detach(), "q_mean": current_q.detach().mean()}
        # Delayed policy updates: the actor maximises Q₁, then the targets follow.
        if self.updates % cfg.policy_delay == 0:
            actor_loss = self.actor_loss(batch["latent"])
            # gradients of the actor alone: the critic only passes them on to ā
            grads = torch.autograd.grad(actor_loss, self.actor_params)
            for param, grad in zip(self.actor_params, grads, strict=True):
                param.grad = grad
            self.actor_step.step()
            self.sync_critic(cfg.tau)
            self.sync_actor(cfg.tau)
            metrics["actor_loss"] = actor_loss.detach()
        return metrics

    def _parts(self) -> tuple[dict[str, nn.Module], dict[str, torch.optim.Optimizer]]:
        modules = {
            "actor": self.actor,
            "critic": self.critic,
            "actor_target": self.actor_target,
            "critic_target": self.critic_target,
        }
        return modules, {"actor": self.actor_opt, "critic": self.critic_opt}

    def state_dict(self) -> dict[str, torch.Tensor]:
        """The one-seed checkpoint layout: the actor as ``nn.Linear`` layers, the critics as a
        (2, in, out) pair, their Adam moments alike, the update count and the noise stream."""
        return member_state(*self._parts(), self.updates, self.noise)

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        self.updates = load_member_state(*self._parts(), state, self.noise)


class TD3(DecodedActions):
    """TD3 for a group of seeds: a :class:`TD3Member` per seed, each computing on its own.

    Args:
        config: hyperparameters.
        latent_dim: size of s̄.
        action_dim: size of ā.
        decode: how ā becomes an env action in a latent state
            (:class:`~sarl_cli.repr.latent_decoding.LatentDecoding`), e.g. argmax δ_d(ā).
        device: where the networks live.
        seeds: one member per seed, initialised (and its target noise drawn) from it.
    """

    member = TD3Member

    @classmethod
    def build(
        cls,
        config: PolicyConfig,
        rep: Representation,
        action_space: ActionSpace,
        device,
        seeds: list[int],
    ) -> TD3:
        """A TD3 agent acting through ``rep``'s latent actions (refused if it has none)."""
        if not rep.has_action_encoder:
            raise SarlError(
                f"td3 acts in a latent action space; the {rep.method} representation has none "
                "(use sarl, jsae, jsae-c, oracle or random, or --algo "
                f"{'dqn' if action_space.is_discrete else 'td3-raw'})"
            )
        return cls.in_latent_actions(config, rep, device, seeds)

    @torch.no_grad()
    def greedy(self, latents: torch.Tensor) -> torch.Tensor:
        return per_seed(self.members, lambda member, s: member.actor(s), latents)

    def act(self, latents: torch.Tensor, mode: str, rngs: list[np.random.Generator]):
        """π̄(s̄), plus N(0, σ) exploration noise when exploring, clipped to [−1, 1]; or a
        uniformly random latent action in the start steps."""
        if mode == "random":
            actions = np.stack([r.uniform(-1.0, 1.0, self.action_dim) for r in rngs])
        else:
            actions = self.greedy(latents[:, None, :])[:, 0].cpu().numpy()
            if mode == "explore":
                sigma = self.config.exploration_noise
                noise = np.stack([r.normal(0.0, sigma, self.action_dim) for r in rngs])
                actions = np.clip(actions + noise, -1.0, 1.0)
        return self.decoded(latents, actions.astype(np.float32))
