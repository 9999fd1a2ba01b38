"""fit-repr --tensorboard: event files that TensorBoard's own reader reads back as the sidecar's
numbers, the settings as hparams, and a one-line refusal without the package."""

from __future__ import annotations

import json
import sys

import pytest
import torch
from typer.testing import CliRunner

from sarl_cli.cli import app
from sarl_cli.methods import ReprConfig
from sarl_cli.repr.stage import fit_representation
from sarl_cli.tensorboard import EVENT_PREFIX, event_folder, open_writer

pytest.importorskip("tensorboard")
from tensorboard.backend.event_processing.event_accumulator import (  # noqa: E402
    EventAccumulator,
)
from tensorboard.plugins.hparams import plugin_data_pb2  # noqa: E402


def read_events(folder):
    accumulator = EventAccumulator(str(folder))
    accumulator.Reload()
    return accumulator


def scalars(accumulator, tag: str) -> list[tuple[int, float]]:
    return [(event.step, event.value) for event in accumulator.Scalars(tag)]


def hparams(accumulator) -> dict:
    content = accumulator.PluginTagToContent("hparams")["_hparams_/session_start_info"]
    return dict(plugin_data_pb2.HParamsPluginData.FromString(content).session_start_info.hparams)


def fit(store, out, **settings):
    config = ReprConfig(method="sarl", batch_size=128, patience=0, **settings)
    return fit_representation(
        store, config, torch.device("cpu"), out, True, tensorboard=True
    ).metadata


def test_events_hold_every_loss_per_epoch_and_the_held_out_metrics(tiny_maze_store, tmp_path):
    out = tmp_path / "runs" / "r.pt"
    meta = fit(tiny_maze_store, out, epochs=3)
    folder = event_folder(out)
    assert folder == tmp_path / "runs" / "tensorboard" / "r"
    events = read_events(folder)
    sidecar = json.loads((tmp_path / "runs" / "r.pt.json").read_text())
    history = sidecar["history"]
    terms = ("transition", "reward", "contrastive", "action", "total")
    for term in terms:
        train = scalars(events, f"train/{term}")
        held_out = scalars(events, f"held_out/{term}")
        assert [step for step, _ in train] == [1, 2, 3] == [step for step, _ in held_out]
        assert [v for _, v in train] == pytest.approx([h[term] for h in history], rel=1e-6)
        expected = [h[f"held_out_{term}"] for h in history]
        assert [v for _, v in held_out] == pytest.approx(expected, rel=1e-6)
    for name in ("action_accuracy", "probe_r2", "hits_at_1", "loss_total"):
        assert scalars(events, f"metrics/{name}") == [(3, pytest.approx(meta["metrics"][name]))]
    settings = hparams(events)
    assert settings["method"].string_value == "sarl"
    assert settings["lr"].number_value == pytest.approx(5e-4)
    assert settings["epochs"].number_value == 3
    assert settings["env_id"].string_value == "sarl/Maze-v0"
    # a forced rerun replaces the earlier run's events instead of drawing both as one curve
    fit(tiny_maze_store, out, epochs=2)
    assert len(list(folder.glob(f"{EVENT_PREFIX}*"))) == 1
    assert [step for step, _ in scalars(read_events(folder), "train/total")] == [1, 2]


def test_no_folder_no_writer():
    assert open_writer(None, {"lr": 1.0}) is None


def test_without_tensorboard_the_flag_is_one_line_before_any_work(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "tensorboard", None)  # import tensorboard now fails
    missing = tmp_path / "missing.zarr"  # not reached: the flag fails first
    result = CliRunner().invoke(app, ["fit-repr", "--data", str(missing), "--tensorboard"])
    assert result.exit_code != 0 and "Traceback" not in result.output
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert len(lines) == 1 and "pip install tensorboard" in lines[0], result.output
