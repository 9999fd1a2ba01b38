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


def greedy_success(model, env, episodes: int) -> float:
    """Greedy episodes from the reset seeds 0..episodes-1: the share that reach the goal."""
    reached = 0
    for seed in range(episodes):
        obs, _ = env.reset(seed=seed)
        while True:
            action, _ = model.predict(obs, deterministic=True)
            obs, _, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                reached += bool(info.get("is_success", terminated))
                break
    return reached / episodes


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
    success = greedy_success(model, evaluation, args.episodes)
    print(f"PPO, {args.steps} steps: greedy success {success:.2f} over {args.episodes} starts")


if __name__ == "__main__":
    main()
