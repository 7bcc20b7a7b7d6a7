"""The planners and the recognition metric against brute-force numpy computations.

Each planner is recomputed here from the model's own arrays (codebook,
transitions, next-unit table) by the most direct method there is: enumeration of
every action sequence for the searches on the mode walk, and value iteration in
float64 to the fixed point for the expected-cost planner. Maps are small (4 x 4
and 5 x 4) so that enumeration stays cheap; training is short but real.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from sapsom_rs import CartPole, Goal, Planner, SapSom, SapSomError

BALANCE = Goal([0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 1.0])
RAW_TILT = Goal([0.0, 0.0, 0.1, 0.5], [0.0, 0.0, 1.0, 0.5], imprint=False)


def train(model: SapSom, episodes: int, seed: int) -> SapSom:
    """Random-push episodes of the native CartPole, learned jointly."""
    pole = CartPole(seed=seed)
    rng = np.random.default_rng(seed)
    for _ in range(episodes):
        states, actions = [pole.reset()], []
        while True:
            action = int(rng.integers(model.n_actions))
            obs, fell = pole.step(action % 2)
            states.append(obs)
            actions.append(action)
            if fell:
                break
        model.train_episode(np.array(states), np.array(actions))
    return model


@pytest.fixture(scope="module")
def model() -> SapSom:
    return train(SapSom(rows=4, cols=4, seed=3), 60, seed=1)


@pytest.fixture(scope="module")
def three_actions() -> SapSom:
    """Three actions (the third pushes like the first), some columns untrained."""
    return train(SapSom(rows=5, cols=4, n_actions=3, seed=5), 8, seed=2)


def unit_costs(model: SapSom, goal: Goal) -> tuple[np.ndarray, np.ndarray]:
    """The target planned for and ``c(s) = sum_i pi_i (w_s,i - g_i)^2``."""
    codebook = model.codebook.astype(np.float64)
    target = goal.target.astype(np.float64)
    if goal.imprint:
        target = codebook[model.winner(goal.target)]
    return target, ((codebook - target) ** 2 * goal.precision.astype(np.float64)).sum(axis=1)


def walk_table(model: SapSom) -> np.ndarray:
    """``next_a(s)``, with an untrained entry staying at ``s``."""
    table = model.next_units()
    stay = np.broadcast_to(np.arange(model.n_units), table.shape)
    return np.where(table < 0, stay, table)


def enumerate_best(
    model: SapSom, goal: Goal, horizon: int, score: str, discount: float = 1.0
) -> tuple[np.ndarray, np.ndarray]:
    """First action and cost from every unit, by trying every sequence in
    lexicographic order and keeping the first strictly better one."""
    _, costs = unit_costs(model, goal)
    table = walk_table(model)
    first = np.zeros(model.n_units, dtype=np.int64)
    best = np.full(model.n_units, np.inf)
    for s0 in range(model.n_units):
        for sequence in itertools.product(range(model.n_actions), repeat=horizon):
            s, total = s0, 0.0
            for k, a in enumerate(sequence):
                s = table[a, s]
                total += discount**k * costs[s]
            value = costs[s] if score == "final" else total
            if value < best[s0]:
                best[s0], first[s0] = value, sequence[0]
    return first, best


def chain(model: SapSom) -> np.ndarray:
    """``P[a, next, current]``: ``T_a`` clipped at zero, columns renormalised,
    an untrained column (``max < 1/(N-1)``) staying where it is."""
    t = model.transitions.astype(np.float64)
    n = model.n_units
    p = np.clip(t, 0.0, None)
    p /= p.sum(axis=1, keepdims=True)
    untrained = model.next_units() < 0
    for a, s in zip(*np.nonzero(untrained), strict=True):
        p[a, :, s] = 0.0
        p[a, s, s] = 1.0
    assert untrained.sum() == (t.max(axis=1) < 1 / (n - 1)).sum()
    return p


def value_iteration(
    model: SapSom, goal: Goal, discount: float, backups: int | None
) -> tuple[np.ndarray, np.ndarray]:
    """``Q[a, s]`` and ``V[s]`` in float64: ``backups`` backups from ``V = 0``,
    or to the fixed point (``1e-13``) without a count."""
    _, costs = unit_costs(model, goal)
    p = chain(model)
    v = np.zeros(model.n_units)
    k = 0
    while True:
        q = np.einsum("ajs,j->as", p, costs + discount * v)
        new = q.min(axis=0)
        k += 1
        done = k == backups if backups is not None else np.abs(new - v).max() < 1e-13
        v = new
        if done:
            return q, v


# ----------------------------------------------------------------------------- searches


@pytest.mark.parametrize("goal", [BALANCE, RAW_TILT], ids=["imprinted", "raw"])
@pytest.mark.parametrize("horizon", [1, 2, 4])
def test_search_is_exhaustive_enumeration_of_final_states(
    model: SapSom, goal: Goal, horizon: int
) -> None:
    planner = model.planner(goal, planner="search", horizon=horizon)
    first, best = enumerate_best(model, goal, horizon, "final")
    np.testing.assert_array_equal(planner.policy, first)
    np.testing.assert_allclose(planner.values, best, rtol=1e-12)
    target, costs = unit_costs(model, goal)
    np.testing.assert_allclose(planner.costs, costs, rtol=1e-12)
    np.testing.assert_allclose(planner.target, target)
    states = model.codebook
    np.testing.assert_array_equal(planner.act_batch(states), first[model.winners(states)])


@pytest.mark.parametrize("discount", [1.0, 0.7])
@pytest.mark.parametrize("horizon", [1, 3, 5])
def test_path_search_sums_the_cost_of_every_predicted_state(
    model: SapSom, horizon: int, discount: float
) -> None:
    planner = model.planner(BALANCE, planner="path", horizon=horizon, discount=discount)
    first, best = enumerate_best(model, BALANCE, horizon, "path", discount)
    np.testing.assert_array_equal(planner.policy, first)
    np.testing.assert_allclose(planner.values, best, rtol=1e-12)
    assert (planner.name, planner.horizon, planner.discount) == ("path", horizon, discount)


def test_searches_with_three_actions_and_untrained_columns(three_actions: SapSom) -> None:
    assert (three_actions.next_units() < 0).any(), "the fixture should keep untrained columns"
    for score, kwargs in (("final", {}), ("path", {"discount": 0.9})):
        name = "search" if score == "final" else "path"
        planner = three_actions.planner(BALANCE, planner=name, horizon=3, **kwargs)
        first, best = enumerate_best(three_actions, BALANCE, 3, score, kwargs.get("discount", 1))
        np.testing.assert_array_equal(planner.policy, first)
        np.testing.assert_allclose(planner.values, best, rtol=1e-12)


def test_the_plan_walks_the_planners_choices(model: SapSom) -> None:
    state = np.array([0.01, -0.1, 0.02, 0.2], dtype=np.float32)
    plan = model.planner(BALANCE, planner="path", horizon=4).plan(state)
    s = model.winner(state)
    table = walk_table(model)
    first, _ = enumerate_best(model, BALANCE, 4, "path")
    assert plan.start_unit == s
    assert plan.actions[0] == first[s]
    for a, unit in zip(plan.actions, plan.units, strict=True):
        s = table[a, s]
        assert unit == s
    np.testing.assert_array_equal(plan.states, model.codebook[plan.units])
    assert len(model.planner(BALANCE, planner="path", horizon=4).plan(state, steps=2).actions) == 2
    with pytest.raises(SapSomError, match=r"1\.\.=4 steps"):
        model.planner(BALANCE, planner="path", horizon=4).plan(state, steps=5)


# ----------------------------------------------------------------------------- value


@pytest.mark.parametrize("goal", [BALANCE, RAW_TILT], ids=["imprinted", "raw"])
@pytest.mark.parametrize("discount", [0.5, 0.95])
def test_value_iteration_reaches_the_fixed_point(
    model: SapSom, goal: Goal, discount: float
) -> None:
    planner = model.planner(goal, planner="value", discount=discount)
    q, v = value_iteration(model, goal, discount, None)
    # Converged to 1e-5 of the largest value, in float32 dot products.
    np.testing.assert_allclose(planner.values, v, rtol=2e-4, atol=2e-4 * v.max())
    np.testing.assert_allclose(planner.q_values, q, rtol=2e-4, atol=2e-4 * v.max())
    gap = np.abs(q[0] - q[1])
    clear = gap > 1e-3 * v.max()
    assert clear.sum() >= model.n_units // 2, "too few clear decisions to test"
    np.testing.assert_array_equal(planner.policy[clear], q.argmin(axis=0)[clear])
    assert 1 < planner.iterations < 10_000


@pytest.mark.parametrize("horizon", [1, 2, 7])
def test_finite_horizon_value_is_backward_induction(three_actions: SapSom, horizon: int) -> None:
    planner = three_actions.planner(BALANCE, planner="value", horizon=horizon, discount=1.0)
    q, v = value_iteration(three_actions, BALANCE, 1.0, horizon)
    np.testing.assert_allclose(planner.q_values, q, rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(planner.values, v, rtol=1e-5, atol=1e-7)
    clear = np.sort(q, axis=0)[1] - q.min(axis=0) > 1e-5 * (1 + v.max())
    np.testing.assert_array_equal(planner.policy[clear], q.argmin(axis=0)[clear])
    assert planner.iterations == horizon
    assert len(planner.plan(three_actions.codebook[0]).actions) == horizon


def test_value_plans_need_steps_without_a_horizon(model: SapSom) -> None:
    planner = model.planner(BALANCE, planner="value")
    with pytest.raises(SapSomError, match="give steps"):
        planner.plan(model.codebook[0])
    plan = planner.plan(model.codebook[0], steps=12)
    assert len(plan.actions) == 12
    assert plan.actions[0] == planner.policy[0]
    assert plan.cost == planner.values[0]


# ----------------------------------------------------------------------------- the API


def test_act_and_control_use_the_compiled_planner(model: SapSom) -> None:
    state = np.array([0.0, 0.1, -0.01, 0.1], dtype=np.float32)
    for kwargs in ({}, {"planner": "path", "horizon": 3}, {"planner": "value"}):
        planner = model.planner(BALANCE, **kwargs)
        assert isinstance(planner, Planner)
        assert model.act(state, BALANCE, **kwargs) == planner.act(state)
        assert model.plan(state, BALANCE, **kwargs, steps=1).actions[0] == planner.act(state)
        run = model.control_cartpole(BALANCE, [4, 5], max_steps=50, **kwargs)
        same = planner.control_cartpole([4, 5], max_steps=50)
        np.testing.assert_array_equal(run.actions, same.actions)
        # Each recorded action is the policy at the winner of the observation before it.
        obs = run.states[0, : run.steps[0]].astype(np.float32)
        np.testing.assert_array_equal(run.actions[0, : run.steps[0]], planner.act_batch(obs))
    assert model.act(state, BALANCE) == model.act(state, BALANCE, planner="search", horizon=1)


def test_a_planner_keeps_the_model_it_was_compiled_on() -> None:
    model = train(SapSom(rows=4, cols=4, seed=1), 20, seed=4)
    planner = model.planner(BALANCE, planner="value")
    policy, values = planner.policy.copy(), planner.values.copy()
    train(model, 20, seed=5)
    np.testing.assert_array_equal(planner.policy, policy)
    np.testing.assert_array_equal(planner.values, values)
    assert model.planner(BALANCE, planner="value") is not planner


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"planner": "greedy"}, 'planner must be "search", "path", "value", "lqr" or "mpc"'),
        ({"planner": "search", "discount": 0.9}, "takes no discount"),
        ({"planner": "path"}, "needs a horizon"),
        ({"planner": "path", "horizon": 0}, "horizon must be in 1..="),
        ({"planner": "path", "horizon": 2, "discount": 1.5}, r"discount must be in \(0, 1\]"),
        ({"planner": "value", "discount": 1.0}, "without a horizon"),
        ({"planner": "value", "discount": float("nan")}, "discount"),
        ({"planner": "value", "horizon": -1}, "horizon must be >= 0"),
    ],
)
def test_bad_planner_arguments_are_refused(
    model: SapSom, kwargs: dict[str, object], message: str
) -> None:
    with pytest.raises(SapSomError, match=message):
        model.planner(BALANCE, **kwargs)  # type: ignore[arg-type]
    with pytest.raises(SapSomError, match=message):
        model.act(model.codebook[0], BALANCE, **kwargs)  # type: ignore[arg-type]


# ----------------------------------------------------------------------------- metric


def weighted_winners(codebook: np.ndarray, states: np.ndarray, weights: np.ndarray) -> np.ndarray:
    d = (((states[:, None, :] - codebook[None, :, :]) ** 2) * weights).sum(axis=2)
    return d.argmin(axis=1)


def test_recognition_weights_define_the_winner_and_the_width() -> None:
    weights = np.array([0.0, 0.25, 1.0, 2.0])
    model = SapSom(rows=4, cols=4, seed=2, recognition_weights=weights)
    np.testing.assert_array_equal(model.recognition_weights, weights)
    rng = np.random.default_rng(0)
    states = rng.normal(0, 0.2, size=(200, 4)).astype(np.float32)
    codebook = model.codebook.astype(np.float64)
    np.testing.assert_array_equal(
        model.winners(states), weighted_winners(codebook, states, weights)
    )
    # x has weight 0: moving it changes nothing the map recognises.
    shifted = states.copy()
    shifted[:, 0] += 100.0
    np.testing.assert_array_equal(model.winners(shifted), model.winners(states))
    np.testing.assert_array_equal(
        model.recognition_density(shifted[0]), model.recognition_density(states[0])
    )
    distances = np.sqrt((((states[:, None, :] - codebook[None]) ** 2) * weights).sum(axis=2))
    assert model.quantization_error(states) == pytest.approx(distances.min(axis=1).mean(), 1e-5)


def test_weighted_learning_moves_every_component() -> None:
    weights = [0.0, 1.0, 1.0, 1.0]
    model = SapSom(rows=4, cols=4, seed=2, recognition_weights=weights)
    before = model.codebook
    state = np.array([3.0, 0.0, 0.0, 0.0], dtype=np.float32)
    winner = model.winner(state)
    model.pretrain_episode(state[None], sigma=1.0, eta=0.5)
    after = model.codebook
    assert after[winner, 0] == pytest.approx(before[winner, 0] + 0.5 * (3.0 - before[winner, 0]))


def test_unit_weights_are_the_papers_model_and_weights_survive_files(tmp_path: object) -> None:
    plain = SapSom(rows=4, cols=4, seed=2)
    ones = SapSom(rows=4, cols=4, seed=2, recognition_weights=[1, 1, 1, 1])
    assert ones.recognition_weights is None
    assert ones.to_bytes() == plain.to_bytes()
    weighted = train(SapSom(rows=4, cols=4, seed=2, recognition_weights=[0.1, 0.1, 1, 1]), 5, 0)
    loaded = SapSom.from_bytes(weighted.to_bytes())
    np.testing.assert_array_equal(loaded.recognition_weights, [0.1, 0.1, 1, 1])
    states = weighted.codebook + 0.01
    np.testing.assert_array_equal(loaded.winners(states), weighted.winners(states))


@pytest.mark.parametrize(
    ("weights", "message"),
    [
        ([1.0, 1.0, 1.0], "dim = 4 entries, got 3"),
        ([1.0, -1.0, 1.0, 1.0], "entry 1 is -1"),
        ([0, 0, 0, 0], "not all be 0"),
        ([[1.0, 1.0], [1.0, 1.0]], "1-d array"),
        (["a", "b", "c", "d"], "real numbers"),
    ],
)
def test_bad_recognition_weights_are_refused(weights: object, message: str) -> None:
    with pytest.raises(SapSomError, match=message):
        SapSom(rows=4, cols=4, recognition_weights=weights)  # type: ignore[arg-type]
