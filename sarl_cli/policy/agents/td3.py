"""TD3 in the latent action space (Fujimoto et al. 2018; the paper's §2.3 and §4.4).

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
from sarl_cli.policy.agents.explicit_mlp import ExplicitMLP
from sarl_cli.policy.agents.networks import TwinCritic, pair
from sarl_cli.policy.agents.protocol import (
    DecodedActions,
    FusedAdamStep,
    SoftUpdate,
    load_member_state,
    member_state,
    noise_generator,
    per_seed,
    seeded,
    soft_update_params,
)
from sarl_cli.policy.config import PolicyConfig
from sarl_cli.repr.latent_decoding import LatentDecoding, decoding_for
from sarl_cli.torch_utils import mlp

if TYPE_CHECKING:
    from sarl_cli.repr.api import Representation


class TD3Member:
    """One seed's TD3: twin critics, delayed actor updates, target policy smoothing.

    Batches are (B, ...) transitions of this seed alone. :meth:`reference_update` is the
    textbook update, written with autograd as in Fujimoto's ``TD3.py``: read it for the maths.
    :meth:`update`, the one training runs, is a checked optimisation of it: the same gradients
    as explicit matrix products (:mod:`explicit_mlp`), and a test holds the two to the same
    weights, targets and optimizer moments over ten updates.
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
        self.sync_critic = SoftUpdate(self.critic_target, self.critic)
        self.sync_actor = SoftUpdate(self.actor_target, self.actor)
        # The same networks, differentiated by hand (see explicit_mlp); Q₁ alone for the actor.
        self.actor_net = ExplicitMLP(self.actor[0])
        self.actor_target_net = ExplicitMLP(self.actor_target[0])
        self.critic_net = ExplicitMLP(self.critic.net)
        self.critic_target_net = ExplicitMLP(self.critic_target.net)
        self.q1_net = ExplicitMLP(self.critic.net, members=slice(0, 1))
        self.updates = 0

    def _target_noise(self, like: torch.Tensor) -> torch.Tensor:
        """Target smoothing noise shaped like the actions ``like``, from this seed's generator."""
        noise = torch.randn(like.shape, generator=self.noise, device=like.device)
        return noise.mul_(self.config.target_noise)

    def reference_update(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """The textbook TD3 update with autograd and Adam (the paper's; :meth:`update`'s oracle).

        The optional ``preact_penalty`` adds λ·mean(pre-tanh²) to the actor loss (0 = TD3).
        """
        cfg = self.config
        s, a, r, s2 = batch["latent"], batch["action"], batch["reward"], batch["next_latent"]
        with torch.no_grad():
            # Select the target policy's action and add clipped noise (target smoothing).
            noise = self._target_noise(a).clamp(-cfg.noise_clip, cfg.noise_clip)
            a2 = (self.actor_target(s2) + noise).clamp(-1.0, 1.0)
            # The target Q: the smaller of the two target critics (clipped double Q).
            target_q = self.critic_target(s2, a2).min(dim=0).values
            target_q = r + (1.0 - batch["terminal"]) * cfg.gamma * target_q
        # Current Q estimates, and the critic loss: both critics regress on the target.
        current_q = self.critic(s, a)  # (2, B)
        critic_loss = (current_q - target_q).square().mean(dim=1).sum()
        self.critic_opt.zero_grad()
        critic_loss.backward()
        self.critic_opt.step()
        self.updates += 1
        metrics = {"critic_loss": critic_loss.detach(), "q_mean": current_q.detach().mean()}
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
        size = len(r)
        # Target policy smoothing: clipped noise on the target actor's action.
        noise = self._target_noise(a).clamp_(-cfg.noise_clip, cfg.noise_clip)
        a2 = self.actor_target_net.forward(s2)[0].tanh_().add_(noise).clamp_(-1.0, 1.0)
        # Clipped double Q-learning: bootstrap from the smaller target critic.
        q_next = self.critic_target_net.forward(pair(s2, a2))[0].view(2, size)
        target = torch.addcmul(r, 1.0 - terminal, q_next.amin(dim=0), value=cfg.gamma)
        # Both critics regress on the same target: the loss is the sum of the two MSEs, whose
        # gradient with respect to each Qᵢ is 2(Qᵢ − y)/B.
        q, inputs = self.critic_net.forward(pair(s, a))
        error = q.view(2, size) - target
        self.critic_net.backward(inputs, error.mul(2.0 / size).view(q.shape))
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
        q1, q1_inputs = self.q1_net.forward(torch.cat([s, action], dim=-1)[None])  # (1, B, 1)
        loss = -q1.mean()
        grad_q1 = torch.full_like(q1, -1.0 / q1.shape[1])
        grad_input = self.q1_net.backward(q1_inputs, grad_q1, weight_grads=False, input_grad=True)
        # through the tanh: grad · (1 − tanh²), in one op
        grad_pre = torch.ops.aten.tanh_backward(grad_input[0, :, s.shape[-1] :], action)
        if self.config.preact_penalty:  # optional: keep the actor out of tanh's flat tails
            weight = self.config.preact_penalty
            loss = loss + weight * pre_tanh.square().mean()
            grad_pre.add_(pre_tanh, alpha=2.0 * weight / pre_tanh.numel())
        self.actor_net.backward(actor_inputs, grad_pre)
        self.actor_step.step()
        return loss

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
        state = member_state(*self._parts(), self.updates)
        state["noise_rng"] = self.noise.get_state()
        return state

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        self.updates = load_member_state(*self._parts(), state)
        if "noise_rng" in state:  # a policy saved for acting only may leave it out
            self.noise.set_state(state["noise_rng"])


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

    def __init__(
        self,
        config: PolicyConfig,
        latent_dim: int,
        action_dim: int,
        decode: LatentDecoding,
        device,
        seeds: list[int],
    ):
        self.config, self.decode, self.device = config, decode, device
        self.action_dim, self.seeds = action_dim, list(seeds)
        self.members = [TD3Member(config, latent_dim, action_dim, device, s) for s in seeds]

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
        action_dim = rep.model.config.action_dim
        return cls(
            config,
            rep.latent_dim,
            action_dim,
            decoding_for(rep, config.latent_action_decoding),
            device,
            seeds,
        )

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
