"""Control on the continuous model (the local linear readout) against float64
numpy and scipy computations: the linearisation against the readout's own
arrays and predictions, LQR's Riccati solution against
``scipy.linalg.solve_discrete_are``, its decisions against the quadratic form,
and the model-predictive search against enumeration of every sequence on
short horizons. Maps are small and training is short but real.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import scipy.linalg
from sapsom_rs import CartPole, Goal, SapSom, SapSomError
from test_core_api import random_episodes

UPRIGHT = Goal([0.0, 0.0, 0.0, 0.0], [1.0, 1.0, 100.0, 1.0], imprint=False)
TILT = Goal([0.0, 0.0, 0.05, 0.2], [0.0, 0.0, 100.0, 1.0], imprint=False)


def train(model: SapSom, episodes: int, seed: int) -> SapSom:
    """Random-push episodes of the native CartPole, learned jointly, each
    ended as terminated (the pole fell)."""
    for states, actions in random_episodes(episodes, seed):
        model.train_episode(states, actions, terminated=True)
    return model


@pytest.fixture(scope="module")
def model() -> SapSom:
    return train(
        SapSom(rows=6, cols=6, seed=4, readout_ridge=1e-6, learn_termination=True), 40, seed=2
    )


def start_states(n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(-0.05, 0.05, size=(n, 4)).astype(np.float32)


# -- the local linear model ------------------------------------------------------------


def test_the_linearisation_is_the_winners_local_map(model: SapSom) -> None:
    maps = model.local_maps()
    for u in start_states(5):
        s = model.winner(u)
        lin = model.linearise(u)
        for a in range(2):
            jac = maps["jacobian"][a, s].astype(np.float64)
            np.testing.assert_allclose(lin["a"][a], np.eye(4) + jac, atol=1e-7)
            c = maps["offset"][a, s] - jac @ maps["anchor"][a, s].astype(np.float64)
            np.testing.assert_allclose(lin["c"][a], c, atol=1e-7)
        assert lin["known"].all()


@pytest.mark.parametrize("readout", ["local_linear", "local_linear_density", "displacement"])
def test_the_linearisation_predicts_what_the_readout_predicts(model: SapSom, readout: str) -> None:
    for u in start_states(5, seed=1):
        lin = model.linearise(u, readout=readout)
        for a in range(2):
            predicted = model.predict(u, [a], readout=readout)[0]
            np.testing.assert_allclose(
                lin["a"][a] @ u.astype(np.float64) + lin["c"][a], predicted, atol=1e-6
            )


def test_readouts_without_a_linearisation_are_refused(model: SapSom) -> None:
    with pytest.raises(SapSomError, match="no linearisation"):
        model.linearise(np.zeros(4), readout="mode")
    with pytest.raises(SapSomError, match="learn_readouts"):
        SapSom(rows=3, cols=3, learn_readouts=False).linearise(np.zeros(4))


# -- LQR ----------------------------------------------------------------------------------


def relaxed_riccati(model: SapSom, goal: Goal, discount: float, action_cost: float) -> np.ndarray:
    """P of the relaxed, affine, discounted LQR at the goal, by scipy."""
    g = goal.target.astype(np.float64)
    lin = model.linearise(goal.target)
    effects = np.stack([lin["a"][a] @ g + lin["c"][a] for a in range(model.n_actions)], axis=1)
    mean = effects.mean(axis=1)
    a_bar = lin["a"].mean(axis=0)
    b = effects - mean[:, None]
    d, k = 4, model.n_actions
    a_z = np.zeros((d + 1, d + 1))
    a_z[:d, :d], a_z[:d, d], a_z[d, d] = a_bar, mean - g, 1.0
    b_z = np.zeros((d + 1, k))
    b_z[:d] = b
    q = np.diag([*goal.precision.astype(np.float64), 0.0])
    root = np.sqrt(discount)
    return scipy.linalg.solve_discrete_are(root * a_z, root * b_z, q, action_cost * np.eye(k))


def quadratic(p: np.ndarray, u: np.ndarray, g: np.ndarray) -> float:
    z = np.append(u.astype(np.float64) - g, 1.0)
    return float(z @ p @ z)


@pytest.mark.parametrize(
    ("goal", "discount", "action_cost"), [(UPRIGHT, 0.99, 0.1), (TILT, 0.9, 0.01)]
)
def test_lqr_solves_the_riccati_equation_as_scipy_does(
    model: SapSom, goal: Goal, discount: float, action_cost: float
) -> None:
    planner = model.planner(goal, planner="lqr", discount=discount, action_cost=action_cost)
    assert (planner.name, planner.readout) == ("lqr", "local_linear")
    assert (planner.discount, planner.action_cost, planner.horizon) == (
        discount,
        action_cost,
        None,
    )
    want = relaxed_riccati(model, goal, discount, action_cost)
    got = planner.cost_to_go["p"]
    np.testing.assert_allclose(got, want, rtol=1e-7, atol=1e-9 * np.abs(want).max())


def test_an_lqr_decision_minimises_the_cost_to_go_of_the_next_state(model: SapSom) -> None:
    planner = model.planner(TILT, planner="lqr")
    p, g = planner.cost_to_go["p"], TILT.target.astype(np.float64)
    states = start_states(40, seed=3)
    chosen = planner.act_batch(states)
    for u, action in zip(states, chosen, strict=True):
        lin = model.linearise(u)
        costs = [quadratic(p, lin["a"][a] @ u + lin["c"][a], g) for a in range(2)]
        assert action == int(np.argmin(costs))
        assert planner.act(u) == action
    # The tables hold the same decision at each unit's codebook vector.
    np.testing.assert_array_equal(planner.policy, planner.act_batch(model.codebook))


def test_an_lqr_plan_rolls_its_decisions_out_on_the_readout(model: SapSom) -> None:
    planner = model.planner(TILT, planner="lqr")
    u = start_states(1, seed=11)[0]
    plan = planner.plan(u, steps=6)
    assert len(plan.actions) == 6
    state = u
    for action, predicted in zip(plan.actions, plan.states, strict=True):
        assert action == planner.act(state)
        np.testing.assert_array_equal(
            predicted, model.predict(state, [action], readout="local_linear")[0]
        )
        state = predicted
    g = TILT.target.astype(np.float64)
    assert plan.cost == pytest.approx(quadratic(planner.cost_to_go["p"], u, g), rel=1e-9)
    with pytest.raises(SapSomError, match="give steps"):
        planner.plan(u)


def test_lqr_balances_the_native_cartpole_from_a_few_hundred_steps(model: SapSom) -> None:
    run = model.control_cartpole(UPRIGHT, seeds=range(5), planner="lqr", max_steps=3000)
    assert (run.steps == 3000).all(), run.steps
    assert np.nanmax(np.abs(run.states[:, :, 0])) < 1.0


# -- model-predictive control -----------------------------------------------------------


def sequence_cost(
    model: SapSom, planner, u: np.ndarray, actions: tuple[int, ...], at_end: str
) -> float:
    """J of the module documentation of the model-predictive planner."""
    goal, beta = planner.goal, planner.discount
    g, pi = goal.target.astype(np.float64), goal.precision.astype(np.float64)
    p = planner.cost_to_go["p"]
    chain_values = None
    if planner.terminal == "value":
        chain_values = model.planner(goal, planner="value", discount=beta).values
    tau = model.ends.astype(np.float64)
    scale = 1.0 / (1.0 - beta) if at_end == "stay" else 1.0
    states = model.predict(u, list(actions), readout="local_linear")
    cost, alive, weight = 0.0, 1.0, 1.0
    for k, state in enumerate(states):
        here = float((pi * (state.astype(np.float64) - g) ** 2).sum())
        on = here
        if k + 1 == len(actions):
            on = (
                quadratic(p, state, g)
                if chain_values is None
                else here + beta * chain_values[model.winner(state)]
            )
        t = tau[model.winner(state)]
        cost += weight * alive * ((1.0 - t) * on + t * here * scale)
        alive *= 1.0 - t
        weight *= beta
    return cost


@pytest.mark.parametrize(
    ("horizon", "at_end", "terminal"),
    [(2, "stay", "lqr"), (4, "stop", "lqr"), (3, "stay", "value"), (4, "stop", "value")],
)
def test_the_sampler_finds_the_best_sequence_of_short_horizons(
    model: SapSom, horizon: int, at_end: str, terminal: str
) -> None:
    goal = Goal(TILT.target, TILT.precision, imprint=False, at_end=at_end)
    planner = model.planner(
        goal, planner="mpc", horizon=horizon, samples=256, terminal=terminal, discount=0.95
    )
    assert planner.terminal == terminal
    for u in start_states(4, seed=5):
        costs = {
            seq: sequence_cost(model, planner, u, seq, at_end)
            for seq in itertools.product(range(2), repeat=horizon)
        }
        plan = planner.plan(u)
        best = min(costs.values())
        assert plan.cost == pytest.approx(best, rel=1e-9)
        assert plan.cost == pytest.approx(costs[tuple(plan.actions)], rel=1e-9)
        np.testing.assert_allclose(
            plan.states, model.predict(u, plan.actions, readout="local_linear"), atol=0
        )
        assert planner.act(u) == plan.actions[0]


def test_one_step_mpc_without_ends_is_lqr() -> None:
    model = train(SapSom(rows=5, cols=5, seed=8, readout_ridge=1e-6), 30, seed=4)
    mpc = model.planner(TILT, planner="mpc", horizon=1, samples=8)
    lqr = model.planner(TILT, planner="lqr")
    states = start_states(30, seed=6)
    np.testing.assert_array_equal(mpc.act_batch(states), lqr.act_batch(states))


def test_mpc_decisions_are_repeatable_and_batched_as_single(model: SapSom) -> None:
    planner = model.planner(UPRIGHT, planner="mpc", horizon=6, samples=16)
    states = start_states(10, seed=7)
    batch = planner.act_batch(states)
    assert [planner.act(u) for u in states] == batch.tolist()
    again = model.planner(UPRIGHT, planner="mpc", horizon=6, samples=16)
    np.testing.assert_array_equal(again.act_batch(states), batch)


# -- arguments and files -------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(planner="lqr", readout="mode"), "continuous readout"),
        (dict(planner="mpc", readout="mode"), "continuous readout"),
        (dict(planner="lqr", horizon=3), "takes no horizon"),
        (dict(planner="lqr", action_cost=0.0), "action_cost must be positive"),
        (dict(planner="lqr", action_cost=float("nan")), "action_cost must be positive"),
        (dict(planner="lqr", discount=1.5), "discount"),
        (dict(planner="mpc", samples=0), "samples must be in"),
        (dict(planner="mpc", horizon=0), "horizon must be in"),
        (dict(planner="mpc", horizon=1000, samples=4096), "at most 1048576 rollout steps"),
        (dict(planner="value", action_cost=0.1), "only the lqr or mpc planner"),
        (dict(planner="lqr", samples=4), "only the mpc planner"),
        (dict(planner="lqr", terminal="value"), "only the mpc planner"),
        (dict(planner="mpc", terminal="chain"), 'terminal must be "lqr" or "value"'),
        (dict(planner="mpc", terminal="value", discount=1.0), "without a horizon"),
        (dict(planner="greedy"), '"lqr" or "mpc"'),
    ],
)
def test_bad_planner_arguments_are_refused(model: SapSom, kwargs: dict, message: str) -> None:
    with pytest.raises(SapSomError, match=message):
        model.planner(UPRIGHT, **kwargs)


def test_a_model_without_data_for_an_action_is_refused() -> None:
    model = SapSom(rows=3, cols=3, seed=1)
    with pytest.raises(SapSomError, match="no data for action 0"):
        model.planner(UPRIGHT, planner="lqr")


def test_an_action_unknown_at_the_goal_is_linearised_at_the_nearest_unit_with_data() -> None:
    # A third action pushing right, taken only while the pole leans left: the
    # units of a right-leaning goal have no data for it.
    model = SapSom(
        rows=8,
        cols=8,
        n_actions=3,
        seed=2,
        sigma0=0.5,
        sigma_min=0.5,
        recognition_weights=[1e-4, 1e-4, 100.0, 1.0],
    )
    pole = CartPole(seed=5)
    rng = np.random.default_rng(5)
    for _ in range(40):
        states, actions = [pole.reset()], []
        while True:
            action = int(rng.integers(2))
            if action == 1 and states[-1][2] < -0.15:
                action = 2
            obs, fell = pole.step(min(action, 1))
            states.append(obs)
            actions.append(action)
            if fell:
                break
        model.train_episode(np.array(states), np.array(actions))
    goal = Goal([0.0, 0.0, 0.15, 0.0], [0.0, 0.0, 100.0, 1.0], imprint=False)
    assert model.linearise(goal.target)["known"].tolist() == [True, True, False]
    maps = model.local_maps()
    known = np.flatnonzero(maps["known"][2])
    distances = ((model.codebook[known] - goal.target) ** 2 * model.recognition_weights).sum(axis=1)
    s = known[np.argmin(distances)]
    jac = maps["jacobian"][2, s].astype(np.float64)
    at_goal = model.planner(goal, planner="lqr").cost_to_go
    np.testing.assert_allclose(at_goal["a"][2], np.eye(4) + jac, atol=1e-7)
    assert at_goal["known"].all()


def test_the_sampling_planner_refuses_a_policy_file(model: SapSom, tmp_path) -> None:
    with pytest.raises(SapSomError, match="samples action sequences"):
        model.planner(UPRIGHT, planner="mpc").save_policy(tmp_path / "p.sapsom-policy")
    assert not (tmp_path / "p.sapsom-policy").exists()


def test_a_loaded_model_plans_as_the_saved_one(model: SapSom, tmp_path) -> None:
    path = tmp_path / "model.safetensors"
    model.save(path)
    loaded = SapSom.load(path)
    states = start_states(20, seed=9)
    for kwargs in (dict(planner="lqr"), dict(planner="mpc", horizon=5, samples=8)):
        np.testing.assert_array_equal(
            loaded.planner(TILT, **kwargs).act_batch(states),
            model.planner(TILT, **kwargs).act_batch(states),
        )
