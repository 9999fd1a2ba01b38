"""A scale's artifacts as a task graph, and the ``sarl`` command that brings each up to date.

Datasets feed representations, and representations feed policy groups (the figures are drawn
from the records, :mod:`sarl_cli.experiments.figures`). A
task asks sarl's own rules whether its artifact is finished on its inputs *when it runs*,
after its inputs were brought up to date, so a rerun runs nothing that is finished, resumes
unfinished policy seeds and interrupted representation fits, and redoes what is stale.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from sarl_cli.experiments.experiment import Experiment, artifact_code
from sarl_cli.experiments.groups import PolicyGroup
from sarl_cli.methods import get_method
from sarl_cli.policy.registry import is_sb3
from sarl_cli.policy.seed_status import DONE, RESTART, RESUME
from sarl_cli.provenance import equivalence


@dataclass(frozen=True)
class Task:
    """One node: ``kind`` (collect, fit-repr, fit-policy) of ``target``, after ``deps``
    (task names). ``cpus`` is what a scheduler reserves for it (a policy group's workers)."""

    name: str
    kind: str
    target: tuple
    deps: tuple[str, ...] = ()
    cpus: int = 1


#: A policy group's worker processes where nothing chose them.
GROUP_WORKERS = 2


@dataclass(frozen=True)
class Execution:
    """How the commands compute, never what: device, local worker processes per policy group
    (None: :data:`GROUP_WORKERS`), whether finished artifacts made by other code are redone,
    and each representation fit's torch threads (None: torch's default). A seed's numbers are
    the same in any worker, so the workers change no result."""

    device: str = "auto"
    workers: int | None = None
    refit_other_code: bool = False
    fit_threads: int | None = None

    @property
    def group_workers(self) -> int:
        return GROUP_WORKERS if self.workers is None else self.workers


def resumable(task: Task) -> bool:
    """Whether a task stopped part-way goes on where it stopped when run again: a policy
    task (its seeds' checkpoints; not SB3's, which keep no rollout in progress) and a
    trained representation (its partial fit); a dataset and a reference representation
    start over."""
    if task.kind == "fit-policy":
        return not is_sb3(task.target[0].algo)
    return task.kind == "fit-repr" and get_method(task.target[1]).trainable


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
            target = (group, repr_seed)
            policies.append(Task(name, "fit-policy", target, deps, execution.group_workers))
    read = {dep for task in policies for dep in task.deps}
    first = [task for name, task in fits.items() if name in read]
    last = [task for name, task in fits.items() if name not in read]
    return [*collects, *first, *policies, *last]


def policy_task_names(experiment: Experiment, group: PolicyGroup) -> list[str]:
    """One task per representation seed the group's policy seeds train on."""
    parts = experiment.seed_parts(group)
    if len(parts) == 1:
        return [f"fit-policy {group.name}"]
    reps = [experiment.representation(group.env, group.method, r).stem for r, _ in parts]
    return [f"fit-policy {group.name} on {rep}" for rep in reps]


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
        # --resume only onto a partial fit of this one: so commands.log tells a fresh start
        # (--force alone) from a run that goes on (--resume --force), as for policies
        resume = not refit and ex.repr_epochs_done(env, method, seed) > 0
        threads = self.execution.fit_threads
        return [
            "fit-repr", "--method", method, "--data", str(ex.dataset(env)),
            "--epochs", str(config.epochs),
            "--patience", str(config.patience),  # 0: every scale runs its fixed epoch count
            "--min-delta", str(config.min_delta), "--min-rel-delta", str(config.min_rel_delta),
            "--seed", str(seed),
            *(["--set", f"encoder={config.encoder}"] if ex.scale.plan(env).encoder else []),
            "--precision", config.precision,  # auto: bf16 only where computed natively
            *([] if threads is None else ["--threads", str(threads)]),
            "--device", self.execution.device, "--out", str(out),
            *(["--resume"] if resume else []), "--force",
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
            "--workers", str(self.execution.group_workers), "--device", self.execution.device,
            "--out", str(ex.policy_folder(group)),
            "--resume" if state == RESUME else "--force",
        ], refit  # fmt: skip
