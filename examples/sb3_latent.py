"""Train stable-baselines3's PPO in a sarl representation's latent MDP; print its greedy success.

The env is the one the representation was trained on, seen through it
(``sarl_cli.make_env``): observations are φ_e(o), actions the env's own (``--latent-actions``:
latent actions ā decoded by δ_d, as sarl's TD3 acts). Needs ``pip install 'sarl[sb3]'``.

    sarl collect --env maze6 && sarl fit-repr
    python examples/sb3_latent.py runs/repr/maze6-sarl-s0.pt --steps 20000
"""

from __future__ import annotations

import argparse

import sarl_cli
from sarl_cli.wrappers import greedy_success


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("representation", help="a checkpoint from `sarl fit-repr`")
    parser.add_argument("--steps", type=int, default=20_000, help="PPO's env steps")
    parser.add_argument("--latent-actions", action="store_true", help="act with ā, not env actions")
    parser.add_argument("--episodes", type=int, default=20, help="greedy evaluation episodes")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    from stable_baselines3 import PPO

    env = sarl_cli.make_env(args.representation, latent_actions=args.latent_actions)
    model = PPO("MlpPolicy", env, seed=args.seed, verbose=0)
    model.learn(args.steps)
    evaluation = sarl_cli.make_env(args.representation, latent_actions=args.latent_actions)
    success = greedy_success(
        lambda obs: model.predict(obs, deterministic=True)[0], evaluation, args.episodes
    )
    print(f"PPO, {args.steps} steps: greedy success {success:.2f} over {args.episodes} starts")


if __name__ == "__main__":
    main()
