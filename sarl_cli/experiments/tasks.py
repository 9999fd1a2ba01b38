"""A scale's artifacts as a task graph, and the ``sarl`` command that brings each up to date.

Datasets feed representations, representations feed policy groups, and both feed figures. A
task asks sarl's own rules whether its artifact is finished on its inputs *when it runs*,
after its inputs were brought up to date, so a rerun runs nothing that is finished, resumes
unfinished policy seeds, and redoes what is stale.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from sarl_cli.experiments.experiment import Experiment
from sarl_cli.experiments.groups import PolicyGroup
from sarl_cli.policy.run_folder import EVALS, seed_folder
from sarl_cli.policy.seed_status import DONE, RESTART, RESUME
from sarl_cli.provenance import artifact_code, equivalence
from sarl_cli.repr.config import LEARNED_METHODS


@dataclass(frozen=True)
class Task:
    """One node: ``kind`` (collect, fit-repr, fit-policy, plot) of ``target``, after ``deps``
    (task names). ``cpus`` is what a scheduler reserves for it (a policy group's workers)."""

    name: str
    kind: str
    target: tuple
    deps: tuple[str, ...] = ()
    cpus: int = 1


@dataclass(frozen=True)
class Execution:
    """How the commands compute, never what: device, local workers per policy group, and
    whether finished artifacts made by other code are redone."""

    device: str = "auto"
    workers: int = 2
    refit_other_code: bool = False


def as_set_value(value: str | float | int | bool) -> str:
    """A setting as ``sarl fit-policy --set`` reads it back: JSON, or the text of a string."""
    return value if isinstance(value, str) else json.dumps(value)


def build_tasks(experiment: Experiment, execution: Execution) -> list[Task]:
    """Every task of the scale, each after the tasks it reads (a topological order): the
    datasets, the representations policies train on, the policies, then the representations
    only the five-method comparison reads, so a long run's policy claims finish hours before
    its last comparison fit (tasks run in this order as their inputs allow)."""
    collects = [Task(f"collect {env}", "collect", (env,)) for env in experiment.scale.envs]
    fits = {}
    for env, method, seed in experiment.repr_jobs():
        name = f"fit-repr {experiment.representation(env, method, seed).stem}"
        fits[name] = Task(name, "fit-repr", (env, method, seed), (f"collect {env}",))
    policies = []
    for group in experiment.policy_groups():
        for (repr_seed, _), name in zip(
            experiment.seed_parts(group), policy_task_names(experiment, group), strict=True
        ):
            rep = experiment.representation(group.env, group.method, repr_seed).stem
            deps = (f"fit-repr {rep}",)
            policies.append(Task(name, "fit-policy", (group, repr_seed), deps, execution.workers))
    read = {dep for task in policies for dep in task.deps}
    first = [task for name, task in fits.items() if name in read]
    last = [task for name, task in fits.items() if name not in read]
    plots = [Task(f"plot {f.name}", "plot", (f,), f.deps) for f in figures(experiment)]
    return [*collects, *first, *policies, *last, *plots]


def policy_task_names(experiment: Experiment, group: PolicyGroup) -> list[str]:
    """One task per representation seed the group's policy seeds train on."""
    parts = experiment.seed_parts(group)
    if len(parts) == 1:
        return [f"fit-policy {group.name}"]
    reps = [experiment.representation(group.env, group.method, r).stem for r, _ in parts]
    return [f"fit-policy {group.name} on {rep}" for rep in reps]


@dataclass(frozen=True)
class Figure:
    """One result figure: its file name, the ``sarl plot`` arguments before ``--out``, the
    artifacts it is drawn from and the tasks that make them."""

    name: str
    args: tuple[str, ...]
    inputs: tuple[Path, ...]
    deps: tuple[str, ...]


def figures(experiment: Experiment) -> list[Figure]:
    """The paper's result figures: PCA panels of the five methods, maze14's latent actions and
    transitions, and each env's learning curves."""
    scale, out = experiment.scale, []
    for env in scale.repr_envs:
        reps = [experiment.representation(env, m, 0) for m in LEARNED_METHODS]
        name = f"pca-{env}"
        args = ("compare", *map(str, reps), "--kind", "pca", "--name", name)
        out.append(Figure(name, args, tuple(reps), tuple(f"fit-repr {r.stem}" for r in reps)))
    for kind in ("actions", "transitions") if "maze14" in scale.repr_envs else ():
        rep = experiment.representation("maze14", "sarl", 0)
        name = f"{kind}-maze14"
        args = ("compare", str(rep), "--kind", kind, "--name", name)
        out.append(Figure(name, args, (rep,), (f"fit-repr {rep.stem}",)))
    for env in scale.envs:
        groups = experiment.policy_groups(env)
        folders = [experiment.policy_folder(g) for g in groups]
        name = f"curves-{env}"
        evals = tuple(seed_folder(f, s) / EVALS for f in folders for s in range(scale.policy_seeds))
        deps = tuple(name for g in groups for name in policy_task_names(experiment, g))
        out.append(Figure(name, ("curves", *map(str, folders), "--name", name), evals, deps))
    return out


class Commands:
    """The command that brings a task's artifact up to date, or None where it is."""

    def __init__(self, experiment: Experiment, execution: Execution):
        self.experiment, self.execution = experiment, execution

    def __call__(self, task: Task) -> tuple[list[str] | None, bool]:
        """The command (None: up to date) and whether it redoes an artifact of other code."""
        return getattr(self, task.kind.replace("-", "_"))(*task.target)

    def _other_code(self, *paths: Path) -> bool:
        """With ``refit_other_code``: whether any finished artifact here was made by other
        code than this sarl's, neither the same nor equivalent (then it is redone, and the
        report says so)."""
        return self.execution.refit_other_code and any(
            p.exists() and equivalence(artifact_code(p))[0] == "other" for p in paths
        )

    def collect(self, env: str):
        ex = self.experiment
        path, samples = ex.dataset(env), ex.scale.plan(env).samples
        fresh = ex.dataset_up_to_date(env)
        refit = fresh and self._other_code(path)
        if fresh and not refit:
            return None, False
        command = ["collect", "--env", ex.env_id(env), "--samples", str(samples)]
        plan = ex.scale.plan(env)
        command += ["--pixels"] if plan.pixels else []
        command += [] if plan.obs_size is None else ["--obs-size", str(plan.obs_size)]
        command += [] if plan.frame_stack == 1 else ["--frame-stack", str(plan.frame_stack)]
        command += (
            [] if plan.action_repeat is None else ["--action-repeat", str(plan.action_repeat)]
        )
        return [*command, "--out", str(path), "--force"], refit

    def fit_repr(self, env: str, method: str, seed: int):
        ex = self.experiment
        out, config = ex.representation(env, method, seed), ex.repr_config(env, method, seed)
        refit = ex.repr_up_to_date(env, method, seed) and self._other_code(out)
        if ex.repr_up_to_date(env, method, seed) and not refit:
            return None, False
        return [
            "fit-repr", "--method", method, "--data", str(ex.dataset(env)),
            "--epochs", str(config.epochs),
            "--patience", str(config.patience),  # 0: every scale runs its fixed epoch count
            "--min-delta", str(config.min_delta), "--min-rel-delta", str(config.min_rel_delta),
            "--seed", str(seed),
            *(["--set", f"encoder={config.encoder}"] if ex.scale.plan(env).encoder else []),
            "--precision", config.precision,  # auto: bf16 only where computed natively
            "--device", self.execution.device, "--out", str(out), "--force",
        ], refit  # fmt: skip

    def fit_policy(self, group: PolicyGroup, repr_seed: int):
        """The seeds of ``group`` that train on representation ``repr_seed``: all of them
        (``--seeds N``) where the method has one seed, else their share (``--seed-list``)."""
        ex = self.experiment
        parts = dict(ex.seed_parts(group))
        seeds = parts[repr_seed]
        state = ex.part_state(group, repr_seed)
        checkpoints = [c for k, c in enumerate(ex.seed_checkpoints(group)) if k in seeds]
        refit = state != RESTART and self._other_code(*checkpoints)
        state = RESTART if refit else state
        if state == DONE:
            return None, False
        config = ex.policy_config(group)
        kwargs = (
            []
            if group.distractors is None
            else ["--env-kwarg", f"n_distractors={group.distractors}"]
        )
        kwargs += [f"--set={key}={as_set_value(value)}" for key, value in ex.settings(group)]
        rep = ex.representation(group.env, group.method, repr_seed)
        which = (
            ["--seeds", str(ex.scale.policy_seeds)]
            if len(parts) == 1
            else ["--seed-list", ",".join(map(str, seeds))]
        )
        return [
            "fit-policy", "--algo", group.algo, "--repr", str(rep), "--env", ex.env_id(group.env),
            *kwargs,
            "--steps", str(config.steps), *which,
            "--eval-every", str(config.eval_every),
            "--set", f"eval_episodes={config.eval_episodes}",
            "--workers", str(self.execution.workers), "--device", self.execution.device,
            "--out", str(ex.policy_folder(group)),
            "--resume" if state == RESUME else "--force",
        ], refit  # fmt: skip

    def plot(self, figure: Figure):
        """Redrawn when it is missing or older than any artifact it is drawn from."""
        png = self.experiment.figures / f"{figure.name}.png"
        inputs = [p.stat().st_mtime for p in figure.inputs if p.exists()]
        if png.exists() and png.stat().st_mtime >= max(inputs, default=0):
            return None, False
        return ["plot", *figure.args, "--out", str(self.experiment.figures), "--force"], False
