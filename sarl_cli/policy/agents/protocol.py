"""What a latent agent provides to the training loop and the evaluator, and the helpers the
agents share: seed isolation, the member group, member states, fused optimizer steps.

Seed isolation holds by construction: a group's agent is a list of one-seed agents, and every
computation on a seed's numbers is a call on that seed's tensors only, with the shapes,
strides and 64-byte alignment it has when the seed runs alone (:func:`seed_parts`). A BLAS or
oneDNN kernel may choose its blocking, vector tails and reduction order from a call's shapes
(it does, differently on every CPU), but the calls a seed makes are the same calls whatever
group it is in, so they round alike. What the group shares is Python control flow and exact
data movement (slicing, stacking, copies), never arithmetic.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Protocol, TypeVar

import numpy as np
import torch
from torch import nn

from sarl_cli.actions import ActionSpace
from sarl_cli.checkpoint import under_prefix, with_prefix
from sarl_cli.errors import SarlError
from sarl_cli.repr.latent_decoding import BoxScaling, decoding_for


class Policy(Protocol):
    """What acts greedily on latent states for a group of seeds: every trained agent, the
    latent planner and SB3's policies. The evaluator and ``load_policy`` use nothing else.

    Every tensor carries a leading seed axis S: latents are (S, B, dim s̄). Member i's numbers
    depend on ``seeds[i]`` only, never on the other members: each member computes in calls
    of its own (tests hold a member to the same agent built for its seed alone, bit for bit).
    """

    #: Size of the actor's actions (None for agents that pick env actions directly).
    action_dim: int | None

    @classmethod
    def build(cls, config, rep, action_space: ActionSpace, device, seeds: list[int]) -> Policy:
        """The agent for ``config`` on representation ``rep`` acting in the env's
        ``action_space``, a member per seed, each initialised from its seed (refusing a
        representation it cannot use; the registry has already refused the wrong kind of
        actions)."""

    def greedy(self, latents: torch.Tensor) -> torch.Tensor:
        """The greedy outputs (S, B, ...) for latent states (S, B, dim s̄)."""

    def env_actions(self, latents: torch.Tensor, greedy: torch.Tensor) -> torch.Tensor:
        """The env actions of :meth:`greedy`'s outputs in latent states ``latents``: indices
        (S, B) int64 for discrete actions, (S, B, d) float32 vectors inside a box."""

    def member_state_dict(self, index: int) -> dict[str, torch.Tensor]:
        """Member ``index``'s state in the one-seed layout of a policy checkpoint."""

    def load_member_state_dicts(self, states: list[dict[str, torch.Tensor]]) -> None:
        """Every member's state at once (one per seed, as :meth:`member_state_dict` gave)."""


class Agent(Policy, Protocol):
    """A learner on latent states for a group of seeds, one member per seed: what the RL loop
    (:mod:`sarl_cli.policy.engine.loop`) knows of an algorithm. It acts (exploring or not),
    updates from replay batches (S, B, ...) and returns its metrics, and saves and loads each
    member's state; the loop writes ``action_dim`` into the checkpoint metadata.
    Registered in :data:`sarl_cli.policy.registry.ALGORITHMS`.
    """

    #: The replay action's (shape, dtype): ā (float32) or an env action index (int64).
    replay_action: tuple[tuple[int, ...], type]

    def act(self, latents: torch.Tensor, mode: str, rngs: list[np.random.Generator]):
        """``(stored_actions, env_actions)`` as numpy (S, ...) and (S,) or (S, d) for one
        latent state per seed (S, dim s̄); ``mode`` is ``random`` (the start steps),
        ``explore`` or ``greedy``. Member i draws from ``rngs[i]`` only."""

    def update(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """One gradient update of every member; returns its metrics, (S,) tensors."""


# -- seed isolation ----------------------------------------------------------------------------


#: The alignment of torch's CPU allocations, and so of every tensor a seed alone is handed.
ALIGNMENT = 64


def seed_parts(tensor: torch.Tensor) -> list[torch.Tensor]:
    """Each seed's part of an (S, ...) tensor as a tensor a seed alone could be handed:
    contiguous and 64-byte aligned, as a fresh allocation of torch's is. A part that already
    is (a contiguous row whose offset is a multiple of 64 bytes) is passed as a view, any
    other is copied: a view at another offset could make a kernel peel an unaligned head
    off, and round differently."""
    return [
        part
        if part.is_contiguous() and part.data_ptr() % ALIGNMENT == 0
        else part.clone(memory_format=torch.contiguous_format)
        for part in tensor.unbind(0)
    ]


def seed_batches(batch: dict[str, torch.Tensor]) -> list[dict[str, torch.Tensor]]:
    """A group's (S, B, ...) replay batch as one (B, ...) batch per seed (:func:`seed_parts`)."""
    parts = {name: seed_parts(value) for name, value in batch.items()}
    return [dict(zip(parts, row, strict=True)) for row in zip(*parts.values(), strict=True)]


M = TypeVar("M")


def per_seed(
    members: Sequence[M], call: Callable[..., torch.Tensor], *tensors: torch.Tensor
) -> torch.Tensor:
    """``call(member, *its parts)`` for every member on its own parts of the (S, ...)
    ``tensors``, the results stacked on a new seed axis."""
    parts = [seed_parts(t) for t in tensors]
    return torch.stack([call(m, *row) for m, *row in zip(members, *parts, strict=True)])


def stacked_metrics(metrics: list[dict[str, torch.Tensor]]) -> dict[str, torch.Tensor]:
    """The members' scalar metrics as (S,) tensors, name by name."""
    return {name: torch.stack([m[name] for m in metrics]) for name in metrics[0]}


class MemberGroup:
    """The group side of TD3 and DQN: ``members``, one one-seed agent per seed, each updated
    on its own row of the (S, B, ...) batch, their scalar metrics stacked to (S,) tensors,
    and each member's checkpoint state its own."""

    members: list

    def update(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """Every member's update, each on its own row of the batch."""
        parts = seed_batches(batch)
        return stacked_metrics([m.update(b) for m, b in zip(self.members, parts, strict=True)])

    def member_state_dict(self, index: int) -> dict[str, torch.Tensor]:
        return self.members[index].state_dict()

    def load_member_state_dicts(self, states: list[dict[str, torch.Tensor]]) -> None:
        for member, state in zip(self.members, states, strict=True):
            member.load_state_dict(state)


class DecodedActions(MemberGroup):
    """The group side of agents whose actors output ā ∈ [−1, 1]^dim ā, which ``decode`` (a
    :class:`~sarl_cli.repr.latent_decoding.LatentDecoding`) turns into env actions: TD3, SAC.
    Replay stores ā."""

    #: The one-seed member class, built as ``member(config, latent_dim, action_dim, device,
    #: seed)``.
    member: type

    def __init__(
        self,
        config,
        latent_dim: int,
        action_dim: int,
        decode: Callable[[torch.Tensor, torch.Tensor], torch.Tensor],
        device,
        seeds: list[int],
    ) -> None:
        self.config, self.decode, self.device = config, decode, device
        self.action_dim, self.seeds = action_dim, list(seeds)
        self.members = [self.member(config, latent_dim, action_dim, device, s) for s in seeds]

    @classmethod
    def in_latent_actions(cls, config, rep, device, seeds: list[int]):
        """The agent acting in ``rep``'s latent actions, decoded as
        ``config.latent_action_decoding`` says (the caller checks that ``rep`` has them)."""
        decode = decoding_for(rep, config.latent_action_decoding)
        return cls(config, rep.latent_dim, rep.model.config.action_dim, decode, device, seeds)

    @classmethod
    def in_env_box(cls, config, rep, action_space: ActionSpace, device, seeds: list[int]):
        """The agent acting in the env's box ``action_space``, rescaled to [−1, 1]^d."""
        if config.latent_action_decoding != "decoder":
            raise SarlError(
                f"{config.algo} has no latent actions to decode: leave latent_action_decoding"
            )
        decode = BoxScaling(action_space, device)
        return cls(config, rep.latent_dim, action_space.dim, decode, device, seeds)

    @property
    def replay_action(self) -> tuple[tuple[int, ...], type]:
        """Shape and dtype of the action a replay buffer stores: the latent action ā."""
        return (self.action_dim,), np.float32

    def env_actions(self, latents: torch.Tensor, greedy: torch.Tensor) -> torch.Tensor:
        """The env actions of latent actions (S, B, dim ā) in latent states (S, B, ·): indices
        (S, B), or (S, B, d) vectors in the env's box; each seed's decoded in a call of its
        own."""
        with torch.no_grad():
            return per_seed(self.members, lambda _, s, a: self.decode(s, a), latents, greedy)

    def decoded(self, latents: torch.Tensor, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(actions, env actions)`` of one float32 latent action (S, dim ā) per seed in the
        latent states (S, dim s̄): what :meth:`Agent.act` returns."""
        stored = torch.from_numpy(actions).to(self.device)[:, None, :]
        return actions, self.env_actions(latents[:, None, :], stored)[:, 0].cpu().numpy()


def seeded(build: Callable[[], nn.Module], seed: int) -> nn.Module:
    """``build()`` under ``torch.manual_seed(seed)`` (a member's initial weights are those of
    its seed, whatever else is built), without disturbing the global RNG."""
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        return build()


def noise_generator(seed: int, device) -> torch.Generator:
    """A torch generator for an agent's own noise (TD3's target smoothing), on a stream apart
    from the one that initialised its weights."""
    generator = torch.Generator(device=device)
    stream = np.random.SeedSequence([seed, NOISE_STREAM]).generate_state(1)[0]
    generator.manual_seed(int(stream))
    return generator


#: The SeedSequence key that sets an agent's noise generators apart from its seed's others.
NOISE_STREAM = 0x7D3


# -- one member's networks ---------------------------------------------------------------------


class SoftUpdate:
    """θ⁻ ← τ θ + (1 − τ) θ⁻ for every parameter, in one fused call.

    The parameter lists are built once: listing a module's parameters walks its submodules,
    which costs more than the fused update itself on networks this small.
    """

    def __init__(self, target: nn.Module, source: nn.Module) -> None:
        self.targets, self.sources = list(target.parameters()), list(source.parameters())

    def __call__(self, tau: float) -> None:
        with torch.no_grad():
            torch._foreach_lerp_(self.targets, self.sources, tau)


def flatten_state(state: dict) -> dict[str, torch.Tensor]:
    """Nested optimizer or module state as a flat name -> tensor map (weights-only files)."""
    flat = {}
    for key, value in state.items():
        if isinstance(value, dict):
            flat.update(with_prefix(str(key), flatten_state(value)))
        elif isinstance(value, torch.Tensor):
            flat[str(key)] = value
        else:
            flat[str(key)] = torch.tensor(value)
    return flat


def optimizer_state(optimizer: torch.optim.Optimizer) -> dict[str, torch.Tensor]:
    """Adam's per-parameter moments and steps, flattened (hyperparameters come from config)."""
    return flatten_state(optimizer.state_dict()["state"])


def load_optimizer_state(optimizer: torch.optim.Optimizer, flat: dict[str, torch.Tensor]) -> None:
    full = optimizer.state_dict()
    state: dict[int, dict[str, torch.Tensor]] = {}
    for name, value in flat.items():
        index, key = name.split(".", 1)
        state.setdefault(int(index), {})[key] = value
    full["state"] = state
    optimizer.load_state_dict(full)


def member_state(
    modules: dict[str, nn.Module],
    optimizers: dict[str, torch.optim.Optimizer],
    updates: int,
    noise: torch.Generator | None = None,
) -> dict[str, torch.Tensor]:
    """One member's flat state: ``name.<key>`` of each module, ``name_opt.<slot>.<field>`` of
    each module's optimizer, its update count and, where it draws noise of its own (TD3's
    target smoothing, SAC's sampling), that generator's position (copies, not the live
    tensors)."""
    state: dict[str, torch.Tensor] = {}
    for name, module in modules.items():
        state |= with_prefix(name, module.state_dict())
    for name, optimizer in optimizers.items():
        state |= with_prefix(f"{name}_opt", optimizer_state(optimizer))
    state = {key: value.detach().clone() for key, value in state.items()}
    state["updates"] = torch.tensor(updates)
    if noise is not None:
        state["noise_rng"] = noise.get_state()
    return state


def load_member_state(
    modules: dict[str, nn.Module],
    optimizers: dict[str, torch.optim.Optimizer],
    state: dict[str, torch.Tensor],
    noise: torch.Generator | None = None,
) -> int:
    """Inverse of :func:`member_state`; returns the update count. A policy saved for acting
    only may leave the optimizers and the noise stream out."""
    for name, module in modules.items():
        module.load_state_dict(under_prefix(name, state))
    for name, optimizer in optimizers.items():
        flat = under_prefix(f"{name}_opt", state)
        if flat:
            load_optimizer_state(optimizer, flat)
    if noise is not None and "noise_rng" in state:
        noise.set_state(state["noise_rng"])
    return int(state["updates"])


class FusedAdamStep:
    """``optimizer.step()`` of a fused torch Adam, without its per-call Python bookkeeping.

    On networks this small the bookkeeping (~0.2 ms) costs as much as the fused kernel itself,
    so this calls the same kernel, ``torch._fused_adam_``, on the optimizer's own state: the
    update is bitwise identical to ``optimizer.step()`` (a test checks it) and ``state_dict``
    keeps working. The state is created up front so that the first step takes this path too.
    Should a torch release change that private kernel, it falls back to ``optimizer.step()``.
    """

    def __init__(self, optimizer: torch.optim.Optimizer) -> None:
        (group,) = optimizer.param_groups
        self.optimizer = optimizer
        self.params = list(group["params"])
        self.fast = (
            hasattr(torch, "_fused_adam_")
            and group.get("fused", False)
            and not group["amsgrad"]
            and not group.get("decoupled_weight_decay", False)
        )
        for param in self.params:  # what torch's Adam creates on its first step
            optimizer.state.setdefault(
                param,
                {
                    "step": torch.zeros((), dtype=torch.float32, device=param.device),
                    "exp_avg": torch.zeros_like(param, memory_format=torch.preserve_format),
                    "exp_avg_sq": torch.zeros_like(param, memory_format=torch.preserve_format),
                },
            )
        self._ones: list[torch.Tensor] = []  # the step increments, a tensor per parameter

    def step(self) -> None:
        states = [self.optimizer.state[p] for p in self.params]
        if not self.fast or any(p.grad is None for p in self.params):
            self.optimizer.step()
            return
        group = self.optimizer.param_groups[0]
        steps = [s["step"] for s in states]
        if not self._ones:  # adding tensors, not a Python scalar, skips a slow foreach path
            self._ones = [torch.ones_like(steps[0])] * len(steps)
        torch._foreach_add_(steps, self._ones)
        try:
            torch._fused_adam_(
                self.params,
                [p.grad for p in self.params],
                [s["exp_avg"] for s in states],
                [s["exp_avg_sq"] for s in states],
                [],
                steps,
                amsgrad=False,
                lr=group["lr"],
                beta1=group["betas"][0],
                beta2=group["betas"][1],
                weight_decay=group["weight_decay"],
                eps=group["eps"],
                maximize=False,
            )
        except (TypeError, RuntimeError):  # the private kernel changed: use the public path
            torch._foreach_sub_(steps, self._ones)
            self.fast = False
            self.optimizer.step()
