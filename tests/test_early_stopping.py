"""fit-repr's early stopping: it stops after ``patience`` epochs without a held-out
improvement, keeps the best epoch's weights and records epochs run and the best epoch;
``patience`` 0 runs every epoch."""

from __future__ import annotations

import pytest
import torch
from typer.testing import CliRunner

from sarl_cli.checkpoint import load_checkpoint
from sarl_cli.cli import app
from sarl_cli.data import load_dataset
from sarl_cli.methods import ReprConfig
from sarl_cli.repr import train
from sarl_cli.repr.stage import fit_representation


def _scripted_run(monkeypatch, store, losses, **settings):
    """Train with the held-out total loss replaced by ``losses`` (one per epoch); returns the
    result and a copy of the weights at the end of every epoch."""
    scripted = iter(losses)
    monkeypatch.setattr(train, "held_out_losses", lambda *a, **k: {"loss_total": next(scripted)})
    snapshots, models = [], []
    original = train.build_model

    def build(*args, **kwargs):
        models.append(original(*args, **kwargs))
        return models[0]

    def on_epoch(epoch, means):
        snapshots.append({k: v.clone() for k, v in models[0].state_dict().items()})

    monkeypatch.setattr(train, "build_model", build)
    config = ReprConfig(method="mdp-h", batch_size=128, **settings)
    result = train.train_representation(
        load_dataset(store), config, torch.device("cpu"), on_epoch=on_epoch
    )
    return result, snapshots


def _same_weights(model, state):
    return all(torch.equal(v, state[k]) for k, v in model.state_dict().items())


def test_stops_after_patience_epochs_and_keeps_the_best_weights(monkeypatch, tiny_maze_store):
    losses = [3.0, 2.0, 2.5, 2.0, 2.6, 1.0, 0.5]  # epoch 2 best; 3 and 4 do not beat it
    result, snapshots = _scripted_run(monkeypatch, tiny_maze_store, losses, epochs=7, patience=2)
    assert result.epochs_run == 4 and result.best_epoch == 2
    assert [h["held_out_total"] for h in result.history] == losses[:4]
    assert _same_weights(result.model, snapshots[1])
    assert not _same_weights(result.model, snapshots[3])


def test_patience_zero_runs_every_epoch_and_keeps_the_last_weights(monkeypatch, tiny_maze_store):
    losses = [1.0, 2.0, 3.0, 4.0]
    result, snapshots = _scripted_run(monkeypatch, tiny_maze_store, losses, epochs=4, patience=0)
    assert result.epochs_run == 4 and result.best_epoch == 4
    assert _same_weights(result.model, snapshots[-1])


def test_the_held_out_loss_watched_is_the_reported_one(tiny_maze_store, tmp_path):
    config = ReprConfig(method="mdp-h", epochs=3, batch_size=128, patience=1)
    run = fit_representation(tiny_maze_store, config, torch.device("cpu"), tmp_path / "r.pt", False)
    meta, _ = load_checkpoint(run.path, "representation")
    assert 1 <= meta["best_epoch"] <= meta["epochs_run"] <= 3
    assert len(meta["history"]) == meta["epochs_run"]
    best = meta["history"][meta["best_epoch"] - 1]["held_out_total"]
    assert best == min(h["held_out_total"] for h in meta["history"])
    assert meta["metrics"]["loss_total"] == pytest.approx(best, rel=1e-5)
    assert meta["config"]["patience"] == 1


def test_a_negative_patience_is_one_clear_line(tiny_maze_store):
    result = CliRunner().invoke(
        app, ["fit-repr", "--data", str(tiny_maze_store), "--patience", "-1"]
    )
    assert result.exit_code != 0
    assert "patience must be >= 0, got -1" in result.output
    assert "Traceback" not in result.output


def test_a_margin_stops_on_a_slow_crawl_but_keeps_the_lowest_loss(monkeypatch, tiny_maze_store):
    losses = [1.0, 0.9, 0.895, 0.893, 0.892, 0.5]  # after epoch 2, less than 0.05 per epoch
    result, snapshots = _scripted_run(
        monkeypatch,
        tiny_maze_store,
        losses,
        epochs=6,
        patience=2,
        min_delta=0.05,
        min_rel_delta=0.0,
    )
    assert result.epochs_run == 4 and result.best_epoch == 4  # the lowest loss seen
    assert _same_weights(result.model, snapshots[3])
    strict, _ = _scripted_run(
        monkeypatch,
        tiny_maze_store,
        losses,
        epochs=6,
        patience=2,
        min_delta=0.0,
        min_rel_delta=0.0,
    )
    assert strict.epochs_run == 6 and strict.best_epoch == 6


def test_a_negative_margin_is_one_clear_line(tiny_maze_store):
    result = CliRunner().invoke(
        app, ["fit-repr", "--data", str(tiny_maze_store), "--min-delta", "-0.1"]
    )
    assert result.exit_code != 0
    assert "min_delta" in result.output and "-0.1" in result.output
    assert "Traceback" not in result.output


@pytest.mark.parametrize("scale", [1.0, 0.01])
def test_the_relative_margin_stops_a_crawl_at_the_same_epoch_on_any_loss_scale(
    monkeypatch, tiny_maze_store, scale
):
    """sarl's loss and jsae's differ a hundredfold: a crawl of 2% an epoch after a fall stops
    at the same epoch on both scales (an absolute margin would not)."""
    curve = [2.0, 1.0, 0.6, 0.5, 0.49, 0.48, 0.47, 0.46, 0.45, 0.44]
    losses = [scale * loss for loss in curve]
    result, _ = _scripted_run(
        monkeypatch, tiny_maze_store, losses, epochs=10, patience=3, min_rel_delta=0.15
    )
    assert result.epochs_run == 7 and result.best_epoch == 7


def test_each_method_has_its_own_default_patience_and_an_explicit_one_wins():
    from sarl_cli.repr_config import PATIENCE

    assert ReprConfig().patience == PATIENCE["sarl"] == 5
    assert ReprConfig(method="mdp-h").patience == 5
    # the paper's schedule for the methods whose loss plateaus before it falls: see PATIENCE
    assert {ReprConfig(method=m).patience for m in ("d-mdp", "jsae", "jsae-c")} == {0}
    assert ReprConfig(method="jsae", patience=3).patience == 3


def test_the_time_left_follows_where_early_stopping_would_end_the_run(monkeypatch, tiny_maze_store):
    """After each epoch the run hears the epoch it would end at without further improvement,
    and the clock's time left counts to it."""
    from sarl_cli.console import RunClock, StageProgress

    horizons = []
    scripted = iter([3.0, 2.0, 2.5, 2.0])
    monkeypatch.setattr(train, "held_out_losses", lambda *a, **k: {"loss_total": next(scripted)})
    config = ReprConfig(method="mdp-h", batch_size=128, epochs=9, patience=2)
    train.train_representation(
        load_dataset(tiny_maze_store), config, torch.device("cpu"), on_horizon=horizons.append
    )
    assert horizons == [3, 4, 4, 4]
    now = iter([0.0, 0.0, 10.0])  # built, started, described
    clock = RunClock(lambda: next(now))
    shown = clock.wrap(StageProgress())
    shown.start("fit-repr", 900)
    shown.advance(100)
    shown.retotal(400)
    assert clock.describe() == "elapsed 0:00:10, left 0:00:30"


def test_the_last_line_says_a_run_stopped_early_and_that_its_loss_still_fell(
    tiny_maze_store, tmp_path
):
    history = [{"held_out_total": x} for x in (2.0, 1.0, 0.95, 0.92)]
    config = ReprConfig(method="sarl", epochs=100, patience=2)
    line = train.early_stop_summary(history, config, best_epoch=4)
    assert line.startswith("stopped early after epoch 4 of 100 (weights of epoch 4)")
    assert "less than 15% in 2 epochs" in line and "still falling (4.0% an epoch)" in line
    assert "--patience 0" in line
    levelled = train.early_stop_summary(history[:3] + [{"held_out_total": 0.97}], config, 3)
    assert "less than 15% in 2 epochs" in levelled and "still falling" not in levelled
    assert train.early_stop_summary(history, config.replace(epochs=4), 4) is None
    assert train.early_stop_summary(history, config.replace(patience=0), 4) is None
    result = CliRunner().invoke(
        app,
        [
            "fit-repr", "--data", str(tiny_maze_store), "--method", "mdp-h", "--epochs", "6",
            "--patience", "1", "--min-rel-delta", "0.99", "--out", str(tmp_path / "r.pt"),
            "--quiet",
        ],
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    assert result.output.strip().splitlines()[-1].startswith("stopped early after epoch 2 of 6")
