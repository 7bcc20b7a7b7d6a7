"""Parity of the Rust core ``sapsom_rs`` with the float64 numpy oracle.

The oracle (``tests/numpy_reference.py``) is written from SPEC section 1 only. The first
group of tests checks the oracle itself against hand-computed values; the rest train the
extension and the oracle on the same gymnasium CartPole episodes and compare codebooks,
transition matrices, densities, predictions, plans and quality measures.

Tolerances: the extension stores float32, the oracle computes in float64, so values are
compared with ``rtol=1e-4, atol=1e-5`` (codebook) or similar. Discrete outputs (winners,
next units, actions) must agree exactly, except where the oracle sees a near-tie between
candidates that float32 rounding can legitimately flip; such cases are counted and must
stay rare.
"""

from __future__ import annotations

import itertools
import math
import sys
from pathlib import Path

import gymnasium
import numpy as np
import pytest

try:
    from numpy_reference import ReferenceSapSom
except ImportError:  # not on sys.path, e.g. pytest --import-mode=importlib
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from numpy_reference import ReferenceSapSom

CODEBOOK_TOL = {"rtol": 1e-4, "atol": 1e-5}
DENSE_T_TOL = {"rtol": 1e-4, "atol": 1e-6}
SPARSE_T_ATOL = 1e-5
NEAR_TIE = 1e-5  # relative gap below which float32 may order two candidates differently

BALANCE = ((0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 1.0, 1.0))
GOALS = [
    BALANCE,
    ((0.0, 0.0, 0.2, 0.5), (0.0, 0.0, 1.0, 1.0)),
    ((0.0, 0.0, 0.15, 0.0), (0.0, 0.0, 1.0, 1.0)),
]


# ----------------------------------------------------------------------------- helpers


def cartpole_episodes(n: int, seed: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """``n`` random-action episodes of the unwrapped CartPole-v1, run until terminated."""
    env = gymnasium.make("CartPole-v1").unwrapped
    rng = np.random.default_rng(seed)
    episodes = []
    for i in range(n):
        obs, _ = env.reset(seed=seed * 100_003 + i)
        states, actions = [obs], []
        while True:
            a = int(rng.integers(2))
            obs, _, terminated, _, _ = env.step(a)
            states.append(obs)
            actions.append(a)
            if terminated:
                break
        episodes.append((np.array(states, dtype=np.float32), np.array(actions, dtype=np.int64)))
    env.close()
    return episodes


def schedule(start: float, end: float, n: int) -> list[float]:
    return [start * (end / start) ** (k / n) for k in range(n)]


def oracle_like(model, **kw) -> ReferenceSapSom:
    """An oracle with the model's hyperparameters and its current codebook."""
    return ReferenceSapSom(
        model.codebook.astype(np.float64),
        model.rows,
        model.cols,
        model.n_actions,
        sigma0=model.sigma0,
        sigma_min=model.sigma_min,
        eta=model.som_learning_rate,
        gamma=model.transition_learning_rate,
        **kw,
    )


def synced_oracle(model) -> ReferenceSapSom:
    """An oracle holding exactly the model's codebook and transitions (as float64)."""
    oracle = oracle_like(model)
    oracle.T = model.transitions.astype(np.float64)
    return oracle


def winner_is_clear(oracle: ReferenceSapSom, u: np.ndarray, k: int = 2) -> bool:
    """True when the oracle's k best units are separated by more than a float32 near-tie."""
    d = np.sort(oracle.distances(u))[:k]
    return bool(np.all(np.diff(d) > NEAR_TIE * (1.0 + d[0])))


def compare_stats(got, want: dict[str, float]) -> None:
    assert got.states == want["states"]
    assert got.quantization_error == pytest.approx(want["quantization_error"], rel=1e-4)
    assert got.sigma == pytest.approx(want["sigma"], rel=1e-4)
    if "transitions" in want:
        assert got.transitions == want["transitions"]
        assert got.transition_error == pytest.approx(want["transition_error"], rel=1e-3, abs=1e-6)
        assert got.next_unit_accuracy == pytest.approx(want["next_unit_accuracy"], abs=1e-9)


def train_in_parallel(model, oracle, episodes, pretrain, t_check) -> float:
    """Pretrain, then train both through ``episodes``; check after every episode.

    ``pretrain`` is a list of (episode, sigma, eta). ``t_check(model_T, oracle_T)`` asserts
    on the transition matrices. Returns the largest absolute transition difference seen.
    """
    for (states, _), sigma, eta in pretrain:
        got = model.pretrain_episode(states, sigma=sigma, eta=eta)
        want = oracle.pretrain_episode(states, sigma, eta)
        compare_stats(got, want)
        np.testing.assert_allclose(model.codebook, oracle.codebook, **CODEBOOK_TOL)
    worst = 0.0
    for i, (states, actions) in enumerate(episodes):
        got = model.train_episode(states, actions)
        want = oracle.train_episode(states, actions)
        compare_stats(got, want)
        np.testing.assert_allclose(
            model.codebook, oracle.codebook, **CODEBOOK_TOL, err_msg=f"episode {i}"
        )
        model_t = model.transitions
        t_check(model_t, oracle.T)
        worst = max(worst, float(np.max(np.abs(model_t - oracle.T))))
    return worst


def action_costs(oracle: ReferenceSapSom, state, target, precision, imprint, horizon):
    """Oracle cost of every sequence, in lexicographic order: (sequences, costs)."""
    goal = oracle.goal_target(target, imprint)
    start = oracle.winner(state)
    seqs = list(itertools.product(range(oracle.n_actions), repeat=horizon))
    costs = []
    for seq in seqs:
        units, _ = oracle.rollout_units(start, seq)
        costs.append(oracle.goal_distance(oracle.codebook[units[-1]], goal, precision))
    return seqs, np.array(costs)


# ----------------------------------------------------------------------------- fixtures


@pytest.fixture(scope="module")
def sapsom_rs():
    return pytest.importorskip("sapsom_rs")


@pytest.fixture(scope="module")
def pretrain_episodes():
    return cartpole_episodes(6, seed=1)


@pytest.fixture(scope="module")
def train_episodes():
    return cartpole_episodes(300, seed=2)


@pytest.fixture(scope="module")
def probe_states():
    """Held-out states: visited states plus jittered copies (off the data manifold)."""
    visited = np.concatenate([s for s, _ in cartpole_episodes(20, seed=3)])
    rng = np.random.default_rng(4)
    jitter = visited + rng.normal(0.0, 0.05, size=visited.shape)
    states = np.concatenate([visited, jitter]).astype(np.float32)
    return states[rng.permutation(len(states))[:300]]


@pytest.fixture(scope="module")
def trained(sapsom_rs, pretrain_episodes, train_episodes):
    """An 8 x 8 model (default sparse support) trained on 6 + 300 episodes."""
    model = sapsom_rs.SapSom(rows=8, cols=8, seed=11)
    sig = schedule(4.0, 1.0, len(pretrain_episodes))
    eta = schedule(0.3, 0.05, len(pretrain_episodes))
    for (states, _), s, e in zip(pretrain_episodes, sig, eta, strict=True):
        model.pretrain_episode(states, sigma=s, eta=e)
    for states, actions in train_episodes:
        model.train_episode(states, actions)
    return model


# -------------------------------------------------------------- oracle self-tests


def test_oracle_hand_computed_2x2_step():
    # 2 x 2 map, D = 1, codebook 0, 1, 2, 3 at grid (0,0), (0,1), (1,0), (1,1).
    ref = ReferenceSapSom(np.array([[0.0], [1.0], [2.0], [3.0]]), 2, 2, 1, 2.0, 0.1, 0.5, 0.1)
    u = np.array([0.5])
    # d = (0.5, 0.5, 1.5, 2.5): tie between units 0 and 1 goes to 0.
    assert ref.winner(u) == 0
    # sigma = 2 * 0.5 / 1.25 = 0.8 (above the floor 0.1)
    assert ref.adaptive_sigma(ref.distances(u)) == pytest.approx(0.8)
    e1, e2 = math.exp(-1 / 1.28), math.exp(-2 / 1.28)
    h = np.array([1.0, e1, e1, e2])
    np.testing.assert_allclose(ref.recognition_density(u), h / h.sum(), rtol=1e-14)
    ref.train_episode(u[None, :], np.zeros(0, dtype=np.int64))
    want = np.array([0.0, 1.0, 2.0, 3.0]) + 0.5 * h * (0.5 - np.array([0.0, 1.0, 2.0, 3.0]))
    np.testing.assert_allclose(ref.codebook[:, 0], want, rtol=1e-14)
    # A single state: SOM step but no transition update.
    np.testing.assert_array_equal(ref.T, np.full((1, 4, 4), 0.25))


def test_oracle_hand_computed_transition_update():
    ref = ReferenceSapSom(np.array([[0.0], [1.0], [2.0], [3.0]]), 2, 2, 2, 2.0, 0.1, 0.5, 0.1)
    u0, u1 = np.array([0.5]), np.array([2.9])
    p0 = ref.recognition_density(u0)
    ref._som_step(u0, None, 0.5)
    p1 = ref.recognition_density(u1)
    w_after_0 = ref.codebook.copy()
    ref2 = ReferenceSapSom(np.array([[0.0], [1.0], [2.0], [3.0]]), 2, 2, 2, 2.0, 0.1, 0.5, 0.1)
    stats = ref2.train_episode(np.array([u0, u1]), np.array([1]))
    # T_1 p0 = 1/4 (columns sum to 1) so T_1 = 1/4 + gamma (p1 - 1/4) p0^T; T_0 untouched.
    np.testing.assert_allclose(ref2.T[1], 0.25 + 0.1 * np.outer(p1 - 0.25, p0), rtol=1e-14)
    np.testing.assert_array_equal(ref2.T[0], np.full((4, 4), 0.25))
    assert stats["transitions"] == 1
    assert stats["transition_error"] == pytest.approx(np.linalg.norm(p1 - 0.25))
    assert p1[3] == np.max(p1)
    assert ref2.winner(u1) == 3
    # The second SOM step used the codebook after the first one.
    assert not np.array_equal(w_after_0, ref2.codebook)


def test_oracle_density_properties(train_episodes):
    states = np.concatenate([s for s, _ in train_episodes[:5]])
    rng = np.random.default_rng(0)
    ref = ReferenceSapSom(rng.normal(0, 0.1, (64, 4)), 8, 8, 2)
    assert ref.sigma0 == 2.0
    for u in states[:50]:
        p = ref.recognition_density(u)
        assert p.sum() == pytest.approx(1.0, abs=1e-12)
        assert int(np.argmax(p)) == ref.winner(u)
        assert np.all(p >= 0)
    # Flushing: a narrow neighbourhood leaves exact zeros far from the winner.
    h = ref.neighbourhood(0, 0.5)
    assert h[63] == 0.0
    assert h[0] == 1.0
    assert np.all(h[h > 0] >= 1e-30)


def test_oracle_training_reduces_error_and_keeps_columns_stochastic(train_episodes):
    rng = np.random.default_rng(5)
    ref = ReferenceSapSom(rng.normal(0, 0.1, (64, 4)), 8, 8, 2)
    probe = np.concatenate([s for s, _ in train_episodes[200:220]])
    qe0 = ref.quantization_error(probe)
    for states, actions in train_episodes[:100]:
        ref.train_episode(states, actions)
    qe1 = ref.quantization_error(probe)
    assert qe1 < 0.5 * qe0
    np.testing.assert_allclose(ref.T.sum(axis=1), 1.0, atol=1e-12)
    assert np.any(ref.next_units() >= 0)


def test_oracle_next_unit_rules():
    ref = ReferenceSapSom(np.zeros((4, 1)), 2, 2, 2)
    ref.T[0, :, 0] = [0.9, 0.05, 0.03, 0.02]  # known; the current unit is excluded
    ref.T[0, :, 2] = [0.4, 0.1, 0.1, 0.4]  # tie between 0 and 3 -> 0
    ref.T[1, :, 3] = [0.3, 0.3, 0.1, 0.3]  # max 0.3 < 1/3 -> unknown
    assert ref.next_unit(0, 0) == 1
    assert ref.next_unit(0, 1) is None  # untouched uniform column
    assert ref.next_unit(0, 2) == 0
    assert ref.next_unit(1, 3) is None
    np.testing.assert_array_equal(ref.next_units(), [[1, -1, 0, -1], [-1, -1, -1, -1]])
    units, known = ref.rollout_units(0, [0, 0, 1])
    np.testing.assert_array_equal(units, [1, 1, 1])
    np.testing.assert_array_equal(known, [True, False, False])


def test_oracle_planning_and_tie_breaking():
    # 1 x 4 map, D = 1; action 0 moves left, action 1 moves right.
    ref = ReferenceSapSom(np.array([[0.0], [1.0], [2.0], [3.0]]), 1, 4, 2)
    ref.T[:] = 0.0
    for s in range(4):
        ref.T[0, s - 1 if s > 0 else 1, s] = 1.0  # unit 0 bounces to 1
        ref.T[1, s + 1 if s < 3 else 2, s] = 1.0  # unit 3 bounces to 2
    prec = np.ones(1)
    assert ref.plan([1.0], [3.0], prec, imprint=False, horizon=2) == ((1, 1), 0.0)
    assert ref.act([2.0], [0.0], prec, imprint=False, horizon=1) == 0
    # From unit 1 with target 1 in two steps: (0, 0), (0, 1) and (1, 0) all come back to
    # unit 1 (cost 0); the lexicographically first wins.
    assert ref.plan([1.0], [1.0], prec, imprint=False, horizon=2) == ((0, 0), 0.0)
    assert ref.plan([1.0], [1.0], prec, imprint=False, horizon=1) == ((0,), 1.0)
    # Imprinting: target 2.4 -> codebook vector 2.0 of its winner.
    assert ref.plan([1.0], [2.4], prec, imprint=True, horizon=1) == ((1,), 0.0)
    assert ref.plan([1.0], [2.4], prec, imprint=False, horizon=1)[1] == pytest.approx(0.16)
    # Expectation from u = 0: d_min = 0 so sigma = floor 1; p_k ~ exp(-k^2 / 2);
    # T_1 p = (0, p_0, p_1 + p_3, p_2); u_hat = sum_j (T_1 p)_j w_j.
    p = np.exp(-(np.arange(4.0) ** 2) / 2)
    p /= p.sum()
    u_hat = 1.0 * p[0] + 2.0 * (p[1] + p[3]) + 3.0 * p[2]
    pred = ref.predict_expectation([0.0], [1, 1])
    assert pred.shape == (2, 1)
    assert pred[0, 0] == pytest.approx(u_hat, rel=1e-14)
    np.testing.assert_allclose(pred[1], ref.predict_expectation_step(pred[0], 1), rtol=1e-14)


def test_oracle_quality_measures_hand_computed():
    w = np.array([[100.0 + j, 100.0] for j in range(9)])
    w[0], w[8], w[4] = (0.0, 0.0), (1.0, 0.0), (0.0, 1.5)
    ref = ReferenceSapSom(w, 3, 3, 1)
    states = np.array([[0.4, 0.0], [0.0, 0.5]])
    # State 1: best 0, second 8 (opposite corners) -> error; state 2: best 0, second 4
    # (diagonal neighbours) -> fine.
    assert ref.topographic_error(states) == 0.5
    assert ref.quantization_error(states) == pytest.approx(0.45)


# ------------------------------------------------------ extension: construction


def test_initial_state(sapsom_rs):
    model = sapsom_rs.SapSom(rows=16, cols=16, seed=3)
    w = model.codebook
    assert w.shape == (256, 4)
    assert w.dtype == np.float32
    assert abs(float(w.mean())) < 0.02
    assert 0.09 < float(w.std()) < 0.11
    t = model.transitions
    assert t.shape == (2, 256, 256)
    assert t.dtype == np.float32
    np.testing.assert_array_equal(t, np.float32(1.0 / 256))
    assert model.sigma0 == pytest.approx(4.0)
    assert model.sigma_min == 1.0
    assert model.som_learning_rate == pytest.approx(0.05)
    assert model.transition_learning_rate == pytest.approx(0.05)
    assert sapsom_rs.SapSom(rows=6, cols=10).sigma0 == pytest.approx(2.5)
    # Same seed, same codebook; another seed, another codebook.
    np.testing.assert_array_equal(sapsom_rs.SapSom(rows=16, cols=16, seed=3).codebook, w)
    assert not np.array_equal(sapsom_rs.SapSom(rows=16, cols=16, seed=4).codebook, w)


def test_density_and_winners_untrained(sapsom_rs, probe_states):
    model = sapsom_rs.SapSom(rows=8, cols=8, seed=0)
    ref = oracle_like(model)
    clear = [u for u in probe_states if winner_is_clear(ref, u)]
    assert len(clear) > 0.95 * len(probe_states)
    for u in clear[:100]:
        assert model.winner(u) == ref.winner(u)
        np.testing.assert_allclose(
            model.recognition_density(u), ref.recognition_density(u), rtol=1e-4, atol=1e-7
        )
    np.testing.assert_array_equal(model.winners(np.array(clear)), ref.winners(np.array(clear)))


def test_mismatched_episode_is_rejected(sapsom_rs):
    model = sapsom_rs.SapSom(rows=4, cols=4)
    with pytest.raises(sapsom_rs.SapSomError):
        model.train_episode(np.zeros((5, 4)), np.zeros(5, dtype=np.int64))


# --------------------------------------------------------- extension: training


def test_dense_training_parity_8x8(sapsom_rs, pretrain_episodes, train_episodes):
    model = sapsom_rs.SapSom(rows=8, cols=8, seed=7, support_threshold=0.0)
    oracle = oracle_like(model, readouts=True)
    n = len(pretrain_episodes)
    pretrain = list(
        zip(pretrain_episodes, schedule(4.0, 1.0, n), schedule(0.3, 0.05, n), strict=True)
    )

    def t_check(model_t, oracle_t):
        np.testing.assert_allclose(model_t, oracle_t, **DENSE_T_TOL)

    train_in_parallel(model, oracle, train_episodes, pretrain, t_check)
    assert model.episodes_pretrained == n
    assert model.episodes_trained == len(train_episodes)
    n_states = sum(len(s) for s, _ in pretrain_episodes + train_episodes)
    assert model.steps_trained == n_states
    assert model.transitions_trained == sum(len(a) for _, a in train_episodes)
    # The run taught something: most columns are known and predictions agree.
    table = model.next_units()
    assert np.mean(table >= 0) > 0.5
    np.testing.assert_array_equal(table, synced_oracle(model).next_units())
    # The continuous readouts learned the same statistics as the oracle's.
    stats = model.readout_stats
    assert oracle.readout_stats is not None
    assert stats["weight"].min() < stats["weight"].max()
    for key, want in oracle.readout_stats.items():
        np.testing.assert_allclose(stats[key], want, rtol=1e-3, atol=1e-5, err_msg=key)


def test_dense_training_parity_16x16(sapsom_rs, pretrain_episodes, train_episodes):
    model = sapsom_rs.SapSom(rows=16, cols=16, seed=1, support_threshold=0.0)
    oracle = oracle_like(model)
    pretrain = list(zip(pretrain_episodes[:3], [8.0, 4.0, 2.0], [0.3, 0.1, 0.05], strict=True))

    def t_check(model_t, oracle_t):
        np.testing.assert_allclose(model_t, oracle_t, **DENSE_T_TOL)

    train_in_parallel(model, oracle, train_episodes[:80], pretrain, t_check)


def test_sparse_training_close_to_dense_oracle(sapsom_rs, pretrain_episodes, train_episodes):
    model = sapsom_rs.SapSom(rows=8, cols=8, seed=7)
    assert model.support_threshold > 0.0
    oracle = oracle_like(model)
    n = len(pretrain_episodes)
    pretrain = list(
        zip(pretrain_episodes, schedule(4.0, 1.0, n), schedule(0.3, 0.05, n), strict=True)
    )

    def t_check(model_t, oracle_t):
        assert float(np.max(np.abs(model_t - oracle_t))) <= SPARSE_T_ATOL

    worst = train_in_parallel(model, oracle, train_episodes, pretrain, t_check)
    assert worst <= SPARSE_T_ATOL


def test_learn_transitions_false(sapsom_rs, train_episodes):
    model = sapsom_rs.SapSom(rows=8, cols=8, seed=2)
    oracle = oracle_like(model)
    for states, actions in train_episodes[:20]:
        got = model.train_episode(states, actions, learn_transitions=False)
        want = oracle.train_episode(states, actions, learn_transitions=False)
        assert got.states == want["states"]
        assert got.quantization_error == pytest.approx(want["quantization_error"], rel=1e-4)
        assert got.sigma == pytest.approx(want["sigma"], rel=1e-4)
    np.testing.assert_allclose(model.codebook, oracle.codebook, **CODEBOOK_TOL)
    np.testing.assert_array_equal(model.transitions, np.float32(1.0 / 64))
    assert model.transitions_trained == 0
    assert model.steps_trained == sum(len(s) for s, _ in train_episodes[:20])


def test_learn_transitions_false_evaluates_but_does_not_update(sapsom_rs, train_episodes):
    # _core.pyi: ``transitions`` counts the transitions seen (and evaluated);
    # without transition learning none is learned from, so ``transitions_trained`` stays 0.
    model = sapsom_rs.SapSom(rows=8, cols=8, seed=2)
    states, actions = train_episodes[0]
    got = model.train_episode(states, actions, learn_transitions=False)
    assert model.transitions_trained == 0
    assert got.transitions == len(actions)


def test_streaming_is_bit_identical(sapsom_rs, train_episodes):
    batch = sapsom_rs.SapSom(rows=8, cols=8, seed=5)
    stream = sapsom_rs.SapSom(rows=8, cols=8, seed=5)
    for k, (states, actions) in enumerate(train_episodes[:60]):
        learn = k % 7 != 3  # a few episodes without transition learning
        got_b = batch.train_episode(states, actions, learn_transitions=learn)
        stream.begin_episode(states[0], learn_transitions=learn)
        assert stream.episode_open
        for a, u in zip(actions, states[1:], strict=True):
            stream.observe(int(a), u)
        got_s = stream.end_episode()
        assert not stream.episode_open
        assert got_b.as_dict() == got_s.as_dict()
        np.testing.assert_array_equal(batch.codebook, stream.codebook)
        np.testing.assert_array_equal(batch.transitions, stream.transitions)
    assert batch.steps_trained == stream.steps_trained
    assert batch.transitions_trained == stream.transitions_trained


# ------------------------------------------------- extension: trained inference


def clear_states(oracle, states, k=2):
    clear = np.array([u for u in states if winner_is_clear(oracle, u, k)])
    assert len(clear) >= 0.95 * len(states), "too many near-ties among the test states"
    return clear


def test_trained_density_winners_tables(trained, probe_states):
    oracle = synced_oracle(trained)
    states = clear_states(oracle, probe_states)
    np.testing.assert_array_equal(trained.winners(states), oracle.winners(states))
    for u in states[:100]:
        np.testing.assert_allclose(
            trained.recognition_density(u), oracle.recognition_density(u), rtol=1e-4, atol=1e-7
        )
    table = trained.next_units()
    assert table.shape == (2, 64)
    assert table.dtype == np.int64
    np.testing.assert_array_equal(table, oracle.next_units())


def test_predict_mode_and_units(trained, probe_states):
    oracle = synced_oracle(trained)
    states = clear_states(oracle, probe_states)
    rng = np.random.default_rng(8)
    for u in states:
        actions = rng.integers(0, 2, size=int(rng.integers(1, 9)))
        want, want_known = oracle.predict_mode(u, actions)
        got = trained.predict(u, actions)
        assert got.shape == (len(actions), 4)
        assert got.dtype == np.float32
        np.testing.assert_array_equal(got, want.astype(np.float32))
        units, known = trained.predict_units(u, actions)
        want_units, _ = oracle.predict_units(u, actions)
        np.testing.assert_array_equal(units, want_units)
        np.testing.assert_array_equal(known, want_known)


def test_predict_units_unknown_mask(sapsom_rs, train_episodes, probe_states):
    # A barely trained map has many untrained columns: unknown steps must stay put.
    model = sapsom_rs.SapSom(rows=8, cols=8, seed=9)
    for states, actions in train_episodes[:2]:
        model.train_episode(states, actions)
    oracle = synced_oracle(model)
    states = clear_states(oracle, probe_states)
    rng = np.random.default_rng(10)
    seen = np.zeros(2, dtype=int)
    for u in states:
        actions = rng.integers(0, 2, size=6)
        units, known = model.predict_units(u, actions)
        want_units, want_known = oracle.predict_units(u, actions)
        np.testing.assert_array_equal(units, want_units)
        np.testing.assert_array_equal(known, want_known)
        np.testing.assert_array_equal(model.predict(u, actions), oracle.codebook[want_units])
        seen += [np.sum(~known), np.sum(known)]
    assert seen[0] > 0
    assert seen[1] > 0


def test_crafted_transitions_next_units_and_rollouts(sapsom_rs):
    """Set T by hand: the rules for unknown columns, the excluded current unit, ties."""
    model = sapsom_rs.SapSom(rows=4, cols=4, seed=3)
    rng = np.random.default_rng(13)
    t = rng.dirichlet(np.full(16, 0.3), size=(2, 16)).transpose(0, 2, 1)  # columns sum to 1
    t[0, :, 0] = 0.5 / 15
    t[0, 0, 0] = 0.5  # only the current unit is above 1/15: known, next = 1 (tie, lowest)
    t[0, :, 1] = 1 / 16  # uniform: unknown
    t[0, :, 2] = 0.4 / 14
    t[0, [5, 7], 2] = 0.3  # tie between 5 and 7 -> 5
    t[0, :, 3] = 0.06  # every entry below 1/15: unknown
    t[1, :, 4] = 0.0
    t[1, [4, 15], 4] = [0.95, 0.05]  # next = 15 although far away and small
    t[1, :, 5] = 1 / 16
    model.transitions = t
    oracle = synced_oracle(model)
    table = model.next_units()
    np.testing.assert_array_equal(table, oracle.next_units())
    assert (table[0, 0], table[0, 1], table[0, 2], table[0, 3]) == (1, -1, 5, -1)
    assert (table[1, 4], table[1, 5]) == (15, -1)
    w = model.codebook
    for s in range(16):
        for actions in ([0, 0, 0], [1, 1], [0, 1, 0, 1, 1], [1, 0, 0]):
            units, known = model.predict_units(w[s], actions)
            want_units, want_known = oracle.rollout_units(s, actions)
            np.testing.assert_array_equal(units, want_units)
            np.testing.assert_array_equal(known, want_known)
            np.testing.assert_array_equal(model.predict(w[s], actions), w[want_units])
            np.testing.assert_allclose(
                model.predict(w[s], actions, readout="expectation"),
                oracle.predict_expectation(w[s], actions),
                rtol=1e-4,
                atol=1e-5,
            )
        for horizon in (1, 2, 4):
            goal = sapsom_rs.Goal(w[(5 * s + 3) % 16], (1.0, 0.5, 1.0, 0.25), imprint=False)
            want_seq, want_cost = oracle.plan(
                w[s], goal.target, goal.precision, imprint=False, horizon=horizon
            )
            plan = model.plan(w[s], goal, horizon=horizon)
            assert tuple(int(a) for a in plan.actions) == want_seq
            assert plan.cost == pytest.approx(want_cost, rel=1e-5, abs=1e-7)
            assert model.act(w[s], goal, horizon=horizon) == want_seq[0]


def test_predict_expectation(trained, probe_states):
    oracle = synced_oracle(trained)
    states = clear_states(oracle, probe_states)
    rng = np.random.default_rng(12)
    for u in states[:150]:
        actions = rng.integers(0, 2, size=int(rng.integers(1, 6)))
        want = oracle.predict_expectation(u, actions)
        got = trained.predict(u, actions, readout="expectation")
        assert got.shape == (len(actions), 4)
        assert got.dtype == np.float32
        np.testing.assert_allclose(got, want, rtol=1e-4, atol=1e-5)


@pytest.mark.parametrize("horizon", [1, 2, 3, 5])
@pytest.mark.parametrize("imprint", [True, False])
def test_act_matches_exhaustive_oracle(sapsom_rs, trained, probe_states, horizon, imprint):
    oracle = synced_oracle(trained)
    states = clear_states(oracle, probe_states)[:120]
    near_ties = decisions = 0
    for target, precision in GOALS:
        goal = sapsom_rs.Goal(target, precision, imprint=imprint)
        tgt = np.asarray(goal.target, dtype=np.float64)
        prec = np.asarray(goal.precision, dtype=np.float64)
        if imprint:
            assert winner_is_clear(oracle, tgt)
        batch = trained.act_batch(states, goal, horizon=horizon)
        assert batch.shape == (len(states),)
        assert batch.dtype == np.int64
        for u, from_batch in zip(states, batch, strict=True):
            got = trained.act(u, goal, horizon=horizon)
            assert got == from_batch
            want_seq, want_cost = oracle.plan(u, tgt, prec, imprint, horizon)
            decisions += 1
            if got != want_seq[0]:
                # Allowed only if float32 cannot tell the two first actions apart.
                seqs, costs = action_costs(oracle, u, tgt, prec, imprint, horizon)
                best_got = min(c for s, c in zip(seqs, costs, strict=True) if s[0] == got)
                gap = best_got - want_cost
                assert 0.0 < gap <= 1e-5 * (1.0 + want_cost), (
                    f"act({u}, {target}, imprint={imprint}, horizon={horizon}) = {got}, "
                    f"oracle {want_seq} cost {want_cost}, model's best cost {best_got}"
                )
                near_ties += 1
    assert near_ties <= 0.01 * decisions


@pytest.mark.parametrize("horizon", [1, 3])
@pytest.mark.parametrize("imprint", [True, False])
def test_plan_matches_oracle(sapsom_rs, trained, probe_states, horizon, imprint):
    oracle = synced_oracle(trained)
    states = clear_states(oracle, probe_states)[:80]
    for target, precision in GOALS:
        goal = sapsom_rs.Goal(target, precision, imprint=imprint)
        tgt = np.asarray(goal.target, dtype=np.float64)
        prec = np.asarray(goal.precision, dtype=np.float64)
        want_target = oracle.goal_target(tgt, imprint)
        for u in states:
            plan = trained.plan(u, goal, horizon=horizon)
            want_seq, want_cost = oracle.plan(u, tgt, prec, imprint, horizon)
            np.testing.assert_array_equal(plan.target, want_target.astype(np.float32))
            assert plan.start_unit == oracle.winner(u)
            assert plan.cost == pytest.approx(want_cost, rel=1e-5, abs=1e-7)
            if tuple(int(a) for a in plan.actions) != want_seq:
                seqs, costs = action_costs(oracle, u, tgt, prec, imprint, horizon)
                got_cost = costs[seqs.index(tuple(int(a) for a in plan.actions))]
                assert 0.0 < got_cost - want_cost <= 1e-5 * (1.0 + want_cost)
                continue
            want_units, _ = oracle.rollout_units(oracle.winner(u), want_seq)
            np.testing.assert_array_equal(plan.units, want_units)
            np.testing.assert_array_equal(plan.states, oracle.codebook[want_units])
            assert plan.actions[0] == trained.act(u, goal, horizon=horizon)


def test_goal_distance(sapsom_rs, probe_states):
    for target, precision in [*GOALS, ((0.1, -0.2, 0.05, 0.3), (0.5, 0.25, 1.0, 0.0))]:
        goal = sapsom_rs.Goal(target, precision)
        for u in probe_states[:50]:
            want = ReferenceSapSom.goal_distance(u, goal.target, goal.precision)
            assert goal.distance(u) == pytest.approx(want, rel=1e-5, abs=1e-9)


def test_quality_measures(trained, probe_states):
    oracle = synced_oracle(trained)
    states = clear_states(oracle, probe_states, k=3)  # best and second best both clear
    assert trained.quantization_error(states) == pytest.approx(
        oracle.quantization_error(states), rel=1e-5
    )
    te = oracle.topographic_error(states)
    assert trained.topographic_error(states) == pytest.approx(te, abs=1e-12)


def test_inference_never_learns(sapsom_rs, trained, probe_states):
    w, t = trained.codebook, trained.transitions
    counters = (trained.steps_trained, trained.transitions_trained, trained.episodes_trained)
    goal = sapsom_rs.Goal(*BALANCE)
    for u in probe_states[:20]:
        trained.predict(u, [0, 1, 1])
        trained.predict(u, [1, 0], readout="expectation")
        trained.predict_units(u, [1])
        trained.act(u, goal, horizon=2)
        trained.plan(u, goal, horizon=3)
        trained.recognition_density(u)
    trained.act_batch(probe_states[:20], goal)
    trained.quantization_error(probe_states)
    trained.topographic_error(probe_states)
    np.testing.assert_array_equal(trained.codebook, w)
    np.testing.assert_array_equal(trained.transitions, t)
    assert counters == (
        trained.steps_trained,
        trained.transitions_trained,
        trained.episodes_trained,
    )
