"""The sparse transition update against the exact dense one (its stated bound).

Transition learning walks only the units whose activation is at least
``support_threshold`` times the winner's. Over the paper's whole schedule
(1000 pretraining + 3000 training episodes) the default threshold must keep
``max |T_sparse - T_dense| / max |T_dense|`` at most 1e-6, the documented bound;
the map itself (which always learns densely) must be unchanged.
"""

from __future__ import annotations

import numpy as np
import pytest
from sapsom_rs import SapSom, exponential_schedule
from sapsom_rs.env import NativeEnvironment, random_episode

BOUND = 1e-6


@pytest.fixture(scope="module")
def episodes() -> list[tuple[np.ndarray, np.ndarray]]:
    env, rng = NativeEnvironment(1), np.random.default_rng(1)
    runs = [random_episode(env, rng) for _ in range(4000)]
    return [(e.states, e.actions) for e in runs]


def train(episodes: list[tuple[np.ndarray, np.ndarray]], threshold: float) -> SapSom:
    model = SapSom(seed=0, support_threshold=threshold)
    sigma, eta = exponential_schedule(8, 0.1, 1000), exponential_schedule(0.3, 0.01, 1000)
    for k, (states, _) in enumerate(episodes[:1000]):
        model.pretrain_episode(states, sigma=sigma[k], eta=eta[k])
    for states, actions in episodes[1000:]:
        model.train_episode(states, actions)
    return model


def test_default_support_stays_within_the_documented_bound(episodes: list) -> None:
    dense = train(episodes, 0.0)
    sparse = train(episodes, SapSom().support_threshold)
    np.testing.assert_array_equal(sparse.codebook, dense.codebook)
    t_dense, t_sparse = dense.transitions, sparse.transitions
    drift = np.abs(t_sparse - t_dense).max() / np.abs(t_dense).max()
    assert 0 < drift <= BOUND, drift


def test_a_coarse_threshold_drifts_beyond_it(episodes: list) -> None:
    """The bound is not vacuous: a threshold of 1e-4 leaves it."""
    dense, coarse = train(episodes, 0.0), train(episodes, 1e-4)
    drift = np.abs(coarse.transitions - dense.transitions).max() / np.abs(dense.transitions).max()
    assert drift > BOUND
