"""Hand-written backpropagation: the same gradients and the same updates as autograd."""

from __future__ import annotations

import copy

import pytest
import torch

from sarl_cli.policy.config import PolicyConfig
from sarl_cli.policy.dqn import DQN
from sarl_cli.policy.explicit_mlp import EnsembleLinear, ExplicitMLP
from sarl_cli.policy.td3 import TD3
from sarl_cli.torch_utils import mlp

CPU = torch.device("cpu")


def ensemble_mlp(members: int, sizes: tuple[int, ...]) -> torch.nn.Sequential:
    layers: list[torch.nn.Module] = []
    for i, (n_in, n_out) in enumerate(zip(sizes, sizes[1:], strict=False)):
        layers += [torch.nn.ReLU()] if i else []
        layers.append(EnsembleLinear(members, n_in, n_out))
    return torch.nn.Sequential(*layers)


@pytest.mark.parametrize(
    "module, x",
    [
        (mlp(7, 3, (16, 16)), torch.randn(9, 7)),
        (ensemble_mlp(2, (7, 16, 16, 1)), torch.randn(9, 7).expand(2, 9, 7)),
        (ensemble_mlp(3, (5, 8, 2)), torch.randn(3, 4, 5)),
    ],
    ids=["linear", "twin-shared-input", "ensemble"],
)
def test_forward_and_gradients_match_autograd(module, x):
    torch.manual_seed(0)
    explicit = ExplicitMLP(module)
    grad_out = torch.randn_like(module(x))
    x_leaf = x.detach().clone().requires_grad_(True)
    reference = copy.deepcopy(module)
    reference(x_leaf).backward(grad_out)

    out, inputs = explicit.forward(x)
    torch.testing.assert_close(out, reference(x))
    grad_x = explicit.backward(inputs, grad_out, input_grad=True)
    torch.testing.assert_close(grad_x, x_leaf.grad)
    for mine, theirs in zip(module.parameters(), reference.parameters(), strict=True):
        torch.testing.assert_close(mine.grad, theirs.grad)
    # gradients are overwritten, not accumulated, and come back after zero_grad(set_to_none)
    for reset in (False, True):
        if reset:
            module.zero_grad()
        explicit.backward(inputs, grad_out)
        for mine, theirs in zip(module.parameters(), reference.parameters(), strict=True):
            torch.testing.assert_close(mine.grad, theirs.grad)


def test_one_ensemble_member_gives_input_gradients_only():
    torch.manual_seed(0)
    module = ensemble_mlp(2, (6, 16, 1))
    member = ExplicitMLP(module, member=1)
    x = torch.randn(5, 6, requires_grad=True)
    out, inputs = member.forward(x.detach())
    expected = module(x.expand(2, 5, 6))[1]
    torch.testing.assert_close(out, expected)
    expected.sum().backward()
    grad_x = member.backward(inputs, torch.ones_like(out), weight_grads=False, input_grad=True)
    torch.testing.assert_close(grad_x, x.grad)
    with pytest.raises(TypeError, match="no weight gradients"):
        member.backward(inputs, torch.ones_like(out))


def test_unsupported_stacks_are_refused():
    with pytest.raises(TypeError, match="cannot run Tanh"):
        ExplicitMLP(torch.nn.Sequential(torch.nn.Linear(2, 2), torch.nn.Tanh()))
    with pytest.raises(TypeError, match="linear output"):
        ExplicitMLP(torch.nn.Sequential(torch.nn.Linear(2, 2), torch.nn.ReLU()))


def random_batch(latent_dim: int, action, size: int = 64) -> dict[str, torch.Tensor]:
    return {
        "latent": torch.randn(size, latent_dim),
        "action": action,
        "reward": -torch.rand(size),
        "next_latent": torch.randn(size, latent_dim),
        "terminal": (torch.rand(size) < 0.2).float(),
    }


def make_td3(preact_penalty: float) -> TD3:
    config = PolicyConfig(hidden=32, lr=1e-2, preact_penalty=preact_penalty)
    return TD3(config, 6, 3, torch.nn.Linear(3, 4), CPU)


@pytest.mark.parametrize(
    "make, action",
    [
        (lambda: make_td3(0.0), lambda: torch.rand(64, 3) * 2 - 1),
        (lambda: make_td3(0.3), lambda: torch.rand(64, 3) * 2 - 1),
        (
            lambda: DQN(PolicyConfig(algo="dqn", hidden=32, lr=1e-2), 6, 4, CPU),
            lambda: torch.randint(4, (64,)),
        ),
    ],
    ids=["td3", "td3-preact-penalty", "dqn"],
)
def test_agent_updates_follow_the_autograd_reference(make, action):
    """Ten updates through the explicit gradients move every network, targets included, as
    the agent's textbook ``reference_update`` does, and report the same metrics."""
    torch.manual_seed(0)
    agent = make()
    twin = copy.deepcopy(agent)
    before = copy.deepcopy(agent.state_dict())
    for step in range(10):
        batch = random_batch(6, action())
        torch.manual_seed(step)  # the same target-smoothing noise for both
        fast = agent.update(batch)
        torch.manual_seed(step)
        textbook = twin.reference_update(batch)
        assert fast.keys() == textbook.keys()
        for name in fast:
            torch.testing.assert_close(fast[name], textbook[name], rtol=1e-4, atol=1e-5)
    mine, theirs = agent.state_dict(), twin.state_dict()
    for name, value in before.items():
        if name.endswith((".step", "updates")):
            continue
        assert not torch.equal(mine[name], value), f"{name} did not move"
        torch.testing.assert_close(mine[name], theirs[name], rtol=1e-4, atol=1e-5, msg=name)
