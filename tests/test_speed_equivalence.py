"""The fast paths of fit-repr compute the paper's networks and losses: equivalence tests.

- the encoder's first FC layer (weight stored (H, W, C)-major, reading the channels_last map
  directly) against ``nn.Linear`` on the NCHW flatten;
- the pixel decoder's channels_last maps against the NCHW ones;
- JSAE's reconstruction on distinct (frame, action) pairs against the per-transition loss;
- bf16 autocast against fp32, within the tolerance the README states.
"""

from __future__ import annotations

import pytest
import torch
import torch.nn.functional as F

from sarl_cli.data import load_dataset
from sarl_cli.methods import ReprConfig
from sarl_cli.methods.nets import PixelDecoder, StateEncoder, to_input
from sarl_cli.repr.batching import TrainingData, make_batch
from sarl_cli.repr.train import build_model
from sarl_cli.torch_utils import autocast

#: bf16 autocast against fp32, per loss term on a fixed batch: |bf16 − fp32| ≤ 3% + 0.01.
BF16_RTOL, BF16_ATOL = 0.03, 0.01


@pytest.fixture(scope="module")
def tiny(tiny_maze_store):
    dataset = load_dataset(tiny_maze_store)
    return dataset, TrainingData.build(dataset, 0.2, seed=0, device=torch.device("cpu"))


def _grads(module, output, seed=0):
    g = torch.randn(output.shape, generator=torch.Generator().manual_seed(seed))
    g = g.to(output.dtype)
    params = list(module.parameters())
    grads = torch.autograd.grad(output, params, g, allow_unused=True)
    return [torch.zeros_like(p) if d is None else d for p, d in zip(params, grads, strict=True)]


def _nchw_reference(encoder: StateEncoder) -> torch.nn.Linear:
    """The readable first FC layer: ``nn.Linear`` on the NCHW flatten, loaded from the
    encoder's state_dict."""
    fc = encoder.head[0]
    reference = torch.nn.Linear(fc.in_features, fc.out_features)
    state = encoder.state_dict()
    reference.load_state_dict({"weight": state["head.0.weight"], "bias": state["head.0.bias"]})
    return reference


def test_channels_last_encoder_equals_the_nchw_flatten():
    torch.manual_seed(0)
    encoder = StateEncoder((48, 48, 3), 10).to(memory_format=torch.channels_last)
    reference = _nchw_reference(encoder)
    frames = torch.randint(0, 256, (5, 48, 48, 3), dtype=torch.uint8)
    fast = encoder(frames)
    features = encoder.convs(to_input(frames))
    slow = encoder.head[1:](reference(features.contiguous().flatten(1)))
    torch.testing.assert_close(fast, slow, rtol=1e-5, atol=1e-6)
    g = torch.randn(fast.shape)
    convs = list(encoder.convs.parameters())
    fast_grads = torch.autograd.grad(fast, [*convs, encoder.head[0].weight], g)
    slow_grads = torch.autograd.grad(slow, [*convs, reference.weight], g)
    fast_grads = [*fast_grads[:-1], encoder.head[0].columns_to_chw(fast_grads[-1])]
    for a, b in zip(fast_grads, slow_grads, strict=True):
        torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-6)


def test_the_encoder_checkpoint_holds_the_nchw_flatten_weight():
    """The first FC layer stores its weight (H, W, C)-major, but its state_dict is that of an
    ``nn.Linear`` on the NCHW flatten, so checkpoints are unchanged; a load round trip gives
    the same weights and latents, bit for bit."""
    torch.manual_seed(0)
    encoder = StateEncoder((48, 48, 3), 10)
    frames = torch.randint(0, 256, (3, 48, 48, 3), dtype=torch.uint8)
    state = encoder.state_dict()
    assert state["head.0.weight"].shape == (64, 64 * 42 * 42)
    assert state["head.0.weight"].is_contiguous()
    with torch.no_grad():
        restored = StateEncoder((48, 48, 3), 10)
        restored.load_state_dict(state)
        assert torch.equal(restored.head[0].weight, encoder.head[0].weight)
        assert torch.equal(restored(frames), encoder(frames))


def test_an_encoder_in_training_evaluates_with_its_current_weights():
    """Fused Adam changes weights in place without bumping their version counter, so nothing
    derived from a weight may be kept between calls: a held-out evaluation after a step sees
    the new weights, exactly as training does."""
    torch.manual_seed(0)
    encoder = StateEncoder((48, 48, 3), 10)
    frames = torch.randint(0, 256, (3, 48, 48, 3), dtype=torch.uint8)
    optimizer = torch.optim.Adam(encoder.parameters(), lr=0.01, fused=True)
    with torch.no_grad():
        before = encoder(frames)
    encoder(frames).square().sum().backward()
    optimizer.step()
    with torch.no_grad():
        after = encoder(frames)
    assert not torch.equal(after, before)
    assert torch.equal(after, encoder(frames).detach())  # what training sees


@pytest.mark.parametrize("size", [48, 50])
def test_channels_last_decoder_equals_nchw(size):
    torch.manual_seed(0)
    decoder = PixelDecoder(10, (size, size, 3)).double()  # float64: only the layout differs
    latent = torch.randn(6, 10, dtype=torch.float64)
    reference = decoder.deconvs(decoder.fc(latent).view(-1, 32, 12, 12))  # NCHW path
    ref_grads = _grads(decoder, reference)
    decoder = decoder.to(memory_format=torch.channels_last)
    fast = decoder(latent)
    assert fast.shape == (6, 3, size, size)
    torch.testing.assert_close(fast, reference, rtol=1e-12, atol=1e-12)
    for a, b in zip(_grads(decoder, fast), ref_grads, strict=True):
        torch.testing.assert_close(a, b, rtol=1e-10, atol=1e-12)


def _per_transition_reconstruction(model, batch):
    """The reference: decode each transition's prediction, BCE against its own next frame."""
    latents = model.encode(batch.frames)
    z = latents[batch.obs_id]
    predicted = model.transition(z, model.latent_action(z, batch.action))
    target = to_input(batch.frames[batch.next_obs_id])
    return F.binary_cross_entropy_with_logits(model.pixel_decoder(predicted), target)


def _model_and_batch(method: str, tiny):
    """A seeded ``method`` model on the tiny maze and a fixed 128-transition batch."""
    dataset, data = tiny
    torch.manual_seed(0)
    config = ReprConfig(method=method)
    model = build_model(config, dataset.meta["obs_shape"], dataset.meta["n_actions"], "cpu")
    return model, make_batch(data, data.train[:128], torch.Generator().manual_seed(0))


@pytest.mark.parametrize("method", ["jsae", "jsae-c"])
def test_pair_reconstruction_equals_the_per_transition_loss(method, tiny):
    model, batch = _model_and_batch(method, tiny)
    fast = model.losses(batch)["reconstruction"]
    reference = _per_transition_reconstruction(model, batch)
    assert len(torch.unique(batch.obs_id * 4 + batch.action)) < len(batch.action)  # pairs repeat
    torch.testing.assert_close(fast, reference, rtol=1e-6, atol=1e-7)
    for a, b in zip(_grads(model, fast), _grads(model, reference), strict=True):
        assert_close_in_norm(a, b)


def assert_close_in_norm(a: torch.Tensor, b: torch.Tensor, rtol: float = 1e-3) -> None:
    """``a`` equals ``b`` up to fp32 summation order: ‖a − b‖ ≤ rtol·‖b‖. Element by element,
    entries near zero differ by the rounding of sums over a whole map, in amounts that depend
    on the CPU's kernels (the deconv weights' gradients differ by up to 4e-5 of their norm on
    an AVX2 EPYC); a wrong pairing or weighting is off by far more than 1e-3."""
    assert a.shape == b.shape
    assert torch.linalg.vector_norm(a - b) <= rtol * torch.linalg.vector_norm(b) + 1e-12


@pytest.mark.parametrize("method", ["sarl", "jsae-c"])
def test_bf16_losses_match_fp32(method, tiny):
    model, batch = _model_and_batch(method, tiny)
    with torch.no_grad():
        fp32 = model.losses(batch)
        with autocast(torch.device("cpu"), True):
            bf16 = model.losses(batch)
    for name, value in fp32.items():
        assert float(bf16[name]) == pytest.approx(float(value), rel=BF16_RTOL, abs=BF16_ATOL), name
