"""Write RESULTS.md from a reproduction's artifacts: tables, figures and a verdict per claim.

Every number is read from the checkpoints' metadata and the policies' JSONL logs in the
reproduction's work folder; nothing is typed in. Called by ``reproduce.py`` at its end, or
alone to rewrite the report from finished runs:

    python examples/results_report.py --scale quick
    python examples/results_report.py --runs runs/policy/Acrobot-v1-td3-sarl  # any run folders
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import platform
from pathlib import Path

import numpy as np
from report_diagnostics import (
    NOT_DECIDED,
    calibration_variant_finding,
    gate,
    oracle_problems,
    representation_problems,
    thresholds_text,
)
from report_runs import (
    curve_stats,
    difference,
    final_evals,
    final_outcome,
    interval,
    mean_or_dash,
    pending,
    seeds_complete,
    success_curves,
    waiting_for,
)
from reproduce import Reproduction, artifact_code, default_report, figures_beside
from scales import (
    CALIBRATION_VARIANTS,
    CONTINUOUS_ENV,
    POLICY_METHOD,
    REFERENCE_ALGO,
    REMEDY_ENVS,
    SCALES,
    SENSITIVITY_ENV,
)

from sarl_cli import __version__
from sarl_cli.checkpoint import sidecar_path
from sarl_cli.envs.robot import RobotConfig
from sarl_cli.paper import DEVIATIONS
from sarl_cli.precision import probe_hardware
from sarl_cli.provenance import code_version, describe_code, same_code
from sarl_cli.repr.config import LEARNED_METHODS, REFERENCE_METHODS
from sarl_cli.torch_utils import resolve_device

# -- representations ------------------------------------------------------------------------
REPR_COLUMNS = ("hits_at_1", "mrr", "probe_r2", "action_accuracy", "decoder_min_share")
#: On continuous actions the decoder is a regression: its R² stands in for the last two.
BOX_REPR_COLUMNS = ("hits_at_1", "mrr", "probe_r2", "decoder_r2")


def repr_metrics(run, env: str, method: str, seed: int = 0) -> dict[str, float]:
    """The held-out metrics a representation checkpoint records."""
    checkpoint = run.representation(env, method, seed)
    return json.loads(checkpoint.with_name(checkpoint.name + ".json").read_text())["metrics"]


def repr_table(
    run, env: str, methods: tuple[str, ...] = LEARNED_METHODS
) -> tuple[list[str], dict[str, dict[str, float]]]:
    """Markdown rows (mean ± std over seeds) and the means, per method of ``methods``; the
    references (one seed, untrained) last."""
    rows, means = [], {}
    columns = BOX_REPR_COLUMNS if env == CONTINUOUS_ENV else REPR_COLUMNS
    for method in (*methods, *REFERENCE_METHODS):
        seeds = 1 if method in REFERENCE_METHODS else run.scale.repr_seeds[env]
        label = f"{method} (reference)" if method in REFERENCE_METHODS else method
        fitted = [
            s for s in range(seeds) if sidecar_path(run.representation(env, method, s)).exists()
        ]
        if len(fitted) < seeds:
            rows.append(f"| {label} | not fitted yet ({len(fitted)} of {seeds} seeds) |")
            continue
        metrics = [repr_metrics(run, env, method, seed) for seed in range(seeds)]
        cells, means[method] = [], {}
        for column in columns:
            values = np.array([m[column] for m in metrics if column in m])
            if len(values) == 0:
                cells.append("–")
                continue
            means[method][column] = float(values.mean())
            cells.append(f"{values.mean():.3f} ± {values.std():.3f}")
        rows.append(f"| {label} | " + " | ".join(cells) + " |")
    header = "| method | " + " | ".join(columns) + " |"
    rule = "|---" * (len(columns) + 1) + "|"
    return [header, rule, *rows], means


def grid_claim(means_by_env: dict[str, dict]) -> tuple[str, str]:
    """sarl and mdp-h recover the grid, d-mdp only partly, jsae and jsae-c struggle."""

    def recovers(m):
        return m["probe_r2"] >= 0.95 and m["hits_at_1"] >= 0.9

    checks = []
    for env, means in means_by_env.items():
        if not env.startswith("maze"):
            continue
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
    held = sum(ok for _, ok in checks)
    verdict = (
        "supported" if held == len(checks) else ("partly supported" if held else "not supported")
    )
    detail = "; ".join(f"{name}: {'yes' if ok else 'no'}" for name, ok in checks)
    evidence = (
        f"{held} of {len(checks)} checks hold ({detail}). *Recovers* means held-out "
        "probe R² ≥ 0.95 and Hits@1 ≥ 0.9, averaged over seeds."
    )
    # converged training is the input here (the probe is the claim's own measure)
    problems = [
        problem
        for env, means in means_by_env.items()
        if env.startswith("maze")
        for problem in representation_problems(env, "sarl", means["sarl"])
        if "action accuracy" in problem
    ]
    return gate(verdict, evidence, problems)


# -- policies -------------------------------------------------------------------------------
ROLE_LABELS = {
    "paper": "",
    "reference": " (calibration)",
    "curve": " (calibration, beyond the budget)",
    "beyond": " (beyond the paper)",
    "sensitivity": " (claim 2 sensitivity)",
    "continuous": " (beyond the paper)",
}


POLICY_HEADER = [
    "| run | seeds | final success (or *return*), all seeds [95% CI] | final, best 3 | "
    "final episode length | final excess steps | curve mean, all seeds [95% CI] | "
    "curve mean, best 3 |",
    "|---|---|---|---|---|---|---|---|",
]


def policy_row(folder: Path, label: str, rng: np.random.Generator) -> str:
    """One run folder's row: its final greedy outcome (success, or the return where the env
    reports none), episode length and excess steps, and its learning curve's mean."""
    finals = final_evals(folder)
    kind, outcome = final_outcome(finals)
    length = np.array([f["mean_length"] for f in finals])
    excess = np.array([f.get("mean_excess_steps", np.nan) for f in finals])
    curve, best3, _ = curve_stats(folder)
    low, high = interval(outcome, rng)
    clow, chigh = interval(curve, rng)
    best = np.sort(outcome)[-3:].mean()  # higher is better for a success rate and a return
    italic = "*" if kind == "return" else ""
    return (
        f"| {label} | {len(finals)} | "
        f"{italic}{outcome.mean():.2f}{italic} [{low:.2f}, {high:.2f}] | "
        f"{italic}{best:.2f}{italic} | {mean_or_dash(length)} | {mean_or_dash(excess)} | "
        f"{curve.mean():.2f} [{clow:.2f}, {chigh:.2f}] | {best3:.2f} |"
    )


def policy_rows(run, env: str) -> list[str]:
    """The policy table of one env's run groups."""
    rng = np.random.default_rng(0)
    rows = list(POLICY_HEADER)
    for group in run.policy_groups(env):
        folder = run.policy_folder(group)
        label = f"{folder.name}{ROLE_LABELS[group.role]}"
        done = seeds_complete(run, group)
        if done < run.scale.policy_seeds:
            rows.append(f"| {label} | {done} of {run.scale.policy_seeds} finished |")
            continue
        rows.append(policy_row(folder, label, rng))
    return rows


def run_folder_rows(folders: list[Path]) -> list[str]:
    """The policy table of any run folders, of any env (``--runs``)."""
    rng = np.random.default_rng(0)
    return [*POLICY_HEADER, *(policy_row(Path(f), Path(f).name, rng) for f in folders)]


def policy_input_problems(run, env: str, distractors=None) -> list[str]:
    """The diagnostics of a policy claim on ``env``: the seed-0 representations that the
    policies act through, and whether oracle DQN learns the env within the budget."""
    problems = [
        problem
        for method in ("sarl", "mdp-h")
        for problem in representation_problems(env, method, repr_metrics(run, env, method))
    ]
    return problems + oracle_calibration(run, env, distractors)


def oracle_calibration(run, env: str, distractors=None) -> list[str]:
    """Whether oracle DQN learns ``env`` within the budget, with its longer run where the scale
    has one (how many steps would decide)."""
    oracle = oracle_group(run, env, distractors)
    steps = run.scale.oracle_curve_steps.get(env)
    longer = (
        success_curves(run.policy_folder(run.oracle_curve(env, distractors, steps)))
        if steps
        else ()
    )
    curves = success_curves(run.policy_folder(oracle))
    problems = oracle_problems(env, curves, run.scale.policy_steps[env], longer)
    finding = variant_finding(run, env, distractors) if problems else None
    if finding:
        problems[-1] += "; " + finding
    return problems


def variant_finding(run, env: str, distractors=None) -> str | None:
    """What the finished calibration variants on ``env`` reached beside the scale's oracle
    calibration (None where the scale runs none, or none has finished)."""
    oracle = oracle_group(run, env, distractors)
    if env not in run.scale.calibration_variant_envs or waiting_for(run, [oracle]):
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


def compare_claim(run, env: str) -> tuple[str, str]:
    """TD3 against DQN on the mean of the learning curve, all seeds and best 3, if its inputs
    pass the diagnostics."""
    groups = [run.group(env, "td3"), run.group(env, "dqn"), oracle_group(run, env)]
    missing = waiting_for(run, groups, [(env, "sarl"), (env, "mdp-h")])
    if missing:
        return pending(missing)
    td3, dqn = (run.policy_folder(g) for g in groups[:2])
    verdict, text = gate(*compare_runs(td3, dqn, env), policy_input_problems(run, env))
    caveats = [d.caveat for d in run.scale.deviations.get(env, ()) if d.caveat]
    if caveats and verdict != NOT_DECIDED:
        text += f" Note: {'; '.join(caveats)}."
    return verdict, text


def oracle_group(run, env: str, distractors=None):
    """The oracle DQN calibration group of ``env``."""
    return run.group(env, REFERENCE_ALGO, distractors, method="oracle", role="reference")


def compare_runs(
    td3_folder: Path, dqn_folder: Path, env: str, names: tuple[str, str] = ("TD3", "DQN")
) -> tuple[str, str]:
    """Claim 2's statistic for two run folders: the verdict (``supported`` when the first's
    curve is better over all seeds at 95%, ``contradicted`` when the second's is, else ``not
    shown``) and the sentence with the numbers, which calls the two ``names``."""
    rng = np.random.default_rng(1)
    td3, td3_best3, lower = curve_stats(td3_folder)
    dqn, dqn_best3, _ = curve_stats(dqn_folder)
    diff, low, high = difference(td3, dqn, rng)
    best = td3_best3 - dqn_best3
    better = (high < 0) if lower else (low > 0)
    worse = (low > 0) if lower else (high < 0)
    best_better = best < 0 if lower else best > 0
    quantity = (
        "steps per episode (lower is better)" if lower else "success ratio (higher is better)"
    )
    verdict = "supported" if better else ("contradicted" if worse else "not shown")
    text = (
        f"{env}: mean {quantity} over training, {names[0]} − {names[1]} = {diff:+.2f} "
        f"[95% CI {low:+.2f}, {high:+.2f}] over all seeds; {best:+.2f} on the best 3 of each "
        f"({f'{names[0]} ahead' if best_better else f'{names[1]} ahead or level'} on the "
        "paper's statistic)."
    )
    return verdict, text


def sensitivity_lines(run) -> list[str]:
    """Claim 2 with one TD3 or DQN setting changed at a time, against the other algorithm's
    paper group: whether the contradiction is a property of the method or of one setting."""
    env = SENSITIVITY_ENV
    groups = [run.group(env, "td3"), run.group(env, "dqn"), oracle_group(run, env)]
    missing = waiting_for(run, groups + run.sensitivity_groups(), [(env, "sarl"), (env, "mdp-h")])
    if missing:
        verdict, evidence = pending(missing)
        return [f"**{verdict}.** {evidence}"]
    paper = {algo: run.policy_folder(run.group(env, algo)) for algo in ("td3", "dqn")}
    rows = [
        "| setting | TD3 run | DQN run | verdict | TD3 − DQN |",
        "|---|---|---|---|---|",
    ]
    faster, verdicts = [], []
    variants = [("the paper's (σ 0.35, 1000 start steps, ε 0.25)", paper["td3"], paper["dqn"])]
    for group in run.sensitivity_groups():
        folder = run.policy_folder(group)
        setting = ", ".join(f"{key} {value}" for key, value in group.settings)
        pair = (folder, paper["dqn"]) if group.algo == "td3" else (paper["td3"], folder)
        variants.append((f"{group.algo} {setting}", *pair))
    for setting, td3, dqn in variants:
        verdict, text = compare_runs(td3, dqn, env)
        verdicts.append(verdict)
        if verdict == "supported":
            faster.append(setting)
        statistic = text.split("TD3 − DQN = ", 1)[1]
        rows.append(f"| {setting} | `{td3.name}` | `{dqn.name}` | {verdict} | {statistic} |")
    contradicted = sum(v == "contradicted" for v in verdicts)
    if faster:
        line = f"TD3 converges faster than DQN under: {'; '.join(faster)}."
    elif contradicted == len(verdicts):
        line = (
            f"The contradiction holds across all {len(verdicts)} settings: DQN is faster in each."
        )
    else:
        line = (
            f"TD3 is faster under none of the {len(verdicts)} settings; DQN is faster in "
            f"{contradicted} of them and level (interval across 0) in the rest."
        )
    verdict, evidence = gate("decided", line, policy_input_problems(run, env))
    intro = (
        f"The claim 2 comparison on {env} again, 10 seeds a run, with one setting changed at a "
        "time: TD3's exploration σ, its uniform start steps, the `preact_penalty` remedy, and "
        "DQN's ε; each changed run is read against the other algorithm's paper run. The "
        "statistic is claim 2's: the mean over training of steps per episode (lower is "
        "better), TD3 − DQN over all seeds with a 95% bootstrap interval, then on the best 3."
    )
    head = f"**Verdict: {evidence}**" if verdict == "decided" else f"**{verdict}.** {evidence}"
    return [intro, "", head, "", *rows]


def continuous_lines(run) -> list[str]:
    """Beyond the paper: latent TD3 (sarl) against TD3 on the env's own box (mdp-h's latent
    states), with TD3 on the oracle as the calibration, gated like the discrete claims."""
    env = CONTINUOUS_ENV
    latent, raw, oracle = run.policy_groups(env)
    missing = waiting_for(run, [latent, raw, oracle], [(env, "sarl"), (env, "mdp-h")])
    intro = (
        f"`{env}`: the robot's arena and reward, with the action (v, ω) in [−1, 1]² (the "
        "paper's footnote: ψ_e takes the raw action, δ_d regresses it with a squared error). "
        "Latent TD3 acts in sarl's ā and sends δ_d(ā) clipped to the box; `td3-raw` is the "
        "same TD3 acting in the box itself on mdp-h's latent states, so it has no action "
        "representation; TD3 on the oracle's true state is the calibration. The statistic is "
        "the robot claims': the mean success ratio over training (higher is better), all seeds "
        "with a 95% bootstrap interval, then on the best 3."
    )
    if missing:
        verdict, evidence = pending(missing)
    else:
        folders = [run.policy_folder(g) for g in (latent, raw)]
        problems = [
            problem
            for method in ("sarl", "mdp-h")
            for problem in representation_problems(env, method, repr_metrics(run, env, method))
        ]
        problems += oracle_problems(
            env,
            success_curves(run.policy_folder(oracle)),
            run.scale.policy_steps[env],
            agent="oracle TD3",
        )
        measured = compare_runs(*folders, env, names=("latent TD3", "TD3 on raw actions"))
        verdict, evidence = gate(*measured, problems)
    claim = "Latent TD3 learns faster than TD3 on the raw actions"
    table = f"Its runs are tabled under [Policies](#{env})."
    return [intro, "", f"**{claim}: {verdict}.** {evidence}", "", table]


def distractor_claim(run) -> tuple[str, str]:
    """The latent policy keeps its final success with unseen distractors."""
    env = "maze5-distractors"
    groups = [run.group(env, "td3", n) for n in (0, 1, 2, 3)] + [oracle_group(run, env, 0)]
    missing = waiting_for(run, groups, [(env, "sarl")])
    if missing:
        return pending(missing)
    rng = np.random.default_rng(2)
    parts, successes = [], []
    for n in (0, 1, 2, 3):
        folder = run.policy_folder(run.group("maze5-distractors", "td3", n))
        success = np.array([f["success_rate"] for f in final_evals(folder)])
        low, high = interval(success, rng)
        successes.append(success.mean())
        parts.append(
            f"{n} distractor{'s' * (n != 1)}: {success.mean():.2f} [{low:.2f}, {high:.2f}], "
            f"best 3 {np.sort(success)[-3:].mean():.2f}"
        )
    if successes[0] < 0.5:
        verdict = "not testable here (TD3 did not learn the maze without distractors)"
    elif min(successes[1:]) >= successes[0] - 0.1:
        verdict = "supported"
    else:
        verdict = "not supported"
    evidence = (
        "TD3 final greedy success, all seeds [95% CI] and the best 3 (the paper's statistic): "
        + "; ".join(parts)
        + ". *Robust* means within 0.1 of the distractor-free success."
    )
    problems = representation_problems(env, "sarl", repr_metrics(run, env, "sarl"))
    problems += oracle_calibration(run, env, 0)
    return gate(verdict, evidence, problems)


def remedy_rows(run) -> list[str]:
    """Beyond the paper: TD3 with each coverage remedy against the paper's decoder."""
    rng = np.random.default_rng(3)
    lines = []
    for env in (e for e in REMEDY_ENVS if e in run.scale.envs):
        remedies = [g for g in run.policy_groups(env) if g.role == "beyond"]
        missing = waiting_for(run, [run.group(env, "td3"), *remedies], [(env, "sarl")])
        if missing:
            lines.append(f"- {env}: {pending(missing)[1]}")
            continue
        paper = np.array(
            [f["success_rate"] for f in final_evals(run.policy_folder(run.group(env, "td3")))]
        )
        share = repr_metrics(run, env, "sarl").get("decoder_min_share", float("nan"))
        for group in run.policy_groups(env):
            if group.role != "beyond":
                continue
            remedy = np.array([f["success_rate"] for f in final_evals(run.policy_folder(group))])
            diff, low, high = difference(remedy, paper, rng)
            lines.append(
                f"- {env}, `{group.remedy}` against the paper's argmax δ_d(ā) (sarl's "
                f"decoder_min_share {share:.3f}): final success {remedy.mean():.2f} vs "
                f"{paper.mean():.2f} over {len(remedy)} and {len(paper)} seeds, difference "
                f"{diff:+.2f} [95% CI {low:+.2f}, {high:+.2f}]."
            )
    return lines


def planning_rows(run) -> list[str]:
    """Beyond the paper: the latent plan's evaluation at 0 env steps, per env."""
    rows = [
        "| env | seeds | success [min, max] | excess steps | its sarl representation |",
        "|---|---|---|---|---|",
    ]
    for env in run.scale.envs:
        for group in run.policy_groups(env):
            if group.algo != "plan":
                continue
            if waiting_for(run, [group], [(env, "sarl")]):
                rows.append(f"| {env} | not finished yet | | | |")
                continue
            finals = final_evals(run.policy_folder(group))
            success = np.array([f["success_rate"] for f in finals])
            excess = np.array([f.get("mean_excess_steps", np.nan) for f in finals])
            problems = representation_problems(env, "sarl", repr_metrics(run, env, "sarl"))
            state = "passes the diagnostics" if not problems else "; ".join(problems)
            count = group.distractors
            tag = env if count is None else f"{env}, {count} distractor{'s' * (count != 1)}"
            rows.append(
                f"| {tag} | {len(finals)} | {success.mean():.2f} [{success.min():.2f}, "
                f"{success.max():.2f}] | {mean_or_dash(excess)} | {state} |"
            )
    return rows


# -- provenance ---------------------------------------------------------------------------
#: Artifacts made by other code that the header names one by one (the rest are counted).
LISTED_OTHER_CODE = 8


def code_lines(run) -> list[str]:
    """The header's account of the code behind the report: which code versions made its
    artifacts (datasets, representations, policy seeds), those made by other code than the
    report's own by name, and that reuse is the default."""
    made: dict[str, list[Path]] = {}
    codes: dict[str, dict | None] = {}
    for path in run.artifacts():
        if path.exists():
            code = artifact_code(path)
            key = (code or {}).get("sources_sha256", "none")
            made.setdefault(key, []).append(path)
            codes[key] = code
    if not made:
        return []
    ours = code_version()
    lines = [
        f"Code: this report was written by `{describe_code(ours)}`. Its "
        f"{sum(map(len, made.values()))} artifacts (datasets, representations, policy seeds) "
        "were made by:",
        "",
    ]
    other = []
    for key, paths in sorted(made.items(), key=lambda item: -len(item[1])):
        mine = same_code(codes[key], ours)
        whose = "this code" if mine else "**other code**"
        lines.append(f"- `{describe_code(codes[key])}` ({whose}): {len(paths)}")
        other += [] if mine else paths
    if other:
        shown = ", ".join(f"`{p.relative_to(run.work)}`" for p in other[:LISTED_OTHER_CODE])
        more = len(other) - LISTED_OTHER_CODE
        lines += ["", f"Made by other code: {shown}{f', and {more} more' if more > 0 else ''}."]
    redone = f" This run redid {len(run.refit)} made by other code." if run.refit else ""
    lines += [
        "",
        "Reuse is the default: a finished artifact whose inputs still match is reused, whatever "
        "code made it. `reproduce.py --refit-other-code` redoes those made by other code; "
        f"`sarl info PATH` shows any artifact's code.{redone}",
        "",
    ]
    return lines


# -- the document ---------------------------------------------------------------------------
#: The paper's claims, each with the envs its evidence needs.
CLAIMS = (
    (
        "sarl and mdp-h recover the grid, d-mdp only partly, jsae and jsae-c struggle",
        ("maze6", "maze14"),
    ),
    ("The latent TD3 converges faster than DQN as mazes grow (maze14, 8 actions)", ("maze14",)),
    ("The latent policy is robust to unseen distractors", ("maze5-distractors",)),
    ("The latent policy beats DQN on the robot (3 actions)", ("robot3",)),
    ("The latent policy beats DQN on the robot (8 actions)", ("robot8",)),
)


def claim_verdicts(run, means: dict[str, dict]) -> list[tuple[str, tuple[str, str]]]:
    """Each claim with its verdict and evidence; a claim whose envs this scale does not run
    says so (another scale's report decides it)."""
    scale = run.scale

    def grid() -> tuple[str, str]:
        mazes = [env for env in scale.repr_envs if env.startswith("maze")]
        missing = waiting_for(run, (), [(env, m) for env in mazes for m in LEARNED_METHODS])
        return pending(missing) if missing else grid_claim(means)

    decide = [
        grid,
        lambda: compare_claim(run, "maze14"),
        lambda: distractor_claim(run),
        lambda: compare_claim(run, "robot3"),
        lambda: compare_claim(run, "robot8"),
    ]
    out = []
    for (claim, envs), verdict in zip(CLAIMS, decide, strict=True):
        needs_repr = envs == CLAIMS[0][1]
        present = set(envs) <= set(scale.repr_envs if needs_repr else scale.envs)
        if present:
            out.append((claim, verdict()))
        else:
            out.append((claim, ("not run at this scale", f"needs {', '.join(envs)}.")))
    return out


def calibration_text(envs: tuple[str, ...]) -> str:
    """Which runs calibrate the budget: DQN on the references for discrete actions, TD3 on
    the oracle for continuous ones."""
    discrete = [env for env in envs if env != CONTINUOUS_ENV]
    parts = []
    if discrete:
        where = "every env" if len(discrete) == len(envs) else ", ".join(discrete)
        parts.append(
            "DQN on the `oracle` (the env's true state, scaled) and `random` (a frozen random "
            f"φ_e) references, on {where}"
        )
    if CONTINUOUS_ENV in envs:
        parts.append(f"TD3 on the `oracle` on {CONTINUOUS_ENV}")
    return f"Calibration: {'; '.join(parts)}."


def deviation_text(run) -> str:
    """The scale's settings that are not the paper's, why, and (for DQN, where its calibration
    variants have run) what the oracle calibration reached with and without them."""
    parts = []
    for env, deviations in run.scale.deviations.items():
        for deviation in deviations:
            measured = ""
            if deviation is run.scale.dqn_deviation(env):
                where = f"DQN on {env} (every DQN group, the calibration's too, but its variants)"
                finding = variant_finding(run, env)
                measured = f" (measured: {finding})" if finding else ""
            else:
                algos = "every" if deviation.algos is None else " and ".join(deviation.algos)
                where = f"{algos} group on {env} (the calibration and its variants too)"
            parts.append(f", except {where}: {deviation.description}{measured}")
    return "".join(parts)


def paper_deviation_text() -> str:
    """sarl's standing departures from the paper (:data:`sarl_cli.paper.DEVIATIONS`), which
    every scale inherits but where it pins a setting back (patience 0 here)."""
    items = [
        f"{name}: {d.what} ({d.why})"
        for name, d in DEVIATIONS.items()
        if name != "repr.patience"  # the reproduction pins patience 0, the paper's
    ]
    return "sarl's own departures from the paper, in every group: " + "; ".join(items) + "."


def header_lines(run, scale_name: str, minutes: float | None) -> list[str]:
    """What made the report: command, date, code, machine, and the scale's sizes.
    ``minutes`` is reproduce.py's wall time; None where results_report.py rewrote the report
    from finished artifacts (then no invocation made or reused any)."""
    scale, envs = run.scale, run.scale.envs
    hardware = probe_hardware(resolve_device(run.device))
    made = f"`python examples/reproduce.py --scale {scale_name}`"
    machine = (
        f"on {dt.date.today().isoformat()} with sarl {__version__} ({platform.machine()}, "
        f"{hardware.device}: {hardware.describe()}, {os.cpu_count()} cores)"
    )
    if minutes is None:
        origin = (
            f"Written by `python examples/results_report.py --scale {scale_name}` {machine} "
            f"from the artifacts {made} made."
        )
    else:
        origin = (
            f"Generated by {made} {machine}; this invocation took {minutes:.0f} min and reused "
            f"{run.skipped} finished artifacts."
        )
    return [
        f"# Reproduction results: `--scale {scale_name}`",
        "",
        f"{origin} The scale's cost: {scale.expected}. Every number is read from the "
        f"artifacts in `{run.work}`; `commands.log` there lists each `sarl` command that made "
        "them, with its seconds.",
        "",
        *code_lines(run),
        "| setting | " + " | ".join(envs) + " |",
        "|---" * (len(envs) + 1) + "|",
        "| dataset transitions | " + " | ".join(str(scale.samples[e]) for e in envs) + " |",
        "| representation epochs | " + " | ".join(str(scale.epochs[e]) for e in envs) + " |",
        "| policy env steps per seed | "
        + " | ".join(str(scale.policy_steps[e]) for e in envs)
        + " |",
        "",
        "Representations: "
        + ", ".join(f"{scale.repr_seeds[e]} seed(s) per method on {e}" for e in scale.repr_envs)
        + (", " if scale.repr_envs else "")
        + f"sarl and mdp-h (seed 0) on {'the other envs' if scale.repr_envs else 'each env'} "
        "(precision auto: bf16 where native, else fp32). Policies: "
        f"{scale.policy_seeds} seeds per algorithm, {scale.evals_per_run} evaluations of "
        f"{scale.eval_episodes} episodes each, greedy but where named below. All other "
        f"settings are the paper's (Tables 1 and 2), but for sarl's own departures below"
        f"{deviation_text(run)}. {calibration_text(envs)}",
        "",
        paper_deviation_text(),
        "",
        thresholds_text(),
        "",
    ]


def write_report(run, scale_name: str, minutes: float | None, path: Path) -> None:
    scale = run.scale
    figures = Path(run.figures.name)  # relative to the report beside it
    lines = header_lines(run, scale_name, minutes)
    means = {}
    repr_sections = []
    for env in scale.repr_envs:
        table, means[env] = repr_table(run, env)
        repr_sections += [
            f"### {env}",
            "",
            *table,
            "",
            f"![PCA of {env}]({figures}/pca-{env}.png)",
            "",
        ]
    for env in (e for e in scale.envs if e not in scale.repr_envs):
        table, _ = repr_table(run, env, tuple(dict.fromkeys(POLICY_METHOD.values())))
        repr_sections += [f"### {env} (the policies' representations)", "", *table, ""]
    lines += ["## The paper's claims", ""]
    for k, (claim, (verdict, evidence)) in enumerate(claim_verdicts(run, means), start=1):
        lines += [f"{k}. **{claim}: {verdict}.** {evidence}", ""]
    if "maze6" in scale.envs:
        verdict, maze6 = compare_claim(run, "maze6")
        lines += [f"For contrast, TD3 against DQN on maze6 ({verdict}): {maze6}", ""]
    if scale.sensitivity:
        lines += ["## Claim 2 sensitivity", "", *sensitivity_lines(run), ""]
    if CONTINUOUS_ENV in scale.envs:
        lines += ["## Continuous actions (beyond the paper)", "", *continuous_lines(run), ""]
    lines += [
        "## Representations (Fig. 5, 6 and 9)",
        "",
        "Held-out metrics (split by episode), mean ± std over seeds. Hits@1 and MRR rank each "
        "predicted next latent among all distinct held-out next latents, with ties counted "
        "against the model; probe R² is a linear map from s̄ to the ground-truth state. jsae's "
        "prediction is not tied to φ_e(o′) by any of its losses, so its Hits@1 is low by "
        "construction.",
        "",
        *repr_sections,
        *(
            [
                f"![latent actions, maze14]({figures}/actions-maze14.png)",
                f"![latent transitions, maze14]({figures}/transitions-maze14.png)",
            ]
            if "maze14" in scale.repr_envs
            else []
        ),
        "",
        "## Policies (Fig. 7 and 10)",
        "",
        "Final success is the last evaluation from fixed starts (greedy, but where the header "
        "names another protocol; its mean return, in "
        "italics, where the env reports no success); excess steps are over "
        "the BFS shortest path (mazes). The curve mean is the mean over training of the "
        "learning curve: steps per episode on mazes (lower is better), success ratio on the "
        "robot. *Best 3* is the paper's statistic; *all seeds* with a bootstrap interval is the "
        "honest one.",
        "",
    ]
    for env in scale.envs:
        picture = f"![curves {env}]({figures}/curves-{env}.png)"
        lines += [f"### {env}", "", *policy_rows(run, env), "", picture, ""]
    remedies, plans = remedy_rows(run), planning_rows(run)
    if remedies:
        lines += [
            "## Latent-action coverage (beyond the paper)",
            "",
            "TD3's uniform start steps and σ = 0.35 noise rarely reach an action whose share of "
            "the box [−1, 1]^dim ā under δ_d is small (`decoder_min_share`). The remedy "
            "`--set latent_action_decoding=nearest-code` acts with the action whose code "
            "ψ_e(s̄, a) lies nearest ā, which gives every action a cell in every state. These rows "
            "are not the paper's; its rows above stay as they are.",
            "",
            *remedies,
            "",
        ]
    if len(plans) > 2:  # a header and a rule, then a row per plan group
        lines += [
            "## Planning (beyond the paper)",
            "",
            "`sarl fit-policy --algo plan`: value iteration in an abstract MDP over the latent "
            "prototypes of sarl's dataset, evaluated from the same fixed starts as the other "
            "groups of its env (greedily, but where the header names another protocol) at 0 env "
            "steps. Its transitions and rewards are the dataset's own wherever it took an action "
            "from a prototype (`plan_model=observed`, the default) and sarl's T̄ and R̄ elsewhere. "
            "The unseen distractors are in no prototype: the plan acts through the prototypes "
            "nearest their latents. The paper leaves planning to future work.",
            "",
            *plans,
            "",
        ]
    path.write_text("\n".join(lines) + "\n")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scale", choices=SCALES, default="quick")
    parser.add_argument("--work", type=Path, default=None)
    parser.add_argument(
        "--report", type=Path, default=None, help="default: the one reproduce.py writes"
    )
    parser.add_argument(
        "--runs",
        type=Path,
        nargs="+",
        help="instead of a report: print the policy table of these run folders, of any env "
        "(the return stands in for success where the env reports none)",
    )
    args = parser.parse_args(argv)
    if args.runs:
        print("\n".join(run_folder_rows(args.runs)))
        return
    work = args.work or Path("runs") / f"reproduce-{args.scale}"
    options = argparse.Namespace(device="cpu", workers=1, backend="local", address=None)
    report = args.report or default_report(args.scale)
    run = Reproduction(SCALES[args.scale], work, figures_beside(report), options)
    write_report(run, args.scale, None, report)
    print(f"wrote {report}")


if __name__ == "__main__":
    main()
