"""Hand-written backpropagation: the same gradients and the same updates as autograd."""

from __future__ import annotations

import copy

import pytest
import torch

from sarl_cli.policy.agents.dqn import DQN
from sarl_cli.policy.agents.explicit_mlp import ExplicitMLP
from sarl_cli.policy.agents.networks import EnsembleLinear
from sarl_cli.policy.agents.td3 import TD3
from sarl_cli.policy.config import PolicyConfig
from sarl_cli.repr.latent_decoding import ArgmaxDecoder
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


def test_a_subset_of_members_gives_input_gradients_only():
    """Every second member (each seed's first critic) as a strided view: its outputs and input
    gradients are those members' own, and it refuses to write weight gradients."""
    torch.manual_seed(0)
    module = ensemble_mlp(4, (6, 16, 1))
    firsts = ExplicitMLP(module, members=slice(0, None, 2))
    x = torch.randn(2, 5, 6, requires_grad=True)
    out, inputs = firsts.forward(x.detach())
    expected = module(x.repeat_interleave(2, dim=0))[0::2]
    torch.testing.assert_close(out, expected)
    expected.sum().backward()
    grad_x = firsts.backward(inputs, torch.ones_like(out), weight_grads=False, input_grad=True)
    torch.testing.assert_close(grad_x, x.grad)
    with pytest.raises(TypeError, match="no weight gradients"):
        firsts.backward(inputs, torch.ones_like(out))


def test_unsupported_stacks_are_refused():
    with pytest.raises(TypeError, match="cannot run Tanh"):
        ExplicitMLP(torch.nn.Sequential(torch.nn.Linear(2, 2), torch.nn.Tanh()))
    with pytest.raises(TypeError, match="linear output"):
        ExplicitMLP(torch.nn.Sequential(torch.nn.Linear(2, 2), torch.nn.ReLU()))


SEEDS = [3, 0, 7]


def random_batch(latent_dim: int, action, size: int = 64) -> dict[str, torch.Tensor]:
    """A (seeds, size, ...) batch: one row of transitions per seed."""
    seeds = len(SEEDS)
    return {
        "latent": torch.randn(seeds, size, latent_dim),
        "action": action,
        "reward": -torch.rand(seeds, size),
        "next_latent": torch.randn(seeds, size, latent_dim),
        "terminal": (torch.rand(seeds, size) < 0.2).float(),
    }


def make_td3(preact_penalty: float, seeds: list[int]) -> TD3:
    config = PolicyConfig(hidden=32, lr=1e-2, preact_penalty=preact_penalty)
    return TD3(config, 6, 3, ArgmaxDecoder(torch.nn.Linear(3, 4)), CPU, seeds)


def make_dqn(seeds: list[int], double_q: bool = False) -> DQN:
    config = PolicyConfig(algo="dqn", hidden=32, lr=1e-2, double_q=double_q)
    return DQN(config, 6, 4, CPU, seeds)


@pytest.mark.parametrize(
    "make, action",
    [
        (lambda seeds: make_td3(0.0, seeds), lambda: torch.rand(len(SEEDS), 64, 3) * 2 - 1),
        (lambda seeds: make_td3(0.3, seeds), lambda: torch.rand(len(SEEDS), 64, 3) * 2 - 1),
        (make_dqn, lambda: torch.randint(4, (len(SEEDS), 64))),
        (lambda seeds: make_dqn(seeds, True), lambda: torch.randint(4, (len(SEEDS), 64))),
    ],
    ids=["td3", "td3-preact-penalty", "dqn", "double-dqn"],
)
def test_agent_updates_follow_the_autograd_reference(make, action):
    """Ten batched updates of a group of seeds move every member's networks, targets
    included, as each seed's own agent moves under the textbook ``reference_update``, with
    the same metrics; and the group's member starts from the weights of its seed alone."""
    torch.manual_seed(0)
    group = make(SEEDS)
    alone = [make([seed]) for seed in SEEDS]
    before = [copy.deepcopy(group.member_state_dict(i)) for i in range(len(SEEDS))]
    for i, agent in enumerate(alone):
        for name, value in agent.member_state_dict(0).items():
            assert torch.equal(value, before[i][name]), name
    for _ in range(10):
        batch = random_batch(6, action())
        fast = group.update(batch)
        for i, agent in enumerate(alone):
            textbook = agent.reference_update({k: v[i : i + 1] for k, v in batch.items()})
            assert fast.keys() == textbook.keys()
            for name in fast:
                torch.testing.assert_close(
                    fast[name][i : i + 1], textbook[name], rtol=1e-4, atol=1e-5
                )
    for i, agent in enumerate(alone):
        mine, theirs = group.member_state_dict(i), agent.member_state_dict(0)
        assert mine.keys() == theirs.keys()
        for name, value in before[i].items():
            if name.endswith((".step", "updates", "noise_rng")):
                continue
            assert not torch.equal(mine[name], value), f"{name} did not move"
            torch.testing.assert_close(mine[name], theirs[name], rtol=1e-4, atol=1e-5, msg=name)
        assert torch.equal(
            mine.get("noise_rng", torch.zeros(1)), theirs.get("noise_rng", torch.zeros(1))
        )


@pytest.mark.parametrize("make", [lambda seeds: make_td3(0.0, seeds), make_dqn], ids=["td3", "dqn"])
def test_member_states_round_trip_in_the_one_seed_layout(make):
    """A member's checkpoint state has the one-seed layout (nn.Linear weights (out, in) for
    an actor or Q-network, the twin pair (2, in, out) for critics), and loading every
    member's state into a fresh group restores the group exactly."""
    group = make(SEEDS)
    batch = random_batch(
        6,
        torch.rand(len(SEEDS), 64, 3) * 2 - 1
        if isinstance(group, TD3)
        else torch.randint(4, (len(SEEDS), 64)),
    )
    for _ in range(4):
        group.update(batch)
    states = [group.member_state_dict(i) for i in range(len(SEEDS))]
    first = "actor.0.0.weight" if isinstance(group, TD3) else "q.0.weight"
    assert states[0][first].shape == (32, 6)
    if isinstance(group, TD3):
        assert states[0]["critic.net.0.weight"].shape == (2, 9, 32)
        assert states[0]["critic_opt.0.exp_avg"].shape == (2, 9, 32)
    fresh = make([11, 12, 13])
    fresh.load_member_state_dicts(states)
    for i in range(len(SEEDS)):
        for name, value in fresh.member_state_dict(i).items():
            assert torch.equal(value, states[i][name]), name
    torch.manual_seed(1)
    next_batch = random_batch(6, batch["action"])
    one, two = group.update(next_batch), fresh.update(next_batch)
    for name in one:
        assert torch.equal(one[name], two[name])
