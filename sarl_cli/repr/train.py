"""Stage 2, ``sarl fit-repr``: the training loop, generic over every registered method.

Minibatches come from :mod:`sarl_cli.repr.batching`; with ``dedup_frames`` a batch carries each
distinct frame once (exact, see :func:`~sarl_cli.repr.batching.make_batch`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import torch

from sarl_cli.data import Dataset
from sarl_cli.errors import SarlError
from sarl_cli.methods import ReprConfig, RepresentationMethod, get_method
from sarl_cli.repr.batching import TrainingData, make_batch
from sarl_cli.torch_utils import autocast, seed_everything


def build_model(config: ReprConfig, obs_shape, n_actions: int, device) -> RepresentationMethod:
    model = get_method(config.method)(config, tuple(obs_shape), n_actions)
    return model.to(device=device, memory_format=torch.channels_last)


@dataclass
class TrainResult:
    model: RepresentationMethod
    data: TrainingData
    history: list[dict[str, float]] = field(default_factory=list)


def check_finite(losses: dict[str, torch.Tensor], epoch: int, step: int) -> None:
    bad = [name for name, value in losses.items() if not torch.isfinite(value).all()]
    if bad:
        raise SarlError(
            f"non-finite {bad[0]} loss at epoch {epoch + 1}, step {step + 1}; "
            "try a lower --lr (training stopped, nothing written)"
        )


def train_representation(
    dataset: Dataset,
    config: ReprConfig,
    device: torch.device,
    on_step: Callable[[int, dict[str, float]], None] | None = None,
    on_epoch: Callable[[int, dict[str, float]], None] | None = None,
    on_start: Callable[[int], None] | None = None,
) -> TrainResult:
    """Fit ``config.method`` on ``dataset``; returns the model, data and per-epoch mean losses.

    ``on_start(steps_per_epoch)``, ``on_step(epoch, losses)`` and ``on_epoch(epoch,
    mean_losses)`` report progress.
    """
    config.validate()
    generator = seed_everything(config.seed)
    data = TrainingData.build(dataset, config.eval_fraction, config.seed, device)
    meta = dataset.meta
    model = build_model(config, meta["obs_shape"], int(meta["n_actions"]), device)
    # Fused Adam: the same update in one kernel (on the encoder's 7.9M-weight FC layer, 4 ms
    # instead of 34 ms per step on the 2-core development CPU).
    optimizer = torch.optim.Adam(model.parameters(), lr=config.lr, fused=True)
    rng = np.random.default_rng(config.seed)
    steps_per_epoch = math.ceil(len(data.train) / config.batch_size)
    result = TrainResult(model, data)
    if on_start:
        on_start(steps_per_epoch)
    model.train()
    for epoch in range(config.epochs):
        order = rng.permutation(data.train)
        sums: dict[str, float] = {}
        for step in range(steps_per_epoch):
            idx = order[step * config.batch_size : (step + 1) * config.batch_size]
            batch = make_batch(data, idx, generator, config.dedup_frames)
            with autocast(device, config.bf16):
                losses = model.losses(batch)
            check_finite(losses, epoch, step)
            optimizer.zero_grad(set_to_none=True)
            losses["total"].backward()
            optimizer.step()
            values = {name: float(value.detach()) for name, value in losses.items()}
            for name, value in values.items():
                sums[name] = sums.get(name, 0.0) + value
            if on_step:
                on_step(epoch, values)
        means = {name: total / steps_per_epoch for name, total in sums.items()}
        result.history.append(means)
        if on_epoch:
            on_epoch(epoch, means)
    model.eval()
    return result
