"""What a trained policy does greedily: each episode's outcome, its action counts, and the
actions it ends on, from the fixed starts of the run's own evaluations.

A policy whose evaluations time out often loops; its last actions show the loop. On robot8,
forward then backward (and each arc then its reverse) returns the robot exactly to its pose,
so a looping greedy policy alternates two actions in place:

    python examples/greedy_actions.py \
        runs/reproduce-robot/runs/policy/robot8-dqn-oracle/seed-4/checkpoint.pt
"""

from __future__ import annotations

import argparse
from collections import Counter
from pathlib import Path

from sarl_cli.envs.third_party import ObsSpec, make_env
from sarl_cli.policy.api import load_policy
from sarl_cli.policy.evaluation import start_seed

TAIL = 12  # last actions shown per episode


def greedy_episodes(checkpoint: Path, episodes: int) -> list[dict]:
    """Per episode from the evaluation's starts: length, return, success, action counts and
    the last :data:`TAIL` actions."""
    policy = load_policy(checkpoint)
    if not policy.action_space.is_discrete:
        raise SystemExit(f"{checkpoint} acts in a box of continuous actions: nothing to count")
    meta = policy.metadata
    env = make_env(meta["env_id"], meta["env_kwargs"], ObsSpec.from_attrs(meta["env_obs"]))
    played = []
    for episode in range(episodes):
        obs, info = env.reset(seed=start_seed(meta["seed"], episode))
        actions, total, done = [], 0.0, False
        while not done:
            action = policy.act(obs, info.get("state"))
            obs, reward, terminated, truncated, info = env.step(action)
            actions.append(int(action))
            total, done = total + float(reward), terminated or truncated
        played.append(
            {
                "length": len(actions),
                "return": total,
                "success": bool(info.get("is_success", False)),
                "counts": Counter(actions),
                "tail": actions[-TAIL:],
            }
        )
    env.close()
    return played


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoint", type=Path, help="a policy seed's checkpoint.pt")
    parser.add_argument("--episodes", type=int, default=5, help="greedy episodes to play")
    args = parser.parse_args()
    print("| episode | length | return | success | action counts | last actions |")
    print("|---|---|---|---|---|---|")
    for k, e in enumerate(greedy_episodes(args.checkpoint, args.episodes)):
        counts = ", ".join(f"{a}: {n}" for a, n in sorted(e["counts"].items()))
        tail = " ".join(map(str, e["tail"]))
        print(f"| {k} | {e['length']} | {e['return']:.2f} | {e['success']} | {counts} | {tail} |")


if __name__ == "__main__":
    main()
