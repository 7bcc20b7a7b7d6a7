"""Behaviour of the Python API of the Rust core, ``sapsom_rs._core``.

Every test asserts values, not just that a call returns. The numerics themselves are
checked against the numpy oracle in ``test_reference_parity.py``; this file covers the
binding: defaults, shapes, dtypes, counters, validation and its exceptions, input
conversion, files and pickling. Maps are small and training short to keep it fast.
"""

from __future__ import annotations

import copy
import errno
import math
import os
import pickle
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import sapsom_rs
from sapsom_rs import (
    MAX_HORIZON,
    CartPole,
    EpisodeStats,
    Goal,
    ModelFileError,
    SapSom,
    SapSomError,
    exponential_schedule,
)

BALANCE = Goal([0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 1.0])
STATS_FIELDS = (
    "states",
    "transitions",
    "quantization_error",
    "sigma",
    "transition_error",
    "next_unit_accuracy",
)

Episode = tuple[np.ndarray, np.ndarray]


# ----------------------------------------------------------------------------- helpers


def random_episodes(n: int, seed: int) -> list[Episode]:
    """``n`` random-action episodes of the native CartPole, until the pole falls."""
    pole = CartPole(seed=seed)
    rng = np.random.default_rng(seed)
    episodes = []
    for _ in range(n):
        states, actions = [pole.reset()], []
        while True:
            action = int(rng.integers(2))
            obs, fell = pole.step(action)
            states.append(obs)
            actions.append(action)
            if fell:
                break
        episodes.append((np.array(states), np.array(actions, dtype=np.int64)))
    return episodes


EPISODES = random_episodes(120, seed=7)


def snapshot(model: SapSom) -> tuple[np.ndarray, np.ndarray, tuple[int, ...]]:
    return (
        model.codebook,
        model.transitions,
        (
            model.episodes_pretrained,
            model.episodes_trained,
            model.steps_trained,
            model.transitions_trained,
        ),
    )


def assert_same_learned_state(a: SapSom, b: SapSom) -> None:
    """Bit-identical codebook and transitions, equal counters."""
    ca, ta, na = snapshot(a)
    cb, tb, nb = snapshot(b)
    assert np.array_equal(ca.view(np.uint32), cb.view(np.uint32))
    assert np.array_equal(ta.view(np.uint32), tb.view(np.uint32))
    assert na == nb


def assert_same_hyperparameters(a: SapSom, b: SapSom) -> None:
    for name in (
        "rows",
        "cols",
        "dim",
        "n_actions",
        "n_units",
        "seed",
        "sigma0",
        "sigma_min",
        "som_learning_rate",
        "transition_learning_rate",
        "support_threshold",
    ):
        assert getattr(a, name) == getattr(b, name), name


def stats_tuple(stats: EpisodeStats) -> tuple[float, ...]:
    return tuple(getattr(stats, name) for name in STATS_FIELDS)


def same_stats(a: EpisodeStats, b: EpisodeStats) -> bool:
    return all(
        x == y or (math.isnan(x) and math.isnan(y))
        for x, y in zip(stats_tuple(a), stats_tuple(b), strict=True)
    )


def sample_states(n: int = 300, seed: int = 3) -> np.ndarray:
    """States spread over the region random episodes visit."""
    rng = np.random.default_rng(seed)
    scale = np.array([0.3, 0.6, 0.1, 0.9])
    return (rng.standard_normal((n, 4)) * scale).astype(np.float32)


def train(model: SapSom, episodes: list[Episode]) -> SapSom:
    for states, actions in episodes:
        model.train_episode(states, actions)
    return model


@pytest.fixture(scope="module")
def trained_bytes() -> bytes:
    model = SapSom(rows=6, cols=6, seed=2)
    sigma = exponential_schedule(3.0, 0.5, 20)
    eta = exponential_schedule(0.3, 0.01, 20)
    for k, (states, _) in enumerate(EPISODES[:20]):
        model.pretrain_episode(states, sigma=sigma[k], eta=eta[k])
    return train(model, EPISODES[20:]).to_bytes()


@pytest.fixture
def trained(trained_bytes: bytes) -> SapSom:
    """A fresh copy of a 6 x 6 map pretrained 20 and trained 100 random episodes."""
    return SapSom.from_bytes(trained_bytes)


# ----------------------------------------------------------------------------- construction


def test_constructor_defaults_are_the_papers() -> None:
    model = SapSom()
    assert (model.rows, model.cols, model.dim, model.n_actions) == (16, 16, 4, 2)
    assert model.n_units == 256
    assert model.seed == 0
    assert model.sigma0 == 4.0  # 0.25 * max(rows, cols)
    assert model.sigma_min == 1.0
    assert model.som_learning_rate == 0.05
    assert model.transition_learning_rate == 0.05
    assert model.support_threshold == 1e-6
    assert model.episodes_pretrained == 0
    assert model.episodes_trained == 0
    assert model.steps_trained == 0
    assert model.transitions_trained == 0
    assert model.episode_open is False


def test_constructor_keywords_and_sigma0_default() -> None:
    model = SapSom(
        rows=4,
        cols=10,
        dim=3,
        n_actions=5,
        seed=9,
        sigma_min=0.5,
        som_learning_rate=0.25,
        transition_learning_rate=0.125,
        support_threshold=0.0,
    )
    assert (model.rows, model.cols, model.dim, model.n_actions, model.n_units) == (4, 10, 3, 5, 40)
    assert model.seed == 9
    assert model.sigma0 == 2.5  # 0.25 * max(4, 10)
    assert model.sigma_min == 0.5
    assert model.som_learning_rate == 0.25
    assert model.transition_learning_rate == 0.125
    assert model.support_threshold == 0.0
    assert SapSom(rows=7, cols=3).sigma0 == 1.75
    assert SapSom(rows=6, cols=6, sigma0=3.5).sigma0 == 3.5
    with pytest.raises(TypeError):
        SapSom(6, 6)  # type: ignore[misc]


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"rows": 0}, "rows=0"),
        ({"cols": 0}, "cols=0"),
        ({"rows": 1, "cols": 1}, "at least 2 units"),
        ({"dim": 0}, "dim"),
        ({"n_actions": 0}, "n_actions"),
        ({"n_actions": 1000}, "n_actions"),
        ({"sigma0": 0.0}, "sigma0"),
        ({"sigma0": math.nan}, "sigma0"),
        ({"sigma_min": -1.0}, "sigma_min"),
        ({"som_learning_rate": 1.5}, "som_learning_rate"),
        ({"transition_learning_rate": -0.1}, "transition_learning_rate"),
        ({"support_threshold": 1.0}, "support_threshold"),
        ({"rows": 1 << 16, "cols": 1 << 16}, "GiB"),
    ],
)
def test_constructor_rejects_bad_hyperparameters(kwargs: dict[str, float], needle: str) -> None:
    with pytest.raises(SapSomError, match=needle):
        SapSom(**kwargs)  # type: ignore[arg-type]


def test_sapsom_error_is_a_value_error_and_model_file_error_an_os_error() -> None:
    assert issubclass(SapSomError, ValueError)
    assert issubclass(ModelFileError, OSError)
    assert not issubclass(ModelFileError, ValueError)
    assert sapsom_rs.SapSomError is sapsom_rs._core.SapSomError
    assert isinstance(sapsom_rs.__version__, str)
    assert sapsom_rs.__version__


@pytest.mark.parametrize("exception", [SapSomError, ModelFileError])
def test_exceptions_pickle(exception: type[Exception]) -> None:
    # Exceptions cross process boundaries (multiprocessing, concurrent.futures) by pickle.
    assert exception.__module__ == "sapsom_rs._core"
    restored = pickle.loads(pickle.dumps(exception("boom")))
    assert type(restored) is exception
    assert str(restored) == "boom"


# ----------------------------------------------------------------------------- codebook and T


def test_codebook_shape_dtype_and_initialisation() -> None:
    model = SapSom(rows=16, cols=16, seed=4)
    codebook = model.codebook
    assert codebook.shape == (256, 4)
    assert codebook.dtype == np.float32
    assert codebook.flags.c_contiguous
    # N(0, 0.1^2) per component.
    assert abs(codebook.mean()) < 0.015
    assert 0.09 < codebook.std() < 0.11
    assert np.array_equal(SapSom(seed=4).codebook, codebook)
    assert not np.array_equal(SapSom(seed=5).codebook, codebook)
    # A copy: writing to it does not change the model.
    codebook[:] = 7.0
    assert not np.any(model.codebook == 7.0)


def test_transitions_start_uniform() -> None:
    model = SapSom(rows=6, cols=8, n_actions=3)
    transitions = model.transitions
    assert transitions.shape == (3, 48, 48)
    assert transitions.dtype == np.float32
    assert np.all(transitions == np.float32(1 / 48))
    transitions[0, 0, 0] = 5.0
    assert model.transitions[0, 0, 0] == np.float32(1 / 48)


def test_codebook_setter_round_trips_and_validates() -> None:
    model = SapSom(rows=6, cols=6)
    rng = np.random.default_rng(0)
    value = rng.standard_normal((36, 4)).astype(np.float32)
    model.codebook = value
    assert np.array_equal(model.codebook, value)
    as_float64 = rng.standard_normal((36, 4))
    model.codebook = as_float64
    assert np.array_equal(model.codebook, as_float64.astype(np.float32))
    model.codebook = as_float64.tolist()
    assert np.array_equal(model.codebook, as_float64.astype(np.float32))
    before = model.codebook
    bad_nan = before.copy()
    bad_nan[3, 2] = np.nan
    bad_inf = before.copy()
    bad_inf[0, 0] = np.inf
    for bad, needle in [
        (before[:5], r"\(36, 4\)"),
        (before.T, r"\(36, 4\)"),
        (before.ravel(), r"\(36, 4\)"),
        (np.zeros((36, 5)), r"\(36, 4\)"),
        (bad_nan, "finite"),
        (bad_inf, "finite"),
    ]:
        with pytest.raises(SapSomError, match=needle):
            model.codebook = bad
        assert np.array_equal(model.codebook, before)


def test_transitions_setter_round_trips_and_validates() -> None:
    model = SapSom(rows=4, cols=4)
    rng = np.random.default_rng(1)
    value = rng.random((2, 16, 16)).astype(np.float32)
    model.transitions = value
    assert np.array_equal(model.transitions, value)
    # [a, next, current]: column s of T_a drives next_units()[a, s].
    value = np.full((2, 16, 16), 1 / 16, dtype=np.float32)
    value[1, 9, 3] = 0.5
    model.transitions = value
    table = model.next_units()
    assert table[1, 3] == 9
    assert np.sum(table != -1) == 1
    before = model.transitions
    bad_nan = before.copy()
    bad_nan[1, 2, 3] = np.nan
    for bad, needle in [
        (before[:1], r"\(2, 16, 16\)"),
        (before[:, :, :15], r"\(2, 16, 16\)"),
        (before[0], r"\(2, 16, 16\)"),
        (bad_nan, "finite"),
    ]:
        with pytest.raises(SapSomError, match=needle):
            model.transitions = bad
        assert np.array_equal(model.transitions, before)


# ----------------------------------------------------------------------------- training


def test_train_episode_stats_and_counters() -> None:
    model = SapSom(rows=6, cols=6, seed=1)
    states, actions = EPISODES[0]
    t = len(actions)
    stats = model.train_episode(states, actions)
    assert isinstance(stats, EpisodeStats)
    assert stats.states == t + 1
    assert stats.transitions == t
    assert math.isfinite(stats.quantization_error)
    assert stats.quantization_error > 0.0
    assert stats.sigma >= model.sigma_min
    assert math.isfinite(stats.transition_error)
    assert 0.0 <= stats.next_unit_accuracy <= 1.0
    assert stats.as_dict() == {name: getattr(stats, name) for name in STATS_FIELDS}
    assert (model.episodes_trained, model.steps_trained, model.transitions_trained) == (1, t + 1, t)
    assert model.episodes_pretrained == 0
    total_states, total_transitions = t + 1, t
    for states, actions in EPISODES[1:6]:
        stats = model.train_episode(states, actions)
        assert stats.sigma >= 1.0
        total_states += len(states)
        total_transitions += len(actions)
    assert model.episodes_trained == 6
    assert model.steps_trained == total_states
    assert model.transitions_trained == total_transitions
    assert not np.all(model.transitions == np.float32(1 / 36))


def test_train_episode_without_transition_learning() -> None:
    model = SapSom(rows=6, cols=6)
    states, actions = EPISODES[1]
    codebook, transitions = model.codebook, model.transitions
    stats = model.train_episode(states, actions, learn_transitions=False)
    assert stats.transitions == len(actions)
    assert math.isfinite(stats.transition_error)
    assert np.array_equal(model.transitions, transitions)
    assert not np.array_equal(model.codebook, codebook)
    assert model.transitions_trained == 0
    assert model.steps_trained == len(states)
    assert model.episodes_trained == 1


def test_single_state_episode() -> None:
    model = SapSom(rows=6, cols=6)
    stats = model.train_episode(EPISODES[0][0][:1], np.array([], dtype=np.int64))
    assert (stats.states, stats.transitions) == (1, 0)
    assert math.isnan(stats.transition_error)
    assert math.isnan(stats.next_unit_accuracy)
    assert (model.episodes_trained, model.steps_trained, model.transitions_trained) == (1, 1, 0)


def test_pretrain_episode_leaves_transitions_alone() -> None:
    model = SapSom(rows=6, cols=6)
    states, _ = EPISODES[2]
    codebook, transitions = model.codebook, model.transitions
    stats = model.pretrain_episode(states, sigma=1.7, eta=0.2)
    assert stats.states == len(states)
    assert stats.transitions == 0
    assert stats.sigma == pytest.approx(1.7)  # the fixed width
    assert math.isfinite(stats.quantization_error)
    assert math.isnan(stats.transition_error)
    assert np.array_equal(model.transitions, transitions)
    assert not np.array_equal(model.codebook, codebook)
    assert model.episodes_pretrained == 1
    assert model.episodes_trained == 0
    assert model.steps_trained == len(states)
    assert model.transitions_trained == 0


@pytest.mark.parametrize(
    ("sigma", "eta", "needle"),
    [(0.0, 0.1, "sigma"), (-1.0, 0.1, "sigma"), (math.nan, 0.1, "sigma"), (1.0, 1.5, "eta")],
)
def test_pretrain_rejects_bad_schedule_values(sigma: float, eta: float, needle: str) -> None:
    model = SapSom(rows=6, cols=6)
    with pytest.raises(SapSomError, match=needle):
        model.pretrain_episode(EPISODES[0][0], sigma=sigma, eta=eta)
    assert model.episodes_pretrained == 0


@pytest.mark.parametrize(
    ("states", "actions", "needle"),
    [
        (np.zeros((0, 4)), [], "states"),
        (np.zeros((3, 4)), [0], "2 states"),
        (np.zeros((2, 4)), [0, 1], "3 states"),
        (np.zeros((2, 3)), [0], "states"),
        (np.zeros(4), [], "states"),
        (np.zeros((2, 4)), [2], r"0\.\.2"),
        (np.zeros((2, 4)), [-1], ">= 0"),
        (np.zeros((2, 4)), [[0]], "1-d"),
        (np.full((2, 4), np.nan), [0], "finite"),
        (np.full((2, 4), 1e40), [0], "float32"),
        (np.zeros((2, 4)), ["a"], "integers"),
    ],
)
def test_train_episode_rejects_bad_input_without_learning(
    states: np.ndarray, actions: list[object], needle: str
) -> None:
    model = SapSom(rows=6, cols=6)
    codebook, transitions, counters = snapshot(model)
    with pytest.raises(SapSomError, match=needle):
        model.train_episode(states, actions)
    assert np.array_equal(model.codebook, codebook)
    assert np.array_equal(model.transitions, transitions)
    assert snapshot(model)[2] == counters == (0, 0, 0, 0)


# ----------------------------------------------------------------------------- streaming


def test_streaming_equals_train_episode() -> None:
    batch, stream = SapSom(rows=6, cols=6, seed=3), SapSom(rows=6, cols=6, seed=3)
    for states, actions in EPISODES[:8]:
        expected = batch.train_episode(states, actions)
        assert stream.episode_open is False
        stream.begin_episode(states[0])
        assert stream.episode_open is True
        for action, state in zip(actions, states[1:], strict=True):
            stream.observe(int(action), state)
        got = stream.end_episode()
        assert stream.episode_open is False
        assert same_stats(got, expected)
    assert_same_learned_state(batch, stream)


def test_streaming_errors() -> None:
    model = SapSom(rows=6, cols=6)
    with pytest.raises(SapSomError, match="begin_episode"):
        model.observe(0, np.zeros(4))
    with pytest.raises(SapSomError, match="no episode is open"):
        model.end_episode()
    model.begin_episode(np.zeros(4))
    states, actions = EPISODES[0]
    for call in (
        lambda: model.train_episode(states, actions),
        lambda: model.pretrain_episode(states, sigma=1.0, eta=0.1),
        lambda: model.begin_episode(np.zeros(4)),
        lambda: setattr(model, "codebook", model.codebook),
        lambda: setattr(model, "transitions", model.transitions),
    ):
        with pytest.raises(SapSomError, match="end_episode"):
            call()
    for action, state, needle in [
        (2, np.zeros(4), r"0\.\.2"),
        (-1, np.zeros(4), ">= 0"),
        (1.5, np.zeros(4), "integer"),
        (0, np.zeros(3), "4 numbers"),
        (0, [0.0, math.nan, 0.0, 0.0], "finite"),
    ]:
        with pytest.raises(SapSomError, match=needle):
            model.observe(action, state)  # type: ignore[arg-type]
    assert model.episode_open is True  # a refused observation keeps the episode open
    stats = model.end_episode()
    assert (stats.states, stats.transitions) == (1, 0)
    assert model.episodes_trained == 1
    with pytest.raises(SapSomError, match="no episode is open"):
        model.end_episode()


# ----------------------------------------------------------------------------- queries never learn


def test_queries_never_learn(trained: SapSom) -> None:
    before = snapshot(trained)
    states = sample_states(50)
    goal = Goal([0.0, 0.0, 0.1, 0.2], [0.0, 0.0, 1.0, 1.0], imprint=False)
    for state in states[:10]:
        trained.predict(state, [0, 1, 1, 0])
        trained.predict(state, [0, 1, 1, 0], readout="expectation")
        trained.predict_units(state, [1, 0])
        trained.act(state, BALANCE)
        trained.act(state, goal, horizon=3)
        trained.plan(state, BALANCE, horizon=4)
        trained.winner(state)
        trained.recognition_density(state)
    trained.act_batch(states, BALANCE, horizon=2)
    trained.winners(states)
    trained.quantization_error(states)
    trained.topographic_error(states)
    trained.distance_map()
    trained.next_units()
    trained.control_cartpole(BALANCE, np.arange(5), max_steps=50)
    after = snapshot(trained)
    assert np.array_equal(before[0], after[0])
    assert np.array_equal(before[1], after[1])
    assert before[2] == after[2]


# ----------------------------------------------------------------------------- prediction


def test_predict_shapes_and_mode_rows_are_codebook_rows(trained: SapSom) -> None:
    codebook = trained.codebook
    rng = np.random.default_rng(5)
    for state in sample_states(40):
        actions = rng.integers(2, size=int(rng.integers(1, 9)))
        predicted = trained.predict(state, actions)
        assert predicted.shape == (len(actions), 4)
        assert predicted.dtype == np.float32
        units, known = trained.predict_units(state, actions)
        assert units.dtype == np.int64
        assert known.dtype == np.bool_
        assert units.shape == known.shape == (len(actions),)
        assert np.array_equal(predicted, codebook[units])
        expectation = trained.predict(state, actions, readout="expectation")
        assert expectation.shape == (len(actions), 4)
        assert expectation.dtype == np.float32
        assert np.all(np.isfinite(expectation))
    assert trained.predict(np.zeros(4), []).shape == (0, 4)


def test_predict_units_walks_the_next_unit_table(trained: SapSom) -> None:
    table = trained.next_units()
    for state in sample_states(30):
        actions = [0, 1, 1, 0, 1]
        units, known = trained.predict_units(state, actions)
        s = trained.winner(state)
        for action, unit, k in zip(actions, units, known, strict=True):
            assert k == (table[action, s] != -1)
            s = table[action, s] if k else s
            assert unit == s


def test_untrained_model_predicts_nothing_and_stays() -> None:
    model = SapSom(rows=6, cols=6, seed=8)
    codebook = model.codebook
    for state in sample_states(20):
        winner = model.winner(state)
        units, known = model.predict_units(state, [0, 1, 0, 0, 1])
        assert not known.any()
        assert np.all(units == winner)
        assert np.array_equal(model.predict(state, [1, 0, 1]), codebook[[winner] * 3])
        assert np.array_equal(model.next_units(), np.full((2, 36), -1))


def test_predict_rejects_bad_readout_and_actions(trained: SapSom) -> None:
    state = np.zeros(4)
    with pytest.raises(SapSomError, match="readout"):
        trained.predict(state, [0], readout="bogus")  # type: ignore[arg-type]
    with pytest.raises(SapSomError, match=r"0\.\.2"):
        trained.predict(state, [0, 2])
    with pytest.raises(SapSomError, match="4 numbers"):
        trained.predict(np.zeros(5), [0])
    with pytest.raises(SapSomError, match="finite"):
        trained.predict([0.0, 0.0, math.inf, 0.0], [0])


def test_next_units_table(trained: SapSom) -> None:
    table = trained.next_units()
    n = trained.n_units
    assert table.shape == (2, n)
    assert table.dtype == np.int64
    known = table != -1
    assert known.all()  # every column was trained
    assert np.all(table[known] < n)
    assert not np.any(table == np.arange(n))  # never the current unit
    # The mode readout of SPEC 1.3, from the transition matrices themselves.
    transitions = trained.transitions
    for a in range(2):
        for s in range(n):
            column = transitions[a, :, s].copy()
            column[s] = -np.inf
            assert table[a, s] == int(np.argmax(column))


def test_next_units_is_minus_one_where_untrained() -> None:
    model = SapSom(rows=4, cols=4)
    transitions = np.full((2, 16, 16), 1 / 16, dtype=np.float32)
    transitions[0, 11, 5] = 0.4  # T_0 moves unit 5 to unit 11
    transitions[1, 2, 2] = 0.9  # T_1 keeps unit 2, excluded: the runner-up is next
    transitions[1, 7, 2] = 0.08
    model.transitions = transitions
    table = model.next_units()
    expected = np.full((2, 16), -1)
    expected[0, 5] = 11
    expected[1, 2] = 7
    assert np.array_equal(table, expected)
    codebook = model.codebook
    units, known = model.predict_units(codebook[5], [0, 0, 1])
    assert units.tolist() == [11, 11, 11]
    assert known.tolist() == [True, False, False]


# ----------------------------------------------------------------------------- planning


def test_act_and_act_batch(trained: SapSom) -> None:
    states = sample_states(200)
    for horizon in (1, 2, 5):
        batch = trained.act_batch(states, BALANCE, horizon=horizon)
        assert batch.dtype == np.int64
        assert batch.shape == (200,)
        single = [trained.act(state, BALANCE, horizon=horizon) for state in states]
        assert all(type(a) is int for a in single)
        assert all(a in (0, 1) for a in single)
        assert batch.tolist() == single
    # Balancing: both pushes are used over a spread of states.
    assert set(trained.act_batch(states, BALANCE).tolist()) == {0, 1}


@pytest.mark.parametrize("imprint", [True, False])
@pytest.mark.parametrize("horizon", [1, 2, 3])
def test_plan_is_consistent_and_optimal(trained: SapSom, imprint: bool, horizon: int) -> None:
    goal = Goal([0.0, 0.0, 0.05, 0.3], [0.0, 0.0, 1.0, 0.5], imprint=imprint)
    codebook = trained.codebook
    target = codebook[trained.winner(goal.target)] if imprint else goal.target
    sequences = [[(k >> (horizon - 1 - i)) & 1 for i in range(horizon)] for k in range(2**horizon)]
    for state in sample_states(25):
        plan = trained.plan(state, goal, horizon=horizon)
        assert plan.actions[0] == trained.act(state, goal, horizon=horizon)
        assert plan.actions.dtype == np.int64
        assert plan.actions.shape == plan.units.shape == (horizon,)
        assert plan.states.shape == (horizon, 4)
        assert plan.states.dtype == np.float32
        assert np.array_equal(plan.states, codebook[plan.units])
        assert plan.start_unit == trained.winner(state)
        assert np.array_equal(plan.target, target)
        units, _ = trained.predict_units(state, plan.actions)
        assert np.array_equal(units, plan.units)
        final = codebook[plan.units[-1]].astype(np.float64)
        precision = goal.precision.astype(np.float64)
        cost = float(np.sum(precision * (final - target.astype(np.float64)) ** 2))
        assert plan.cost == pytest.approx(cost, rel=1e-12, abs=1e-15)
        # Exhaustive search: the plan is the lexicographically first optimal sequence.
        costs = []
        for sequence in sequences:
            end = codebook[trained.predict_units(state, sequence)[0][-1]].astype(np.float64)
            costs.append(float(np.sum(precision * (end - target) ** 2)))
        best = min(costs)
        assert plan.cost == pytest.approx(best, rel=1e-12, abs=1e-15)
        assert plan.actions.tolist() == sequences[costs.index(best)]


def test_horizon_limits(trained: SapSom) -> None:
    state = np.zeros(4)
    assert trained.plan(state, BALANCE, horizon=MAX_HORIZON).actions.shape == (MAX_HORIZON,)
    assert trained.act(state, BALANCE, horizon=MAX_HORIZON) in (0, 1)
    calls: list[Callable[[int], object]] = [
        lambda h: trained.act(state, BALANCE, horizon=h),
        lambda h: trained.act_batch(np.zeros((3, 4)), BALANCE, horizon=h),
        lambda h: trained.plan(state, BALANCE, horizon=h),
        lambda h: trained.control_cartpole(BALANCE, [0], horizon=h),
    ]
    for call in calls:
        for horizon in (0, MAX_HORIZON + 1):
            with pytest.raises(SapSomError, match=rf"horizon must be in 1\.\.={MAX_HORIZON}"):
                call(horizon)


def test_goal_of_the_wrong_dimension(trained: SapSom) -> None:
    goal = Goal([0.0, 0.0, 0.0], [1.0, 1.0, 1.0])
    state = np.zeros(4)
    for call in (
        lambda: trained.act(state, goal),
        lambda: trained.act_batch(np.zeros((2, 4)), goal),
        lambda: trained.plan(state, goal),
        lambda: trained.control_cartpole(goal, [0]),
    ):
        with pytest.raises(SapSomError, match="dimension 3"):
            call()
    with pytest.raises(TypeError):
        trained.act(state, ([0.0] * 4, [1.0] * 4))  # type: ignore[arg-type]


def test_control_cartpole_needs_a_cartpole_model() -> None:
    model = SapSom(rows=4, cols=4, dim=3)
    with pytest.raises(SapSomError, match="dim = 4"):
        model.control_cartpole(Goal([0.0] * 3, [1.0] * 3), [0])


# ----------------------------------------------------------------------------- goals


def test_goal_properties() -> None:
    goal = Goal([1, 2.5, -3, 0], np.array([0.0, 1.0, 0.5, 2.0]))
    assert goal.target.dtype == np.float32
    assert goal.precision.dtype == np.float32
    assert goal.target.tolist() == [1.0, 2.5, -3.0, 0.0]
    assert goal.precision.tolist() == [0.0, 1.0, 0.5, 2.0]
    assert goal.imprint is True
    assert goal.dim == 4
    assert Goal([0.0], [1.0], imprint=False).imprint is False


@pytest.mark.parametrize(
    ("target", "precision", "needle"),
    [
        ([0.0, 0.0], [1.0], "one length"),
        ([], [], "non-empty"),
        ([0.0, 0.0], [1.0, -1.0], "entry 1 is -1"),
        ([math.nan, 0.0], [1.0, 1.0], "finite"),
        ([0.0, 0.0], [math.inf, 1.0], "finite"),
        ([[0.0, 0.0]], [[1.0, 1.0]], "1-d"),
    ],
)
def test_goal_validation(target: list[object], precision: list[object], needle: str) -> None:
    with pytest.raises(SapSomError, match=needle):
        Goal(target, precision)


def test_goal_from_demonstration_by_hand() -> None:
    demonstration = np.array(
        [
            [-4.0, 0.2, -2.0, 1.0],
            [4.0, 0.2, 2.0, 1.5],
        ]
    )
    # Means: 0, 0.2, 0, 1.25. Population variances: 16, 0, 4, 0.0625, so inverse
    # variances 1/16, inf, 1/4, 16; capped at 1 and those below 0.1 set to 0.
    goal = Goal.from_demonstration(demonstration)
    assert goal.target.tolist() == pytest.approx([0.0, 0.2, 0.0, 1.25])
    assert goal.precision.tolist() == [0.0, 1.0, 0.25, 1.0]
    assert goal.imprint is True
    capped = Goal.from_demonstration(demonstration, max_precision=0.5, imprint=False)
    assert capped.precision.tolist() == [0.0, 0.5, 0.25, 0.5]
    assert capped.imprint is False
    assert Goal.from_demonstration(demonstration, min_precision=0.3).precision.tolist() == [
        0.0,
        1.0,
        0.0,
        1.0,
    ]
    kept = Goal.from_demonstration(demonstration, min_precision=0.0)
    assert kept.precision.tolist() == [0.0625, 1.0, 0.25, 1.0]
    # Three states: theta 0.1, 0.2, 0.3 has mean 0.2 and variance 0.02 / 3.
    three = Goal.from_demonstration(
        [[0.0, 0.0, 0.1, 0.0], [0.0, 0.0, 0.2, 0.0], [0.0, 0.0, 0.3, 0.0]], max_precision=1000.0
    )
    assert three.target[2] == pytest.approx(0.2)
    assert three.precision.tolist() == pytest.approx([1000.0, 1000.0, 150.0, 1000.0], rel=1e-5)


@pytest.mark.parametrize(
    ("states", "kwargs", "needle"),
    [
        (np.zeros(4), {}, "2-d"),
        (np.zeros((0, 4)), {}, "demonstration"),
        (np.zeros((3, 4)), {"max_precision": 0.0}, "max_precision"),
        (np.zeros((3, 4)), {"min_precision": 2.0}, "min_precision"),
        (np.full((3, 4), np.nan), {}, "finite"),
    ],
)
def test_goal_from_demonstration_rejects(
    states: np.ndarray, kwargs: dict[str, float], needle: str
) -> None:
    with pytest.raises(SapSomError, match=needle):
        Goal.from_demonstration(states, **kwargs)  # type: ignore[arg-type]


@pytest.mark.parametrize("imprint", [True, False])
def test_goal_pickles_and_copies(imprint: bool) -> None:
    goal = Goal([0.1, -0.2, 0.3, 4.0], [0.0, 0.5, 1.0, 1.0], imprint=imprint)
    for restored in (pickle.loads(pickle.dumps(goal)), copy.deepcopy(goal), copy.copy(goal)):
        assert isinstance(restored, Goal)
        assert np.array_equal(restored.target, goal.target)
        assert np.array_equal(restored.precision, goal.precision)
        assert restored.imprint is imprint
        assert restored.dim == 4


def test_goal_distance() -> None:
    goal = Goal([1.0, 2.0], [3.0, 4.0])
    assert goal.distance([0.0, 0.0]) == 19.0  # 3 * 1 + 4 * 4
    assert goal.distance(np.array([1.0, 2.0], dtype=np.float32)) == 0.0
    assert BALANCE.distance([5.0, -3.0, 0.1, -0.2]) == pytest.approx(0.01 + 0.04, rel=1e-6)
    # Against the raw target even when planning imprints it.
    assert Goal([0.5], [2.0], imprint=True).distance([0.0]) == 0.5
    with pytest.raises(SapSomError, match="2 numbers"):
        goal.distance([0.0, 0.0, 0.0])
    with pytest.raises(SapSomError, match="finite"):
        goal.distance([math.nan, 0.0])


# ----------------------------------------------------------------------------- files


def assert_same_model(a: SapSom, b: SapSom) -> None:
    assert_same_hyperparameters(a, b)
    assert_same_learned_state(a, b)
    assert np.array_equal(a.next_units(), b.next_units())
    states = sample_states(300, seed=11)
    goal = Goal([0.0, 0.0, 0.1, 0.0], [0.0, 0.0, 1.0, 1.0], imprint=False)
    for g in (BALANCE, goal):
        assert np.array_equal(a.act_batch(states, g), b.act_batch(states, g))
        assert np.array_equal(a.act_batch(states, g, horizon=3), b.act_batch(states, g, horizon=3))
    for state in states[:100]:
        assert a.act(state, BALANCE) == b.act(state, BALANCE)
    for state in states[:30]:
        for readout in ("mode", "expectation"):
            pa = a.predict(state, [0, 1, 1, 0, 1], readout=readout)
            pb = b.predict(state, [0, 1, 1, 0, 1], readout=readout)
            assert np.array_equal(pa, pb)


def test_save_and_load(trained: SapSom, tmp_path: Path) -> None:
    path = tmp_path / "model.safetensors"
    trained.save(path)
    assert path.is_file()
    loaded = SapSom.load(path)
    assert_same_model(trained, loaded)
    assert loaded.episodes_pretrained == 20
    assert loaded.episodes_trained == 100
    assert loaded.episode_open is False
    # str paths work too, and no temporary file is left behind.
    loaded.save(str(tmp_path / "again.safetensors"))
    assert_same_model(trained, SapSom.load(str(tmp_path / "again.safetensors")))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["again.safetensors", "model.safetensors"]


def test_non_default_hyperparameters_survive_a_file(tmp_path: Path) -> None:
    model = SapSom(
        rows=3,
        cols=5,
        dim=2,
        n_actions=3,
        seed=12345678901234,
        sigma0=0.7,
        sigma_min=0.3,
        som_learning_rate=0.123,
        transition_learning_rate=0.9,
        support_threshold=0.01,
    )
    model.train_episode(np.array([[0.0, 1.0], [0.5, 0.2], [0.1, 0.1]]), [2, 1])
    path = tmp_path / "odd.safetensors"
    model.save(path)
    loaded = SapSom.load(path)
    assert_same_hyperparameters(model, loaded)
    assert_same_learned_state(model, loaded)
    assert loaded.seed == 12345678901234
    assert loaded.som_learning_rate == 0.123


def test_bytes_pickle_and_deepcopy(trained: SapSom) -> None:
    data = trained.to_bytes()
    assert isinstance(data, bytes)
    for restored in (
        SapSom.from_bytes(data),
        pickle.loads(pickle.dumps(trained)),
        copy.deepcopy(trained),
        copy.copy(trained),
    ):
        assert isinstance(restored, SapSom)
        assert restored is not trained
        assert_same_model(trained, restored)
    # Copies are independent.
    duplicate = copy.deepcopy(trained)
    duplicate.train_episode(*EPISODES[0])
    assert duplicate.episodes_trained == trained.episodes_trained + 1
    assert not np.array_equal(duplicate.codebook, trained.codebook)


def test_to_bytes_is_deterministic(trained: SapSom) -> None:
    # The same model must serialize to the same bytes (reproducible files, checksums).
    data = trained.to_bytes()
    assert trained.to_bytes() == data
    assert SapSom.from_bytes(data).to_bytes() == data
    assert pickle.dumps(trained) == pickle.dumps(trained)


def test_save_replaces_an_existing_file(trained: SapSom, tmp_path: Path) -> None:
    path = tmp_path / "model.safetensors"
    path.write_bytes(b"old contents that are not a model")
    small = SapSom(rows=4, cols=4, seed=3)
    small.save(path)
    assert SapSom.load(path).n_units == 16
    trained.save(path)
    loaded = SapSom.load(path)
    assert loaded.n_units == 36
    assert_same_learned_state(trained, loaded)
    assert [p.name for p in tmp_path.iterdir()] == ["model.safetensors"]


def test_loading_a_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "missing.safetensors"
    with pytest.raises(FileNotFoundError) as info:
        SapSom.load(path)
    assert isinstance(info.value, OSError)
    assert info.value.errno == errno.ENOENT
    assert os.fspath(info.value.filename) == str(path)
    with pytest.raises(FileNotFoundError):
        SapSom.load(str(path))


def test_missing_file_message_reads_like_pythons_own(tmp_path: Path) -> None:
    # open() says "[Errno 2] No such file or directory: '/path'"; the same for a model.
    path = tmp_path / "missing.safetensors"
    with pytest.raises(FileNotFoundError) as info:
        SapSom.load(path)
    message = str(info.value)
    assert str(path) in message
    assert "PosixPath(" not in message
    assert "os error" not in message
    assert info.value.strerror == os.strerror(errno.ENOENT)


def test_saving_into_a_missing_directory(trained: SapSom, tmp_path: Path) -> None:
    path = tmp_path / "no" / "such" / "dir" / "model.safetensors"
    with pytest.raises(FileNotFoundError):
        trained.save(path)
    assert not (tmp_path / "no").exists()


@pytest.mark.parametrize(
    "data",
    [
        b"",
        b"garbage",
        b"\x00" * 64,
        bytes(range(256)) * 8,
        b"\x10\x00\x00\x00\x00\x00\x00\x00{not json at all}",
    ],
)
def test_loading_garbage_bytes(data: bytes, tmp_path: Path) -> None:
    with pytest.raises(ModelFileError) as info:
        SapSom.from_bytes(data)
    assert isinstance(info.value, OSError)
    assert str(info.value)
    path = tmp_path / "garbage.safetensors"
    path.write_bytes(data)
    with pytest.raises(ModelFileError) as info:
        SapSom.load(path)
    assert str(path) in str(info.value)


def test_loading_damaged_model_bytes(trained: SapSom) -> None:
    data = trained.to_bytes()
    for damaged in (data[: len(data) // 2], data[:-1], data[:8], data + b"\x00" * 4):
        with pytest.raises(ModelFileError):
            SapSom.from_bytes(damaged)
    with pytest.raises(ModelFileError, match="format"):
        SapSom.from_bytes(data.replace(b'"sapsom_rs"', b'"sapsom_xx"'))


# ----------------------------------------------------------------------------- natural inputs


def state_variants(state: np.ndarray) -> list[object]:
    canonical = state.astype(np.float32)
    big = np.zeros((3, 8), dtype=np.float32)
    big[1, ::2] = canonical
    reversed_copy = canonical[::-1].copy()
    assert not big[1, ::2].flags.c_contiguous
    return [
        canonical,
        canonical.astype(np.float64),
        canonical.tolist(),
        tuple(canonical.tolist()),
        big[1, ::2],  # strided view
        big.astype(np.float64)[1, ::2],
        reversed_copy[::-1],  # negative stride
    ]


def states_variants(states: np.ndarray) -> list[object]:
    canonical = states.astype(np.float32)
    big = np.zeros((2 * len(states), 8), dtype=np.float32)
    big[::2, ::2] = canonical
    view = big[::2, ::2]
    assert not view.flags.c_contiguous
    return [
        canonical,
        canonical.astype(np.float64),
        canonical.tolist(),
        np.asfortranarray(canonical),
        view,
        view.astype(np.float64)[:, :],
        [tuple(row) for row in canonical.tolist()],
    ]


def actions_variants(actions: np.ndarray) -> list[object]:
    return [
        actions.astype(np.int64),
        actions.tolist(),
        [bool(a) for a in actions],
        actions.astype(np.int8),
        actions.astype(np.uint16),
        actions.astype(np.int32),
        actions.astype(np.uint64),
        actions.astype(np.bool_),
        np.repeat(actions.astype(np.int64), 2)[::2],
        tuple(int(a) for a in actions),
    ]


def test_train_episode_accepts_natural_states() -> None:
    reference = train(SapSom(rows=6, cols=6, seed=4), EPISODES[:5])
    for i in range(len(states_variants(EPISODES[0][0]))):
        model = SapSom(rows=6, cols=6, seed=4)
        for states, actions in EPISODES[:5]:
            model.train_episode(states_variants(states)[i], actions)
        assert_same_learned_state(reference, model)


def test_train_episode_accepts_natural_actions() -> None:
    reference = train(SapSom(rows=6, cols=6, seed=4), EPISODES[:5])
    for i in range(len(actions_variants(EPISODES[0][1]))):
        model = SapSom(rows=6, cols=6, seed=4)
        for states, actions in EPISODES[:5]:
            model.train_episode(states, actions_variants(actions)[i])
        assert_same_learned_state(reference, model)


def test_pretrain_accepts_natural_states() -> None:
    states = EPISODES[3][0]
    reference = SapSom(rows=6, cols=6)
    reference.pretrain_episode(states, sigma=2.0, eta=0.3)
    for variant in states_variants(states):
        model = SapSom(rows=6, cols=6)
        model.pretrain_episode(variant, sigma=2.0, eta=0.3)
        assert_same_learned_state(reference, model)


def test_streaming_accepts_natural_inputs() -> None:
    states, actions = EPISODES[4]
    reference = SapSom(rows=6, cols=6)
    reference.train_episode(states, actions)
    for action_type in (int, bool, np.int8, np.uint16, np.int64):
        model = SapSom(rows=6, cols=6)
        model.begin_episode([float(v) for v in states[0]])
        for action, state in zip(actions, states[1:], strict=True):
            model.observe(action_type(action), state.astype(np.float64))
        model.end_episode()
        assert_same_learned_state(reference, model)


def test_queries_accept_natural_inputs(trained: SapSom) -> None:
    codebook = trained.codebook
    states = sample_states(20, seed=21)
    for state in states:
        expected_act = trained.act(state, BALANCE, horizon=2)
        expected_mode = trained.predict(state, np.array([0, 1, 1], dtype=np.int64))
        expected_mean = trained.predict(state, [0, 1, 1], readout="expectation")
        expected_units = trained.predict_units(state, np.array([1, 0], dtype=np.int64))
        expected_density = trained.recognition_density(state)
        for variant in state_variants(state):
            assert trained.winner(variant) == trained.winner(state)
            assert trained.act(variant, BALANCE, horizon=2) == expected_act
            assert trained.plan(variant, BALANCE).start_unit == trained.winner(state)
            assert np.array_equal(trained.recognition_density(variant), expected_density)
            for actions in actions_variants(np.array([0, 1, 1])):
                assert np.array_equal(trained.predict(variant, actions), expected_mode)
                assert np.array_equal(
                    trained.predict(variant, actions, readout="expectation"), expected_mean
                )
            for actions in actions_variants(np.array([1, 0])):
                units, known = trained.predict_units(variant, actions)
                assert np.array_equal(units, expected_units[0])
                assert np.array_equal(known, expected_units[1])
    expected_batch = trained.act_batch(states, BALANCE)
    for variant in states_variants(states):
        assert np.array_equal(trained.act_batch(variant, BALANCE), expected_batch)
        assert np.array_equal(trained.winners(variant), trained.winners(states))
    assert np.array_equal(
        trained.predict(codebook[0], [True, False]), trained.predict(codebook[0], [1, 0])
    )


@pytest.mark.parametrize(
    "actions",
    [
        [1.5],
        [0.0, 1.0],
        np.array([0.0, 1.0]),
        np.array([0, 1], dtype=np.float32),
        ["0"],
        [None],
        np.array([1 + 0j]),
    ],
)
def test_non_integer_actions_raise(trained: SapSom, actions: object) -> None:
    state = np.zeros(4)
    with pytest.raises(SapSomError, match="integer"):
        trained.predict(state, actions)  # type: ignore[arg-type]
    with pytest.raises(SapSomError, match="integer"):
        trained.predict_units(state, actions)  # type: ignore[arg-type]
    states = np.zeros((len(actions) + 1, 4))  # type: ignore[arg-type]
    with pytest.raises(SapSomError, match="integer"):
        trained.train_episode(states, actions)  # type: ignore[arg-type]
    assert trained.episodes_trained == 100


@pytest.mark.parametrize("action", [1.5, 1.0, np.float64(0.0), "1", None])
def test_non_integer_streamed_action_raises(action: object) -> None:
    model = SapSom(rows=4, cols=4)
    model.begin_episode(np.zeros(4))
    with pytest.raises(SapSomError, match="integer"):
        model.observe(action, np.zeros(4))  # type: ignore[arg-type]
    assert model.end_episode().transitions == 0


# ----------------------------------------------------------------------------- schedule


def test_exponential_schedule() -> None:
    values = exponential_schedule(8, 0.1, 1000)
    assert values.dtype == np.float64
    assert values.shape == (1000,)
    assert values[0] == 8.0
    assert values[500] == pytest.approx(math.sqrt(8 * 0.1), rel=1e-12)
    assert values[999] == pytest.approx(8 * (0.1 / 8) ** 0.999, rel=1e-12)
    assert values[999] > 0.1
    assert np.all(np.diff(values) < 0)
    expected = [8 * (0.1 / 8) ** (k / 1000) for k in range(1000)]
    assert values.tolist() == pytest.approx(expected, rel=1e-12)
    assert exponential_schedule(0.3, 0.01, 1).tolist() == [0.3]
    assert exponential_schedule(2.0, 2.0, 3).tolist() == [2.0, 2.0, 2.0]
    rising = exponential_schedule(1.0, 4.0, 2)
    assert rising.tolist() == pytest.approx([1.0, 2.0])


@pytest.mark.parametrize(
    ("start", "end", "episodes"),
    [
        (0.0, 0.1, 10),
        (8.0, 0.0, 10),
        (-1.0, 0.1, 10),
        (8.0, math.nan, 10),
        (math.inf, 1, 3),
        (8, 0.1, 0),
    ],
)
def test_exponential_schedule_rejects(start: float, end: float, episodes: int) -> None:
    with pytest.raises(SapSomError, match="schedule"):
        exponential_schedule(start, end, episodes)


# ----------------------------------------------------------------------------- integer ranges


@pytest.mark.parametrize(
    ("call", "needle"),
    [
        (lambda: exponential_schedule(8.0, 0.1, -1), "episodes"),
        (lambda: SapSom(rows=-1), "rows"),
        (lambda: SapSom(rows=6, cols=6).act(np.zeros(4), BALANCE, horizon=-1), "horizon"),
        (lambda: SapSom(rows=6, cols=6).act(np.zeros(4), BALANCE, horizon=2**70), "horizon"),
        (lambda: SapSom(rows=6, cols=6).control_cartpole(BALANCE, [0], max_steps=-1), "max_steps"),
        (lambda: SapSom(rows=6, cols=6).control_cartpole(BALANCE, [-1]), "seeds"),
    ],
    ids=["schedule-episodes", "rows", "horizon", "huge-horizon", "max_steps", "seeds"],
)
def test_out_of_range_integer_arguments_raise_sapsom_error(
    call: Callable[[], object], needle: str
) -> None:
    # A negative (or absurdly large) count is an invalid value like any other: it should
    # raise SapSomError (a ValueError) naming the argument, as horizon=0 does, not an
    # OverflowError from the conversion.
    with pytest.raises(SapSomError, match=needle):
        call()
