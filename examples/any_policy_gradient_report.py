"""The report of ``any_policy_gradient.sh``: does claim 2's contradiction belong to TD3, or to
the latent action space?

Reads the work folder the script filled and prints Markdown: the representations' held-out
metrics, each run folder's policy row (as RESULTS.md writes them), and claim 2's statistic
(mean steps per training episode, all seeds with a 95% bootstrap interval, and the best 3) for
every algorithm against DQN on mdp-h, and on the true state against DQN on it. Every number is
read from the artifacts; nothing is typed in.

    python examples/any_policy_gradient_report.py runs-any-policy-gradient \
        > examples/RESULTS-any-policy-gradient.md
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from sarl_cli.checkpoint import sidecar_path
from sarl_cli.experiments.comparisons import compare_runs
from sarl_cli.experiments.report_tables import POLICY_HEADER, policy_row
from sarl_cli.experiments.stats import curve_stats
from sarl_cli.precision import probe_hardware
from sarl_cli.provenance import describe_code

ENV = "maze14"
#: (label, algorithm, what it acts in) of each learner, in report order.
LEARNERS = (
    ("TD3", "td3", "latent actions"),
    ("PPO", "sb3-ppo", "latent actions"),
    ("SAC", "sb3-sac", "latent actions"),
    ("PPO (env actions)", "sb3-ppo-env", "the env's 8 actions"),
)
BASELINE = ("DQN", "dqn")
REPR_COLUMNS = ("probe_r2", "knn_cell_accuracy", "hits_at_1", "action_accuracy")


def metadata(path: Path) -> dict:
    return json.loads(sidecar_path(path).read_text())


def repr_lines(work: Path) -> list[str]:
    lines = ["| representation | " + " | ".join(REPR_COLUMNS) + " |"]
    lines.append("|---" * (len(REPR_COLUMNS) + 1) + "|")
    for path in sorted((work / "runs" / "repr").glob(f"{ENV}-*-s0.pt")):
        metrics = metadata(path)["metrics"]
        cells = [f"{metrics[c]:.3f}" if c in metrics else "–" for c in REPR_COLUMNS]
        lines.append(f"| `{path.name}` | " + " | ".join(cells) + " |")
    return lines


def folder(work: Path, algo: str, method: str) -> Path:
    return work / "runs" / "policy" / f"{ENV}-{algo}-{method}"


def comparison_lines(work: Path) -> list[str]:
    """Each learner against DQN, on the learned representations and on the true state."""
    lines = [
        "| comparison | claim 2's statistic (first − second) | reading |",
        "|---|---|---|",
    ]
    pairs = []
    for states, baseline in (("sarl", "mdp-h"), ("oracle", "oracle")):
        where = "on the oracle" if states == "oracle" else "on sarl"
        against = "DQN on the oracle" if states == "oracle" else "DQN on mdp-h"
        for label, algo, _ in LEARNERS:
            learner, dqn = folder(work, algo, states), folder(work, "dqn", baseline)
            pairs.append((f"{label} {where} vs {against}", learner, dqn, label))
    for states in ("sarl", "oracle"):  # the action-space control: one algorithm, two spaces
        latent, env = folder(work, "sb3-ppo", states), folder(work, "sb3-ppo-env", states)
        pairs.append((f"PPO latent vs PPO env actions, {states} states", latent, env, "PPO"))
    for title, learner, dqn, label in pairs:
        other = "PPO (env actions)" if "PPO env" in title else BASELINE[0]
        verdict, text = compare_runs(learner, dqn, ENV, (label, other))
        reading = {"supported": f"{label} faster", "contradicted": f"{other} faster"}.get(
            verdict, "no difference at 95%"
        )
        lines.append(f"| {title} | {text.removeprefix(f'{ENV}: ')} | {reading} |")
    return lines


def faster(first: Path, second: Path) -> str:
    """``first``, ``second`` or ``neither``: which run's training episodes are shorter at 95%
    (claim 2's statistic over all seeds)."""
    verdict, _ = compare_runs(first, second, ENV)
    return {"supported": "first", "contradicted": "second"}.get(verdict, "neither")


def reading_lines(work: Path) -> list[str]:
    """What the comparisons answer, in words; the numbers are the tables'."""
    ppo_space = faster(folder(work, "sb3-ppo", "sarl"), folder(work, "sb3-ppo-env", "sarl"))
    td3_true = faster(folder(work, "td3", "oracle"), folder(work, "dqn", "oracle"))
    ppo_env = faster(folder(work, "sb3-ppo-env", "sarl"), folder(work, "dqn", "mdp-h"))
    latent_lose = [
        label
        for label, algo, _ in LEARNERS[:3]
        if faster(folder(work, algo, "sarl"), folder(work, "dqn", "mdp-h")) == "second"
    ]
    words = {"first": "faster than", "second": "slower than", "neither": "level with"}
    space = {
        "second": ": what PPO pays for is the latent action space, not the algorithm",
        "first": ": the latent action space helps PPO here",
        "neither": "",
    }
    if len(latent_lose) == 3:
        losers = "all three (TD3, PPO, SAC)"
    else:
        losers = f"{' and '.join(latent_lose)} of TD3, PPO and SAC" if latent_lose else "none"
    return [
        f"- In the latent action space, {losers} train slower than DQN on mdp-h's states.",
        f"- The same PPO on the same sarl states is {words[ppo_space]} itself in the env's 8 "
        f"actions{space[ppo_space]}.",
        f"- In the env's actions PPO is {words[ppo_env]} DQN (the paper's baseline).",
        f"- On the true state, acting through the oracle's fixed latent action codes, TD3 is "
        f"{words[td3_true]} DQN: both read the exact state, so the gap is TD3 with latent "
        "actions against DQN with the env's.",
        "- A greedy evaluation of PPO or SAC in the latent box acts on the Gaussian's mean "
        "(decoded by argmax δ_d), which can sit in one action's region from every state while "
        "the samples around it reach the goal: compare final success with the curve mean.",
    ]


def code_census(work: Path) -> str:
    """The code versions behind the policy runs: each one, with the runs it made."""
    made: dict[str, list[str]] = {}
    for run in sorted((work / "runs" / "policy").iterdir()):
        code = describe_code(metadata(run / "seed-0" / "checkpoint.pt").get("code"))
        made.setdefault(code, []).append(run.name.removeprefix(f"{ENV}-"))
    return "; ".join(f"{code}: {', '.join(runs)}" for code, runs in made.items())


def header_lines(work: Path) -> list[str]:
    td3 = metadata(folder(work, "td3", "sarl") / "seed-0" / "checkpoint.pt")
    ppo = metadata(folder(work, "sb3-ppo", "sarl") / "seed-0" / "checkpoint.pt")
    numerics, config = td3["numerics"], td3["config"]
    evals = -(-config["steps"] // config["eval_every"])  # and one at an off-grid last step
    return [
        "# Any policy gradient algorithm? PPO and SAC in sarl's latent action space",
        "",
        "The paper's Discussion says the learned MDP \"can be quickly and efficiently optimised "
        'by any policy gradient algorithm". Claim 2 (TD3 in the latent action space converges '
        "faster than DQN as mazes grow) is contradicted on maze14. This report asks whether "
        "that belongs to TD3 or to the latent action space: stable-baselines3's PPO and SAC "
        "learn in the same latent MDP (φ_e's states, ā ∈ [−1, 1]^5 decoded by argmax δ_d) "
        "as sarl's TD3, against the paper's DQN on mdp-h's states. Each algorithm also runs on "
        "the true state (the `oracle` representation, whose latent actions are fixed codes "
        "with an exact decoder), the calibration that separates the state space from the "
        "action space.",
        "",
        f"Made by `examples/any_policy_gradient.sh` ({code_census(work)}), on "
        f"{numerics['processor']} ({numerics['capability']}, ATen "
        f"{numerics['aten_cpu_capability']}), torch {numerics['libraries'].get('torch', '?')}, "
        f"SB3 {ppo['sb3']['version']}.",
        "",
        f"Sizes: the decisive scale's maze14 — 8000 random transitions, representations of 40 "
        f"epochs (seed 0), {len(list(folder(work, 'td3', 'sarl').glob('seed-*')))} policy seeds "
        f"× {config['steps']} env steps, {evals} greedy evaluations of "
        f"{config['eval_episodes']} episodes from fixed starts. TD3 and DQN at the paper's "
        "Table 2; PPO and SAC at SB3's defaults, but PPO collects rollouts of 256 steps in "
        "minibatches of 64 (SB3's 2048 would leave two updates in 6000 steps). Statistic: "
        "claim 2's, the mean steps per training episode (lower is better), all seeds with a "
        "95% bootstrap interval, and the best 3 (the paper's).",
    ]


def verdict_lines(work: Path) -> list[str]:
    """The means of the learners' curves, to say in one place who is ahead."""
    rows = []
    for label, algo, _ in (*LEARNERS, (BASELINE[0], BASELINE[1], "")):
        for method in ("mdp-h" if algo == "dqn" else "sarl", "oracle"):
            curve, best3, _ = curve_stats(folder(work, algo, method))
            rows.append(f"| {label} | {method} | {np.mean(curve):.1f} | {best3:.1f} |")
    return [
        "| algorithm | states | mean steps per episode, all seeds | best 3 |",
        "|---|---|---|---|",
        *rows,
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("work", type=Path, help="the folder any_policy_gradient.sh filled")
    work = parser.parse_args().work
    policies = [
        policy_row(path, path.name)
        for path in sorted((work / "runs" / "policy").iterdir())
        if path.is_dir()
    ]
    hardware = probe_hardware("cpu")
    sections = [
        *header_lines(work),
        "",
        "## Representations (held-out metrics)",
        "",
        *repr_lines(work),
        "",
        "## Policies",
        "",
        *POLICY_HEADER,
        *policies,
        "",
        "## Claim 2's statistic, each learner against DQN",
        "",
        *verdict_lines(work),
        "",
        *comparison_lines(work),
        "",
        "## What it answers",
        "",
        *reading_lines(work),
        "",
        f"Report written on {hardware.name}.",
    ]
    print("\n".join(sections))


if __name__ == "__main__":
    main()
