"""A frozen network's linear layers evaluated in blocks of a fixed number of rows, so that a
row's output is the same bits whichever rows share its call.

A GEMM's blocking and vector tails depend on its row count, and how depends on the CPU (AMX,
AVX-512 and AVX2 machines differ), so a frame's latent would change in its last bits with the
frames encoded beside it. Here every call has :data:`BLOCK_ROWS` rows, zero-padded: one shape
ever, whatever the number of rows asked for. Whether a row's place in that block and its
neighbours change its bits is then a question about one shape, which a probe on the layer's
own weights answers exhaustively at first use (every position, beside random rows and beside
zeros, for the dtype, device, autocast state and thread count of the call). Where it does
change them, every row is evaluated in a block of its own, at row 0: the exact fallback,
which costs the same weight reads per row as a matrix-vector product. A kernel's path is
taken to depend on shapes and strides, never on the values it multiplies (true of the BLAS
and oneDNN kernels torch calls).

Padding costs less than it seems where it is used: the encoder's first linear layer reads its
7.2M weights once per call whatever the row count, so a 16-row block took 8.3 ms against
2.9 ms for one row (2-core AMD EPYC Zen 4; docs/notes/performance.md), and a group's frames fill one
or two blocks.
"""

from __future__ import annotations

import torch
from torch import nn

#: Rows of every call: a group's frames (at most one per seed per env step) fill one or two.
BLOCK_ROWS = 16


class RowBlocks:
    """``module`` (rows, ...) -> (rows, out) in :data:`BLOCK_ROWS`-row calls, each row's output
    independent of the other rows (see the module docstring). Inference only."""

    def __init__(self, module: nn.Module) -> None:
        self.module = module
        self._shared: dict[tuple, bool] = {}  # probe verdicts: may rows share a block?

    def __call__(self, rows: torch.Tensor) -> torch.Tensor:
        key = (
            tuple(rows.shape[1:]),
            rows.dtype,
            rows.device,
            torch.is_autocast_enabled(rows.device.type),
            torch.get_num_threads(),
        )
        if key not in self._shared:
            self._shared[key] = self._rows_may_share_blocks(rows)
        size = BLOCK_ROWS if self._shared[key] else 1
        return torch.cat([self._block(rows[i : i + size]) for i in range(0, len(rows), size)])

    def _block(self, rows: torch.Tensor) -> torch.Tensor:
        """The module on ``rows`` (at most a block) padded with zero rows to a full block."""
        layout = torch.channels_last if rows.dim() == 4 else torch.contiguous_format
        shape = (BLOCK_ROWS, *rows.shape[1:])
        padded = torch.empty(shape, dtype=rows.dtype, device=rows.device, memory_format=layout)
        padded[len(rows) :] = 0
        padded[: len(rows)] = rows
        return self.module(padded)[: len(rows)]

    def _rows_may_share_blocks(self, like: torch.Tensor) -> bool:
        """Whether every row of a block gets the bits it gets alone at row 0, beside random
        rows and beside zeros, on the module's weights."""
        generator = torch.Generator().manual_seed(0)
        rows = torch.rand((BLOCK_ROWS, *like.shape[1:]), generator=generator)
        rows = rows.to(like.device, like.dtype)
        together = self._block(rows)
        for position in range(BLOCK_ROWS):
            alone = self._block(rows[position : position + 1])
            among_zeros = torch.zeros_like(rows)
            among_zeros[position] = rows[position]
            if not torch.equal(together[position], alone[0]):
                return False
            if not torch.equal(self._block(among_zeros)[position], alone[0]):
                return False
        return True
