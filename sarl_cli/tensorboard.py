"""TensorBoard event files for one run (``--tensorboard``), through torch's ``SummaryWriter``.

RL researchers follow training curves in TensorBoard (SB3's ``tensorboard_log``, cleanrl's
``writer.add_scalar``), so a stage can stream its scalars there beside its own logs. The
``tensorboard`` package is an optional extra (``pip install "sarl[tensorboard]"``):
:func:`require_tensorboard` refuses the flag in one line before any work when it is missing.

The API is three calls, the same for every stage:

- ``writer = open_writer(folder, hparams)``: a :class:`RunWriter` writing into ``folder``
  (None for ``folder`` None, so a stage calls it unconditionally); ``hparams`` are the run's
  settings, shown in TensorBoard's HParams tab;
- ``writer.scalars(step, prefix, values)``: one scalar per entry, tagged ``prefix/name``;
- ``writer.close()``.

A folder holds one run: event files already in it (from an earlier run of the same output,
which ``--force`` or a failed run left there) are deleted when it is opened, so TensorBoard
never draws two runs as one curve. A write that fails mid-run (a full disk) stops the events
with one note on stderr and never stops training.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from sarl_cli.errors import UsageError, WriteError

#: The prefix of TensorBoard's event files (``events.out.tfevents.<time>.<host>...``).
EVENT_PREFIX = "events.out.tfevents."
#: Seconds between flushes to disk, so a running fit can be followed live.
FLUSH_SECS = 5


def require_tensorboard() -> None:
    """Fail in one line when the optional ``tensorboard`` package is not installed."""
    try:
        import tensorboard  # noqa: F401
    except ImportError:
        raise UsageError(
            "--tensorboard needs the tensorboard package: pip install tensorboard "
            '(or pip install -e ".[tensorboard]")'
        ) from None


def event_folder(out: Path) -> Path:
    """Where the events of a run whose output is ``out`` go: ``<out's folder>/tensorboard/
    <out's stem>/`` (``runs/repr/tensorboard/maze6-sarl-s0/``), one TensorBoard run per
    output; ``tensorboard --logdir runs`` shows them all."""
    out = Path(out)
    return out.parent / "tensorboard" / out.stem


def hparam_value(value: Any) -> bool | int | float | str:
    """A setting as TensorBoard's HParams accepts it: numbers, text and booleans as they
    are, anything else (None, lists) as its JSON text."""
    if isinstance(value, bool | int | float | str):
        return value
    return json.dumps(value)


class RunWriter:
    """One run's event files (see the module docstring for the API)."""

    def __init__(self, folder: Path, hparams: Mapping[str, Any]) -> None:
        from torch.utils.tensorboard import SummaryWriter
        from torch.utils.tensorboard.summary import hparams as hparams_summary

        self.folder = Path(folder)
        self.failed: str | None = None
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            for old in self.folder.glob(f"{EVENT_PREFIX}*"):
                old.unlink()
            self._writer = SummaryWriter(log_dir=str(self.folder), flush_secs=FLUSH_SECS)
            settings = {key: hparam_value(value) for key, value in hparams.items()}
            # Only the session start: TensorBoard infers the metrics from the scalar tags.
            _, session_start, _ = hparams_summary(settings, {})
            self._writer.file_writer.add_summary(session_start)
        except OSError as exc:
            raise WriteError(f"cannot write TensorBoard events to {self.folder}: {exc}") from None

    def scalars(self, step: int, prefix: str, values: Mapping[str, float]) -> None:
        """Log ``values`` at ``step`` as ``prefix/<name>`` (non-numbers are skipped)."""
        if self.failed:
            return
        try:
            for name, value in values.items():
                if isinstance(value, int | float) and not isinstance(value, bool):
                    if math.isfinite(value):
                        self._writer.add_scalar(f"{prefix}/{name}", value, step)
        except OSError as exc:
            self._fail(exc)

    def close(self) -> None:
        try:
            self._writer.close()
        except OSError as exc:
            self._fail(exc)

    def _fail(self, exc: OSError) -> None:
        from rich.text import Text

        from sarl_cli.console import err_console

        self.failed = str(exc)
        note = f"note: TensorBoard events in {self.folder} stopped ({exc}); training goes on"
        err_console.print(Text(note), soft_wrap=True, highlight=False)


def open_writer(folder: Path | None, hparams: Mapping[str, Any]) -> RunWriter | None:
    """A :class:`RunWriter` into ``folder`` with the run's settings ``hparams``; None (write
    nothing) when ``folder`` is None."""
    if folder is None:
        return None
    require_tensorboard()
    return RunWriter(folder, hparams)
