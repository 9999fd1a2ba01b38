"""One seed's update, eager autograd against ``torch.compile``: milliseconds per update and the
compile time, for TD3, SAC and DQN at sarl's sizes (batch 64, two hidden layers of 256).

Each agent's losses are its own methods (``critic_loss``, ``actor_loss``, ...); the compiled
variant replaces those methods of one member with their ``torch.compile`` and leaves the rest
of the update (noise draws, backward, the fused Adam step, the target averaging) as it is, so
both variants run the same maths and one seed's operands per call. Prints the median of
``--repeats`` timed blocks of ``--updates`` updates each, the ratio, and the machine.

    python benchmarks/compiled_update.py --updates 300 --repeats 5
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import torch

from sarl_cli.policy.agents.dqn import DQNMember
from sarl_cli.policy.agents.sac import SACMember
from sarl_cli.policy.agents.td3 import TD3Member
from sarl_cli.policy.config import PolicyConfig

sys.path.insert(0, str(Path(__file__).parent))
from machine import cpu_times, describe  # noqa: E402

LATENT_DIM, ACTION_DIM, N_ACTIONS, BATCH = 2, 2, 4, 64
#: Each agent's loss methods, the parts ``torch.compile`` takes.
LOSSES = {"td3": ("critic_loss", "actor_loss"), "sac": ("critic_loss", "actor_loss"),
          "dqn": ("q_loss",)}  # fmt: skip


def member(algo: str):
    config = PolicyConfig(algo=algo)
    if algo == "dqn":
        return DQNMember(config, LATENT_DIM, N_ACTIONS, torch.device("cpu"), seed=0)
    cls = TD3Member if algo == "td3" else SACMember
    return cls(config, LATENT_DIM, ACTION_DIM, torch.device("cpu"), seed=0)


def batch(algo: str) -> dict[str, torch.Tensor]:
    generator = torch.Generator().manual_seed(0)
    action = (
        torch.randint(N_ACTIONS, (BATCH,), generator=generator)
        if algo == "dqn"
        else torch.rand(BATCH, ACTION_DIM, generator=generator) * 2 - 1
    )
    return {
        "latent": torch.randn(BATCH, LATENT_DIM, generator=generator),
        "action": action,
        "reward": torch.randn(BATCH, generator=generator),
        "next_latent": torch.randn(BATCH, LATENT_DIM, generator=generator),
        "terminal": torch.zeros(BATCH),
    }


def ms_per_update(agent, data, updates: int) -> float:
    start = time.perf_counter()
    for _ in range(updates):
        agent.update(data)
    return (time.perf_counter() - start) / updates * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--updates", type=int, default=300, help="updates per timed block")
    parser.add_argument("--repeats", type=int, default=5, help="timed blocks per variant")
    args = parser.parse_args()
    torch.set_num_threads(1)  # as fit-policy runs its groups
    since = cpu_times()
    print(f"one member's update, batch {BATCH}, hidden 256; median of {args.repeats} blocks "
          f"of {args.updates} updates")  # fmt: skip
    print(f"{'algo':5s} {'eager ms':>9s} {'compiled ms':>12s} {'ratio':>6s} {'compile s':>10s}")
    for algo, losses in LOSSES.items():
        data = batch(algo)
        eager, compiled = member(algo), member(algo)
        started = time.perf_counter()
        for name in losses:
            setattr(compiled, name, torch.compile(getattr(compiled, name), dynamic=False))
        compiled.update(data)  # compiles forward and backward graphs
        compile_seconds = time.perf_counter() - started
        eager.update(data)
        times = {"eager": [], "compiled": []}
        for _ in range(args.repeats):  # alternating, so slow drifts hit both
            times["eager"].append(ms_per_update(eager, data, args.updates))
            times["compiled"].append(ms_per_update(compiled, data, args.updates))
        e, c = (statistics.median(times[k]) for k in ("eager", "compiled"))
        print(f"{algo:5s} {e:9.3f} {c:12.3f} {e / c:5.2f}x {compile_seconds:10.1f}", flush=True)
    print(describe(since))


if __name__ == "__main__":
    main()
