"""``sarl reproduce``: run a scale's unfinished chains in its work folder, record each as it
finishes, and render the report and figures from the records alone.

A chain (:mod:`sarl_cli.experiments.chains`) runs only where its records are missing or were
made for another request; inside it a task runs only where its artifact is not finished on its
inputs in the work folder (sarl's own rules), so a chain killed part-way resumes its policy
seeds. With ``--budget`` only the chains whose estimate fits in the time left start, those of
the claims with the fewest finished inputs first; a chain longer than a whole job runs
part-way, after the chains the job can finish, and a later job on the same work folder goes on
with it. The report is always rendered from the records, so the same command renders it byte
for byte on any machine, and it never replaces a report of more finished chains without
``--force``.
"""

from __future__ import annotations

import fnmatch
import os
import re
import time
from dataclasses import dataclass, replace
from pathlib import Path

from sarl_cli.atomic import ArtifactKind, write_bytes_atomic
from sarl_cli.console import say
from sarl_cli.errors import UsageError
from sarl_cli.experiments.census import standing_lines
from sarl_cli.experiments.chains import Chain, build_chains, recorded_state
from sarl_cli.experiments.claims import CLAIMS
from sarl_cli.experiments.cost import let_commands_hear_ctrl_c, this_cpu
from sarl_cli.experiments.estimates import Estimate, History, cpu_history, estimate, task_estimate
from sarl_cli.experiments.experiment import Experiment
from sarl_cli.experiments.figures import draw_figures
from sarl_cli.experiments.recorded import recorded_experiment
from sarl_cli.experiments.records import RecordStore
from sarl_cli.experiments.report import Invocation, render_report
from sarl_cli.experiments.runner import ChainRun, run_chains_local, run_chains_ray
from sarl_cli.experiments.scale import Scale, load_scale
from sarl_cli.experiments.tasks import GROUP_WORKERS, Commands, Execution, Task, build_tasks

REPORT_TITLE = "# Reproduction results"
REPORT = ArtifactKind(
    "a sarl reproduction report",
    False,
    lambda path: path.read_text(errors="replace").startswith(REPORT_TITLE),
)
#: The report's hidden line naming the chains it was rendered from.
RECORDED_LINE = re.compile(r"^<!-- sarl records: ?(.*) -->$", re.M)
#: Minutes a budget keeps back for writing the last records and committing them.
BUDGET_MARGIN = 5.0
#: An estimate is a guess: a chain starts only if this many times it fits.
ESTIMATE_SLACK = 1.15


class ThinnerReport(UsageError):
    """The report rendered now would replace one of more finished chains."""


@dataclass(frozen=True)
class Request:
    """What ``sarl reproduce`` was asked: the scale (a shipped name or a file), where its
    artifacts, records and report go, which chains, for how long, and how to run them."""

    scale: str
    work: Path | None = None
    report: Path | None = None
    jobs: int = 1
    backend: str = "local"
    address: str | None = None
    execution: Execution = Execution()
    report_only: bool = False
    records: Path | None = None
    budget: float | None = None  # minutes
    chains: str | None = None  # a glob of chain names
    force: bool = False
    on_record: str | None = None  # a shell command run after each chain is recorded


def figures_beside(report: Path) -> Path:
    """``figures/`` beside ``RESULTS.md``; ``figures-<scale>/`` beside ``RESULTS-<scale>.md``."""
    suffix = report.stem.removeprefix("RESULTS")
    return report.parent / f"figures{suffix}"


def records_beside(report: Path, scale: Scale) -> Path:
    """``records/<scale>/`` beside the report (``examples/records/decisive`` for
    ``examples/RESULTS-decisive.md``)."""
    return report.parent / "records" / scale.name


def cores_per_chain(at_once: int) -> int:
    """This machine's cores (those this process may run on) over ``at_once`` chains."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return max(1, (cores or 1) // at_once)


def threads_per_fit(at_once: int, backend: str) -> int | None:
    """A representation fit's torch threads where ``at_once`` chains share this machine: its
    cores over the chains. Two fits of torch's default threads on 2 cores run 4 threads, and
    each parallel region waits at its barrier for a thread the other fit has descheduled
    (``benchmarks/concurrent_fits.py``). None (torch's default) for a chain alone, or on Ray
    (what runs beside a chain there is the cluster's to decide)."""
    if at_once == 1 or backend != "local":
        return None
    return cores_per_chain(at_once)


def workers_per_group(at_once: int, backend: str) -> int | None:
    """A policy group's worker processes where ``at_once`` chains share this machine: at most
    :data:`GROUP_WORKERS`, and no more than the cores over the chains. Alone, two workers
    beat one; two groups of two workers on 2 cores are four processes taking turns, slower
    than two of one (``benchmarks/concurrent_policies.py``). None (the default) on Ray."""
    if backend != "local":
        return None
    return min(GROUP_WORKERS, cores_per_chain(at_once))


def execution_for(request: Request, chains: int) -> Execution:
    """The request's execution, with what it leaves to sarl filled in for the chains that run
    at once (``--jobs``, or fewer where fewer are left): each fit's threads and each policy
    group's workers, from this machine's cores over those chains."""
    at_once = min(request.jobs, chains)
    execution = request.execution
    if execution.fit_threads is None:
        execution = replace(execution, fit_threads=threads_per_fit(at_once, request.backend))
    if execution.workers is None:
        execution = replace(execution, workers=workers_per_group(at_once, request.backend))
    return execution


def reproduce(request: Request) -> Path:
    """Run the scale's unfinished chains (none with ``report_only``), then render its report
    and figures from the records; the report's path."""
    if request.jobs < 1:
        raise UsageError(f"--jobs must be at least 1, got {request.jobs}")
    if request.backend not in ("local", "ray"):
        raise UsageError(f"--backend must be local or ray, got {request.backend!r}")
    scale = load_scale(request.scale)
    work = request.work or Path("runs") / f"reproduce-{scale.name}"
    report = request.report or work / "RESULTS.md"
    store = RecordStore(request.records or records_beside(report, scale))
    if not request.report_only:
        run_scale(scale, work, store, request)
    return write_report(scale, store, report, request)


# -- running ----------------------------------------------------------------------------------
def run_scale(scale: Scale, work: Path, store: RecordStore, request: Request) -> None:
    started = time.time()
    let_commands_hear_ctrl_c()
    work.mkdir(parents=True, exist_ok=True)
    experiment = Experiment(scale, work, work / "figures")
    chains = build_chains(experiment, build_tasks(experiment, request.execution))
    selected = [c for c in chains if fnmatch.fnmatch(c.name, request.chains or "*")]
    if request.chains and not selected:
        raise UsageError(f"--chains {request.chains!r} names none of the scale's chains")
    states = {c.name: recorded_state(store, experiment, c) for c in chains}
    todo = [c for c in selected if states[c.name] != "done"]
    done_before = sum(states[c.name] == "done" for c in selected)
    say(f"{done_before} of {len(selected)} chains are recorded; {len(todo)} to run")
    if not todo:
        return
    decide = Commands(experiment, execution_for(request, len(todo)))
    cpu = this_cpu()

    def recorded_now() -> History:
        """This CPU's costs from the records as they are now (a chain this job ran counts)."""
        return cpu_history(experiment, chains, list(store.chains()), cpu, request.jobs)

    def estimate_of(chain: Chain, history: History | None = None) -> Estimate:
        history = history or recorded_now()
        return estimate(experiment, chain, pending(chain, decide), history, request.jobs)

    def task_minutes(task: Task) -> float:
        """What is left of a task now (0: finished in the work folder)."""
        if decide(task)[0] is None:
            return 0.0
        return task_estimate(experiment, task, recorded_now(), request.jobs)[0]

    history = recorded_now()
    estimates = {c.name: estimate_of(c, history) for c in todo}
    order = by_claims(experiment, chains, todo, states)
    deadline = None
    if request.budget is not None:
        deadline = started + (request.budget - BUDGET_MARGIN) * 60
    left_hours = sum(e.minutes for e in estimates.values()) / 60
    say(f"estimated {left_hours:.1f} h of chains for the {len(todo)} chains"
        + (f", about {left_hours / request.jobs:.1f} h of wall time at {request.jobs} at a time"
           if request.jobs > 1 else " (their wall time, one at a time)"))  # fmt: skip
    job = None if request.budget is None else request.budget - BUDGET_MARGIN
    plan = ChainRun(
        experiment,
        decide,
        store,
        estimates,
        deadline,
        ESTIMATE_SLACK,
        job,
        estimate_of,
        task_minutes,
        request.on_record,
    )
    if request.backend == "ray":
        finished = run_chains_ray(order, plan, request.address)
    else:
        finished = run_chains_local(order, plan, request.jobs)
    skipped = [c.name for c in order if c.name not in finished]
    say(f"{len(finished)} chains ran and were recorded; {len(skipped)} left for a later job")
    for name, task in plan.part_way.items():
        say(f"{name} ran part-way, to {task}: a later job with --work {work} goes on from there "
            "(elsewhere it starts over)")  # fmt: skip
    if skipped and deadline is not None:
        hours = sum(estimates[name].minutes for name in skipped) / 60
        say(f"about {hours:.1f} h of chains remain: {', '.join(skipped[:6])}"
            + (f" and {len(skipped) - 6} more" if len(skipped) > 6 else ""))  # fmt: skip


def pending(chain: Chain, decide: Commands) -> list:
    """The chain's tasks not finished in the work folder."""
    return [task for task in chain.tasks if decide(task)[0] is not None]


def by_claims(
    experiment: Experiment, chains: list[Chain], todo: list[Chain], states: dict[str, str]
) -> list[Chain]:
    """``todo`` in the order that brings verdicts soonest: first the chains of the claims with
    the smallest share of finished inputs, then the scale's own order."""

    def feeds(claim, chain: Chain) -> bool:
        if not claim.runs_at(experiment) or chain.env not in claim.envs:
            return False
        return claim.reads == "representations" or bool(chain.policy_tasks)

    share = {}
    for claim in CLAIMS:
        mine = [c for c in chains if feeds(claim, c)]
        if mine:
            share[claim.number] = sum(states[c.name] == "done" for c in mine) / len(mine)

    def priority(chain: Chain) -> float:
        shares = [share[c.number] for c in CLAIMS if c.number in share and feeds(c, chain)]
        return min(shares, default=1.0)

    return sorted(todo, key=lambda c: (priority(c), todo.index(c)))


# -- the report -------------------------------------------------------------------------------
def write_report(scale: Scale, store: RecordStore, report: Path, request: Request) -> Path:
    """Render the report and its figures from the records; refuse to thin a report."""
    made_by = f"sarl reproduce --scale {request.scale}"
    source = f"the records in `{os.path.relpath(store.root, report.parent)}`"
    invocation = Invocation(f"{made_by} --report-only", made_by, source, rerenders=True)
    figures = figures_beside(report)
    with recorded_experiment(scale, store, figures) as run:
        text = render_report(run, invocation)
        check_not_thinner(report, text, request.force)
        for line in standing_lines(run):
            say(line)
        if report.exists() and report.read_text() == text:
            say(f"{report} stands as rendered")
        else:
            report.parent.mkdir(parents=True, exist_ok=True)
            write_bytes_atomic(report, text.encode(), force=True, kind=REPORT)
            say(f"wrote {report}")
        drawn = draw_figures(run, figures)
    if drawn:
        say(f"drew {', '.join(drawn)} in {figures}")
    return report


def recorded_chains(text: str) -> set[str] | None:
    """The chains a report names as rendered from (None: a report from before records)."""
    found = RECORDED_LINE.search(text)
    return None if found is None else set(found.group(1).split())


def check_not_thinner(report: Path, text: str, force: bool) -> None:
    """Refuse, in one line naming what is missing, to replace a report rendered from chains
    that the records no longer hold, or one that cannot be re-rendered (from before records)."""
    if force or not report.exists():
        return
    old = recorded_chains(report.read_text(errors="replace"))
    new = recorded_chains(text) or set()
    if old is None:
        raise ThinnerReport(
            f"{report} was not rendered from records and cannot be re-rendered; "
            f"the records hold {len(new)} finished chains: --force replaces it"
        )
    missing = sorted(old - new)
    if missing:
        shown = ", ".join(missing[:4]) + (
            f" and {len(missing) - 4} more" if len(missing) > 4 else ""
        )
        raise ThinnerReport(
            f"{report} reads {len(old)} finished chains, the records {len(new)}: missing "
            f"{shown}; --force replaces it"
        )
