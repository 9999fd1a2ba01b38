"""The agents' group side, for every learner: a member of a group moves as its seed's agent
alone does, bit for bit, and member states round-trip in the one-seed checkpoint layout."""

from __future__ import annotations

import copy

import pytest
import torch

from sarl_cli.policy.agents.dqn import DQN
from sarl_cli.policy.agents.networks import TwinCritic
from sarl_cli.policy.agents.sac import SAC
from sarl_cli.policy.agents.td3 import TD3
from sarl_cli.policy.config import PolicyConfig
from sarl_cli.repr.latent_decoding import ArgmaxDecoder

CPU = torch.device("cpu")
SEEDS = [3, 0, 7]
LATENT, LATENT_ACTION, ACTIONS = 6, 3, 4


def random_batch(action: torch.Tensor, size: int = 64) -> dict[str, torch.Tensor]:
    """A (seeds, size, ...) batch: one row of transitions per seed."""
    seeds = len(SEEDS)
    return {
        "latent": torch.randn(seeds, size, LATENT),
        "action": action,
        "reward": -torch.rand(seeds, size),
        "next_latent": torch.randn(seeds, size, LATENT),
        "terminal": (torch.rand(seeds, size) < 0.2).float(),
    }


def make(algo: str, seeds: list[int], **settings):
    config = PolicyConfig(algo=algo, hidden=32, lr=1e-2, **settings)
    if algo == "dqn":
        return DQN(config, LATENT, ACTIONS, CPU, seeds)
    cls = TD3 if algo == "td3" else SAC
    decode = ArgmaxDecoder(torch.nn.Linear(LATENT_ACTION, ACTIONS))
    return cls(config, LATENT, LATENT_ACTION, decode, CPU, seeds)


def actions(agent) -> torch.Tensor:
    if isinstance(agent, DQN):
        return torch.randint(ACTIONS, (len(SEEDS), 64))
    return torch.rand(len(SEEDS), 64, LATENT_ACTION) * 2 - 1


AGENTS = {
    "td3": ("td3", {}),
    "td3-preact-penalty": ("td3", {"preact_penalty": 0.3}),
    "sac": ("sac", {}),
    "dqn": ("dqn", {}),
    "double-dqn": ("dqn", {"double_q": True}),
}


@pytest.mark.parametrize("name", AGENTS)
def test_a_member_moves_as_its_seeds_agent_alone(name):
    """Ten group updates move every member's networks, targets and optimizer moments
    exactly as the same seed's agent alone moves on its row, with the same metrics."""
    torch.manual_seed(0)
    algo, settings = AGENTS[name]
    group = make(algo, SEEDS, **settings)
    alone = [make(algo, [seed], **settings) for seed in SEEDS]
    before = [copy.deepcopy(group.member_state_dict(i)) for i in range(len(SEEDS))]
    for i, agent in enumerate(alone):
        for name, value in agent.member_state_dict(0).items():
            assert torch.equal(value, before[i][name]), name
    for _ in range(10):
        batch = random_batch(actions(group))
        together = group.update(batch)
        for i, agent in enumerate(alone):
            own = agent.update({k: v[i : i + 1] for k, v in batch.items()})
            assert together.keys() == own.keys()
            for metric in together:
                assert torch.equal(together[metric][i : i + 1], own[metric]), metric
    for i, agent in enumerate(alone):
        mine, theirs = group.member_state_dict(i), agent.member_state_dict(0)
        assert mine.keys() == theirs.keys()
        for key, value in before[i].items():
            assert torch.equal(mine[key], theirs[key]), key
            if not key.endswith((".step", "updates", "noise_rng")):
                assert not torch.equal(mine[key], value), f"{key} did not move"


@pytest.mark.parametrize("algo", ["td3", "sac", "dqn"])
def test_member_states_round_trip_in_the_one_seed_layout(algo):
    """A member's checkpoint state has the one-seed layout (nn.Linear weights (out, in) for
    an actor or Q-network, the twin pair (2, in, out) for critics), and loading every
    member's state into a fresh group restores the group exactly."""
    group = make(algo, SEEDS)
    batch = random_batch(actions(group))
    for _ in range(4):
        group.update(batch)
    states = [group.member_state_dict(i) for i in range(len(SEEDS))]
    first = {"td3": "actor.0.0.weight", "sac": "actor.net.0.weight", "dqn": "q.0.weight"}[algo]
    assert states[0][first].shape == (32, LATENT)
    if algo != "dqn":
        assert states[0]["critic.net.0.weight"].shape == (2, LATENT + LATENT_ACTION, 32)
        assert states[0]["critic_opt.0.exp_avg"].shape == (2, LATENT + LATENT_ACTION, 32)
    fresh = make(algo, [11, 12, 13])
    fresh.load_member_state_dicts(states)
    for i in range(len(SEEDS)):
        for name, value in fresh.member_state_dict(i).items():
            assert torch.equal(value, states[i][name]), name
    torch.manual_seed(1)
    next_batch = random_batch(batch["action"])
    one, two = group.update(next_batch), fresh.update(next_batch)
    for name in one:
        assert torch.equal(one[name], two[name])


def test_q1_alone_is_the_first_of_the_twin_critics():
    critic = TwinCritic(LATENT, LATENT_ACTION, 32)
    latent, action = torch.randn(50, LATENT), torch.rand(50, LATENT_ACTION)
    torch.testing.assert_close(critic.q1(latent, action), critic(latent, action)[0])
