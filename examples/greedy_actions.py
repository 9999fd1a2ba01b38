"""What a trained policy does greedily: each episode's outcome, its action counts, and the
actions it ends on, from the fixed starts of the run's own evaluations.

A policy whose evaluations time out often loops; its last actions show the loop. On robot8,
forward then backward (and each arc then its reverse) returns the robot exactly to its pose,
so a looping greedy policy alternates two actions in place:

    python examples/greedy_actions.py \
        runs/reproduce-robot/runs/policy/robot8-dqn-oracle/seed-4/checkpoint.pt

``--epsilon 0.05`` plays the same starts ε-greedily (uniform random actions with probability
ε, as DQN's evaluations in Mnih et al. 2015, and as ``--set eval_epsilon=0.05`` evaluates):
whether a policy fails by such a loop, which a random action breaks, or by not knowing the
way. Several checkpoints print one table each and
their success over all episodes.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from sarl_cli.policy.replay_evaluation import greedy_episodes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoints", type=Path, nargs="+", help="policy seeds' checkpoint.pt")
    parser.add_argument("--episodes", type=int, default=5, help="episodes to play per policy")
    parser.add_argument(
        "--epsilon", type=float, default=0.0, help="probability of a random action (0: greedy)"
    )
    args = parser.parse_args()
    successes = []
    for checkpoint in args.checkpoints:
        print(f"\n{checkpoint}")
        print("| episode | length | return | success | action counts | last actions |")
        print("|---|---|---|---|---|---|")
        for k, e in enumerate(greedy_episodes(checkpoint, args.episodes, args.epsilon)):
            counts = ", ".join(f"{a}: {n}" for a, n in sorted(e["counts"].items()))
            tail = " ".join(map(str, e["tail"]))
            print(
                f"| {k} | {e['length']} | {e['return']:.2f} | {e['success']} | {counts} | {tail} |"
            )
            successes.append(e["success"])
    rate = np.mean(successes)
    print(f"\nsuccess at ε = {args.epsilon:g}: {rate:.2f} over {len(successes)} episodes")


if __name__ == "__main__":
    main()
