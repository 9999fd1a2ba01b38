"""TD3 in the latent action space (Fujimoto et al. 2018; the paper's §2.3 and §4.4).

The actor maps s̄ to ā ∈ [−1, 1]^dim ā; the env receives what the frozen action decoder δ_d of
the representation makes of it (:mod:`~sarl_cli.policy.latent_decoding`): argmax δ_d(ā) for
discrete actions, δ_d(ā) clipped into the env's box for continuous ones. The policy is learned
on latent actions only; ``td3-raw`` (:mod:`~sarl_cli.policy.td3_raw`) is this same TD3 with ā
mapped affinely onto the env's box instead.

One :class:`TD3` holds the networks of every seed of a group as ensemble members (a leading
seed axis), so S seeds update in the matrix products of one. :meth:`TD3.reference_update` is
the textbook update, written with autograd as in Fujimoto's ``TD3.py``: read it for the maths
(each seed's loss is its own; their sum only lets one backward pass serve all). :meth:`TD3.update`,
the one training runs, is a checked optimisation of it: the same gradients as explicit matrix
products (:mod:`explicit_mlp`), and a test holds the two to the same weights, targets and
optimizer moments over ten updates, member by member.
"""

from __future__ import annotations

import copy
from typing import TYPE_CHECKING

import numpy as np
import torch
from torch import nn

from sarl_cli.actions import ActionSpace
from sarl_cli.errors import SarlError
from sarl_cli.policy.agents import (
    FusedAdamStep,
    SeedSlices,
    SoftUpdate,
    ensemble_of,
    load_member_states,
    member_state,
    noise_generators,
    soft_update_params,
    stacked,
)
from sarl_cli.policy.config import PolicyConfig
from sarl_cli.policy.explicit_mlp import EnsembleLinear, ExplicitMLP
from sarl_cli.policy.latent_decoding import (
    ArgmaxDecoder,
    BoxDecoder,
    LatentDecoding,
    NearestCode,
)
from sarl_cli.torch_utils import mlp

if TYPE_CHECKING:
    from sarl_cli.repr.api import Representation


class TwinCritic(nn.Module):
    """Q₁(s̄, ā) and Q₂(s̄, ā) of every seed, each 2×hidden ReLU, evaluated together: members
    2i and 2i + 1 of the ensemble layers are seed i's pair."""

    def __init__(self, latent_dim: int, action_dim: int, hidden: int) -> None:
        super().__init__()
        self.net = nn.Sequential(
            EnsembleLinear(2, latent_dim + action_dim, hidden),
            nn.ReLU(),
            EnsembleLinear(2, hidden, hidden),
            nn.ReLU(),
            EnsembleLinear(2, hidden, 1),
        )

    @classmethod
    def of_seeds(cls, critics: list[TwinCritic]) -> TwinCritic:
        """One module holding the pairs of ``critics`` (one per seed), in order."""
        group = cls.__new__(cls)
        nn.Module.__init__(group)
        group.net = ensemble_of([critic.net for critic in critics])
        return group

    def forward(self, latent: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """(S, 2, B): [i, 0] is seed i's Q₁, [i, 1] its Q₂."""
        seeds, batch = latent.shape[:2]
        return self.net(_pairs(latent, action)).view(seeds, 2, batch)


class TD3:
    """Twin critics, delayed actor updates, target policy smoothing, for a group of seeds.

    Args:
        config: hyperparameters.
        latent_dim: size of s̄.
        action_dim: size of ā.
        decode: how ā becomes an env action in a latent state
            (:class:`~sarl_cli.policy.latent_decoding.LatentDecoding`), e.g. argmax δ_d(ā).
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
        hidden = (config.hidden,) * 2

        def actor() -> nn.Sequential:
            return nn.Sequential(mlp(latent_dim, action_dim, hidden), nn.Tanh())

        def critic() -> TwinCritic:
            return TwinCritic(latent_dim, action_dim, config.hidden)

        # Each seed's networks are drawn as they would be alone, then stacked as members.
        actors = stacked(actor, self.seeds)
        self.actor = nn.Sequential(ensemble_of([a[0] for a in actors]), nn.Tanh()).to(device)
        self.critic = TwinCritic.of_seeds(stacked(critic, self.seeds)).to(device)
        self.actor_target = copy.deepcopy(self.actor).requires_grad_(False)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.noise = noise_generators(self.seeds, device)
        # Fused Adam: one kernel per step instead of ~10 per tensor (3x faster on small nets).
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=config.lr, fused=True)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=config.lr, fused=True)
        self.critic_step = FusedAdamStep(self.critic_opt, len(self.seeds))
        self.actor_step = FusedAdamStep(self.actor_opt, len(self.seeds))
        self.sync_critic = SoftUpdate(self.critic_target, self.critic)
        self.sync_actor = SoftUpdate(self.actor_target, self.actor)
        # The same networks, differentiated by hand (see explicit_mlp); Q₁ alone for the actor.
        self.actor_net = ExplicitMLP(self.actor[0])
        self.actor_target_net = ExplicitMLP(self.actor_target[0])
        self.critic_net = ExplicitMLP(self.critic.net)
        self.critic_target_net = ExplicitMLP(self.critic_target.net)
        self.q1_net = ExplicitMLP(self.critic.net, members=slice(0, None, 2))
        self.updates = 0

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
        return cls(config, rep.latent_dim, action_dim, latent_decoding(config, rep), device, seeds)

    @property
    def replay_action(self) -> tuple[tuple[int, ...], type]:
        """Shape and dtype of the action a replay buffer stores: the latent action ā."""
        return (self.action_dim,), np.float32

    def env_actions(self, latents: torch.Tensor, greedy: torch.Tensor) -> torch.Tensor:
        """The env actions of latent actions (S, B, dim ā) in latent states (S, B, ·): indices
        (S, B), or (S, B, d) vectors in the env's box."""
        with torch.no_grad():
            flat = greedy.reshape(-1, self.action_dim)
            actions = self.decode(latents.reshape(len(flat), -1), flat)
        return actions.view(*greedy.shape[:-1], *actions.shape[1:])

    @torch.no_grad()
    def greedy(self, latents: torch.Tensor) -> torch.Tensor:
        return self.actor(latents)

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
        actions = actions.astype(np.float32)
        stored = torch.from_numpy(actions).to(self.device)[:, None, :]
        return actions, self.env_actions(latents[:, None, :], stored)[:, 0].cpu().numpy()

    def _target_noise(self, like: torch.Tensor) -> torch.Tensor:
        """Target smoothing noise (S, B, dim ā), seed i's rows from seed i's generator."""
        shape = like.shape[1:]
        noise = [torch.randn(shape, generator=g, device=like.device) for g in self.noise]
        return torch.stack(noise).mul_(self.config.target_noise)

    def reference_update(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """The textbook TD3 update with autograd and Adam (the paper's; :meth:`update`'s oracle).

        Batches are (S, B, ...), a row of B transitions per seed. The optional
        ``preact_penalty`` adds λ·mean(pre-tanh²) to the actor loss (0 = TD3).
        """
        cfg = self.config
        s, a, r, s2 = batch["latent"], batch["action"], batch["reward"], batch["next_latent"]
        with torch.no_grad():
            # Select the target policy's action and add clipped noise (target smoothing).
            noise = self._target_noise(a).clamp(-cfg.noise_clip, cfg.noise_clip)
            a2 = (self.actor_target(s2) + noise).clamp(-1.0, 1.0)
            # The target Q: the smaller of the two target critics (clipped double Q).
            target_q = self.critic_target(s2, a2).min(dim=1).values
            target_q = r + (1.0 - batch["terminal"]) * cfg.gamma * target_q
        # Current Q estimates, and the critic loss: both critics regress on the target.
        current_q = self.critic(s, a)  # (S, 2, B)
        critic_loss = (current_q - target_q[:, None]).square().mean(dim=2).sum(dim=1)
        self.critic_opt.zero_grad()
        critic_loss.sum().backward()  # seeds share no weights: each gets its own gradient
        self.critic_opt.step()
        self.updates += 1
        metrics = {"critic_loss": critic_loss.detach(), "q_mean": current_q.detach().mean((1, 2))}
        # Delayed policy updates: the actor maximises Q₁, then the targets follow.
        if self.updates % cfg.policy_delay == 0:
            pre_tanh = self.actor[0](s)
            actor_loss = -self.critic(s, torch.tanh(pre_tanh))[:, 0].mean(dim=1)
            actor_loss = actor_loss + cfg.preact_penalty * pre_tanh.square().mean(dim=(1, 2))
            self.actor_opt.zero_grad()
            actor_loss.sum().backward()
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
        seeds, size = r.shape
        # Target policy smoothing: clipped noise on the target actor's action.
        noise = self._target_noise(a).clamp_(-cfg.noise_clip, cfg.noise_clip)
        a2 = self.actor_target_net.forward(s2)[0].tanh_().add_(noise).clamp_(-1.0, 1.0)
        # Clipped double Q-learning: bootstrap from the smaller target critic.
        q_next = self.critic_target_net.forward(_pairs(s2, a2))[0].view(seeds, 2, size)
        target = torch.addcmul(r, 1.0 - terminal, q_next.amin(dim=1), value=cfg.gamma)
        # Both critics regress on the same target: each seed's loss is the sum of its two
        # MSEs, whose gradient with respect to each Qᵢ is 2(Qᵢ − y)/B.
        q, inputs = self.critic_net.forward(_pairs(s, a))
        error = q.view(seeds, 2, size) - target[:, None, :]
        self.critic_net.backward(inputs, error.mul(2.0 / size).view(q.shape))
        self.critic_step.step()
        self.updates += 1
        metrics = {
            "critic_loss": error.square().mean(dim=(1, 2)) * 2,
            "q_mean": q.view(seeds, -1).mean(dim=1),
        }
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
        q1, q1_inputs = self.q1_net.forward(torch.cat([s, action], dim=-1))  # (S, B, 1)
        loss = -q1.mean(dim=(1, 2))
        grad_q1 = torch.full_like(q1, -1.0 / q1.shape[1])
        grad_input = self.q1_net.backward(q1_inputs, grad_q1, weight_grads=False, input_grad=True)
        # through the tanh: grad · (1 − tanh²), in one op
        grad_pre = torch.ops.aten.tanh_backward(grad_input[..., s.shape[-1] :], action)
        if self.config.preact_penalty:  # optional: keep the actor out of tanh's flat tails
            weight = self.config.preact_penalty
            loss = loss + weight * pre_tanh.square().mean(dim=(1, 2))
            grad_pre.add_(pre_tanh, alpha=2.0 * weight / pre_tanh[0].numel())
        self.actor_net.backward(actor_inputs, grad_pre)
        self.actor_step.step()
        return loss

    def _parts(self) -> dict[str, SeedSlices]:
        return {
            "actor": SeedSlices(self.actor, 1, True, self.actor_opt),
            "critic": SeedSlices(self.critic, 2, False, self.critic_opt),
            "actor_target": SeedSlices(self.actor_target, 1, True),
            "critic_target": SeedSlices(self.critic_target, 2, False),
        }

    def member_state_dict(self, index: int) -> dict[str, torch.Tensor]:
        state = member_state(self._parts(), index, self.updates)
        state["noise_rng"] = self.noise[index].get_state()
        return state

    def load_member_state_dicts(self, states: list[dict[str, torch.Tensor]]) -> None:
        self.updates = load_member_states(self._parts(), states)
        for generator, state in zip(self.noise, states, strict=True):
            if "noise_rng" in state:  # a policy saved for acting only may leave it out
                generator.set_state(state["noise_rng"])


def latent_decoding(config: PolicyConfig, rep: Representation) -> LatentDecoding:
    """How ``config`` turns ā into an env action of ``rep``'s actions (one line where the
    setting does not apply to them)."""
    if not rep.action_space.is_discrete:
        if config.latent_action_decoding == "nearest-code":
            raise SarlError(
                "latent_action_decoding nearest-code picks among K discrete actions; "
                f"{rep.action_space.describe()} has no finite set of codes (use decoder)"
            )
        return BoxDecoder(rep)
    if config.latent_action_decoding == "nearest-code":
        return NearestCode(rep.model)
    return ArgmaxDecoder(rep.model.action_decoder)


def _pairs(latent: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
    """[s̄, ā] (S, B, in) as the (2S, B, in) input of every seed's twin critics."""
    inputs = torch.cat([latent, action], dim=-1)
    return inputs.repeat_interleave(2, dim=0)
