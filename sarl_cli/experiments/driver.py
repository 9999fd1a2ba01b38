"""``sarl reproduce``: bring a scale's artifacts up to date as a task graph, then write its
report from them.

A rerun runs only what is not finished on its inputs (sarl's own rules: a dataset's recipe, a
representation's config and dataset fingerprint, a policy seed's settings and representation
SHA-256), resumes interrupted policy seeds, and redoes what is stale. Reuse does not ask which
code made an artifact: the report lists the code behind its artifacts, and
``refit_other_code`` redoes those made by other code.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from sarl_cli.atomic import ArtifactKind, write_bytes_atomic
from sarl_cli.console import say
from sarl_cli.errors import UsageError
from sarl_cli.experiments.experiment import Experiment
from sarl_cli.experiments.report import Invocation, render_report
from sarl_cli.experiments.runner import run_local, run_ray
from sarl_cli.experiments.scale import load_scale
from sarl_cli.experiments.tasks import Commands, Execution, build_tasks

REPORT_TITLE = "# Reproduction results"
REPORT = ArtifactKind(
    "a sarl reproduction report",
    False,
    lambda path: path.read_text(errors="replace").startswith(REPORT_TITLE),
)


@dataclass(frozen=True)
class Request:
    """What ``sarl reproduce`` was asked: the scale (a shipped name or a file), where its
    artifacts and report go, and how to run its tasks."""

    scale: str
    work: Path | None = None
    report: Path | None = None
    jobs: int = 1
    backend: str = "local"
    address: str | None = None
    execution: Execution = Execution()
    report_only: bool = False


def figures_beside(report: Path) -> Path:
    """``figures/`` beside ``RESULTS.md``; ``figures-<scale>/`` beside ``RESULTS-<scale>.md``."""
    suffix = report.stem.removeprefix("RESULTS")
    return report.parent / f"figures{suffix}"


def reproduce(request: Request) -> Path:
    """Run the scale's tasks that are not up to date and write its report; the report's path."""
    if request.jobs < 1:
        raise UsageError(f"--jobs must be at least 1, got {request.jobs}")
    if request.backend not in ("local", "ray"):
        raise UsageError(f"--backend must be local or ray, got {request.backend!r}")
    scale = load_scale(request.scale)
    work = request.work or Path("runs") / f"reproduce-{scale.name}"
    report = request.report or work / "RESULTS.md"
    experiment = Experiment(scale, work, figures_beside(report))
    made_by = f"sarl reproduce --scale {request.scale}"
    if request.report_only:
        invocation = Invocation(f"{made_by} --report-only", made_by)
    else:
        work.mkdir(parents=True, exist_ok=True)
        tasks = build_tasks(experiment, request.execution)
        decide = Commands(experiment, request.execution)
        started = time.perf_counter()
        if request.backend == "ray":
            outcomes = run_ray(tasks, decide, work, request.address)
        else:
            outcomes = run_local(tasks, decide, work, request.jobs)
        minutes = (time.perf_counter() - started) / 60
        ran = [o for o in outcomes if o.ran]
        say(f"{len(ran)} tasks ran, {len(outcomes) - len(ran)} were up to date")
        if not ran and report.exists():
            say(f"nothing to do: {report} stands as written")
            return report
        reused = sum(not o.ran for o in outcomes if not o.name.startswith("plot "))
        refit = sum(o.refit for o in outcomes)
        invocation = Invocation(made_by, made_by, minutes, reused, refit)
    text = render_report(experiment, invocation, request.execution.device)
    report.parent.mkdir(parents=True, exist_ok=True)
    write_bytes_atomic(report, text.encode(), force=True, kind=REPORT)
    say(f"wrote {report}")
    return report
