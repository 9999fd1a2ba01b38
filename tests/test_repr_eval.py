"""The evaluation metrics on constructed cases, and the split."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from sarl_cli.errors import SarlError
from sarl_cli.repr.batching import split_by_episode
from sarl_cli.repr.evaluate import (
    ground_truth_correlation,
    knn_mse,
    ranking_metrics,
    uniform_decoding_shares,
)


def test_perfect_predictions_rank_first():
    candidates = np.eye(4)
    target = np.array([0, 1, 2, 3, 1])
    metrics = ranking_metrics(candidates[target] + 0.01, candidates, target)
    assert metrics == {"hits_at_1": 1.0, "mrr": 1.0}


def test_a_collapsed_encoder_scores_zero_hits():
    candidates = np.zeros((5, 3))  # every next latent identical
    predicted = np.zeros((7, 3))
    metrics = ranking_metrics(predicted, candidates, np.arange(7) % 5)
    assert metrics["hits_at_1"] == 0.0
    assert metrics["mrr"] == pytest.approx(1 / 5)


def test_ranks_count_closer_candidates():
    candidates = np.array([[0.0], [1.0], [2.0]])
    predicted = np.array([[0.9], [0.9]])  # nearest is candidate 1
    metrics = ranking_metrics(predicted, candidates, np.array([1, 0]))
    # first: rank 1; second: candidate 1 closer, so rank 2
    assert metrics["hits_at_1"] == 0.5 and metrics["mrr"] == pytest.approx((1 + 1 / 2) / 2)


def test_split_holds_out_whole_episodes():
    episode = np.repeat(np.arange(20), 7)
    train, test = split_by_episode(episode, 0.25, seed=0)
    assert len(np.intersect1d(episode[train], episode[test])) == 0
    assert len(np.unique(episode[test])) == 5
    assert len(train) + len(test) == len(episode)
    again = split_by_episode(episode, 0.25, seed=0)
    np.testing.assert_array_equal(test, again[1])
    with pytest.raises(SarlError):
        split_by_episode(np.zeros(10, dtype=int), 0.1, seed=0)


def test_uniform_decoding_shares_measure_the_decoders_regions():
    even = uniform_decoding_shares(lambda a: a[:, :4], 5, 4)  # argmax of 4 iid coordinates
    np.testing.assert_allclose(even, 0.25, atol=0.03)
    # action 1 wins only where ā₀ > 0.9 (5% of the box); action 2 never does
    lopsided = uniform_decoding_shares(
        lambda a: torch.stack([torch.zeros(len(a)), 10 * (a[:, 0] - 0.9), a[:, 1] - 5], 1), 3, 3
    )
    assert lopsided[1] == pytest.approx(0.05, abs=0.01) and lopsided[2] == 0.0
    assert lopsided.sum() == pytest.approx(1.0)


def test_knn_mse_and_gtc_tell_a_faithful_latent_from_a_scrambled_one():
    """srl-zoo's continuous ground-truth measures: a latent that is the state, rotated and
    scaled, keeps KNN-MSE near 0 and a GTC near 1 where its axes stay the state's; random
    latents do neither."""
    rng = np.random.default_rng(0)
    states = rng.uniform(0, 1, (600, 2))
    faithful = np.column_stack([3 * states[:, 0], -2 * states[:, 1], np.zeros(600)])
    noise = rng.normal(size=(600, 3))
    train, test = slice(0, 400), slice(400, None)
    good = knn_mse(faithful[train], states[train], faithful[test], states[test])
    bad = knn_mse(noise[train], states[train], noise[test], states[test])
    assert good < 0.01 < 0.1 < bad  # uniform states in [0, 1]²: random pairs are ~1/3 apart
    assert ground_truth_correlation(faithful, states) == pytest.approx(
        {"gtc_mean": 1.0, "gtc_min": 1.0}
    )
    scrambled = ground_truth_correlation(noise, states)
    assert scrambled["gtc_mean"] < 0.2 and scrambled["gtc_min"] <= scrambled["gtc_mean"]
    # a ground-truth dimension that never varies (a fixed goal) is left out
    with_goal = np.column_stack([states, np.full(600, 5.0)])
    assert ground_truth_correlation(faithful, with_goal) == pytest.approx(
        {"gtc_mean": 1.0, "gtc_min": 1.0}
    )
