"""A scale's report, rendered from its artifacts: this module computes the verdicts and the
sections, :mod:`.report_tables` the tables, and ``templates/report.md.j2`` holds the document
and its prose.

Every number is read from the representations' and policy seeds' metadata and the policies'
JSONL logs, of a records folder (:mod:`sarl_cli.experiments.recorded`) or a work folder;
nothing is typed in.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import jinja2
import numpy as np

from sarl_cli.experiments import claims
from sarl_cli.experiments.census import code_versions
from sarl_cli.experiments.chains import build_chains, chain_done
from sarl_cli.experiments.comparisons import (
    compare_on,
    compare_runs,
    made_of,
    policy_input_problems,
    repr_parts,
    variant_finding,
)
from sarl_cli.experiments.diagnostics import (
    NOT_DECIDED,
    gate,
    learning_problems,
    oracle_problems,
    thresholds_text,
)
from sarl_cli.experiments.evidence import (
    listed,
    mean_repr_metrics,
    pending,
    repr_problems,
    waiting_for,
)
from sarl_cli.experiments.experiment import Experiment
from sarl_cli.experiments.figures import figures, ready
from sarl_cli.experiments.groups import POLICY_METHOD
from sarl_cli.experiments.published import NOT_LIKE_FOR_LIKE, published_rows
from sarl_cli.experiments.report_tables import (
    planning_rows,
    policy_rows,
    repr_sections,
)
from sarl_cli.experiments.report_text import CONTROLS_SECTION
from sarl_cli.experiments.stats import (
    difference,
    final_evals,
    reports_success,
    return_curves,
    success_curves,
)
from sarl_cli.experiments.tasks import Execution, build_tasks
from sarl_cli.paper import DEVIATIONS
from sarl_cli.repr_config import REFERENCE_METHODS


@dataclass(frozen=True)
class Invocation:
    """What renders the report: the command that renders it, the one that makes the scale's
    artifacts, and what the numbers are read from (a records folder or a work folder)."""

    command: str
    made_by: str
    source: str = "the artifacts in the work folder"
    #: Rendered from records, so the same command renders it again anywhere.
    rerenders: bool = False


def sensitivity(run: Experiment, env: str) -> dict:
    """Claim 2 with one TD3 or DQN setting changed at a time, against the other algorithm's
    paper group: whether the contradiction is a property of the method or of one setting."""
    groups = [run.group(env, "td3"), run.group(env, "dqn"), run.oracle_group(env)]
    groups += run.sensitivity_groups(env)
    missing = waiting_for(run, groups, [(env, "sarl"), (env, "mdp-h")])
    if missing:
        return {"env": env, "verdict": pending(missing), "rows": []}
    paper = {algo: run.policy_folder(run.group(env, algo)) for algo in ("td3", "dqn")}
    faster, found, rows = [], [], []
    variants = [("the paper's (σ 0.35, 1000 start steps, ε 0.25)", paper["td3"], paper["dqn"])]
    for group in run.sensitivity_groups(env):
        folder = run.policy_folder(group)
        setting = ", ".join(f"{key} {value}" for key, value in group.settings)
        pair = (folder, paper["dqn"]) if group.algo == "td3" else (paper["td3"], folder)
        variants.append((f"{group.algo} {setting}", *pair))
    parts = repr_parts(run, run.group(env, "td3"), run.group(env, "dqn"))
    for setting, td3, dqn in variants:
        verdict, text = compare_runs(td3, dqn, env, parts=parts)
        found.append(verdict)
        if verdict == "supported":
            faster.append(setting)
        statistic = text.split("TD3 − DQN = ", 1)[1]
        rows.append(f"| {setting} | `{td3.name}` | `{dqn.name}` | {verdict} | {statistic} |")
    contradicted = sum(v == "contradicted" for v in found)
    if faster:
        line = f"TD3 converges faster than DQN under: {'; '.join(faster)}."
    elif contradicted == len(found):
        line = f"The contradiction holds across all {len(found)} settings: DQN is faster in each."
    else:
        line = (
            f"TD3 is faster under none of the {len(found)} settings; DQN is faster in "
            f"{contradicted} of them and level (interval across 0) in the rest."
        )
    return {"env": env, "verdict": gate("decided", line, policy_input_problems(run, env)),
            "rows": rows}  # fmt: skip


def continuous(run: Experiment, env: str) -> dict:
    """Latent TD3 (sarl) against TD3 on the env's own box (mdp-h's latent states), and latent
    SAC against the same latent TD3, each with TD3 on the oracle as the calibration and gated
    like the discrete claims on the representations it reads."""
    latent, raw, oracle, sac = run.policy_groups(env)
    shown = {"env": env, "robot": env.startswith("robot"), **published(run, env)}
    return {
        **shown,
        "verdict": box_comparison(
            run, (latent, raw), oracle, names=("latent TD3", "TD3 on raw actions")
        ),
        "sac": box_comparison(run, (sac, latent), oracle, names=("latent SAC", "latent TD3")),
    }


def box_comparison(run: Experiment, pair: tuple, oracle, names: tuple[str, str]) -> tuple:
    """``pair``'s first group against its second on a box env: waiting for the chains that make
    either or the calibration, else measured and gated on the methods the two train on."""
    env, methods = pair[0].env, list(dict.fromkeys(group.method for group in pair))
    if missing := waiting_for(run, [*pair, oracle], [(env, method) for method in methods]):
        return pending(missing)
    measured = compare_runs(
        run.policy_folder(pair[0]), run.policy_folder(pair[1]), env, names=names,
        parts=repr_parts(run, *pair),
    )  # fmt: skip
    return gate(*measured, continuous_problems(run, env, oracle, methods))


#: How the published table names the box groups (algo, method).
BOX_GROUP_NAMES = {
    ("td3", "sarl"): "latent TD3 on sarl",
    ("td3-raw", "mdp-h"): "TD3 in the box on mdp-h",
    ("td3", "oracle"): "TD3 on the oracle's state",
    ("sac", "sarl"): "latent SAC on sarl",
}


def published(run: Experiment, env: str) -> dict:
    """The published 100k scores of ``env``'s task, with this scale's own groups in the same
    statistic (the final evaluation's return, mean ± std over seeds) and what the scale spends
    beside the policies' budget: the representation's random interaction."""
    rows = published_rows(run.env_id(env))
    if not rows:
        return {"published": []}
    ours = []
    for group in run.policy_groups(env):
        name = BOX_GROUP_NAMES[(group.algo, group.method)]
        if waiting_for(run, [group]):
            ours.append(f"| sarl: {name} | not finished yet | `{group.name}` |")
            continue
        finals = final_evals(run.policy_folder(group))
        returns = np.array([f["mean_return"] for f in finals])
        at = sorted({f["env_step"] for f in finals})
        ours.append(
            f"| sarl: {name} | {returns.mean():.0f} ± {returns.std(ddof=1):.0f} | "
            f"`{group.name}`, {len(returns)} seeds, at {', '.join(map(str, at))} env steps |"
        )
    plan = run.scale.plan(env)
    repeat = plan.action_repeat or 1
    fits = run.repr_seeds(env, "sarl")
    sac = run.policy_config(next(g for g in run.policy_groups(env) if g.algo == "sac"))
    spent = (
        f"sarl's representations were fitted beforehand on {plan.samples} random transitions "
        f"({plan.samples * repeat} env steps at action repeat {repeat}), which the 100k does not "
        f"count; {'one fit serves' if fits == 1 else f'{fits} fits serve'} all "
        f"{run.scale.policy_seeds} policy seeds, so the ± spans "
        f"{'the policy seeds alone' if fits == 1 else 'fits and policy seeds'}; and its SAC runs "
        f"sarl's settings (learning rate {sac.lr:g}, batch {sac.batch_size}, two layers of "
        f"{sac.hidden}, {sac.start_steps} env steps of uniform actions first), not CURL's or DrQ's"
    )
    return {"published": [*rows, *ours], "spent": spent}


def continuous_problems(run: Experiment, env: str, oracle, methods) -> list[str]:
    """What keeps a box env's comparison undecided: the diagnostics of the ``methods`` its
    policies train on, and the oracle TD3 calibration (its success where the env reports one,
    else that it learns)."""
    problems = [problem for method in methods for problem in repr_problems(run, env, method)]
    folder = run.policy_folder(oracle)
    if reports_success(folder):
        curves = success_curves(folder)
        return problems + oracle_problems(
            env, curves, run.scale.plan(env).policy_steps, agent="oracle TD3"
        )
    return problems + learning_problems(env, return_curves(folder))  # a return to maximise


def remedy_lines(run: Experiment) -> list[str]:
    """TD3 with each coverage remedy against the paper's decoder."""
    rng = np.random.default_rng(3)
    lines = []
    for env in (e for e in run.scale.envs if run.scale.runs(e, "remedy")):
        remedies = [g for g in run.policy_groups(env) if g.role == "beyond"]
        missing = waiting_for(run, [run.group(env, "td3"), *remedies], [(env, "sarl")])
        if missing:
            lines.append(f"- {env}: {pending(missing)[1]}")
            continue
        paper = np.array(
            [f["success_rate"] for f in final_evals(run.policy_folder(run.group(env, "td3")))]
        )
        share = mean_repr_metrics(run, env, "sarl").get("decoder_min_share", float("nan"))
        for group in remedies:
            remedy = np.array([f["success_rate"] for f in final_evals(run.policy_folder(group))])
            parts = repr_parts(run, group, run.group(env, "td3"))
            diff, low, high = difference(remedy, paper, rng, parts=parts)
            lines.append(
                f"- {env}, `{group.remedy}` against the paper's argmax δ_d(ā) (sarl's "
                f"decoder_min_share {share:.3f}): final success {remedy.mean():.2f} vs "
                f"{paper.mean():.2f} over {len(remedy)} and {len(paper)} seeds, difference "
                f"{diff:+.2f} [95% CI {low:+.2f}, {high:+.2f}]."
            )
    return lines


# -- header ---------------------------------------------------------------------------------
#: How the report names an algorithm's groups.
ALGO_NAMES = {"dqn": "DQN", "td3": "TD3", "sac": "SAC"}


def deviation_scope(run: Experiment, env: str, deviation) -> str:
    """The groups of ``env`` a deviation covers, with those whose own settings override it
    named, as the settings the groups run with say (not as the deviation is meant)."""
    covered = [g for g in run.policy_groups(env) if deviation.applies_to(g.algo)]
    wanted = dict(deviation.settings).items()
    overridden = [f"`{g.name}`" for g in covered if not wanted <= dict(run.settings(g)).items()]
    algos = " and ".join(ALGO_NAMES.get(a, a) for a in deviation.algos or ())
    where = f"every {algos + ' ' if algos else ''}group on {env}"
    if not overridden:
        return where
    return f"{where} but {listed(overridden)}"


def scale_deviations(run: Experiment) -> list[dict]:
    """The scale's settings that are not the paper's, where, and (for DQN, where its
    calibration variants have run) what the oracle calibration reached with and without."""
    found = []
    for env in run.scale.envs:
        for deviation in run.scale.deviations(env):
            dqn = deviation is run.scale.dqn_deviation(env)
            found.append({
                "where": deviation_scope(run, env, deviation),
                "what": deviation.description,
                "measured": variant_finding(run, env) if dqn else None,
            })  # fmt: skip
    return found


def own_departures(run: Experiment) -> list[str]:
    """sarl's standing departures from the paper that touch what the scale runs (DQN's where a
    DQN group runs, the maze's on mazes), but where the reproduction pins a setting back
    (patience 0)."""
    runs = {"dqn": any(g.algo == "dqn" for g in run.policy_groups()),
            "maze": any(env.startswith("maze") for env in run.scale.envs)}  # fmt: skip
    return [
        f"{name}: {d.what} ({d.why})"
        for name, d in DEVIATIONS.items()
        if name != "repr.patience" and runs.get(name.split(".")[0], True)
    ]


def calibration_envs(run: Experiment) -> dict:
    discrete = [env for env in run.scale.envs if not run.scale.runs(env, "continuous")]
    box = [env for env in run.scale.envs if run.scale.runs(env, "continuous")]
    every = len(discrete) == len(run.scale.envs)
    return {"discrete": "every env" if every else ", ".join(discrete), "box": box,
            "any_discrete": bool(discrete)}  # fmt: skip


def representation_seeds(run: Experiment) -> str:
    """How many seeds each method is fitted at, env by env, as the scale's fits are (a method
    with fewer seeds than the others is named with its own count)."""
    parts, jobs = [], run.repr_jobs()
    for env in run.scale.envs:
        fitted = [m for e, m, _ in jobs if e == env and m not in REFERENCE_METHODS]
        by_count: dict[int, list[str]] = {}
        for method in dict.fromkeys(fitted):
            by_count.setdefault(run.repr_seeds(env, method), []).append(method)
        counts = [
            f"{n} seed{'s' if n > 1 else ''}{' each' if len(methods) > 1 else ''} of "
            f"{listed(methods)}"
            for n, methods in sorted(by_count.items(), reverse=True)
        ]
        parts.append(f"{' and '.join(counts)} on {env}")
    references = listed(list(REFERENCE_METHODS))
    return f"{'; '.join(parts)}; 1 of each reference ({references}) on every env"


def seeding(run: Experiment) -> dict:
    """The representation seeds, and whether any group's policy seeds are spread over several
    representations (its intervals then resample both)."""
    policy_methods = tuple(dict.fromkeys(POLICY_METHOD.values()))
    spread = any(
        run.repr_seeds(env, method) > 1 for env in run.scale.envs for method in policy_methods
    )
    return {"representations": representation_seeds(run), "spread": spread}


#: Chains the status line names one by one (the rest are counted).
LISTED_WAITING = 6


def chain_status(run: Experiment) -> dict:
    """Which of the scale's chains are finished on its current request, and when the last
    was recorded (for a records folder)."""
    chains = build_chains(run, build_tasks(run, Execution()))
    recorded = [c.name for c in chains if chain_done(run, c)]
    waiting = [f"`{c.name}`" for c in chains if c.name not in recorded]
    shown = ", ".join(waiting[:LISTED_WAITING])
    more = len(waiting) - LISTED_WAITING
    seeds = (
        f"{run.scale.policy_seeds} policy seeds per group; its representation seeds are listed "
        "under [How this report was made](#how-this-report-was-made)"
    )
    return {
        "total": len(chains),
        "seeds": seeds,
        "recorded": recorded,
        "finished": not waiting,
        "waiting": shown + (f" and {more} more" if more > 0 else ""),
        "last": run.last_recorded(),
    }


# -- the document ---------------------------------------------------------------------------
TEMPLATES = jinja2.Environment(
    loader=jinja2.PackageLoader("sarl_cli.experiments", "templates"),
    trim_blocks=True,
    lstrip_blocks=True,
    keep_trailing_newline=True,
    undefined=jinja2.StrictUndefined,
    autoescape=False,  # Markdown, not HTML
)


def render_report(run: Experiment, invocation: Invocation) -> str:
    """The report's Markdown: a function of what ``run`` reads alone (never of the machine
    or the day it is rendered on)."""
    scale = run.scale
    contrast = compare_on(run, "maze6") if "maze6" in scale.envs else None
    context = {
        "scale": scale,
        "invocation": invocation,
        "status": chain_status(run),
        "chains": run.chain_rows(),
        "made": {
            "machines": run.machines(),
            "precisions": run.precisions(),
            "fingerprints": run.dataset_fingerprints(),
        },
        "figures": Path(run.figures.name),  # relative to the report beside it
        "drawn": {f.name for f in figures(run) if ready(run, f)},  # a link only to these
        "census": code_versions(run),
        "measured": run.cost().describe(),
        "plans": [scale.plan(env) for env in scale.envs],
        "deviations": scale_deviations(run),
        "own_departures": own_departures(run),
        "calibration": calibration_envs(run),
        "seeding": seeding(run),
        "thresholds": thresholds_text(
            returns=any(not e.startswith(("maze", "robot")) for e in scale.envs)
        ),
        "verdicts": claims.verdicts(run),
        "contrast": contrast,
        "controls_section": CONTROLS_SECTION,
        "made_of": [
            line for e in scale.envs if scale.runs(e, "controls") for line in made_of(run, e)
        ],
        "sensitivity": [sensitivity(run, e) for e in scale.envs if scale.runs(e, "sensitivity")],
        "continuous": [continuous(run, e) for e in scale.envs if scale.runs(e, "continuous")],
        "not_like_for_like": NOT_LIKE_FOR_LIKE,
        "repr_sections": repr_sections(run),
        "policy_sections": [{"env": e, "rows": policy_rows(run, e)} for e in scale.envs],
        "remedies": remedy_lines(run),
        "plans_rows": planning_rows(run),
        "not_decided": NOT_DECIDED,
    }
    return TEMPLATES.get_template("report.md.j2").render(context)
