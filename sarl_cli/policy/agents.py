"""What a latent agent provides to the training loop, and helpers shared by TD3 and DQN."""

from __future__ import annotations

from typing import Protocol

import numpy as np
import torch
from torch import nn

from sarl_cli.checkpoint import under_prefix, with_prefix


class Agent(Protocol):
    """A learner on latent states: acts, updates from replay batches, saves its state.

    Registered in :data:`sarl_cli.policy.registry.ALGORITHMS`; the training loop, the policy
    API and the tests use nothing else of an agent.
    """

    #: Latent-action size (None for agents acting on env actions) and the replay action's
    #: (shape, dtype).
    action_dim: int | None
    replay_action: tuple[tuple[int, ...], type]

    @classmethod
    def build(cls, config, rep, n_actions: int, device) -> Agent:
        """The agent for ``config`` on representation ``rep`` (refusing one it cannot use)."""

    def greedy(self, latents: torch.Tensor) -> torch.Tensor:
        """The greedy outputs for a batch of latent states (in the agent's action space)."""

    def env_actions(self, latents: torch.Tensor, greedy: torch.Tensor) -> torch.Tensor:
        """Env action indices of :meth:`greedy`'s outputs in latent states ``latents``."""

    def random_action(self, latent: np.ndarray, rng: np.random.Generator):
        """``(stored_action, env_action)`` of the random start-steps phase in ``latent``."""

    def act(self, latent: np.ndarray, explore: bool, rng: np.random.Generator):
        """``(stored_action, env_action)`` for one latent state, exploring or greedy."""

    def update(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """One gradient update; returns its metrics (tensors, read only when logged)."""

    def reference_update(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """The textbook form of :meth:`update` (autograd), its documentation and test oracle."""

    def state_dict(self) -> dict[str, torch.Tensor]: ...

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None: ...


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


class NumpyMLP:
    """Batch-of-one forward passes of a Linear/ReLU/Tanh stack in numpy, for acting.

    At batch size one torch's per-op dispatch dominates; numpy views of the module's own
    weights avoid it and see every in-place optimizer step and ``load_state_dict`` (both
    write into the same storage). CPU modules only.
    """

    def __init__(self, module: nn.Module) -> None:
        self.layers: list = []
        for leaf in (m for m in module.modules() if not list(m.children())):
            if isinstance(leaf, nn.Linear):
                self.layers.append((leaf.weight.detach().numpy().T, leaf.bias.detach().numpy()))
            elif isinstance(leaf, nn.ReLU | nn.Tanh):
                self.layers.append(np.tanh if isinstance(leaf, nn.Tanh) else _relu)
            elif isinstance(leaf, nn.Identity):
                continue
            else:
                raise TypeError(f"NumpyMLP cannot run {type(leaf).__name__}")

    def __call__(self, x: np.ndarray) -> np.ndarray:
        for layer in self.layers:
            x = layer(x) if callable(layer) else x @ layer[0] + layer[1]
        return x


def _relu(x: np.ndarray) -> np.ndarray:
    return np.maximum(x, 0.0)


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


def save_parts(modules: dict[str, nn.Module], optimizers: dict, updates: int) -> dict:
    """One flat tensor map of several modules, their optimizers and the update count."""
    state = {}
    for name, module in modules.items():
        state.update(with_prefix(name, module.state_dict()))
    for name, optimizer in optimizers.items():
        state.update(with_prefix(name, optimizer_state(optimizer)))
    state["updates"] = torch.tensor(updates)
    return state


def load_parts(state: dict, modules: dict[str, nn.Module], optimizers: dict) -> int:
    """Inverse of :func:`save_parts`; returns the update count. Optimizers are optional."""
    for name, module in modules.items():
        module.load_state_dict(under_prefix(name, state))
    for name, optimizer in optimizers.items():
        sub = under_prefix(name, state)
        if sub:
            load_optimizer_state(optimizer, sub)
    return int(state["updates"])


class FusedAdamStep:
    """``optimizer.step()`` of a fused torch Adam, without its per-call Python bookkeeping.

    On networks this small the bookkeeping (~0.2 ms) costs as much as the fused kernel itself,
    so this calls the same kernel, ``torch._fused_adam_``, on the optimizer's own state: the
    update is bitwise identical (a test checks it) and ``state_dict`` keeps working. Should a
    torch release change that private kernel, it falls back to ``optimizer.step()``.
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
        self._ones: list[torch.Tensor] = []  # the step increments, a tensor per parameter

    def step(self) -> None:
        states = [self.optimizer.state.get(p) for p in self.params]
        if not self.fast or not all(states):  # torch initialises the state on its first step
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
