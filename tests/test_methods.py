"""Every registered representation method: finite losses, learning, exact frame dedup."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from sarl_cli.data import load_dataset
from sarl_cli.methods import METHODS, ReprConfig
from sarl_cli.methods.losses import contrastive_loss, distance, transition_loss
from sarl_cli.repr.batching import TrainingData, make_batch
from sarl_cli.repr.train import build_model
from sarl_cli.repr_config import LEARNED_METHODS

ALL_METHODS = sorted(LEARNED_METHODS)  # the references (oracle, random) have no losses


@pytest.fixture(scope="module")
def tiny(tiny_maze_store):
    dataset = load_dataset(tiny_maze_store)
    return dataset, TrainingData.build(dataset, 0.2, seed=0, device=torch.device("cpu"))


def _model(method: str, dataset, seed: int = 0, **settings):
    torch.manual_seed(seed)
    config = ReprConfig(method=method, **settings)
    return build_model(config, dataset.meta["obs_shape"], dataset.meta["n_actions"], "cpu")


def _train(model, data, steps: int) -> None:
    """``steps`` Adam steps (lr 1e-3) on random 128-transition batches, seeded."""
    optimizer = torch.optim.Adam(model.parameters(), lr=1e-3)
    generator, rng = torch.Generator().manual_seed(0), np.random.default_rng(0)
    for _ in range(steps):
        batch = make_batch(data, rng.choice(data.train, 128, replace=False), generator)
        optimizer.zero_grad()
        model.losses(batch)["total"].backward()
        optimizer.step()


def test_registry_has_the_papers_five_methods():
    assert set(LEARNED_METHODS) == {"sarl", "mdp-h", "d-mdp", "jsae", "jsae-c"}
    assert all(METHODS[name].trainable for name in LEARNED_METHODS)
    for name, cls in METHODS.items():
        assert cls.name == name and cls.summary


@pytest.mark.parametrize("method", ALL_METHODS)
def test_one_finite_loss_step(method, tiny):
    dataset, data = tiny
    model = _model(method, dataset)
    batch = make_batch(data, data.train[:64], torch.Generator().manual_seed(0))
    losses = model.losses(batch)
    assert "total" in losses and all(torch.isfinite(v) for v in losses.values())
    expected = {
        "sarl": {"transition", "reward", "contrastive", "action"},
        "mdp-h": {"transition", "reward", "contrastive"},
        "d-mdp": {"transition", "reward"},
        "jsae": {"reconstruction", "action"},
        "jsae-c": {"reconstruction", "action", "contrastive"},
    }[method]
    assert set(losses) - {"total"} == expected
    losses["total"].backward()
    grads = [p.grad for p in model.encoder.parameters()]
    assert all(g is not None and torch.isfinite(g).all() for g in grads)
    assert any(g.abs().sum() > 0 for g in grads)


@pytest.mark.parametrize("method", ALL_METHODS)
def test_loss_falls_on_a_tiny_maze(method, tiny):
    dataset, data = tiny
    model = _model(method, dataset)
    fixed = make_batch(data, data.train[:128], torch.Generator().manual_seed(1))
    with torch.no_grad():
        before = float(model.losses(fixed)["total"])
    _train(model, data, steps=25)
    with torch.no_grad():
        after = float(model.losses(fixed)["total"])
    assert after < 0.8 * before, (before, after)


@pytest.mark.parametrize("method", ALL_METHODS)
def test_frame_dedup_is_exact(method, tiny):
    dataset, data = tiny
    idx = data.train[:96]
    losses, grads = [], []
    for dedup in (True, False):
        model = _model(method, dataset, seed=3)
        batch = make_batch(data, idx, torch.Generator().manual_seed(5), dedup=dedup)
        if dedup:
            assert len(batch.frames) <= len(dataset.arrays["obs"]) and len(batch.frames) <= 9
        else:
            assert len(batch.frames) == 2 * len(idx)
        terms = model.losses(batch)
        terms["total"].backward()
        losses.append({k: float(v.detach()) for k, v in terms.items()})
        grads.append([p.grad.clone() for p in model.parameters() if p.grad is not None])
    for name in losses[0]:
        assert losses[0][name] == pytest.approx(losses[1][name], rel=1e-4, abs=1e-6)
    for a, b in zip(*grads, strict=True):
        torch.testing.assert_close(a, b, rtol=1e-3, atol=1e-6)


def test_loss_functions_on_known_values():
    a, b = torch.tensor([[0.0, 0.0], [3.0, 4.0]]), torch.tensor([[0.0, 0.0], [0.0, 0.0]])
    torch.testing.assert_close(distance(a, b), torch.tensor([0.0, 5.0]), atol=1e-5, rtol=0)
    torch.testing.assert_close(distance(a, b, squared=True), torch.tensor([0.0, 25.0]))
    assert float(transition_loss(a, b)) == pytest.approx(2.5, abs=1e-5)
    # hinge: distance 0 costs the full margin, distance 5 costs nothing
    assert float(contrastive_loss(a, b, hinge=1.0)) == pytest.approx(0.5, abs=1e-5)


def test_contrastive_loss_leaves_out_invalid_rows():
    negatives, anchors = torch.zeros(3, 2), torch.tensor([[0.0, 0.0], [0.5, 0.0], [2.0, 0.0]])
    valid = torch.tensor([False, True, True])
    # only rows 1 (hinge 0.5) and 2 (hinge 0) count
    assert float(contrastive_loss(negatives, anchors, 1.0, False, valid)) == pytest.approx(0.25)
    assert float(contrastive_loss(negatives, anchors, 1.0, False, valid & False)) == 0.0


def test_negatives_are_never_the_positives_own_next_frame(tiny):
    """The paper's negative is "not a successor of o": a negative whose frame equals the
    positive's next frame (the permutation's fixed points included) is marked invalid."""
    _, data = tiny
    generator = torch.Generator().manual_seed(0)
    seen_invalid = 0
    for dedup in (True, False):
        for _ in range(20):
            batch = make_batch(data, data.train[:96], generator, dedup=dedup)
            negative = batch.frames[batch.negative_id]
            positive = batch.frames[batch.next_obs_id]
            same = (negative == positive).flatten(1).all(1)
            assert torch.equal(batch.negative_valid, ~same)
            seen_invalid += int(same.sum())
    assert seen_invalid > 0  # a 3x3 maze repeats frames, so the mask has work to do


@pytest.mark.parametrize("method", ["sarl", "mdp-h", "jsae-c"])
def test_every_contrastive_method_ignores_invalid_negatives(method, tiny):
    """Moving an invalid negative's latent changes no contrastive loss."""
    dataset, data = tiny
    model = _model(method, dataset)
    batch = make_batch(data, data.train[:96], torch.Generator().manual_seed(2))
    assert not batch.negative_valid.all()
    with torch.no_grad():
        before = float(model.losses(batch)["contrastive"])
        batch.negative_valid = torch.zeros_like(batch.negative_valid)
        assert float(model.losses(batch)["contrastive"]) == 0.0
    assert before > 0


def test_jsae_c_contrastive_term_is_active_and_moves_the_encoder(tiny):
    """jsae-c's L_c acts on φ_e: non-zero at the start, with encoder gradient, and it falls."""
    dataset, data = tiny
    model = _model("jsae-c", dataset, w_reconstruction=0.0, w_action=0.0)
    fixed = make_batch(data, data.train[:128], torch.Generator().manual_seed(1))
    first = model.losses(fixed)["contrastive"]
    first.backward()
    assert float(first.detach()) > 0.1
    assert any(p.grad.abs().sum() > 0 for p in model.encoder.parameters())
    _train(model, data, steps=30)
    with torch.no_grad():
        assert float(model.losses(fixed)["contrastive"]) < 0.5 * float(first)


def test_the_torch_free_method_names_match_the_registry():
    from sarl_cli.repr_config import METHOD_NAMES

    assert sorted(METHODS) == sorted(METHOD_NAMES)


def test_the_strided_encoder_learns_and_keeps_a_frames_bits_in_any_batch(tiny, tmp_path):
    """``encoder=strided`` (SAC-AE's shape, for 84x84 frames) trains like the paper's φ_e,
    its first FC layer is a tenth of the paper's on 84x84 frames, and it loads back as
    itself, encoding a frame alone and in a batch to the same bits."""
    from sarl_cli.methods.nets import ENCODERS, StridedEncoder, encoder_fc_weights
    from sarl_cli.repr.api import load_representation
    from sarl_cli.repr.stage import fit_representation
    from sarl_cli.repr_config import ENCODER_NAMES

    assert tuple(ENCODERS) == ENCODER_NAMES
    assert encoder_fc_weights("paper", 84, 84) > 9 * encoder_fc_weights("strided", 84, 84)
    dataset, data = tiny
    model = _model("sarl", dataset, encoder="strided")
    assert isinstance(model.encoder, StridedEncoder)
    fixed = make_batch(data, data.train[:128], torch.Generator().manual_seed(1))
    with torch.no_grad():
        before = float(model.losses(fixed)["total"])
    _train(model, data, steps=25)
    with torch.no_grad():
        assert float(model.losses(fixed)["total"]) < 0.8 * before
    config = ReprConfig(method="sarl", encoder="strided", epochs=1, patience=0)
    run = fit_representation(dataset.path, config, torch.device("cpu"), tmp_path / "s.pt", False)
    rep = load_representation(run.path)
    assert rep.metadata["config"]["encoder"] == "strided"
    assert isinstance(rep.model.encoder, StridedEncoder)
    frames = dataset.arrays["obs"][:20]
    batch = rep.encode(frames)
    assert all(np.array_equal(batch[i], rep.encode(frames[i])) for i in (0, 7, 19))
