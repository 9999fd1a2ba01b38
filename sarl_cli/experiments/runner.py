"""Run a task graph: locally with ``jobs`` tasks at once, or as Ray tasks on a cluster.

Each task runs its ``sarl`` command in a process of its own (``python -m sarl_cli``), so tasks
share nothing but files, and a cluster worker runs exactly what a local job would. Every
command run is appended to ``commands.log`` with its wall and CPU seconds
(:mod:`sarl_cli.experiments.cost`), so any artifact can be rebuilt by hand and its cost read.
"""

from __future__ import annotations

import shlex
import subprocess
import sys
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path

from sarl_cli.errors import SarlError
from sarl_cli.experiments.cost import log_command, run_measured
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


def run_local(tasks: list[Task], decide: Decide, work: Path, jobs: int) -> list[Outcome]:
    """Run every task after its dependencies, ``jobs`` at a time; on a failure, start nothing
    more, let the running tasks finish, and raise it."""
    done: dict[str, Outcome] = {}
    waiting = list(tasks)
    running: dict[Future, Task] = {}
    failure: BaseException | None = None
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        while waiting or running:
            ready = [t for t in waiting if failure is None and all(d in done for d in t.deps)]
            for task in ready[: jobs - len(running)]:
                waiting.remove(task)
                running[pool.submit(run_task, task, decide, work, jobs > 1)] = task
            if not running:
                break
            finished, _ = wait(running, return_when=FIRST_COMPLETED)
            for future in finished:
                task = running.pop(future)
                try:
                    done[task.name] = future.result()
                except BaseException as exc:  # noqa: BLE001 - re-raised once the rest stop
                    failure = failure or exc
    if failure is not None:
        raise failure
    return list(done.values())


def run_ray(tasks: list[Task], decide: Decide, work: Path, address: str | None) -> list[Outcome]:
    """Every task as a Ray task that depends on its inputs' tasks, so a cluster runs
    independent representation fits and policy groups at once. The work folder must be on a
    file system every node shares."""
    try:
        import ray
    except ImportError:
        raise SarlError('--backend ray needs Ray: pip install "sarl[ray]"') from None

    def remote_task(task: Task, *_inputs: Outcome) -> Outcome:
        return run_task(task, decide, work, quiet=True)

    ray.init(address=address, ignore_reinit_error=True, log_to_driver=False)
    remote = ray.remote(remote_task)
    refs: dict[str, object] = {}
    for task in tasks:
        inputs = [refs[d] for d in task.deps]
        refs[task.name] = remote.options(num_cpus=task.cpus, name=task.name).remote(task, *inputs)
    try:
        return ray.get(list(refs.values()))
    except ray.exceptions.RayTaskError as exc:
        cause = exc.cause if isinstance(getattr(exc, "cause", None), TaskFailed) else exc
        raise TaskFailed(str(cause).splitlines()[0]) from None
