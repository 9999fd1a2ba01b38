"""A seed's agent computes alone what it computes among others, bit for bit: the check that
``test_seed_isolation.py`` runs in-process and, under emulated CPU paths, in subprocesses.

Run as a script it checks every agent at every group size and prints one line per case,
exiting 1 if any differs (``python tests/seed_isolation_check.py``).

Each seed's inputs (latents, replay batches, exploration draws) come from generators of its
own seed, so the seed under test is handed the same inputs alone and in any group; the
networks have the paper's sizes (dim s̄ 10, dim ā 5, 2×256, batch 64).
"""

from __future__ import annotations

import sys
from collections.abc import Callable

import numpy as np
import torch

from sarl_cli.actions import ActionSpace
from sarl_cli.policy.agents.dqn import DQN
from sarl_cli.policy.agents.td3 import TD3
from sarl_cli.policy.config import PolicyConfig
from sarl_cli.repr.latent_decoding import ArgmaxDecoder, BoxScaling
from sarl_cli.torch_utils import mlp

CPU = torch.device("cpu")
LATENT, LATENT_ACTION, K, BATCH, EVAL_ROWS, UPDATES = 10, 5, 8, 64, 3, 6
BOX = ActionSpace.box([-1.0, -2.0], [1.0, 0.5])


def _decoder() -> torch.nn.Module:
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(123)
        return mlp(LATENT_ACTION, K).requires_grad_(False)  # δ_d's shape


def _td3(decode) -> Callable[[list[int]], TD3]:
    return lambda seeds: TD3(PolicyConfig(algo="td3"), LATENT, LATENT_ACTION, decode, CPU, seeds)


def _td3_raw(seeds: list[int]) -> TD3:
    config = PolicyConfig(algo="td3-raw")
    return TD3(config, LATENT, BOX.dim, BoxScaling(BOX, CPU), CPU, seeds)


def _dqn(double_q: bool) -> Callable[[list[int]], DQN]:
    return lambda seeds: DQN(PolicyConfig(algo="dqn", double_q=double_q), LATENT, K, CPU, seeds)


#: Each agent the engine trains, as a builder of a group from its seeds, and its replay
#: actions (latent actions in [−1, 1]^d, or indices).
AGENTS: dict[str, tuple[Callable, int | None]] = {
    "td3": (_td3(ArgmaxDecoder(_decoder())), LATENT_ACTION),
    "td3-raw-box": (_td3_raw, BOX.dim),
    "dqn": (_dqn(False), None),
    "double-dqn": (_dqn(True), None),
}

#: Groups the seed under test (3) runs in, at other positions: first, inside, last.
GROUPS = {1: [3], 3: [3, 0, 1], 8: list(range(8)), 10: [9, 8, 7, 6, 5, 4, 2, 1, 0, 3]}
SEED = 3


def seed_inputs(seed: int, action_dim: int | None) -> dict[str, list[torch.Tensor]]:
    """Everything a seed is handed in the check, drawn from its own seed."""
    g = torch.Generator().manual_seed(seed)

    def batch():
        actions = (
            torch.randint(K, (BATCH,), generator=g)
            if action_dim is None
            else torch.rand(BATCH, action_dim, generator=g) * 2 - 1
        )
        return {
            "latent": torch.randn(BATCH, LATENT, generator=g),
            "action": actions,
            "reward": -torch.rand(BATCH, generator=g),
            "next_latent": torch.randn(BATCH, LATENT, generator=g),
            "terminal": (torch.rand(BATCH, generator=g) < 0.1).float(),
        }

    return {
        "act": [torch.randn(LATENT, generator=g) for _ in range(UPDATES)],
        "eval": [torch.randn(EVAL_ROWS, LATENT, generator=g) for _ in range(UPDATES)],
        "batches": [batch() for _ in range(UPDATES)],
    }


def trace(name: str, seeds: list[int]) -> list[torch.Tensor]:
    """Everything seed :data:`SEED` computes in a group of ``seeds``: its acting, exploring
    and greedy-evaluation outputs, its update metrics, then its whole state."""
    build, action_dim = AGENTS[name]
    agent = build(seeds)
    inputs = [seed_inputs(s, action_dim) for s in seeds]
    me = seeds.index(SEED)
    rngs = [np.random.default_rng(s) for s in seeds]
    out: list[torch.Tensor] = []
    for step in range(UPDATES):
        latents = torch.stack([i["act"][step] for i in inputs])
        stored, sent = agent.act(latents, "explore", rngs)
        out += [torch.as_tensor(stored[me]), torch.as_tensor(sent[me])]
        evals = torch.stack([i["eval"][step] for i in inputs])
        greedy = agent.greedy(evals)
        out += [greedy[me], agent.env_actions(evals, greedy)[me]]
        batch = {
            k: torch.stack([i["batches"][step][k] for i in inputs]) for k in inputs[0]["batches"][0]
        }
        out += [value[me] for _, value in sorted(agent.update(batch).items())]
    out += [value for _, value in sorted(agent.member_state_dict(me).items())]
    return out


def differences(name: str, size: int) -> int:
    """How many traced tensors of the seed differ between alone and a group of ``size``."""
    alone, among = trace(name, GROUPS[1]), trace(name, GROUPS[size])
    if len(alone) != len(among):
        return max(len(alone), len(among))
    return sum(not torch.equal(a, b) for a, b in zip(alone, among, strict=True))


def main() -> int:
    torch.set_num_threads(1)  # as the policy engine runs
    failed = 0
    for name in AGENTS:
        for size in GROUPS:
            if size == 1:
                continue
            differ = differences(name, size)
            failed += bool(differ)
            print(
                f"{name} alone vs {size} seeds: {'identical' if not differ else f'{differ} differ'}"
            )
    print(f"cpu capability {torch.backends.cpu.get_cpu_capability()}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
