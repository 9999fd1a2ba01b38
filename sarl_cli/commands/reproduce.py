"""``sarl reproduce``: the paper's reproduction at a scale, as a resumable task graph."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from sarl_cli.commands.common import DeviceOption


def scales_epilog() -> str:
    from sarl_cli.experiments.scale import load_scale, scale_names

    return "Scales: " + "; ".join(f"{name}: {load_scale(name).cost}" for name in scale_names())


def reproduce(
    scale: Annotated[
        str,
        typer.Option(
            help="A scale of sarl's (smoke, quick, decisive, robot, sensitivity, continuous, "
            "paper; listed below with their costs) or the path of a scale file of the same "
            "shape (sarl_cli/experiments/scales/*.toml)."
        ),
    ] = "quick",
    work: Annotated[
        Path | None,
        typer.Option(
            help="Folder for datasets, runs and commands.log. Default: runs/reproduce-<scale>."
        ),
    ] = None,
    report: Annotated[
        Path | None,
        typer.Option(
            help="The report to write; its figures go to figures/ beside it "
            "(figures-<scale>/ beside a RESULTS-<scale>.md). Default: <work>/RESULTS.md."
        ),
    ] = None,
    jobs: Annotated[
        int,
        typer.Option(
            help="Independent tasks run at once (a dataset, a representation, a "
            "policy group, a figure); each prints to <work>/logs/ when above 1."
        ),
    ] = 1,
    workers: Annotated[
        int, typer.Option(help="Local processes for the seeds of each policy group.")
    ] = 2,
    backend: Annotated[
        str,
        typer.Option(
            help="local, or ray: every task a Ray task after its inputs' tasks, "
            "so a cluster runs independent fits at once (the work folder must "
            "be on a file system every node shares)."
        ),
    ] = "local",
    address: Annotated[
        str | None,
        typer.Option(help="Ray cluster HOST:PORT (--backend ray). Default: a local Ray instance."),
    ] = None,
    device: DeviceOption = "auto",
    refit_other_code: Annotated[
        bool,
        typer.Option(
            help="Redo finished artifacts made by other code than this sarl's. "
            "Default: reuse them; the report lists which code made what."
        ),
    ] = False,
    report_only: Annotated[
        bool,
        typer.Option(
            help="Run nothing: rewrite the report from the finished artifacts "
            "(a claim whose runs are unfinished reads 'not decided yet')."
        ),
    ] = False,
) -> None:
    """Reproduce the paper at a scale: datasets, representations, policies, figures and a
    report with a verdict per claim. A rerun runs only what is not finished on its inputs and
    resumes interrupted policy seeds; every command it runs is appended to
    <work>/commands.log."""
    from sarl_cli.experiments.driver import Request
    from sarl_cli.experiments.driver import reproduce as run_reproduction
    from sarl_cli.experiments.tasks import Execution
    from sarl_cli.validation import device_name, integer

    execution = Execution(device_name(device), integer("--workers", workers, 1), refit_other_code)
    jobs = integer("--jobs", jobs, 1)
    run_reproduction(Request(scale, work, report, jobs, backend, address, execution, report_only))
