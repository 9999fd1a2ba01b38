"""``fit-repr --compile``: a method's losses through ``torch.compile``, eager if that fails.

One :class:`LossFunction` serves the training step (forward and backward, under the run's
autocast) and the held-out evaluation of every epoch (fp32, no gradients); torch.compile keeps
a graph for each. Shapes are dynamic: the number of distinct frames differs from batch to
batch, and a fixed shape would recompile for each.

Compilation happens on the first call of each graph, not at ``torch.compile``: TorchInductor
writes C++ (CPU) or Triton (CUDA) kernels and builds them then. Any failure there, or later
(no C++ compiler, an op it cannot lower), is reported in one line and the run continues with
the eager losses, redoing the call that failed; a :class:`~sarl_cli.errors.SarlError` raised
inside the call (a non-finite loss) is the run's own failure and passes through.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable

import torch

from sarl_cli.errors import SarlError
from sarl_cli.methods import Batch, RepresentationMethod
from sarl_cli.precision import Hardware

Losses = dict[str, torch.Tensor]


def _graphs_compiled() -> int:
    """How many graphs torch.compile has built in this process (dynamo's own counter)."""
    try:
        from torch._dynamo.utils import counters
    except ImportError:  # pragma: no cover - a torch without dynamo
        return 0
    return int(counters["stats"]["unique_graphs"])


def first_line(exc: BaseException) -> str:
    """``Type: first line of the message``, the one line a failure is reported in; for
    dynamo's wrapper ("backend='inductor' raised:") that of the exception it wraps."""
    inner = getattr(exc, "inner_exception", None)
    if isinstance(inner, BaseException):
        return first_line(inner)
    text = next((line.strip() for line in str(exc).splitlines() if line.strip()), "")
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


class LossFunction:
    """``model.losses``, compiled when ``compile`` is True, with an eager fallback.

    Attributes:
        compiled: whether calls still go through torch.compile.
        compile_seconds: wall time of the calls that built a new graph (compilation and that
            one call's run, which is small beside it).
        failure: why compilation failed (``Type: first line``), or None.
    """

    def __init__(
        self, model: RepresentationMethod, compile: bool, note: Callable[[str], None]
    ) -> None:
        self.eager = model.losses
        self.note = note
        self.compile_seconds = 0.0
        self.failure: str | None = None
        self._compiled: Callable[[Batch], Losses] | None = None
        if compile:
            try:
                self._compiled = torch.compile(model.losses, dynamic=True)
            except Exception as exc:  # torch.compile refuses this Python or platform
                self._fall_back(exc)

    @property
    def compiled(self) -> bool:
        return self._compiled is not None

    def __call__(
        self,
        batch: Batch,
        then: Callable[[Losses], None] | None = None,
        context: Callable[[], contextlib.AbstractContextManager] = contextlib.nullcontext,
    ) -> Losses:
        """The losses of ``batch``, computed inside ``context()`` (the run's autocast);
        ``then(losses)`` (the backward pass) runs after it, under the same fallback, so a
        failure in the compiled backward also falls back to eager."""
        if self._compiled is not None:
            graphs, started = _graphs_compiled(), time.perf_counter()
            try:
                with context():
                    losses = self._compiled(batch)
                if then is not None:
                    then(losses)
            except SarlError:
                raise
            except Exception as exc:
                self._fall_back(exc)
            else:
                if _graphs_compiled() > graphs:
                    self.compile_seconds += time.perf_counter() - started
                return losses
        with context():
            losses = self.eager(batch)
        if then is not None:
            then(losses)
        return losses

    def _fall_back(self, exc: Exception) -> None:
        self._compiled = None
        self.failure = first_line(exc)
        self.note(f"torch.compile failed, continuing eagerly: {self.failure}")


def compile_by_default(hardware: Hardware) -> bool:
    """Whether ``fit-repr`` compiles when neither ``--compile`` nor ``--no-compile`` is given:
    only where ``benchmarks/repr_limit.py`` showed the compile time paid back within the
    first epoch of a default-size dataset (docs/guide/performance.md, "Precision and
    compilation")."""
    return False
