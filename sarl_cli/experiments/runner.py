"""Run a scale's chains: locally with ``jobs`` chains at once, or as Ray tasks on a cluster.

Each task of a chain runs its ``sarl`` command in a process of its own (``python -m
sarl_cli``), so tasks share nothing but files, and a cluster worker runs exactly what a local
job would. Every command run is appended to ``commands.log`` with its wall and CPU seconds
(:mod:`sarl_cli.experiments.cost`), so any artifact can be rebuilt by hand and its cost read.

Under a budget a chain starts where its estimate fits the time left. A chain longer than a
whole job of that budget would never start so: a local job runs it *part-way* instead, each
task while it fits, its resumable tasks until the deadline (policy seeds resume from their
checkpoints, a representation fit from its last epoch), and a later job on the same work
folder goes on from there and records it.
"""

from __future__ import annotations

import os
import shlex
import subprocess
import sys
import time
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path

from sarl_cli.errors import SarlError
from sarl_cli.experiments.chains import Chain
from sarl_cli.experiments.cost import Deadline, log_command, run_measured
from sarl_cli.experiments.estimates import Estimate, epochs_left
from sarl_cli.experiments.experiment import Experiment
from sarl_cli.experiments.records import RecordStore
from sarl_cli.experiments.tasks import Task, resumable

#: What decides a task's command: (the command, or None when up to date; whether it redoes
#: an artifact of other code).
Decide = Callable[[Task], tuple[list[str] | None, bool]]
#: How a chain runs under a budget: to its end, or part-way (a chain longer than a job).
WHOLE, PART_WAY = "whole", "part-way"
#: The fewest minutes a resumable task is started for part-way: a policy task keeps only its
#: checkpoints (every ``checkpoint_every`` env steps), a representation fit only its finished
#: epochs, so a shorter slice would keep little or nothing.
MIN_SLICE_MINUTES = 10.0
#: A representation fit is started part-way only for at least this many of its epochs.
MIN_SLICE_EPOCHS = 2


def as_minutes(value: float) -> str:
    """Minutes as the runner prints them: whole ones, tenths below 10."""
    return f"{value:.1f}" if value < 10 else f"{value:.0f}"


class TaskFailed(SarlError):
    """A task's command exited non-zero: the reproduction stops, what finished stays."""


@dataclass(frozen=True)
class Outcome:
    name: str
    ran: bool
    refit: bool = False
    seconds: float = 0.0
    stopped: bool = False  # at the deadline, before its end


def run_task(
    task: Task, decide: Decide, work: Path, quiet: bool, stop_at: float | None = None
) -> Outcome:
    """Bring one task's artifact up to date, or with ``stop_at`` (a :func:`time.time`) as far
    as it gets by then; with ``quiet``, its output goes to ``<work>/logs/<task>.log`` instead
    of this terminal (several tasks run at once)."""
    command, refit = decide(task)
    if command is None:
        return Outcome(task.name, ran=False)
    line = "sarl " + shlex.join(command)
    argv = [sys.executable, "-m", "sarl_cli", *command]
    if quiet:
        log = work / "logs" / f"{task.name.replace(' ', '-')}.log"
        log.parent.mkdir(parents=True, exist_ok=True)
        print(f"start: {line}  (log: {log})", flush=True)
        with open(log, "w") as out:
            ran = run_measured(argv, stop_at, stdout=out, stderr=subprocess.STDOUT)
    else:
        print(f"\n$ {line}", flush=True)
        ran = run_measured(argv, stop_at)
    log_command(work, line, ran.wall_s, ran.cpu_s)
    if ran.stopped:
        print(
            f"stopped at the deadline: {task.name}, after {as_minutes(ran.wall_s / 60)} min",
            flush=True,
        )
    elif ran.code:
        raise TaskFailed(f"stopped: `{line}` exited with {ran.code}")
    return Outcome(task.name, True, refit, ran.wall_s, ran.stopped)


@dataclass
class ChainRun:
    """What every chain of one invocation shares: its experiment and commands, the records
    it writes to, each chain's estimate, and the deadline (a :func:`time.time`; None: no
    budget) a chain must fit before, with the slack its estimate gets."""

    experiment: Experiment
    decide: Decide
    store: RecordStore
    estimates: dict[str, Estimate]
    deadline: float | None = None
    slack: float = 1.0
    #: The minutes a whole job of this budget gives chains (None: no budget).
    job_minutes: float | None = None
    #: A chain's estimate again, from what is recorded by then (a like chain this job ran).
    reestimate: Callable[[Chain], Estimate] | None = None
    #: What is left of one task in minutes, from the work folder (0: it is finished); without
    #: it no chain runs part-way.
    task_minutes: Callable[[Task], float] | None = None
    #: A shell command run after each chain is recorded (``--on-record``; None: none).
    on_record: str | None = None
    finished: list[str] = field(default_factory=list)
    #: The chains a part-way run left unfinished, with the task each stopped before or in.
    part_way: dict[str, str] = field(default_factory=dict)

    def admit(self, chain: Chain, part_way: bool = True) -> str | None:
        """How the chain may start now: :data:`WHOLE` where its estimate fits before the
        deadline; :data:`PART_WAY` where it is longer than a whole job of this budget and its
        next task may start (``part_way``); else None, saying why."""
        if self.deadline is None:
            return WHOLE
        if self.reestimate is not None:
            self.estimates[chain.name] = self.reestimate(chain)
        needed = self.estimates[chain.name].minutes * self.slack
        left = self.minutes_left()
        if needed <= left or needed == 0:  # nothing to run: only its records, in the margin
            return WHOLE
        too_long = self.job_minutes is not None and needed > self.job_minutes
        if too_long and part_way and self.task_minutes is not None:
            task = self.next_task(chain)
            why = self.why_not_start(task)
            if why is None:
                print(f"part-way: {chain.name}, estimated {as_minutes(needed)} min, more than a "
                      f"whole job of {as_minutes(self.job_minutes)} min; from {task.name}",
                      flush=True)  # fmt: skip
                return PART_WAY
        else:
            why = (
                f"more than a whole job of {as_minutes(self.job_minutes)} min"
                if too_long
                else f"{as_minutes(max(left, 0))} min left in the budget"
            )
        print(f"not started: {chain.name}, estimated {as_minutes(needed)} min, {why}", flush=True)
        return None

    def minutes_left(self) -> float:
        return float("inf") if self.deadline is None else (self.deadline - time.time()) / 60

    def next_task(self, chain: Chain) -> Task | None:
        """The chain's first task not finished in the work folder (None: all are)."""
        return next((t for t in chain.tasks if self.task_minutes(t) > 0), None)

    def why_not_start(self, task: Task | None) -> str | None:
        """Why a part-way chain's ``task`` may not start now (None: it may). A
        :func:`~sarl_cli.experiments.tasks.resumable` task runs until the deadline, given
        :meth:`slice_minutes`; any other starts only where its estimate fits. A finished task,
        and one whose estimate fits, always may."""
        minutes = 0.0 if task is None else self.task_minutes(task)
        if minutes == 0:
            return None
        needed, left = minutes * self.slack, self.minutes_left()
        if resumable(task):
            least = self.slice_minutes(task, needed)
            if needed <= left or left >= least:
                return None
            return f"{as_minutes(left)} min left, under the {as_minutes(least)} of a slice"
        if needed <= left:
            return None
        if self.job_minutes is not None and needed > self.job_minutes:
            whole = f"more than a whole job of {as_minutes(self.job_minutes)} min"
            return f"{task.name} needs {as_minutes(needed)} min, {whole}, and cannot resume"
        left_now = f"{as_minutes(max(left, 0))} min left in the budget"
        return f"{task.name} needs {as_minutes(needed)} min, {left_now}"

    def slice_minutes(self, task: Task, needed: float) -> float:
        """The fewest minutes ``task`` (``needed`` minutes from its end) is started for:
        :data:`MIN_SLICE_MINUTES`, and for a representation fit :data:`MIN_SLICE_EPOCHS` of
        its epochs."""
        if task.kind != "fit-repr":
            return MIN_SLICE_MINUTES
        per_epoch = needed / max(epochs_left(self.experiment, task), 1)
        return max(MIN_SLICE_MINUTES, MIN_SLICE_EPOCHS * per_epoch)

    def leave(self, chain: Chain, task: Task, why: str) -> None:
        """Note a part-way chain left before its end (a later job on this work folder goes on)."""
        self.part_way[chain.name] = task.name
        print(f"left part-way: {chain.name} at {task.name} ({why})", flush=True)

    def record(self, chain: Chain, record: dict, codes: dict, minutes: float, left: int) -> None:
        """Write a finished chain's records and say what it cost against its estimate, and
        where its dataset has other bytes than the recorded chains of its env read (collected
        again on a machine that makes other bytes: the report says so)."""
        fingerprint = record["dataset"]["fingerprint"]
        others = {
            r["dataset"]["fingerprint"] for r in self.store.chains()
            if r["chain"] != chain.name and r["request"]["dataset"] == record["request"]["dataset"]
        }  # fmt: skip
        if others - {fingerprint}:
            known = ", ".join(sorted(others))
            print(f"note: {chain.name} read a dataset of other bytes ({fingerprint}) than the "
                  f"recorded chains of its env ({known})", flush=True)  # fmt: skip
        self.store.write(record, codes)
        self.finished.append(chain.name)
        est = self.estimates[chain.name]
        hours = sum(e.minutes for n, e in self.estimates.items() if n not in self.finished) / 60
        print(
            f"recorded {chain.name} ({len(self.finished)} this run, {left} left, about "
            f"{hours:.1f} h of them): estimated {est.minutes:.1f} min ({est.basis}), took "
            f"{minutes:.1f} min",
            flush=True,
        )
        if self.on_record:
            run_on_record(self.on_record, chain.name, self.store.root)


def run_on_record(command: str, chain: str, records: Path) -> None:
    """Run ``--on-record``'s shell command for a chain just recorded, with ``SARL_CHAIN`` (its
    name) and ``SARL_RECORDS`` (the records folder) set, so a job can commit each chain's
    records the moment they exist. Its failure is one warning line: the records are written,
    and the chains still to run are worth more than the job stopping."""
    env = {**os.environ, "SARL_CHAIN": chain, "SARL_RECORDS": str(records)}
    code = subprocess.run(command, shell=True, env=env, check=False).returncode
    if code:
        print(f"warning: --on-record exited with {code} after {chain} (its records are "
              f"written in {records})", flush=True)  # fmt: skip


def run_chain(
    chain: Chain, plan: ChainRun, quiet: bool, mode: str = WHOLE, stoppable: bool = True
) -> tuple[dict, dict, float] | None:
    """Run a chain's unfinished tasks in order, then read its record from the work folder:
    (the record, the code records it names, its wall minutes); None where it stops before its
    end. A resumable task runs until the deadline where the chain is ``stoppable`` (a local
    job, whose work folder stays), so a chain that runs over its estimate is left part-way
    rather than past the budget. :data:`PART_WAY`: each task only where
    :meth:`ChainRun.why_not_start` allows."""
    from sarl_cli.experiments.chains import chain_record
    from sarl_cli.experiments.figures import fit_points

    started = time.monotonic()
    ex = plan.experiment
    for task in chain.tasks:
        if mode == PART_WAY and (why := plan.why_not_start(task)) is not None:
            return plan.leave(chain, task, why)
        stop_at = plan.deadline if stoppable and resumable(task) else None
        if run_task(task, plan.decide, ex.work, quiet, stop_at).stopped:
            what = "its seeds resume" if task.kind == "fit-policy" else "its epochs are kept"
            return plan.leave(chain, task, f"stopped at the deadline; {what}")
    points = fit_points(ex, chain.env, chain.method, chain.seed)
    record, codes = chain_record(ex, chain, points)
    return record, codes, (time.monotonic() - started) / 60


def finishable_first(order: list[Chain], plan: ChainRun) -> list[Chain]:
    """``order`` with the chains longer than a whole job after those a job can finish, each in
    its own order: a chain run part-way holds its slot until the deadline."""
    if plan.job_minutes is None:
        return list(order)
    return sorted(
        order, key=lambda c: plan.estimates[c.name].minutes * plan.slack > plan.job_minutes
    )


def run_chains_local(order: list[Chain], plan: ChainRun, jobs: int) -> list[str]:
    """Run the chains in ``order``, ``jobs`` at once (their datasets first, which chains
    share), each started only as :meth:`ChainRun.admit` allows; record each as it finishes. On
    a failure, start nothing more, let the running chains finish, and raise it; on a Ctrl-C,
    stop the commands it runs part-way too (each in a process group of its own)."""
    if jobs > 1:
        for task in dict.fromkeys(t for c in order for t in c.tasks if t.kind == "collect"):
            run_task(task, plan.decide, plan.experiment.work, quiet=False)
    waiting, running = finishable_first(order, plan), {}
    failure: BaseException | None = None
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        try:
            while waiting or running:
                while failure is None and waiting and len(running) < jobs:
                    chain = waiting.pop(0)
                    mode = plan.admit(chain)
                    if mode is not None:
                        running[pool.submit(run_chain, chain, plan, jobs > 1, mode)] = chain
                if not running:
                    break
                done, _ = wait(running, return_when=FIRST_COMPLETED)
                for future in done:
                    chain = running.pop(future)
                    try:
                        finished = future.result()
                        if finished is not None:
                            plan.record(chain, *finished, left=len(waiting) + len(running))
                    except BaseException as exc:  # noqa: BLE001 - re-raised once the rest stop
                        failure = failure or exc
        except KeyboardInterrupt:
            Deadline.stop_all()
            raise
    if failure is not None:
        raise failure
    return plan.finished


def run_chains_ray(order: list[Chain], plan: ChainRun, address: str | None) -> list[str]:
    """Every chain as a Ray task: a cluster runs many at once, each on its node's work folder,
    and each chain's record comes back to this driver, which writes it, so no file system
    has to be shared for the evidence. The datasets are collected first, as tasks of their
    own, so two chains of one env never collect it at once on a shared work folder."""
    from sarl_cli.policy.engine.backends import connect_ray

    def remote_task(task: Task) -> Outcome:
        return run_task(task, plan.decide, plan.experiment.work, quiet=True)

    def remote_chain(chain: Chain) -> tuple[dict, dict, float]:
        return run_chain(chain, plan, quiet=True, stoppable=False)

    ray = connect_ray(address)
    collects = dict.fromkeys(t for c in order for t in c.tasks if t.kind == "collect")
    try:
        ray.get([ray.remote(remote_task).remote(task) for task in collects])
        runner = ray.remote(remote_chain)
        refs = {}
        for chain in order:  # part-way runs want a work folder that stays: local jobs only
            if plan.admit(chain, part_way=False):
                cpus = max(t.cpus for t in chain.tasks)
                refs[runner.options(num_cpus=cpus, name=chain.name).remote(chain)] = chain
        waiting = list(refs)
        while waiting:
            ready, waiting = ray.wait(waiting, num_returns=1)
            plan.record(refs[ready[0]], *ray.get(ready[0]), left=len(waiting))
    except ray.exceptions.RayTaskError as exc:
        cause = exc.cause if isinstance(getattr(exc, "cause", None), TaskFailed) else exc
        raise TaskFailed(str(cause).splitlines()[0]) from None
    return plan.finished
