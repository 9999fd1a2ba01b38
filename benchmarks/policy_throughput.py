"""Env steps/s of sarl's TD3 and DQN against stable-baselines3's, on the same latent maze6 env.

Both learners see the same frozen ``sarl`` representation: observations are latents (cached by
frame, as ``sarl fit-policy`` does) and TD3's continuous actions are decoded by δ_d. Same
hyperparameters (Table 2 and TD3's defaults), one torch thread each, the same number of steps.
Prints steps/s (each run timed from building its env and networks to the end of training;
sarl's also loads the representation from disk and writes its checkpoint), the ratio of the
medians and the paired per-repeat ratios, and each policy's greedy success rate and excess
steps over the shortest path, so speed is not bought with worse learning. Needs
``pip install stable-baselines3``.

    python benchmarks/policy_throughput.py --steps 5000 --repeats 3
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from machine import cpu_times, describe  # noqa: E402  (beside this script)

import sarl_cli
from sarl_cli.checkpoint import file_sha256
from sarl_cli.data.collect import CollectConfig, collect
from sarl_cli.envs import resolve_env
from sarl_cli.methods import ReprConfig
from sarl_cli.policy.config import PolicyConfig
from sarl_cli.policy.engine.backends import run_seed
from sarl_cli.policy.engine.evaluation import start_seed
from sarl_cli.policy.engine.job import SeedJob
from sarl_cli.policy.run_folder import CHECKPOINT
from sarl_cli.repr.stage import fit_representation


def sb3_run(algo: str, rep, cfg: PolicyConfig, seed: int):
    """An SB3 model trained ``cfg.steps`` steps on the env of ``rep`` seen through it (latent
    actions for TD3), and the seconds it took."""
    from stable_baselines3 import DQN, TD3
    from stable_baselines3.common.noise import NormalActionNoise

    start = time.perf_counter()  # like sarl's run, the time includes building env and model
    env = sarl_cli.make_env(rep, latent_actions=algo == "td3")
    common = dict(
        learning_rate=cfg.lr,
        batch_size=cfg.batch_size,
        buffer_size=cfg.buffer_size,
        gamma=cfg.gamma,
        tau=cfg.tau,
        learning_starts=cfg.start_steps,
        train_freq=1,
        gradient_steps=1,
        policy_kwargs={"net_arch": [cfg.hidden, cfg.hidden]},
        seed=seed,
        device="cpu",
        verbose=0,
    )
    if algo == "td3":
        dim = env.action_space.shape[0]
        noise = NormalActionNoise(np.zeros(dim), cfg.exploration_noise * np.ones(dim))
        model = TD3(
            "MlpPolicy",
            env,
            action_noise=noise,
            policy_delay=cfg.policy_delay,
            target_policy_noise=cfg.target_noise,
            target_noise_clip=cfg.noise_clip,
            **common,
        )
    else:
        model = DQN(
            "MlpPolicy",
            env,
            exploration_initial_eps=cfg.epsilon,
            exploration_final_eps=cfg.epsilon,
            target_update_interval=1,
            max_grad_norm=1e9,
            **common,
        )
    model.learn(total_timesteps=cfg.steps)
    return model, time.perf_counter() - start


def td3_matmul_floor_ms(cfg: PolicyConfig, latent_dim: int, action_dim: int, repeats: int = 300):
    """Milliseconds per env step of the matrix products alone that one TD3 step needs.

    The same shapes as sarl's TD3 (twin critics batched, Q₁-only actor loss, the actor updated
    every ``policy_delay`` steps, a batch-1 actor for acting), with no autograd, optimizer,
    replay or env: a floor that any implementation at this precision pays.
    """
    b, h, e = cfg.batch_size, cfg.hidden, 2
    critic_in = latent_dim + action_dim
    crit = [(critic_in, h), (h, h), (h, 1)]
    act = [(latent_dim, h), (h, h), (h, action_dim)]
    twin = {  # input, weight, bias, output gradient
        (i, o): (
            torch.randn(e, b, i),
            torch.randn(e, i, o),
            torch.randn(e, 1, o),
            torch.randn(e, b, o),
        )
        for i, o in crit
    }
    single = {
        (i, o): (torch.randn(b, i), torch.randn(i, o), torch.randn(1, o)) for i, o in act + crit
    }

    def step(actor_turn: bool) -> None:
        for _ in range(2):  # target critic and online critic, forward
            for i, o in crit:
                x, w, bias, _ = twin[(i, o)]
                torch.baddbmm(bias, x, w)
        for i, o in crit:  # critic backward: weight grads, and input grads above layer 1
            x, w, _, g = twin[(i, o)]
            torch.bmm(x.transpose(1, 2), g)
            if i != critic_in:
                torch.bmm(g, w.transpose(1, 2))
        # target actor; on actor turns also the actor and Q₁ forward, Q₁'s input gradients and
        # the actor's weight and input gradients
        layers = act if not actor_turn else act * 4 + crit * 2
        for i, o in layers:
            x, w, bias = single[(i, o)]
            torch.addmm(bias, x, w)
        for i, o in act:  # acting: batch of one
            torch.addmm(single[(i, o)][2], single[(i, o)][0][:1], single[(i, o)][1])

    for _ in range(20):
        step(True)
    start = time.perf_counter()
    for k in range(repeats):
        step(k % cfg.policy_delay == 0)
    return (time.perf_counter() - start) / repeats * 1e3


def greedy_evaluation(choose, env: gym.Env, cfg: PolicyConfig) -> dict[str, float]:
    """Success rate and mean excess steps of ``choose(latent) -> env action`` from the fixed
    starts of sarl's evaluations (seed ``cfg.seed``)."""
    successes, excess = [], []
    for k in range(cfg.eval_episodes):
        latent, _ = env.reset(seed=start_seed(cfg.seed, k))
        shortest, length, done, info = env.unwrapped.shortest_path_length(), 0, False, {}
        while not done:
            latent, _, terminated, truncated, info = env.step(choose(latent))
            length, done = length + 1, terminated or truncated
        successes.append(bool(info.get("is_success")))
        excess.append(length - shortest)
    return {"success_rate": float(np.mean(successes)), "mean_excess_steps": float(np.mean(excess))}


def sarl_chooser(policy):
    """Greedy env actions of a loaded sarl policy, from latents."""
    agent = policy.agent

    def choose(latent):
        latents = torch.from_numpy(latent[None, None])
        return int(agent.env_actions(latents, agent.greedy(latents))[0, 0])

    return choose


def sb3_chooser(model, rep, algo: str):
    def choose(latent):
        action, _ = model.predict(latent, deterministic=True)
        if algo == "td3":
            return int(rep.decode_actions(action[None].astype(np.float32))[0])
        return int(action)

    return choose


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=5000)
    parser.add_argument("--repeats", type=int, default=3, help="alternating runs per library")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repr-epochs", type=int, default=5)
    args = parser.parse_args()
    started = cpu_times()
    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        collect(resolve_env("maze6"), CollectConfig(5000, seed=0), tmp / "maze6.zarr")
        config = ReprConfig(method="sarl", epochs=args.repr_epochs)
        cpu = torch.device("cpu")
        ckpt = fit_representation(tmp / "maze6.zarr", config, cpu, tmp / "r.pt", False).path
        rep = sarl_cli.load_representation(ckpt)
        eval_env = sarl_cli.make_env(rep)
        print(f"maze6, {args.steps} env steps per run, median of {args.repeats}, 1 torch thread")
        print(f"{'algo':5s} {'library':8s} {'steps/s':>9s} {'success':>8s} {'excess steps':>13s}")
        for algo in ("td3", "dqn"):
            cfg = PolicyConfig(
                algo=algo,
                steps=args.steps,
                seed=args.seed,
                eval_every=10**9,
                eval_episodes=20,
                checkpoint_every=10**9,
            )
            rates = {"sarl": [], "sb3": []}
            for r in range(args.repeats):
                folder = tmp / f"{algo}-{r}"
                # the run evaluates once, at its last step: one episode, not the 20 below
                timed = cfg.replace(eval_episodes=1)
                job = SeedJob(timed, "sarl/Maze6-v0", {}, str(ckpt), file_sha256(ckpt), str(folder))
                start = time.perf_counter()
                run_seed(job)
                rates["sarl"].append(args.steps / (time.perf_counter() - start))
                model, seconds = sb3_run(algo, rep, cfg, args.seed)
                rates["sb3"].append(args.steps / seconds)
            # The last repeat's policies, evaluated with one protocol from the same starts.
            ours = sarl_cli.load_policy(folder / CHECKPOINT)
            results = {
                "sarl": greedy_evaluation(sarl_chooser(ours), eval_env, cfg),
                "sb3": greedy_evaluation(sb3_chooser(model, rep, algo), eval_env, cfg),
            }
            median = {name: statistics.median(values) for name, values in rates.items()}
            for name, result in results.items():
                print(
                    f"{algo:5s} {name:8s} {median[name]:9.0f} {result['success_rate']:8.2f} "
                    f"{result['mean_excess_steps']:13.2f}"
                )
            # each sarl run is paired with the SB3 run right after it, so slow drifts of a
            # shared machine cancel in the paired ratios
            paired = [a / b for a, b in zip(rates["sarl"], rates["sb3"], strict=True)]
            print(
                f"{algo:5s} ratio    {median['sarl'] / median['sb3']:8.2f}x   paired: median "
                f"{statistics.median(paired):.2f}x [{min(paired):.2f}-{max(paired):.2f}]"
            )
            if algo == "td3":
                floor = td3_matmul_floor_ms(cfg, rep.latent_dim, rep.model.config.action_dim)
                print(
                    f"td3   ms/step: sarl {1e3 / median['sarl']:.2f}, "
                    f"sb3 {1e3 / median['sb3']:.2f}, matmuls alone {floor:.2f} "
                    f"(2x sb3 needs {0.5e3 / median['sb3']:.2f})"
                )
    print(describe(started))


if __name__ == "__main__":
    main()
