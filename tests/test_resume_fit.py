"""An interrupted representation fit goes on from its last epoch (``sarl fit-repr --resume``)
and ends with the bits of the fit never stopped; a partial fit is never resumed into a fit of
other settings, nor replaced without ``--force``."""

from __future__ import annotations

import pytest
import torch

from sarl_cli.console import StageProgress
from sarl_cli.errors import OutputExistsError, UsageError
from sarl_cli.methods import ReprConfig
from sarl_cli.repr import resume
from sarl_cli.repr.resume import FitIdentity, epochs_done, partial_path
from sarl_cli.repr.stage import fit_representation

CPU = torch.device("cpu")


@pytest.fixture(autouse=True)
def _keep_every_epoch(monkeypatch):
    """These fits' epochs take a fraction of a second: keep each (a test below keeps the
    default)."""
    monkeypatch.setattr(resume, "KEEP_EVERY_SECONDS", 0.0)


class Stop(KeyboardInterrupt):
    """What a Ctrl-C raises, here after a given epoch's line."""


def stopping_after(epoch: int, epochs: int) -> StageProgress:
    """Progress that raises a Ctrl-C once epoch ``epoch`` of ``epochs`` is logged (that epoch
    is not yet kept: its partial fit is written after its line)."""

    def log(text: str) -> None:
        if text.startswith(f"epoch {epoch + 1}/{epochs}"):
            raise Stop

    return StageProgress(log=log)


def fit(store, config, out, **kwargs):
    return fit_representation(store, config, CPU, out, False, **kwargs)


def same_weights(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


@pytest.mark.parametrize(
    "config",
    [
        ReprConfig(method="sarl", epochs=4, patience=0, lr=3e-3),
        pytest.param(ReprConfig(method="jsae-c", epochs=4, lr=3e-3), marks=pytest.mark.slow),
        # early stopping's marks and best weights go across the stop too
        ReprConfig(method="mdp-h", epochs=6, patience=2, min_rel_delta=0.0, lr=3e-3),
    ],
    ids=["sarl", "jsae-c", "mdp-h-early-stopping"],
)
def test_a_resumed_fit_ends_with_the_bits_of_the_fit_never_stopped(
    tiny_maze_store, tmp_path, config
):
    whole = fit(tiny_maze_store, config, tmp_path / "whole.pt")
    out = tmp_path / "stopped.pt"
    with pytest.raises(Stop):
        fit(tiny_maze_store, config, out, progress=stopping_after(2, config.epochs))
    assert not out.exists() and partial_path(out).exists()
    notes: list[str] = []
    resumed = fit(tiny_maze_store, config, out, resume=True, note=notes.append)
    assert same_weights(resumed.model.state_dict(), whole.model.state_dict())
    for key in ("history", "epochs_run", "best_epoch", "metrics"):
        assert resumed.metadata[key] == whole.metadata[key], key
    assert f"resuming {partial_path(out)}: 2 epochs done" in notes
    runs = [(s["first_epoch"], s["last_epoch"]) for s in resumed.metadata["segments"]]
    assert runs == [(1, 2), (3, whole.metadata["epochs_run"])]
    assert {s["torch_threads"] for s in resumed.metadata["segments"]} == {torch.get_num_threads()}
    assert resumed.metadata["train_seconds"] == pytest.approx(
        sum(s["train_seconds"] for s in resumed.metadata["segments"]), abs=0.15
    )
    assert not partial_path(out).exists()  # the checkpoint replaced it


@pytest.fixture
def interrupted(tiny_maze_store, tmp_path):
    """A 4-epoch sarl fit stopped after its second epoch: (its config, its checkpoint path)."""
    config = ReprConfig(method="sarl", epochs=4, patience=0, lr=3e-3)
    out = tmp_path / "r.pt"
    with pytest.raises(Stop):
        fit(tiny_maze_store, config, out, progress=stopping_after(2, 4))
    return config, out


def test_a_partial_fit_is_never_replaced_without_force(tiny_maze_store, interrupted):
    config, out = interrupted
    before = partial_path(out).read_bytes()
    with pytest.raises(OutputExistsError, match="--resume continues it, --force starts over"):
        fit(tiny_maze_store, config, out)
    assert partial_path(out).read_bytes() == before
    run = fit_representation(tiny_maze_store, config, CPU, out, True)  # --force: from epoch 1
    assert [(s["first_epoch"], s["last_epoch"]) for s in run.metadata["segments"]] == [(1, 4)]
    assert not partial_path(out).exists()


def test_a_partial_fit_of_other_settings_is_refused_and_force_starts_over(
    tiny_maze_store, interrupted
):
    config, out = interrupted
    other = config.replace(lr=1e-3)
    with pytest.raises(UsageError, match=r"something else \(lr 0.003 there, 0.001 here\)"):
        fit(tiny_maze_store, other, out, resume=True)
    assert partial_path(out).exists()
    notes: list[str] = []
    run = fit_representation(tiny_maze_store, other, CPU, out, True, resume=True, note=notes.append)
    assert any(n.startswith("starting over:") for n in notes)
    assert run.metadata["segments"][0]["first_epoch"] == 1 and run.metadata["config"]["lr"] == 1e-3


def test_what_a_partial_fit_holds_is_read_without_its_weights(tiny_maze_store, interrupted):
    """The reproduction's estimates ask how far a fit got: the epochs of a fit of the same
    identity, 0 for one of another."""
    from sarl_cli.data import load_dataset

    config, out = interrupted
    fingerprint = load_dataset(tiny_maze_store).meta["fingerprint"]
    same = FitIdentity(config.what_it_computes(), fingerprint)
    assert epochs_done(partial_path(out), same) == 2
    other = FitIdentity(config.replace(seed=1).what_it_computes(), fingerprint)
    assert epochs_done(partial_path(out), other) == 0
    assert epochs_done(out, same) == 0  # nothing there


def test_a_file_in_the_partial_fits_place_is_never_removed(tiny_maze_store, tmp_path):
    config = ReprConfig(method="sarl", epochs=2, patience=0)
    out = tmp_path / "r.pt"
    partial_path(out).write_text("my notes")
    for force in (False, True):
        with pytest.raises(UsageError, match="not a partial fit sarl wrote"):
            fit_representation(tiny_maze_store, config, CPU, out, force, resume=True)
    assert partial_path(out).read_text() == "my notes"


def test_resume_with_nothing_to_resume_starts_at_epoch_one(tiny_maze_store, tmp_path):
    notes: list[str] = []
    config = ReprConfig(method="sarl", epochs=2, patience=0)
    run = fit(tiny_maze_store, config, tmp_path / "r.pt", resume=True, note=notes.append)
    assert run.metadata["epochs_run"] == 2
    assert any(n.startswith("nothing to resume at") for n in notes)


def test_a_partial_fit_is_kept_at_most_every_keep_every_seconds(tiny_maze_store, tmp_path):
    """Each partial fit is three times the model: a fit of sub-second epochs keeps none
    within its first minute, so a stop there leaves nothing, and a rerun needs no --force."""
    resume.KEEP_EVERY_SECONDS = 60.0  # the default (the fixture puts it back to 0 after)
    config = ReprConfig(method="sarl", epochs=4, patience=0)
    out = tmp_path / "r.pt"
    with pytest.raises(Stop):
        fit(tiny_maze_store, config, out, progress=stopping_after(3, 4))
    assert not partial_path(out).exists()
    assert fit(tiny_maze_store, config, out).metadata["segments"][0]["first_epoch"] == 1
