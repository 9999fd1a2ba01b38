"""What a claim's evidence is, and whether it is finished: the held-out metrics of the
representations a claim reads (one seed's, or the mean over the seeds its policies train on),
and the representations and policy groups that are not finished on the scale's inputs."""

from __future__ import annotations

import json

import numpy as np

from sarl_cli.experiments.diagnostics import representation_problems
from sarl_cli.experiments.experiment import Experiment

Verdict = tuple[str, str]
#: A claim whose runs are not all finished: the report can be written (and committed) while a
#: long scale is still running, and a rerun resumes them.
WAITING = "not decided yet"


def repr_metrics(run: Experiment, env: str, method: str, seed: int = 0) -> dict[str, float]:
    """The held-out metrics a representation checkpoint records."""
    checkpoint = run.representation(env, method, seed)
    return json.loads(checkpoint.with_name(checkpoint.name + ".json").read_text())["metrics"]


def seed_repr_metrics(run: Experiment, env: str, method: str) -> list[dict[str, float]]:
    """The held-out metrics of each representation seed a method's policies train on."""
    return [repr_metrics(run, env, method, s) for s in range(run.repr_seeds(env, method))]


def mean_repr_metrics(run: Experiment, env: str, method: str) -> dict[str, float]:
    """The held-out metrics of the representations a method's policies train on, each the
    mean over their seeds (one seed's own where there is one)."""
    return mean_metrics(seed_repr_metrics(run, env, method))


def mean_metrics(seeds: list[dict[str, float]]) -> dict[str, float]:
    """Each metric's mean over the seeds that record it."""
    keys = dict.fromkeys(key for m in seeds for key in m)
    return {key: float(np.mean([m[key] for m in seeds if key in m])) for key in keys}


def repr_problems(run: Experiment, env: str, method: str) -> list[str]:
    """The diagnostics a method's representations fail on ``env``, on each of their seeds,
    each naming the seeds that fail it."""
    seeds = seed_repr_metrics(run, env, method)
    return representation_problems(env, method, mean_metrics(seeds), seeds)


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
