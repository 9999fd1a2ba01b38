"""Where a run's seed groups execute: in this process, in spawned worker processes, or as Ray
tasks. Every backend reports each group's steps and evaluations to the one display while it
runs, and lands the same seed-folder files; a seed's numbers do not depend on its backend.

A group runs through its algorithm's registered runner (:func:`run_group`): the RL loop for
learners, planning or SB3 beside it; nothing here knows which."""

from __future__ import annotations

import socket
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from multiprocessing import get_context
from pathlib import Path
from queue import Empty
from typing import Any

from sarl_cli.atomic import OWN_FILE, write_bytes_atomic
from sarl_cli.checkpoint import load_checkpoint
from sarl_cli.console import StageProgress
from sarl_cli.errors import SarlError, UsageError
from sarl_cli.policy.engine.job import SeedJob
from sarl_cli.policy.registry import algorithm
from sarl_cli.policy.run_folder import CHECKPOINT

#: Fraction of a GPU each Ray task (a group of seeds) asks for with --device cuda.
GPU_SHARE_PER_GROUP = 0.25


def run_group(
    jobs: list[SeedJob],
    on_progress: Callable[[int], None] | None = None,
    on_eval: Callable[[int, dict[str, Any]], None] | None = None,
    on_status: Callable[[str | None], None] | None = None,
) -> list[dict[str, Any]]:
    """Train the seeds of ``jobs`` together to ``config.steps`` env steps each; returns every
    seed's final checkpoint metadata, in job order.

    The jobs differ in their seed only, and all start from the same step (0, or the step of
    their checkpoints when resumed). ``on_progress(count)`` hears of env steps (all seeds'
    together, every 100 group steps), ``on_eval(seed, record)`` of every greedy evaluation
    (as logged to ``evals.jsonl``), ``on_status(text)`` of what an evaluation has played while
    it runs (None once it is done). Runs on one torch thread (the networks are small), so a
    seed gives the same numbers in this process, in a worker process or in a Ray task.
    """
    import torch

    runner = algorithm(jobs[0].config.algo).load_runner()
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        return runner(jobs, on_progress, on_eval, on_status)
    finally:
        torch.set_num_threads(threads)


def run_seed(
    job: SeedJob,
    on_progress: Callable[[int], None] | None = None,
    on_eval: Callable[[dict[str, Any]], None] | None = None,
) -> dict[str, Any]:
    """One seed: :func:`run_group` of a group of one."""
    relay = None if on_eval is None else (lambda seed, record: on_eval(record))
    return run_group([job], on_progress, relay)[0]


def _worker_init() -> None:
    import torch

    torch.set_num_threads(1)


#: How often the driver relays workers' progress to the display (seconds).
POLL_SECONDS = 0.5


def describe_eval(seed: int, record: dict[str, Any]) -> str:
    """One line for the display: an evaluation of one seed, with its update metrics."""
    fields = [f"seed {seed}", f"step {record['env_step']}"]
    fields += [f"{k} {v:.4g}" for k, v in record.items() if k != "env_step"]
    return "  ".join(fields)


def _relay(item: tuple, progress: StageProgress) -> None:
    """Show one progress message of a worker: ("steps", count), ("eval", seed, record) or
    ("status", text) while an evaluation runs."""
    if item[0] == "steps":
        progress.advance(item[1])
    elif item[0] == "status":
        progress.status(item[1])
    else:
        progress.log(describe_eval(item[1], item[2]))


class _Relay:
    """A queue stand-in for groups run in this process: messages go straight to the display."""

    def __init__(self, progress: StageProgress) -> None:
        self.progress = progress

    def put(self, item: tuple) -> None:
        _relay(item, self.progress)


def _reporting_group(jobs: list[SeedJob], queue) -> list[dict[str, Any]]:
    """A group that reports its steps and evaluations through ``queue`` (worker processes and
    Ray tasks), so the driver's bar moves while it runs."""
    return run_group(
        jobs,
        lambda count: queue.put(("steps", count)),
        lambda seed, record: queue.put(("eval", seed, record)),
        lambda text: queue.put(("status", text)),
    )


def run_local(
    groups: list[list[SeedJob]], workers: int, progress: StageProgress, on_seed: Callable
) -> None:
    """Groups in this process (``workers == 1``) or in a pool of spawned processes."""
    if len(groups) <= 1 or workers == 1:  # none left (all seeds done), or no parallelism
        for jobs in groups:
            for meta in _reporting_group(jobs, _Relay(progress)):
                on_seed(meta)
        return
    context = get_context("spawn")
    with context.Manager() as manager:
        queue = manager.Queue()
        with ProcessPoolExecutor(min(workers, len(groups)), context, _worker_init) as pool:
            pending = {pool.submit(_reporting_group, jobs, queue) for jobs in groups}
            while pending:
                finished, pending = wait(pending, POLL_SECONDS, FIRST_COMPLETED)
                _drain(queue, progress)
                for future in finished:
                    for meta in future.result():
                        on_seed(meta)


def _drain(queue, progress: StageProgress) -> None:
    while True:
        try:
            item = queue.get_nowait()
        except Empty:
            return
        _relay(item, progress)


def _ray_group(jobs: list[SeedJob], queue) -> dict[str, dict[str, bytes]]:
    """A Ray task: run one group, return its seed folders' files so they land on the driver."""
    _reporting_group(jobs, queue)
    files = {}
    for job in jobs:
        folder = Path(job.out_dir)
        files[job.out_dir] = {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}
    return files


def check_reachable(address: str, timeout: float = 5.0) -> None:
    """Fail in seconds, not minutes, when nothing listens at a Ray address HOST:PORT."""
    host, _, port = address.rpartition(":")
    try:
        with socket.create_connection((host, int(port)), timeout=timeout):
            pass
    except (OSError, ValueError) as exc:
        raise SarlError(f"cannot connect to Ray at {address}: {exc}") from None


def connect_ray(address: str | None):
    """Ray, connected to the cluster at ``address`` (HOST:PORT) or to a local instance it
    starts (None); one line, in seconds, where Ray is not installed or nothing answers."""
    try:
        import ray
    except ImportError:
        raise UsageError("--backend ray needs Ray: pip install 'sarl[ray]'") from None
    if address:
        check_reachable(address)
    try:
        ray.init(
            address=address, ignore_reinit_error=True, log_to_driver=False, include_dashboard=False
        )
    except (ConnectionError, RuntimeError, ValueError) as exc:
        where = f"connect to Ray at {address}" if address else "start a local Ray instance"
        raise SarlError(f"cannot {where}: {exc}") from None
    return ray


def run_ray(
    groups: list[list[SeedJob]], address: str | None, progress: StageProgress, on_seed: Callable
) -> None:
    """Each group as a Ray task on an existing cluster (or a local Ray when address is None)."""
    ray = connect_ray(address)
    # Ray hides GPUs from tasks that ask for none; a group's small nets share a GPU four ways.
    gpus = GPU_SHARE_PER_GROUP if groups and groups[0][0].device.startswith("cuda") else 0
    task = ray.remote(num_cpus=1, num_gpus=gpus)(_ray_group)
    from ray.util.queue import Queue

    queue = Queue(actor_options={"num_cpus": 0})
    pending = {task.remote(jobs, queue): jobs for jobs in groups}
    while pending:
        ready, _ = ray.wait(list(pending), num_returns=1, timeout=POLL_SECONDS)
        for item in queue.get_nowait_batch(queue.qsize()):
            _relay(item, progress)
        if not ready:
            continue
        jobs = pending.pop(ready[0])
        try:
            files = ray.get(ready[0])
        except ray.exceptions.RayTaskError as exc:
            cause = exc.cause
            if isinstance(cause, SarlError):
                raise type(cause)(str(cause).splitlines()[0]) from None
            seeds = ", ".join(str(job.config.seed) for job in jobs)
            raise SarlError(f"seeds {seeds} failed on Ray: {cause!r}") from None
        for out_dir, contents in files.items():
            _land(Path(out_dir), contents)
            on_seed(load_checkpoint(Path(out_dir) / CHECKPOINT, "policy")[0])


def _land(folder: Path, files: dict[str, bytes]) -> None:
    """Write a Ray task's seed folder on the driver, skipping files already identical."""
    folder.mkdir(parents=True, exist_ok=True)
    for name, data in files.items():
        target = folder / name
        if not target.exists() or target.read_bytes() != data:
            write_bytes_atomic(target, data, True, OWN_FILE)
