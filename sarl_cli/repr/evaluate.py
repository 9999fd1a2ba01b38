"""Quantitative evaluation of a representation on the held-out split (SPEC §4.4).

- every loss term of the method, and the action decoder's accuracy (for a box of continuous
  actions: the R² of its regression, :func:`decoder_metrics`);
- for discrete actions, how much of the latent action box [−1, 1]^dim ā the decoder gives its
  rarest action (what a uniformly random latent explorer, like TD3's start steps, gets to
  try);
- ranking of 1-step latent predictions among the distinct held-out next frames' latents:
  Hits@1 and MRR, with ties counted against the model (a collapsed encoder scores 0);
- a linear probe from s̄ to the ground-truth state (R² on held-out transitions), and two
  measures of continuous ground truth from srl-zoo (Raffin et al.): KNN-MSE, the mean squared
  ground-truth distance from a held-out state to the states of its latent's k nearest
  training latents (low is better), and GTC, for each varying ground-truth dimension the
  largest absolute correlation with any latent dimension (its mean and minimum; 1 is best);
- reference representations (untrained) get the probe and action-space metrics only;
- for grid mazes, k-NN accuracy of the agent's cell.

The last two need ground truth; a dataset without it (``state_dim`` 0, a third-party env that
reports none) gets neither, and the checkpoint records them in ``skipped_metrics``.
"""

from __future__ import annotations

import numpy as np
import torch
from sklearn.linear_model import LinearRegression
from sklearn.metrics import r2_score
from sklearn.neighbors import KNeighborsClassifier, NearestNeighbors

from sarl_cli.methods import RepresentationMethod
from sarl_cli.repr.batching import TrainingData, make_batch

RANK_CHUNK = 256
#: Neighbours of the k-NN metrics (cell accuracy, KNN-MSE).
NEIGHBOURS = 5


def ranking_metrics(
    predicted: np.ndarray, candidates: np.ndarray, target: np.ndarray
) -> dict[str, float]:
    """Hits@1 and MRR of each prediction's true candidate; ties rank against the model.

    Args:
        predicted: (N, d) predicted next latents.
        candidates: (M, d) latents of the distinct candidate next frames.
        target: (N,) index of each prediction's true next frame among the candidates.
    """
    ranks = []
    for start in range(0, len(predicted), RANK_CHUNK):  # bounded memory for many candidates
        pred = predicted[start : start + RANK_CHUNK]
        dist = ((pred[:, None, :] - candidates[None, :, :]) ** 2).sum(-1)
        true = dist[np.arange(len(pred)), target[start : start + RANK_CHUNK]][:, None]
        # rank = 1 + candidates strictly closer + other candidates exactly as close
        ranks.append(1 + (dist < true).sum(1) + (dist == true).sum(1) - 1)
    rank = np.concatenate(ranks)
    return {"hits_at_1": float((rank == 1).mean()), "mrr": float((1.0 / rank).mean())}


def uniform_decoding_shares(
    decode, action_dim: int, n_actions: int, samples: int = 8192, seed: int = 0
) -> np.ndarray:
    """(K,) share of latent actions ā ~ U[−1, 1]^dim ā that ``decode`` maps to each env action.

    1/K each when the decoder splits the box evenly; an action near 0 is one that TD3's
    uniform start steps and small exploration noise will almost never try.
    """
    generator = torch.Generator().manual_seed(seed)
    latent_actions = torch.rand(samples, action_dim, generator=generator) * 2 - 1
    decoded = decode(latent_actions).argmax(-1).cpu()
    return np.bincount(decoded.numpy(), minlength=n_actions) / samples


def decoder_metrics(
    model: RepresentationMethod, latent_actions: torch.Tensor, actions: torch.Tensor
) -> dict[str, float]:
    """How well δ_d recovers the held-out ``actions`` from their latent actions.

    Discrete actions: ``action_accuracy`` of argmax δ_d(ā), and ``decoder_min_share``
    (:func:`uniform_decoding_shares`). A box: ``decoder_r2``, the R² of δ_d's output (as
    regressed, before clipping into the box) against the true actions, each action
    component's R² weighing the same (scikit-learn's ``uniform_average``); a share per action
    has no meaning for a continuum of actions, so there is no ``decoder_min_share``.
    """
    decoded = model.decode_actions(latent_actions)
    if not model.action_space.is_discrete:
        r2 = r2_score(actions.cpu().numpy(), decoded.float().cpu().numpy())
        return {"decoder_r2": float(r2)}
    device = latent_actions.device
    shares = uniform_decoding_shares(
        lambda a: model.decode_actions(a.to(device)), model.config.action_dim, model.n_actions
    )
    return {
        "action_accuracy": float((decoded.argmax(-1) == actions).float().mean()),
        "decoder_min_share": float(shares.min()),
    }


@torch.no_grad()
def held_out_losses(
    model, data: TrainingData, seed: int, batch_size: int = 1024, losses=None
) -> dict:
    """Each loss term averaged over the held-out split (fixed negatives for a given seed), in
    fp32; ``losses`` computes a batch's terms (default ``model.losses``; fit-repr passes its
    compiled :class:`~sarl_cli.repr.compiled.LossFunction`)."""
    losses_of = losses or model.losses
    generator = torch.Generator().manual_seed(seed)
    sums: dict[str, float] = {}
    for start in range(0, len(data.test), batch_size):
        idx = data.test[start : start + batch_size]
        losses = losses_of(make_batch(data, idx, generator))
        for name, value in losses.items():
            sums[name] = sums.get(name, 0.0) + float(value) * len(idx)
    return {f"loss_{name}": value / len(data.test) for name, value in sums.items()}


def transition_latents(
    model: RepresentationMethod, data: TrainingData, features: np.ndarray
) -> tuple[torch.Tensor, torch.Tensor | None]:
    """(N, d) latents of every transition's observation, and of the frame table (None for a
    method that reads the ground-truth state, whose latents are not a function of frames)."""
    device = data.frames.device
    if model.reads_state:
        return model.encode_state(torch.as_tensor(features, device=device)), None
    frame_latents = model.encode_many(data.frames)
    return frame_latents[torch.from_numpy(data.obs_id).to(device)], frame_latents


def knn_mse(
    train_latents: np.ndarray,
    train_states: np.ndarray,
    latents: np.ndarray,
    states: np.ndarray,
    k: int = NEIGHBOURS,
) -> float:
    """KNN-MSE: the mean over ``latents`` of the squared ground-truth distance from each one's
    state to the states of its ``k`` nearest ``train_latents`` (in the env's own units): low
    where latent neighbours are neighbours in the world."""
    k = min(k, len(train_latents))
    index = NearestNeighbors(n_neighbors=k).fit(train_latents)
    neighbours = index.kneighbors(latents, return_distance=False)
    gaps = train_states[neighbours] - states[:, None, :]
    return float((gaps**2).sum(-1).mean())


def ground_truth_correlation(latents: np.ndarray, states: np.ndarray) -> dict[str, float]:
    """GTC: for each ground-truth dimension that varies, the largest absolute Pearson
    correlation with any latent dimension; ``gtc_mean`` and ``gtc_min`` over them (none where
    no dimension varies). A latent dimension that never varies correlates with nothing."""
    varying = states.std(0) > 0
    if not varying.any() or len(latents) < 2:
        return {}
    centred_states = states[:, varying] - states[:, varying].mean(0)
    centred_latents = latents - latents.mean(0)
    scale = np.outer(
        np.linalg.norm(centred_states, axis=0), np.linalg.norm(centred_latents, axis=0)
    )
    with np.errstate(divide="ignore", invalid="ignore"):
        corr = np.where(scale > 0, centred_states.T @ centred_latents / scale, 0.0)
    best = np.abs(corr).max(1)
    return {"gtc_mean": float(best.mean()), "gtc_min": float(best.min())}


def probe_metrics(
    latents: np.ndarray,
    features: np.ndarray | None,
    data: TrainingData,
    grid_cells: np.ndarray | None,
) -> dict[str, float]:
    """Linear-probe R² of the state features (if any), and k-NN cell accuracy on grid mazes."""
    train, test = data.train, data.test
    metrics = {}
    if features is not None:
        probe = LinearRegression().fit(latents[train], features[train])
        metrics["probe_r2"] = float(r2_score(features[test], probe.predict(latents[test])))
        metrics["knn_mse"] = knn_mse(latents[train], features[train], latents[test], features[test])
        metrics.update(ground_truth_correlation(latents[test], features[test]))
    if grid_cells is not None:
        knn = KNeighborsClassifier(n_neighbors=NEIGHBOURS).fit(latents[train], grid_cells[train])
        metrics["knn_cell_accuracy"] = float(knn.score(latents[test], grid_cells[test]))
    return metrics


@torch.no_grad()
def evaluate(
    model: RepresentationMethod,
    data: TrainingData,
    features: np.ndarray | None,
    grid_cells: np.ndarray | None,
    seed: int = 0,
) -> dict[str, float]:
    """All held-out metrics of ``model``; ``features`` (N, F) are the probe's targets (the
    env's state features; None without ground truth skips the probe), ``grid_cells`` (N,)
    enables the k-NN cell accuracy.

    A reference (untrained) method has no losses and no latent model, so it gets the probe
    and action-space metrics only.
    """
    model.eval()
    device = data.frames.device
    test = data.test
    latents, frame_latents = transition_latents(model, data, features)
    actions = torch.from_numpy(data.action[test]).to(device)
    z = latents[torch.from_numpy(test).to(device)]
    x = model.latent_action(z, actions)
    metrics = {"n_train": len(data.train), "n_test": len(test), "n_frames": len(data.frames)}
    if model.trainable:
        metrics.update(held_out_losses(model, data, seed))
    if model.has_action_encoder:
        metrics.update(decoder_metrics(model, x, actions))
    if frame_latents is not None and hasattr(model, "transition"):
        candidate_ids, target = np.unique(data.next_obs_id[test], return_inverse=True)
        metrics.update(
            ranking_metrics(
                model.predict_next(z, x).float().cpu().numpy(),
                frame_latents[torch.from_numpy(candidate_ids).to(device)].cpu().numpy(),
                target,
            )
        )
    metrics.update(probe_metrics(latents.float().cpu().numpy(), features, data, grid_cells))
    return metrics
