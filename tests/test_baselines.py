"""Tests of the tabular Q-learning baseline (sapsom_rs.baselines)."""

from __future__ import annotations

import itertools
import math

import gymnasium
import numpy as np
import pytest
from sapsom_rs.baselines import (
    QLearningConfig,
    QLearningResult,
    bin_edges,
    discretize,
    epsilon,
    run_qlearning,
)

CFG = QLearningConfig()


# --- epsilon schedule -------------------------------------------------------------------


@pytest.mark.parametrize(
    ("n", "expected"),
    [
        (1, 1.0),  # 1 - log10(1/25) = 2.4, clipped
        (25, 1.0),  # exactly 1
        (79, 1.0 - math.log10(79 / 25)),  # interior, about 0.5003
        (100, 1.0 - math.log10(4.0)),  # about 0.398
        (198, 1.0 - math.log10(198 / 25)),  # just above the floor
        (250, 0.1),  # 1 - log10(10) = 0, clipped to epsilon_min
        (4000, 0.1),
    ],
)
def test_epsilon_schedule(n: int, expected: float) -> None:
    assert epsilon(n, CFG) == pytest.approx(expected, abs=1e-12)


def test_epsilon_values_and_monotonic() -> None:
    assert 0.5 < epsilon(79, CFG) < 0.501
    values = [epsilon(n, CFG) for n in range(1, 400)]
    assert all(a >= b for a, b in itertools.pairwise(values))
    assert min(values) == 0.1
    assert max(values) == 1.0


def test_epsilon_rejects_episode_zero() -> None:
    with pytest.raises(ValueError, match="episode numbers start at 1"):
        epsilon(0, CFG)


# --- discretisation ----------------------------------------------------------------------


def test_bin_edges_are_interior_edges_of_even_grids() -> None:
    edges = bin_edges(CFG)
    assert [len(e) for e in edges] == [2, 2, 5, 5]
    for e in edges:
        assert list(e) == sorted(e)
        assert list(e) == [-v for v in reversed(e)]  # exactly symmetric
    assert edges[2][2] == 0.0
    assert edges[3][2] == 0.0
    np.testing.assert_allclose(edges[0], [-0.8, 0.8])
    np.testing.assert_allclose(edges[1], [-1 / 6, 1 / 6])
    th = math.radians(12.0)
    np.testing.assert_allclose(edges[2], [-2 * th / 3, -th / 3, 0.0, th / 3, 2 * th / 3])
    thd = math.radians(50.0)
    np.testing.assert_allclose(edges[3], [-2 * thd / 3, -thd / 3, 0.0, thd / 3, 2 * thd / 3])


def _index(ix: int, ixd: int, ith: int, ithd: int) -> int:
    return ((ix * 3 + ixd) * 6 + ith) * 6 + ithd


@pytest.mark.parametrize(
    ("obs", "bins"),
    [
        # centre: x, x_dot in the middle bin; theta = 0 and theta_dot = 0 sit on an edge
        # and go to the upper bin (np.digitize semantics)
        ((0.0, 0.0, 0.0, 0.0), (1, 1, 3, 3)),
        ((0.0, 0.0, -1e-9, -1e-9), (1, 1, 2, 2)),
        ((0.0, 0.0, -1e-30, -1e-30), (1, 1, 2, 2)),
        ((1.0, -0.2, 0.1, -0.5), (2, 0, 4, 1)),
        # the range limits themselves are inside the outer bins
        ((-2.4, -0.5, -math.radians(12), -math.radians(50)), (0, 0, 0, 0)),
        ((2.4, 0.5, math.radians(12), math.radians(50)), (2, 2, 5, 5)),
        # out of range: outer bins
        ((-50.0, -7.0, -3.0, -20.0), (0, 0, 0, 0)),
        ((50.0, 7.0, 3.0, 20.0), (2, 2, 5, 5)),
        ((0.3, 3.0, -0.5, 0.0), (1, 2, 0, 3)),
    ],
)
def test_discretize_known_observations(
    obs: tuple[float, float, float, float], bins: tuple[int, int, int, int]
) -> None:
    assert discretize(obs, CFG) == _index(*bins)
    assert discretize(np.asarray(obs, dtype=np.float32), CFG) == _index(*bins)


def test_discretize_extremes_are_first_and_last_state() -> None:
    assert discretize((-1e9, -1e9, -1e9, -1e9), CFG) == 0
    assert discretize((1e9, 1e9, 1e9, 1e9), CFG) == 323
    assert CFG.n_states == 324


def test_discretize_matches_numpy_digitize() -> None:
    rng = np.random.default_rng(123)
    scale = np.array([3.0, 1.0, 0.3, 1.2])
    obs = (rng.normal(size=(2000, 4)) * scale).astype(np.float32)
    edges = [np.asarray(e) for e in bin_edges(CFG)]
    # include the edges themselves
    obs[:5, 2] = edges[2].astype(np.float32)
    hit = set()
    for u in obs:
        ref = np.ravel_multi_index([int(np.digitize(u[i], edges[i])) for i in range(4)], CFG.bins)
        got = discretize(u, CFG)
        assert got == ref
        hit.add(got)
    assert len(hit) > 150  # the test covers much of the table


def test_discretize_rejects_wrong_length() -> None:
    with pytest.raises(ValueError, match="4 components"):
        discretize((0.0, 0.0, 0.0), CFG)


# --- runs ---------------------------------------------------------------------------------


def _short(episodes: int = 300) -> QLearningConfig:
    return QLearningConfig(episodes=episodes, score_last=100)


def test_short_run_is_reproducible_bit_for_bit() -> None:
    cfg = _short()
    a = run_qlearning(cfg, seed=7)
    b = run_qlearning(cfg, seed=7)
    assert a.steps == b.steps
    assert a.q_table.tobytes() == b.q_table.tobytes()
    assert a.to_dict() == b.to_dict()
    c = run_qlearning(cfg, seed=8)
    assert c.steps != a.steps
    assert c.q_table.tobytes() != a.q_table.tobytes()


def test_result_fields_and_dict() -> None:
    calls: list[tuple[int, int]] = []
    cfg = _short(episodes=120)
    r = run_qlearning(cfg, seed=1, callback=lambda n, t: calls.append((n, t)))
    assert isinstance(r, QLearningResult)
    assert r.episodes == 120
    assert len(r.steps) == 120
    assert calls == [(n, t) for n, t in enumerate(r.steps, start=1)]
    assert all(1 <= t <= cfg.max_steps for t in r.steps)
    assert r.q_table.shape == (324, 2)
    assert r.q_table.dtype == np.float64
    assert r.score_last == 100
    last = r.steps[-100:]
    assert r.last_mean_steps == pytest.approx(sum(last) / 100)
    assert r.last_success_rate == sum(t >= cfg.max_steps for t in last) / 100
    d = r.to_dict()
    assert set(d) == {
        "episodes",
        "last1000_success_rate",
        "last1000_mean_steps",
        "seed",
        "score_last",
    }
    assert d["episodes"] == 120
    assert d["last1000_success_rate"] == r.last_success_rate
    assert d["last1000_mean_steps"] == r.last_mean_steps
    assert d["seed"] == 1


def test_score_last_is_capped_at_episodes() -> None:
    r = run_qlearning(QLearningConfig(episodes=30), seed=0)
    assert r.score_last == 30
    assert r.last_mean_steps == pytest.approx(sum(r.steps) / 30)


def test_truncation_handling_changes_learning() -> None:
    # With a 15-step cap most early episodes are cut off, so bootstrapping the cut-off or
    # not must give different value tables. Without bootstrap, Q of a state-action is at
    # most the number of remaining steps before the cap (< max_steps) ...
    cfg_b = QLearningConfig(episodes=200, max_steps=15, score_last=50)
    cfg_t = QLearningConfig(episodes=200, max_steps=15, score_last=50, bootstrap_truncation=False)
    rb = run_qlearning(cfg_b, seed=0)
    rt = run_qlearning(cfg_t, seed=0)
    assert rb.q_table.tobytes() != rt.q_table.tobytes()
    assert rt.q_table.max() <= 15.0
    # ... whereas bootstrapping lets values grow past the cap.
    assert rb.q_table.max() > rt.q_table.max()


def _random_policy_mean(episodes: int, seed: int) -> float:
    env = gymnasium.make("CartPole-v1", max_episode_steps=200)
    rng = np.random.default_rng(seed)
    lengths = []
    for k in range(episodes):
        env.reset(seed=seed) if k == 0 else env.reset()
        n = 0
        while True:
            _, _, terminated, truncated, _ = env.step(int(rng.integers(2)))
            n += 1
            if terminated or truncated:
                break
        lengths.append(n)
    env.close()
    return float(np.mean(lengths))


def _greedy_mean(q_table: np.ndarray, cfg: QLearningConfig, episodes: int, seed: int) -> float:
    env = gymnasium.make("CartPole-v1", max_episode_steps=cfg.max_steps)
    lengths = []
    for k in range(episodes):
        obs, _ = env.reset(seed=seed + k)
        n = 0
        while True:
            action = int(np.argmax(q_table[discretize(obs, cfg)]))
            obs, _, terminated, truncated, _ = env.step(action)
            n += 1
            if terminated or truncated:
                break
        lengths.append(n)
    env.close()
    return float(np.mean(lengths))


def test_learning_beats_random_policy() -> None:
    random_mean = _random_policy_mean(300, seed=0)
    assert 17.0 < random_mean < 28.0  # about 22 steps
    cfg = QLearningConfig(episodes=1000, score_last=200)
    r = run_qlearning(cfg, seed=0)
    # epsilon-greedy training episodes (epsilon = 0.1 from episode 199 on)
    assert r.last_mean_steps > 3.0 * random_mean
    # the greedy policy of the learned table
    assert _greedy_mean(r.q_table, cfg, 10, seed=100) > 4.0 * random_mean


def test_native_backend_learns_the_same_way() -> None:
    """The Rust CartPole has gymnasium's dynamics but its own resets: the run
    differs from gymnasium's, is reproducible, and learns (seed 2 reaches
    143 steps over its last 200 of 1000 episodes; random pushes last ~22)."""
    config = QLearningConfig(episodes=1000, score_last=200)
    native = run_qlearning(config, seed=2, backend="native")
    assert native.steps == run_qlearning(config, seed=2, backend="native").steps
    assert native.steps != run_qlearning(config, seed=2).steps
    assert native.last_mean_steps > 4 * 22
