"""What a scale's artifacts cost, measured: each command the runner runs is logged in
``commands.log`` with its wall seconds, the CPU seconds of its process tree and the CPU it ran
on, and a report sums the log by stage.

CPU seconds are the figure to compare: wall seconds also count the time a machine spent on
other work, or a paused run. Lines written before the log recorded CPU seconds and the CPU
count their wall seconds only. A command killed with its runner is never logged, so the sum
leaves out work that was lost.
"""

from __future__ import annotations

import functools
import json
import os
import re
import signal
import subprocess
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

LOG = "commands.log"
#: ``sarl collect ... # 70 s`` (older lines), ``... # 70 s, 131 cpu s, on AMD EPYC (AVX512)``.
LINE = re.compile(r"^sarl (\S+) .*  # (\d+) s(?:, (\d+) cpu s, on (.+))?$")


@functools.cache
def this_cpu() -> str:
    """The CPU a command runs on, as the reports name it (model and torch's kernels)."""
    from sarl_cli.precision import probe_hardware
    from sarl_cli.torch_utils import resolve_device

    return probe_hardware(resolve_device("cpu")).describe()


#: Seconds a command stopped at its deadline gets to exit on its Ctrl-C before it is killed.
STOP_GRACE_SECONDS = 60.0


class Measured(NamedTuple):
    """A command's exit code, wall seconds, CPU seconds (user and system, of the process and
    the children it waited for), and whether it was stopped before its end."""

    code: int
    wall_s: float
    cpu_s: float
    stopped: bool = False


def let_commands_hear_ctrl_c() -> None:
    """Make the commands this process starts from now on take a Ctrl-C, as :class:`Deadline`
    stops them. A job started in the background by a shell (``nohup sarl reproduce … &``)
    ignores SIGINT, and its commands inherit that, so a deadline's Ctrl-C would go unheard and
    only the kill after the grace would stop them, losing what they had not checkpointed. A
    handler that does nothing keeps this process deaf to it (as the shell asked) while the
    commands, whose handlers reset at exec, start with the default one. Main thread only."""
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, lambda signum, frame: None)


class Deadline:
    """Stops one command's process group at a :func:`time.time`, or at once (the runner was
    interrupted): the Ctrl-C of a terminal first, a kill :data:`STOP_GRACE_SECONDS` later."""

    running: set[Deadline] = set()  # the commands a Ctrl-C of the runner must stop

    def __init__(self, pid: int, at: float):
        self.pid, self.stopped, self.exited = pid, threading.Event(), threading.Event()
        self.timer = threading.Timer(max(at - time.time(), 0.0), self.stop)
        self.timer.daemon = True

    def __enter__(self) -> Deadline:
        Deadline.running.add(self)
        self.timer.start()
        return self

    def __exit__(self, *exc) -> None:
        self.exited.set()
        self.timer.cancel()
        Deadline.running.discard(self)
        _signal_group(self.pid, signal.SIGKILL)  # any worker the command left behind

    def stop(self) -> None:
        self.stopped.set()
        _signal_group(self.pid, signal.SIGINT)
        if not self.exited.wait(STOP_GRACE_SECONDS):
            _signal_group(self.pid, signal.SIGKILL)

    @classmethod
    def stop_all(cls) -> None:
        """Stop every running command now, each in a thread of its own (each may wait)."""
        for deadline in list(cls.running):
            threading.Thread(target=deadline.stop, daemon=True).start()


def run_measured(argv: list[str], stop_at: float | None = None, **popen) -> Measured:
    """Run ``argv`` to its end, or with ``stop_at`` (a :func:`time.time`) until then: the
    command and its worker processes run in a process group of their own, which
    :class:`Deadline` stops (``fit-policy`` keeps its finished checkpoints on a Ctrl-C)."""
    started = time.perf_counter()
    if stop_at is None:
        process = subprocess.Popen(argv, **popen)
        _, status, usage = os.wait4(process.pid, 0)
        stopped = False
    else:
        process = subprocess.Popen(argv, process_group=0, **popen)
        with Deadline(process.pid, stop_at) as deadline:
            _, status, usage = os.wait4(process.pid, 0)
        stopped = deadline.stopped.is_set()
    process.returncode = os.waitstatus_to_exitcode(status)
    wall, cpu = time.perf_counter() - started, usage.ru_utime + usage.ru_stime
    return Measured(process.returncode, wall, cpu, stopped)


def _signal_group(pgid: int, sig: signal.Signals) -> None:
    try:
        os.killpg(pgid, sig)
    except (ProcessLookupError, PermissionError):
        pass  # the group has ended


def log_command(work: Path, line: str, seconds: float, cpu_seconds: float) -> None:
    with open(work / LOG, "a") as fh:  # one short append per command
        fh.write(f"{line}  # {seconds:.0f} s, {cpu_seconds:.0f} cpu s, on {this_cpu()}\n")


@dataclass
class Cost:
    """The commands of a work folder's log, summed by stage (``collect``, ``fit-repr``, ...)."""

    commands: int = 0
    wall_s: dict[str, float] = field(default_factory=dict)
    cpu_s: dict[str, float] = field(default_factory=dict)
    #: Commands logged before the log recorded CPU seconds (their wall seconds stand in).
    unmeasured: int = 0
    cpus: list[str] = field(default_factory=list)

    def describe(self) -> str:
        if not self.commands:
            return "no command has run yet"
        hours = sum(self.cpu_s.values()) / 3600
        stages = ", ".join(f"{stage} {s / 3600:.1f} h" for stage, s in self.cpu_s.items())
        text = (
            f"{self.commands} commands, {hours:.1f} CPU hours ({stages}); "
            f"{sum(self.wall_s.values()) / 3600:.1f} h of wall time"
        )
        if self.unmeasured:
            text += f"; {self.unmeasured} of the commands logged wall time only, counted as CPU"
        return text + (f", on {' and '.join(self.cpus)}" if self.cpus else "")


def log_entries(work: Path) -> list[dict]:
    """Each command of ``work``'s log: its line, wall and CPU seconds, and CPU."""
    path = Path(work) / LOG
    entries = []
    for line in path.read_text().splitlines() if path.exists() else []:
        found = LINE.match(line)
        if found:
            entries.append(entry_of(found))
    return entries


def entry_of(found: re.Match) -> dict:
    """A log line as a record keeps it."""
    _, wall, cpu, where = found.groups()
    return {
        "command": found.string.split("  # ", 1)[0],
        "wall_s": int(wall),
        "cpu_s": None if cpu is None else int(cpu),
        "cpu": where,
    }


def measured_cost(work: Path) -> Cost:
    """Every command in ``work``'s log (a redone or resumed one counts each time it ran)."""
    return cost_of(log_entries(work))


def cost_of(entries) -> Cost:
    """The entries summed by stage; an entry met twice (the dataset command every chain of
    its env records) counts once."""
    cost = Cost()
    for entry in dict.fromkeys(json.dumps(e, sort_keys=True) for e in entries):
        entry = json.loads(entry)
        stage, wall, cpu = entry["command"].split()[1], entry["wall_s"], entry["cpu_s"]
        cost.commands += 1
        cost.wall_s[stage] = cost.wall_s.get(stage, 0.0) + float(wall)
        cost.cpu_s[stage] = cost.cpu_s.get(stage, 0.0) + float(wall if cpu is None else cpu)
        cost.unmeasured += cpu is None
        if entry["cpu"] and entry["cpu"] not in cost.cpus:
            cost.cpus.append(entry["cpu"])
    return cost
