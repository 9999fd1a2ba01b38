"""What a latent agent provides to the training loop, and helpers shared by TD3 and DQN."""

from __future__ import annotations

import copy
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import torch
from torch import nn

from sarl_cli.actions import ActionSpace
from sarl_cli.checkpoint import under_prefix, with_prefix
from sarl_cli.policy.explicit_mlp import EnsembleLinear


class Agent(Protocol):
    """A learner on latent states for a group of seeds: one member per seed, batched.

    Every tensor carries a leading seed axis S: latents are (S, B, dim s̄), replay batches
    (S, B, ...), update metrics (S,). Member i's numbers depend on ``seeds[i]`` only, never on
    the other members (tests hold a member to the same agent built for its seed alone).
    Registered in :data:`sarl_cli.policy.registry.ALGORITHMS`; the training loop, the policy
    API and the tests use nothing else of an agent.
    """

    #: Size of the actor's actions (None for agents that pick env actions directly) and the
    #: replay action's (shape, dtype).
    action_dim: int | None
    replay_action: tuple[tuple[int, ...], type]

    @classmethod
    def build(cls, config, rep, action_space: ActionSpace, device, seeds: list[int]) -> Agent:
        """The agent for ``config`` on representation ``rep`` acting in the env's
        ``action_space``, a member per seed, each initialised from its seed (refusing a
        representation it cannot use; the registry has already refused the wrong kind of
        actions)."""

    def greedy(self, latents: torch.Tensor) -> torch.Tensor:
        """The greedy outputs (S, B, ...) for latent states (S, B, dim s̄)."""

    def env_actions(self, latents: torch.Tensor, greedy: torch.Tensor) -> torch.Tensor:
        """The env actions of :meth:`greedy`'s outputs in latent states ``latents``: indices
        (S, B) int64 for discrete actions, (S, B, d) float32 vectors inside a box."""

    def act(self, latents: torch.Tensor, mode: str, rngs: list[np.random.Generator]):
        """``(stored_actions, env_actions)`` as numpy (S, ...) and (S,) or (S, d) for one
        latent state per seed (S, dim s̄); ``mode`` is ``random`` (the start steps),
        ``explore`` or ``greedy``. Member i draws from ``rngs[i]`` only."""

    def update(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """One gradient update of every member; returns its metrics, (S,) tensors."""

    def reference_update(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """The textbook form of :meth:`update` (autograd), its documentation and test oracle."""

    def member_state_dict(self, index: int) -> dict[str, torch.Tensor]:
        """Member ``index``'s state in the one-seed layout of a policy checkpoint."""

    def load_member_state_dicts(self, states: list[dict[str, torch.Tensor]]) -> None:
        """Every member's state at once (one per seed, as :meth:`member_state_dict` gave)."""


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


@torch.no_grad()
def soft_update_params(source: nn.Module, target: nn.Module, tau: float) -> None:
    """θ⁻ ← τ θ + (1 − τ) θ⁻, parameter by parameter (the readable form of SoftUpdate)."""
    for param, target_param in zip(source.parameters(), target.parameters(), strict=True):
        target_param.lerp_(param, tau)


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


class FusedAdamStep:
    """``optimizer.step()`` of a fused torch Adam, without its per-call Python bookkeeping, and
    with each seed's part of every parameter as a tensor of its own.

    On networks this small the bookkeeping (~0.2 ms) costs as much as the fused kernel itself,
    so this calls the same kernel, ``torch._fused_adam_``, on the optimizer's own state: the
    update is bitwise identical to ``optimizer.step()`` (a test checks it) and ``state_dict``
    keeps working. The kernel treats the last elements of a tensor apart from the rest (its
    vector loop's tail), so on a whole ensemble parameter a seed's last-layer bias would be
    rounded differently among other seeds than alone; handing it each seed's contiguous block
    (``blocks`` per parameter, split along the member axis) gives every seed the bits it gets
    alone. The state is created up front so that the first step takes this path too. Should a
    torch release change that private kernel, it falls back to ``optimizer.step()``.
    """

    def __init__(self, optimizer: torch.optim.Optimizer, blocks: int = 1) -> None:
        (group,) = optimizer.param_groups
        self.optimizer, self.blocks = optimizer, blocks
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
        self._views: tuple = ()  # the kernel's tensor lists, and what they were cut from

    def _blocks(self, tensor: torch.Tensor) -> list[torch.Tensor]:
        return list(tensor.view(self.blocks, -1).unbind(0))

    def _kernel_lists(self, states: list[dict]) -> tuple[list, ...]:
        """Params, grads, moments and steps cut into seed blocks, rebuilt only when the
        optimizer's state or a gradient buffer was replaced (a load, a ``zero_grad``)."""
        sources = [t for p, s in zip(self.params, states, strict=True) for t in _sources(p, s)]
        if not self._views or any(a is not b for a, b in zip(self._views[0], sources, strict=True)):
            lists: tuple[list, ...] = ([], [], [], [], [])
            for param, state in zip(self.params, states, strict=True):
                for i, tensor in enumerate((param, *_sources(param, state))):
                    lists[i].extend(self._blocks(tensor))
                lists[4].extend([state["step"]] * self.blocks)
            self._views = (sources, lists)
        return self._views[1]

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
        params, grads, exp_avgs, exp_avg_sqs, block_steps = self._kernel_lists(states)
        try:
            torch._fused_adam_(
                params,
                grads,
                exp_avgs,
                exp_avg_sqs,
                [],
                block_steps,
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


def _sources(param: torch.Tensor, state: dict) -> tuple[torch.Tensor, ...]:
    """What Adam reads besides the parameter: its gradient and its two moments."""
    return param.grad, state["exp_avg"], state["exp_avg_sq"]


@dataclass(frozen=True)
class SeedSlices:
    """Where one seed's part of a module lies in the group's ensemble module, and how its
    one-seed checkpoint lays it out.

    Attributes:
        module: the group's module (its ensemble layers hold ``per_seed`` members per seed).
        per_seed: members per seed (1 for an actor or a Q-network, 2 for twin critics).
        as_linear: the one-seed layout is ``nn.Linear``'s (weight (out, in), bias (out,)),
            as for a one-member network; otherwise the ensemble's own (per_seed, in, out).
        optimizer: the module's optimizer, whose moments are laid out like its parameters.
    """

    module: nn.Module
    per_seed: int
    as_linear: bool
    optimizer: torch.optim.Optimizer | None = None

    def seed_part(self, key: str, tensor: torch.Tensor, index: int) -> torch.Tensor:
        """Seed ``index``'s part of a parameter-shaped tensor, in the one-seed layout."""
        if tensor.dim() == 0:  # Adam's step count: the same for every seed of a group
            return tensor.clone()
        part = tensor[index * self.per_seed : (index + 1) * self.per_seed]
        if self.as_linear:
            part = part[0, 0] if key.endswith("bias") else part[0].T
        return part.clone()

    def group_tensor(self, key: str, parts: list[torch.Tensor]) -> torch.Tensor:
        """The inverse of :meth:`seed_part` over every seed of the group, in order."""
        if parts[0].dim() == 0:
            return parts[0].clone()
        if self.as_linear:
            parts = [p[None, None] if key.endswith("bias") else p.T[None] for p in parts]
        return torch.cat(parts).contiguous()

    def param_keys(self) -> list[str]:
        """The module's parameter names in the optimizer's order."""
        return [name for name, _ in self.module.named_parameters()]


def member_state(parts: dict[str, SeedSlices], index: int, updates: int) -> dict:
    """One seed's flat state (modules and optimizers) from the group's ensembles."""
    state: dict[str, torch.Tensor] = {}
    for name, part in parts.items():
        for key, value in part.module.state_dict().items():
            state[f"{name}.{key}"] = part.seed_part(key, value, index)
        if part.optimizer is not None:
            keys = part.param_keys()
            for flat, value in optimizer_state(part.optimizer).items():
                slot, field = flat.split(".", 1)
                state[f"{name}_opt.{flat}"] = part.seed_part(keys[int(slot)], value, index)
    state["updates"] = torch.tensor(updates)
    return state


def load_member_states(parts: dict[str, SeedSlices], states: list[dict]) -> int:
    """Inverse of :func:`member_state` for every seed at once; returns the update count."""
    for name, part in parts.items():
        module_state = {
            key: part.group_tensor(key, [s[f"{name}.{key}"] for s in states])
            for key in part.module.state_dict()
        }
        part.module.load_state_dict(module_state)
        if part.optimizer is not None:
            keys = part.param_keys()
            flats = [under_prefix(f"{name}_opt", s) for s in states]
            merged = {
                flat: part.group_tensor(keys[int(flat.split(".", 1)[0])], [f[flat] for f in flats])
                for flat in flats[0]
            }
            if merged:
                load_optimizer_state(part.optimizer, merged)
    counts = {int(s["updates"]) for s in states}
    if len(counts) != 1:
        raise ValueError(f"the seeds of one group have made different numbers of updates: {counts}")
    return counts.pop()


def stacked(build: Callable[[], nn.Module], seeds: list[int]) -> list[nn.Module]:
    """``build()`` once per seed, each under ``torch.manual_seed(seed)`` (so a member's initial
    weights are those of its seed alone), without disturbing the global RNG."""
    modules = []
    for seed in seeds:
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed)
            modules.append(build())
    return modules


def ensemble_of(networks: list[nn.Sequential]) -> nn.Sequential:
    """One Sequential whose linear layers hold every network's layers as members, in order:
    the networks (``nn.Linear`` or ``EnsembleLinear`` stacks of one shape) side by side."""
    layers = []
    for position, layer in enumerate(networks[0]):
        if isinstance(layer, nn.Linear | EnsembleLinear):
            layers.append(EnsembleLinear.stack([net[position] for net in networks]))
        else:
            layers.append(copy.deepcopy(layer))
    return nn.Sequential(*layers)


def noise_generators(seeds: list[int], device) -> list[torch.Generator]:
    """One torch generator per seed for an agent's own noise (TD3's target smoothing), on a
    stream apart from the one that initialised its weights."""
    generators = []
    for seed in seeds:
        generator = torch.Generator(device=device)
        stream = np.random.SeedSequence([seed, NOISE_STREAM]).generate_state(1)[0]
        generator.manual_seed(int(stream))
        generators.append(generator)
    return generators


#: The SeedSequence key that sets an agent's noise generators apart from its seed's others.
NOISE_STREAM = 0x7D3
