"""Run a scale's chains: locally with ``jobs`` chains at once, or as Ray tasks on a cluster.

Each task of a chain runs its ``sarl`` command in a process of its own (``python -m
sarl_cli``), so tasks share nothing but files, and a cluster worker runs exactly what a local
job would. Every
command run is appended to ``commands.log`` with its wall and CPU seconds
(:mod:`sarl_cli.experiments.cost`), so any artifact can be rebuilt by hand and its cost read.
"""

from __future__ import annotations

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
from sarl_cli.experiments.cost import log_command, run_measured
from sarl_cli.experiments.estimates import Estimate
from sarl_cli.experiments.experiment import Experiment
from sarl_cli.experiments.records import RecordStore
from sarl_cli.experiments.tasks import Task

#: What decides a task's command: (the command, or None when up to date; whether it redoes
#: an artifact of other code).
Decide = Callable[[Task], tuple[list[str] | None, bool]]


class TaskFailed(SarlError):
    """A task's command exited non-zero: the reproduction stops, what finished stays."""


@dataclass(frozen=True)
class Outcome:
    name: str
    ran: bool
    refit: bool = False
    seconds: float = 0.0


def run_task(task: Task, decide: Decide, work: Path, quiet: bool) -> Outcome:
    """Bring one task's artifact up to date; with ``quiet``, its output goes to
    ``<work>/logs/<task>.log`` instead of this terminal (several tasks run at once)."""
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
            code, seconds, cpu_seconds = run_measured(argv, stdout=out, stderr=subprocess.STDOUT)
    else:
        print(f"\n$ {line}", flush=True)
        code, seconds, cpu_seconds = run_measured(argv)
    log_command(work, line, seconds, cpu_seconds)
    if code:
        raise TaskFailed(f"stopped: `{line}` exited with {code}")
    return Outcome(task.name, ran=True, refit=refit, seconds=seconds)


@dataclass
class ChainRun:
    """What every chain of one invocation shares: its experiment and commands, the records
    it writes to, each chain's estimate, and the deadline a chain must fit before (None: no
    budget) with the slack its estimate gets."""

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
    finished: list[str] = field(default_factory=list)

    def fits(self, chain: Chain) -> bool:
        """Whether the chain's estimate fits before the deadline; says why not where not, and
        where it would not fit in a whole job of this budget either."""
        if self.deadline is None:
            return True
        if self.reestimate is not None:
            self.estimates[chain.name] = self.reestimate(chain)
        needed = self.estimates[chain.name].minutes * self.slack
        left = (self.deadline - time.monotonic()) / 60
        if needed <= left or needed == 0:  # nothing to run: only its records, in the margin
            return True
        whole = self.job_minutes is not None and needed > self.job_minutes
        why = (
            f"more than a whole job of {self.job_minutes:.0f} min"
            if whole
            else (f"{max(left, 0):.0f} min left in the budget")
        )
        print(f"not started: {chain.name}, estimated {needed:.0f} min, {why}", flush=True)
        return False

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


def run_chain(chain: Chain, plan: ChainRun, quiet: bool) -> tuple[dict, dict, float]:
    """Run a chain's unfinished tasks in order, then read its record from the work folder:
    (the record, the code records it names, its wall minutes)."""
    from sarl_cli.experiments.chains import chain_record
    from sarl_cli.experiments.figures import fit_points

    started = time.monotonic()
    ex = plan.experiment
    for task in chain.tasks:
        run_task(task, plan.decide, ex.work, quiet)
    points = fit_points(ex, chain.env, chain.method, chain.seed)
    record, codes = chain_record(ex, chain, points)
    return record, codes, (time.monotonic() - started) / 60


def run_chains_local(order: list[Chain], plan: ChainRun, jobs: int) -> list[str]:
    """Run the chains in ``order``, ``jobs`` at once (their datasets first, which chains
    share), each started only if it fits the budget; record each as it finishes. On a
    failure, start nothing more, let the running chains finish, and raise it."""
    if jobs > 1:
        for task in dict.fromkeys(t for c in order for t in c.tasks if t.kind == "collect"):
            run_task(task, plan.decide, plan.experiment.work, quiet=False)
    waiting, running = list(order), {}
    failure: BaseException | None = None
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        while waiting or running:
            while failure is None and waiting and len(running) < jobs:
                chain = waiting.pop(0)
                if plan.fits(chain):
                    running[pool.submit(run_chain, chain, plan, jobs > 1)] = chain
            if not running:
                break
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            for future in done:
                chain = running.pop(future)
                try:
                    plan.record(chain, *future.result(), left=len(waiting) + len(running))
                except BaseException as exc:  # noqa: BLE001 - re-raised once the rest stop
                    failure = failure or exc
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
        return run_chain(chain, plan, quiet=True)

    ray = connect_ray(address)
    collects = dict.fromkeys(t for c in order for t in c.tasks if t.kind == "collect")
    try:
        ray.get([ray.remote(remote_task).remote(task) for task in collects])
        runner = ray.remote(remote_chain)
        refs = {}
        for chain in order:
            if plan.fits(chain):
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
