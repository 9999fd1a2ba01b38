"""SAC on latent states (Haarnoja et al. 2018), with the automatic entropy temperature of
their second paper ("Soft Actor-Critic Algorithms and Applications").

A tanh-squashed Gaussian actor π(ā | s̄) over [−1, 1]^dim ā, twin critics with a Polyak target,
and a temperature α tuned so the policy's entropy tracks −dim ā. Its actions mean what TD3's
mean: latent actions decoded by the representation's δ_d where it has an action encoder
(argmax δ_d, or δ_d clipped into a box), else, on a box of continuous actions, the env's box
rescaled to [−1, 1]^d as ``td3-raw`` does. One :class:`SACMember` per seed, each computing in
calls of its own (:mod:`~sarl_cli.policy.agents.protocol`).
"""

from __future__ import annotations

import copy
import math
from typing import TYPE_CHECKING

import numpy as np
import torch
import torch.nn.functional as F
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

#: Bounds of the actor's log standard deviation (those of CleanRL's and DrQ-v2's SAC).
LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0


class GaussianActor(nn.Module):
    """s̄ ↦ (mean, log σ) of the Gaussian that tanh squashes into [−1, 1]^dim ā."""

    def __init__(self, latent_dim: int, action_dim: int, hidden: int) -> None:
        super().__init__()
        self.net = mlp(latent_dim, 2 * action_dim, (hidden, hidden))

    def forward(self, latent: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        mean, raw = self.net(latent).chunk(2, dim=-1)
        # log σ mapped smoothly into [LOG_STD_MIN, LOG_STD_MAX]
        log_std = LOG_STD_MIN + 0.5 * (LOG_STD_MAX - LOG_STD_MIN) * (torch.tanh(raw) + 1.0)
        return mean, log_std


def squashed_sample(
    mean: torch.Tensor, log_std: torch.Tensor, noise: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """ā = tanh(u), u = mean + σ·noise, and log π(ā | s̄) summed over ā's dimensions, with the
    change of variables of the tanh (Haarnoja et al. 2018, appendix C): log π(ā) = log N(u) −
    Σ log(1 − tanh²u), where log(1 − tanh²u) = 2(log 2 − u − softplus(−2u)), stably."""
    u = mean + log_std.exp() * noise
    gaussian = -0.5 * noise.square() - log_std - 0.5 * math.log(2.0 * math.pi)
    squash = 2.0 * (math.log(2.0) - u - F.softplus(-2.0 * u))
    return torch.tanh(u), (gaussian - squash).sum(dim=-1)


class Temperature(nn.Module):
    """log α, learned: α weighs the entropy bonus."""

    def __init__(self, initial: float) -> None:
        super().__init__()
        self.log_alpha = nn.Parameter(torch.tensor(math.log(initial)))


class SACMember:
    """One seed's SAC: a Gaussian actor, twin critics and their target, and the temperature.

    Batches are (B, ...) transitions of this seed alone; its own generator draws the actions
    the updates sample. Its losses are methods of their own (:meth:`critic_loss`,
    :meth:`actor_loss`), with autograd, as in TD3.
    """

    def __init__(
        self, config: PolicyConfig, latent_dim: int, action_dim: int, device, seed: int
    ) -> None:
        self.config = config
        self.actor = seeded(lambda: GaussianActor(latent_dim, action_dim, config.hidden), seed)
        self.actor = self.actor.to(device)
        self.critic = seeded(lambda: TwinCritic(latent_dim, action_dim, config.hidden), seed)
        self.critic = self.critic.to(device)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.temperature = Temperature(config.init_temperature).to(device)
        #: The entropy the temperature steers toward: −dim ā (Haarnoja et al.'s heuristic).
        self.target_entropy = -float(action_dim)
        self.noise = noise_generator(seed, device)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=config.lr, fused=True)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=config.lr, fused=True)
        self.temperature_opt = torch.optim.Adam(
            self.temperature.parameters(), lr=config.lr, fused=True
        )
        self.steps = {
            name: FusedAdamStep(opt)
            for name, opt in self._parts()[1].items()  # one fused kernel per optimizer step
        }
        self.actor_params = list(self.actor.parameters())
        self.critic_params = list(self.critic.parameters())
        self.temperature_params = list(self.temperature.parameters())
        self.sync_critic = SoftUpdate(self.critic_target, self.critic)
        self.updates = 0

    def _noise(self, like: torch.Tensor) -> torch.Tensor:
        """Standard normal noise shaped like ``like``, from this seed's generator."""
        return torch.randn(like.shape, generator=self.noise, device=like.device)

    def critic_loss(
        self, batch: dict[str, torch.Tensor], alpha: torch.Tensor, noise: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Σᵢ mean (Qᵢ(s̄, ā) − y)² against the soft target, and the current Q (2, B)."""
        s, a, r, s2 = batch["latent"], batch["action"], batch["reward"], batch["next_latent"]
        with torch.no_grad():
            # The soft target: the smaller target critic at ā' ~ π(· | s̄'), minus α log π(ā').
            next_action, next_log_pi = squashed_sample(*self.actor(s2), noise)
            next_q = self.critic_target(s2, next_action).min(dim=0).values
            soft_value = next_q - alpha * next_log_pi
            target_q = r + (1.0 - batch["terminal"]) * self.config.gamma * soft_value
        # Both critics regress on the soft target.
        current_q = self.critic(s, a)
        return (current_q - target_q).square().mean(dim=1).sum(), current_q

    def actor_loss(
        self, s: torch.Tensor, alpha: torch.Tensor, noise: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """mean α log π(ā | s̄) − min Q(s̄, ā) with ā reparameterised, and log π(ā | s̄)."""
        action, log_pi = squashed_sample(*self.actor(s), noise)
        return (alpha * log_pi - self.critic(s, action).min(dim=0).values).mean(), log_pi

    def update(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """One SAC update: the critics, then the actor, then the temperature, then the target."""
        s = batch["latent"]
        alpha = self.temperature.log_alpha.exp().detach()
        noise = self._noise(batch["action"])
        critic_loss, current_q = self.critic_loss(batch, alpha, noise)
        self._step("critic", critic_loss, self.critic_params)
        # The actor maximises the soft value; the critic only passes its gradient on to ā.
        actor_loss, log_pi = self.actor_loss(s, alpha, self._noise(batch["action"]))
        self._step("actor", actor_loss, self.actor_params)
        # The temperature rises when the entropy falls below its target, and falls above it.
        log_pi = log_pi.detach()
        temperature_loss = -(self.temperature.log_alpha * (log_pi + self.target_entropy)).mean()
        self._step("temperature", temperature_loss, self.temperature_params)
        self.sync_critic(self.config.tau)
        self.updates += 1
        return {
            "critic_loss": critic_loss.detach(),
            "actor_loss": actor_loss.detach(),
            "alpha": alpha,
            "entropy": -log_pi.mean(),
            "q_mean": current_q.detach().mean(),
        }

    def _step(self, name: str, loss: torch.Tensor, params: list[nn.Parameter]) -> None:
        """A fused Adam step of ``params`` on the gradient of ``loss`` with respect to them."""
        for param, grad in zip(params, torch.autograd.grad(loss, params), strict=True):
            param.grad = grad
        self.steps[name].step()

    def _parts(self) -> tuple[dict[str, nn.Module], dict[str, torch.optim.Optimizer]]:
        modules = {
            "actor": self.actor,
            "critic": self.critic,
            "critic_target": self.critic_target,
            "temperature": self.temperature,
        }
        optimizers = {
            "actor": self.actor_opt,
            "critic": self.critic_opt,
            "temperature": self.temperature_opt,
        }
        return modules, optimizers

    def state_dict(self) -> dict[str, torch.Tensor]:
        """The one-seed checkpoint layout: networks, temperature, their Adam moments, the
        update count and the sampling stream."""
        return member_state(*self._parts(), self.updates, self.noise)

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        self.updates = load_member_state(*self._parts(), state, self.noise)


class SAC(DecodedActions):
    """SAC for a group of seeds: a :class:`SACMember` per seed, each computing on its own.

    Args:
        config: hyperparameters (``init_temperature`` is SAC's own).
        latent_dim: size of s̄.
        action_dim: size of ā.
        decode: how ā becomes an env action in a latent state
            (:class:`~sarl_cli.repr.latent_decoding.LatentDecoding`).
        device: where the networks live.
        seeds: one member per seed, initialised (and its sampling stream drawn) from it.
    """

    member = SACMember

    @classmethod
    def build(
        cls,
        config: PolicyConfig,
        rep: Representation,
        action_space: ActionSpace,
        device,
        seeds: list[int],
    ) -> SAC:
        """SAC in ``rep``'s latent actions, or without an action encoder in the env's box."""
        if rep.has_action_encoder:
            return cls.in_latent_actions(config, rep, device, seeds)
        if action_space.is_discrete:
            raise SarlError(
                f"sac acts in a latent action space or a box; the {rep.method} representation "
                f"has no action encoder and the env has {action_space.describe()} (use sarl, "
                "jsae, jsae-c, oracle or random, or --algo dqn)"
            )
        return cls.in_env_box(config, rep, action_space, device, seeds)

    @torch.no_grad()
    def greedy(self, latents: torch.Tensor) -> torch.Tensor:
        """tanh of the mean action: the deterministic policy SAC is evaluated with."""
        return per_seed(self.members, lambda member, s: torch.tanh(member.actor(s)[0]), latents)

    def act(self, latents: torch.Tensor, mode: str, rngs: list[np.random.Generator]):
        """ā ~ π(· | s̄) when exploring (the Gaussian's noise from each seed's generator), its
        mean when greedy, or a uniformly random latent action in the start steps."""
        if mode == "random":
            actions = np.stack([r.uniform(-1.0, 1.0, self.action_dim) for r in rngs])
        elif mode == "greedy":
            actions = self.greedy(latents[:, None, :])[:, 0].cpu().numpy()
        else:
            with torch.no_grad():
                outputs = per_seed(
                    self.members, lambda m, s: torch.cat(m.actor(s), dim=-1), latents[:, None, :]
                )
            mean, log_std = np.split(outputs[:, 0].cpu().numpy(), 2, axis=-1)
            noise = np.stack([r.standard_normal(self.action_dim) for r in rngs])
            actions = np.tanh(mean + np.exp(log_std) * noise)
        return self.decoded(latents, actions.astype(np.float32))
