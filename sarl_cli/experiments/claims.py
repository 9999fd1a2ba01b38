"""The paper's five claims as records, and how each is decided from a scale's artifacts.

A claim names the envs its evidence reads, its statistic, its thresholds and the function that
decides it. A verdict is given only when the claim's inputs pass the diagnostics
(:mod:`sarl_cli.experiments.diagnostics`); a claim whose runs are unfinished waits for them.
Each decision returns ``(verdict, evidence)``: the evidence is the sentence with the numbers.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sarl_cli.envs.robot import RobotConfig
from sarl_cli.experiments.diagnostics import (
    calibration_variant_finding,
    gate,
    oracle_problems,
    representation_problems,
)
from sarl_cli.experiments.experiment import Experiment
from sarl_cli.experiments.groups import CALIBRATION_VARIANTS, PolicyGroup
from sarl_cli.experiments.stats import (
    curve_stats,
    difference,
    final_evals,
    interval,
    seed_evals,
    success_curves,
)
from sarl_cli.repr.config import LEARNED_METHODS

Verdict = tuple[str, str]
#: A claim whose runs are not all finished: the report can be written (and committed) while a
#: long scale is still running, and a rerun resumes them.
WAITING = "not decided yet"


@dataclass(frozen=True)
class Claim:
    """One of the paper's claims: what it says, the envs and statistic it reads, its
    thresholds, the function that decides it, and the scale whose report decides it."""

    number: int
    text: str
    envs: tuple[str, ...]
    statistic: str
    thresholds: Mapping[str, float]
    decide: Callable[[Experiment, Claim], Verdict]
    decided_by: str
    #: ``representations``: the five-method comparison envs; ``policies``: any env run.
    reads: str = "policies"

    def runs_at(self, experiment: Experiment) -> bool:
        scale = experiment.scale
        envs = scale.repr_envs if self.reads == "representations" else scale.envs
        return set(self.envs) <= set(envs)


def repr_metrics(run: Experiment, env: str, method: str, seed: int = 0) -> dict[str, float]:
    """The held-out metrics a representation checkpoint records."""
    checkpoint = run.representation(env, method, seed)
    return json.loads(checkpoint.with_name(checkpoint.name + ".json").read_text())["metrics"]


def mean_repr_metrics(run: Experiment, env: str, method: str) -> dict[str, float]:
    """The held-out metrics of the representations a method's policies train on, each the
    mean over their seeds (one seed's own where there is one)."""
    metrics = [repr_metrics(run, env, method, s) for s in range(run.repr_seeds(env, method))]
    keys = dict.fromkeys(key for m in metrics for key in m)
    return {key: float(np.mean([m[key] for m in metrics if key in m])) for key in keys}


def waiting_for(run: Experiment, groups=(), reprs=()) -> list[str]:
    """The representations ((env, method), every seed its policies train on) and policy
    groups that are not finished on the scale's current inputs."""
    missing = [
        f"`{run.representation(env, method, seed).name}`"
        for env, method in reprs
        for seed in range(run.repr_seeds(env, method))
        if not run.repr_up_to_date(env, method, seed)
    ]
    for group in groups:
        done = run.seeds_complete(group)
        if done < run.scale.policy_seeds:
            name = run.policy_folder(group).name
            missing.append(f"`{name}` ({done} of {run.scale.policy_seeds} seeds)")
    return missing


def pending(missing: list[str]) -> Verdict:
    """The verdict of a claim whose runs are not all finished."""
    return WAITING, (
        f"Not finished yet: {', '.join(missing)}. Rerun the same `sarl reproduce` command to "
        "resume them."
    )


# -- claim 1 --------------------------------------------------------------------------------
def repr_means(run: Experiment, env: str) -> dict[str, dict]:
    """Per learned method, each held-out metric's mean over the env's representation seeds."""
    return {method: mean_repr_metrics(run, env, method) for method in LEARNED_METHODS}


def decide_grid(run: Experiment, claim: Claim) -> Verdict:
    """sarl and mdp-h recover the grid, d-mdp only partly, jsae and jsae-c below d-mdp."""
    mazes = [env for env in run.scale.repr_envs if env.startswith("maze")]
    reprs = [
        (env, m, s) for env in mazes for m in LEARNED_METHODS
        for s in range(run.repr_seeds(env, m))
    ]  # fmt: skip
    missing = [
        f"`{run.representation(*job).name}`" for job in reprs if not run.repr_up_to_date(*job)
    ]
    if missing:
        return pending(missing)
    probe, hits = claim.thresholds["probe_r2"], claim.thresholds["hits_at_1"]

    def recovers(m):
        return m["probe_r2"] >= probe and m["hits_at_1"] >= hits

    checks, problems = [], []
    for env in mazes:
        means = repr_means(run, env)
        checks += [
            (f"sarl recovers {env}", recovers(means["sarl"])),
            (f"mdp-h recovers {env}", recovers(means["mdp-h"])),
            (
                f"d-mdp only partly on {env}",
                not recovers(means["d-mdp"])
                and means["d-mdp"]["probe_r2"]
                < min(means["sarl"]["probe_r2"], means["mdp-h"]["probe_r2"]),
            ),
            (
                f"jsae and jsae-c below d-mdp on {env}",
                max(means["jsae"]["probe_r2"], means["jsae-c"]["probe_r2"])
                < means["d-mdp"]["probe_r2"],
            ),
        ]
        # converged training is the input here (the probe is the claim's own measure)
        problems += [
            p for p in representation_problems(env, "sarl", means["sarl"]) if "action accuracy" in p
        ]
    held = sum(ok for _, ok in checks)
    verdict = (
        "supported" if held == len(checks) else ("partly supported" if held else "not supported")
    )
    detail = "; ".join(f"{name}: {'yes' if ok else 'no'}" for name, ok in checks)
    evidence = (
        f"{held} of {len(checks)} checks hold ({detail}). *Recovers* means held-out "
        f"probe R² ≥ {probe} and Hits@1 ≥ {hits}, averaged over seeds."
    )
    return gate(verdict, evidence, problems)


# -- claims 2, 4 and 5 ----------------------------------------------------------------------
def compare_runs(
    td3_folder: Path,
    dqn_folder: Path,
    env: str,
    names: tuple[str, str] = ("TD3", "DQN"),
    level: float = 0.95,
    parts: tuple[int, int] = (1, 1),
) -> Verdict:
    """The comparison statistic for two run folders: ``supported`` when the first's curve is
    better over all seeds at ``level``, ``contradicted`` when the second's is, else ``not
    shown``; and the sentence with the numbers, which calls the two ``names``."""
    rng = np.random.default_rng(1)
    td3, td3_best3, lower = curve_stats(td3_folder)
    dqn, dqn_best3, _ = curve_stats(dqn_folder)
    diff, low, high = difference(td3, dqn, rng, level, parts)
    best = td3_best3 - dqn_best3
    best_better = best < 0 if lower else best > 0
    quantity = (
        "steps per episode (lower is better)" if lower else "success ratio (higher is better)"
    )
    verdict = comparison_verdict(low, high, lower)
    text = (
        f"{env}: mean {quantity} over training, {names[0]} − {names[1]} = {diff:+.2f} "
        f"[{level:.0%} CI {low:+.2f}, {high:+.2f}] over all seeds; {best:+.2f} on the best 3 of "
        f"each ({f'{names[0]} ahead' if best_better else f'{names[1]} ahead or level'} on the "
        "paper's statistic)."
    )
    return verdict, text


def repr_parts(run: Experiment, *groups) -> tuple[int, ...]:
    """How many representation seeds each group's policy seeds train on."""
    return tuple(run.repr_seeds(g.env, g.method) for g in groups)


def policy_input_problems(run: Experiment, env: str, distractors=None) -> list[str]:
    """The diagnostics of a policy claim on ``env``: the seed-0 representations that the
    policies act through, and whether oracle DQN learns the env within the budget."""
    problems = [
        problem
        for method in ("sarl", "mdp-h")
        for problem in representation_problems(env, method, mean_repr_metrics(run, env, method))
    ]
    return problems + oracle_calibration(run, env, distractors)


def oracle_calibration(run: Experiment, env: str, distractors=None) -> list[str]:
    """Whether oracle DQN learns ``env`` within the budget, with its longer run where the scale
    has one (how many steps would decide)."""
    plan = run.scale.plan(env)
    steps = plan.oracle_curve_steps
    longer = (
        success_curves(run.policy_folder(run.oracle_curve(env, distractors, steps)))
        if steps
        else ()
    )
    curves = success_curves(run.policy_folder(run.oracle_group(env, distractors)))
    problems = oracle_problems(env, curves, plan.policy_steps, longer)
    finding = variant_finding(run, env, distractors) if problems else None
    if finding:
        problems[-1] += "; " + finding
    return problems


def variant_finding(run: Experiment, env: str, distractors=None) -> str | None:
    """What the finished calibration variants on ``env`` reached beside the scale's oracle
    calibration (None where the scale runs none, or none has finished)."""
    oracle = run.oracle_group(env, distractors)
    if not run.scale.runs(env, "calibration-variants") or waiting_for(run, [oracle]):
        return None
    found = []
    for tag, (description, _) in CALIBRATION_VARIANTS.items():
        group = run.calibration_variant(env, distractors, tag)
        if not waiting_for(run, [group]):
            folder = run.policy_folder(group)
            found.append((description, success_curves(folder), final_q_means(folder)))
    if not found:
        return None
    bound = RobotConfig.r_reached if env.startswith("robot") else None
    folder = run.policy_folder(oracle)
    return calibration_variant_finding(
        env, success_curves(folder), final_q_means(folder), found, bound
    )


def final_q_means(folder: Path) -> list[float]:
    """Each seed's mean Q at its last evaluation (DQN runs)."""
    return [e["q_mean"] for e in final_evals(folder)]


def decide_comparison(run: Experiment, claim: Claim) -> Verdict:
    """TD3 against DQN on the mean of the learning curve, all seeds and best 3, if its inputs
    pass the diagnostics; a deviation's caveat stands beside the verdict."""
    (env,) = claim.envs
    return compare_on(run, env, claim.thresholds["confidence"])


def pairings(run: Experiment, env: str) -> list[tuple[str, PolicyGroup, PolicyGroup]]:
    """The TD3-against-DQN pairings a verdict rests on: the paper's groups, or, where the
    scale tunes both algorithms symmetrically, each pairing at one setting (Table 2's, then
    the tuned one), with the setting in words."""
    td3, dqn = run.group(env, "td3"), run.group(env, "dqn")
    if not run.scale.runs(env, "symmetric-tuning"):
        return [("", td3, dqn)]
    table2, tuned = (g for g in run.policy_groups(env) if g.role == "tuning")

    def setting(group: PolicyGroup) -> str:
        return ", ".join(f"{key} {value:g}" for key, value in group.settings)

    return [
        (f"at Table 2's setting ({setting(table2)} for both)", td3, table2),
        (f"at the tuned setting ({setting(tuned)} for both)", tuned, dqn),
    ]


def evaluation_reading(
    run: Experiment,
    env: str,
    td3: PolicyGroup,
    dqn: PolicyGroup,
    training: str,
    level: float = 0.95,
) -> str:
    """The same comparison on the evaluations over training (under the protocol the header
    names) beside the paper's statistic on training episodes, and whether the two disagree."""
    rng = np.random.default_rng(4)
    lower = curve_stats(run.policy_folder(td3))[2]
    a, b = (evaluation_means(run.policy_folder(g), lower) for g in (td3, dqn))
    diff, low, high = difference(a, b, rng, level, repr_parts(run, td3, dqn))
    quantity = "evaluation episode length" if lower else "evaluation success"
    verdict = comparison_verdict(low, high, lower)
    agree = "agreeing with" if verdict == training else "unlike"
    return (
        f"On the evaluations over training: mean {quantity}, TD3 − DQN = {diff:+.2f} "
        f"[{level:.0%} CI {low:+.2f}, {high:+.2f}] ({verdict}, {agree} the training episodes)."
    )


def evaluation_means(folder: Path, lower: bool) -> np.ndarray:
    """Per seed, the mean over its evaluations of episode length (mazes) or success."""
    key = "mean_length" if lower else "success_rate"
    return np.array([np.mean([e[key] for e in evals]) for evals in seed_evals(folder)])


def comparison_verdict(low: float, high: float, lower: bool) -> str:
    """``supported`` when the interval says the first is better, ``contradicted`` when it
    says the second is, else ``not shown``."""
    better = (high < 0) if lower else (low > 0)
    worse = (low > 0) if lower else (high < 0)
    return "supported" if better else ("contradicted" if worse else "not shown")


def compare_on(run: Experiment, env: str, level: float = 0.95) -> Verdict:
    """TD3 against DQN on ``env`` at each of its :func:`pairings`, beside the evaluations, if
    the inputs pass the diagnostics; a deviation's caveat stands beside the verdict."""
    pairs = pairings(run, env)
    groups = [g for _, td3, dqn in pairs for g in (td3, dqn)] + [run.oracle_group(env)]
    missing = waiting_for(run, groups, [(env, "sarl"), (env, "mdp-h")])
    if missing:
        return pending(missing)
    readings = []
    for label, td3, dqn in pairs:
        folders = (run.policy_folder(td3), run.policy_folder(dqn))
        verdict, text = compare_runs(*folders, env, level=level, parts=repr_parts(run, td3, dqn))
        text += " " + evaluation_reading(run, env, td3, dqn, verdict, level)
        readings.append((label, verdict, text))
    if len(readings) == 1:
        measured = readings[0][1:]
    else:
        verdicts = [verdict for _, verdict, _ in readings]
        same = len(set(verdicts)) == 1
        verdict = verdicts[0] if same else "; ".join(f"{v} {lb}" for lb, v, _ in readings)
        text = " ".join(f"{lb[0].upper()}{lb[1:]}: {t}" for lb, _, t in readings)
        text += " Both settings agree." if same else " The two settings disagree."
        measured = (verdict, text)
    verdict, text = gate(*measured, policy_input_problems(run, env))
    caveats = [d.caveat for d in run.scale.deviations(env) if d.caveat]
    if caveats and verdict != "not decided at this scale":
        text += f" Note: {'; '.join(caveats)}."
    return verdict, text


def made_of(run: Experiment, env: str) -> list[str]:
    """What a TD3-against-DQN verdict on ``env`` is made of, from the controls: the state
    space (DQN on sarl against DQN on mdp-h), the action space (TD3 against DQN, both on the
    true state) and exploration (the evaluations beside the training episodes)."""
    dqn_sarl, td3_oracle = (g for g in run.policy_groups(env) if g.role == "control")
    dqn, oracle = run.group(env, "dqn"), run.oracle_group(env)
    missing = waiting_for(run, [dqn_sarl, td3_oracle, dqn, oracle, run.group(env, "td3")])
    if missing:
        return [f"- {env}: {pending(missing)[1]}"]
    state = compare_runs(
        run.policy_folder(dqn_sarl), run.policy_folder(dqn), env,
        names=("DQN on sarl", "DQN on mdp-h"), parts=repr_parts(run, dqn_sarl, dqn),
    )  # fmt: skip
    action = compare_runs(
        run.policy_folder(td3_oracle), run.policy_folder(oracle), env,
        names=("TD3 on the oracle", "DQN on the oracle"),
    )  # fmt: skip
    td3 = run.group(env, "td3")
    training = compare_runs(
        run.policy_folder(td3), run.policy_folder(dqn), env, parts=repr_parts(run, td3, dqn)
    )[0]
    return [
        f"- {env}, state space ({state[0]}): {state[1]}",
        f"- {env}, action space ({action[0]}): {action[1]}",
        f"- {env}, exploration: the paper's statistic reads the training episodes, where DQN "
        f"explores ε-greedily and TD3 with Gaussian noise on ā ({training}). "
        + evaluation_reading(run, env, td3, dqn, training),
    ]


# -- claim 3 --------------------------------------------------------------------------------
def decide_robustness(run: Experiment, claim: Claim) -> Verdict:
    """The latent policy keeps its final success with unseen distractors."""
    (env,) = claim.envs
    counts = run.scale.plan(env).unseen_distractors
    groups = [run.group(env, "td3", n) for n in counts] + [run.oracle_group(env, counts[0])]
    missing = waiting_for(run, groups, [(env, "sarl")])
    if missing:
        return pending(missing)
    rng = np.random.default_rng(2)
    parts, successes = [], []
    for n in counts:
        folder = run.policy_folder(run.group(env, "td3", n))
        success = np.array([f["success_rate"] for f in final_evals(folder)])
        low, high = interval(success, rng, run.repr_seeds(env, "sarl"))
        successes.append(success.mean())
        parts.append(
            f"{n} distractor{'s' * (n != 1)}: {success.mean():.2f} [{low:.2f}, {high:.2f}], "
            f"best 3 {np.sort(success)[-3:].mean():.2f}"
        )
    margin, learned = claim.thresholds["margin"], claim.thresholds["learned"]
    if successes[0] < learned:
        verdict = "not testable here (TD3 did not learn the maze without distractors)"
    elif min(successes[1:]) >= successes[0] - margin:
        verdict = "supported"
    else:
        verdict = "not supported"
    evidence = (
        "TD3 final greedy success, all seeds [95% CI] and the best 3 (the paper's statistic): "
        + "; ".join(parts)
        + f". *Robust* means within {margin} of the distractor-free success."
    )
    problems = representation_problems(env, "sarl", mean_repr_metrics(run, env, "sarl"))
    problems += oracle_calibration(run, env, counts[0])
    return gate(verdict, evidence, problems)


COMPARISON = "mean over training of the learning curve, TD3 − DQN over all seeds with a bootstrap interval, then on the best 3"  # noqa: E501
CLAIMS = (
    Claim(
        1,
        "sarl and mdp-h recover the grid, d-mdp only partly, jsae and jsae-c struggle",
        ("maze6", "maze14"),
        "held-out linear-probe R² and Hits@1, mean over representation seeds",
        {"probe_r2": 0.95, "hits_at_1": 0.9},
        decide_grid,
        "decisive",
        reads="representations",
    ),
    Claim(
        2,
        "The latent TD3 converges faster than DQN as mazes grow (maze14, 8 actions)",
        ("maze14",),
        COMPARISON,
        {"confidence": 0.95},
        decide_comparison,
        "decisive",
    ),
    Claim(
        3,
        "The latent policy is robust to unseen distractors",
        ("maze5-distractors",),
        "TD3's final success with each number of unseen distractors",
        {"margin": 0.1, "learned": 0.5},
        decide_robustness,
        "decisive",
    ),
    Claim(
        4,
        "The latent policy beats DQN on the robot (3 actions)",
        ("robot3",),
        COMPARISON,
        {"confidence": 0.95},
        decide_comparison,
        "robot",
    ),
    Claim(
        5,
        "The latent policy beats DQN on the robot (8 actions)",
        ("robot8",),
        COMPARISON,
        {"confidence": 0.95},
        decide_comparison,
        "robot",
    ),
)


def verdicts(run: Experiment) -> list[tuple[Claim, Verdict]]:
    """Each claim with its verdict; a claim whose envs this scale does not run says so
    (another scale's report decides it)."""
    return [
        (claim, claim.decide(run, claim) if claim.runs_at(run)
         else ("not run at this scale", f"needs {', '.join(claim.envs)}."))
        for claim in CLAIMS
    ]  # fmt: skip
