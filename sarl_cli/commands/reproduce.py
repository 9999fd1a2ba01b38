"""``sarl reproduce``: the paper's reproduction at a scale, as recorded chains."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from sarl_cli.commands.common import DeviceOption
from sarl_cli.errors import UsageError


def scales_epilog() -> str:
    from sarl_cli.experiments.scale import load_scale, scale_names

    return "Scales: " + "; ".join(f"{name}: {load_scale(name).cost}" for name in scale_names())


def on_record_command(command: str | None) -> str | None:
    """``--on-record``'s command, refused in one line where it is blank."""
    if command is not None and not command.strip():
        raise UsageError("--on-record: give a shell command, or leave the option out")
    return command


def reproduce(
    scale: Annotated[
        str,
        typer.Option(
            help="A scale of sarl's (each listed below with its cost) or the path of a scale "
            "file of the same shape (sarl_cli/experiments/scales/*.toml)."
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
            "(figures-<scale>/ beside a RESULTS-<scale>.md), its records to "
            "records/<scale>/ beside it. Default: <work>/RESULTS.md."
        ),
    ] = None,
    records: Annotated[
        Path | None,
        typer.Option(
            help="The records folder: each finished chain's small outputs, what the report "
            "and figures are rendered from. Default: records/<scale>/ beside the report."
        ),
    ] = None,
    budget: Annotated[
        float | None,
        typer.Option(
            help="Minutes this job may run: start only the chains whose estimate fits in the "
            "time left (5 minutes are kept back to write and commit the records). Estimates "
            "come from recorded like chains on this CPU, else a model. A chain longer than a "
            "whole job runs part-way (local jobs): its fits where they fit, its policies until "
            "the time is up; the next job with this --work resumes it. Default: no limit."
        ),
    ] = None,
    chains: Annotated[
        str | None,
        typer.Option(
            help="Run only the chains whose names match this glob (a chain is named after "
            "its representation: maze14-jsae-s1; 'maze14-*'). Default: every chain."
        ),
    ] = None,
    jobs: Annotated[
        int,
        typer.Option(
            help="Chains run at once (a chain: one representation fit and the policies "
            "that train on it); each task prints to <work>/logs/ when above 1."
        ),
    ] = 1,
    workers: Annotated[
        int | None,
        typer.Option(
            help="Local processes for the seeds of each policy group. Default: 2, or this "
            "machine's cores over the chains run at once where that is fewer (on 2 cores, "
            "two groups of one worker each ran 1.47x the env steps/s of two groups of two)."
        ),
    ] = None,
    fit_threads: Annotated[
        int | None,
        typer.Option(
            help="Torch threads of each representation fit. Default: for local jobs, this "
            "machine's cores over the chains run at once (--jobs, or fewer where fewer are "
            "left), since fits of torch's default threads side by side wait on each other's "
            "threads; else torch's default."
        ),
    ] = None,
    backend: Annotated[
        str,
        typer.Option(
            help="local, or ray: every chain a Ray task, so a cluster runs many at once; "
            "each chain's records come back to this driver, so only the datasets want a "
            "file system every node shares (else each node collects its own)."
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
            help="Run nothing: render the report and its figures from the records (a claim "
            "whose chains are unrecorded reads 'not decided yet')."
        ),
    ] = False,
    on_record: Annotated[
        str | None,
        typer.Option(
            help="A shell command to run after each chain is recorded, with SARL_CHAIN (the "
            "chain's name) and SARL_RECORDS (the records folder) set, e.g. to commit each "
            "chain's records as it finishes: 'git add \"$SARL_RECORDS\" && git commit -m "
            '"Records: $SARL_CHAIN" -- "$SARL_RECORDS"\'. A failure is a warning line; the '
            "job goes on. Default: none."
        ),
    ] = None,
    force: Annotated[
        bool,
        typer.Option(
            help="Replace a report rendered from more finished chains than the records now "
            "hold, or one from before records (otherwise refused, naming what is missing)."
        ),
    ] = False,
) -> None:
    """Reproduce the paper at a scale: datasets, representations, policies, figures and a
    report with a verdict per claim. The scale runs as chains (one representation and the
    policies that train on it), each recorded under records/ when it finishes; a rerun runs
    only the unrecorded chains and, inside one, only what is not finished in the work folder
    (interrupted policy seeds resume). The report is rendered from the records alone, so a
    fresh clone renders it again byte for byte; every command is appended to
    <work>/commands.log."""
    from sarl_cli.experiments.driver import Request
    from sarl_cli.experiments.driver import reproduce as run_reproduction
    from sarl_cli.experiments.tasks import Execution
    from sarl_cli.validation import device_name, integer, positive_number

    threads = None if fit_threads is None else integer("--fit-threads", fit_threads, 1)
    workers = None if workers is None else integer("--workers", workers, 1)
    execution = Execution(device_name(device), workers, refit_other_code, threads)
    jobs = integer("--jobs", jobs, 1)
    budget_minutes = None if budget is None else positive_number("--budget", budget)
    request = Request(
        scale, work, report, jobs, backend, address, execution, report_only,
        records, budget_minutes, chains, force, on_record_command(on_record),
    )  # fmt: skip
    run_reproduction(request)
