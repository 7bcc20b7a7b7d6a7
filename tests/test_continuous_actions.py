"""Continuous actions: the readout that takes the action as an input, and LQR
and iLQR on it, against numpy and scipy computations of the same rules."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import scipy.linalg
from sapsom_rs import ContinuousPlanner, Goal, SapSom, SapSomError
from sapsom_rs.agent import SapSomAgent
from sapsom_rs.env import GymnasiumEnvironment, Planning

#: ``x' = A x + B v``, exactly linear (a damped oscillator pushed by ``v``).
A = np.array([[1.0, 0.1], [-0.05, 0.98]])
B = np.array([[0.0], [0.1]])


def pendulum_step(x: np.ndarray, v: float) -> np.ndarray:
    """A pendulum pushed by a torque: not linear, so rollouts cross units
    whose local maps differ."""
    theta, omega = x
    omega = omega + 0.05 * (-9.8 * np.sin(theta) + 2.0 * v)
    return np.array([theta + 0.05 * omega, omega])


def trained(step, *, seed: int = 0, episodes: int = 300, length: int = 8) -> SapSom:
    """A 4 x 4 map (ridge 0) whose readout on ``(u, v)`` learned ``step`` from
    discrete actions and continuous ones in [-1, 1]."""
    model = SapSom(rows=4, cols=4, dim=2, n_actions=3, seed=seed, readout_ridge=0.0,
                   action_values=[-1.0, 0.0, 1.0])  # fmt: skip
    rng = np.random.default_rng(seed)
    for episode in range(episodes):
        x = rng.uniform(-1.0, 1.0, size=2)
        model.begin_episode(x.astype(np.float32))
        for _ in range(length):
            a = int(rng.integers(3))
            v = rng.uniform(-1.0, 1.0) if episode % 2 else model.action_values[a, 0]
            x = step(x, v)
            model.observe(a, x.astype(np.float32), action_input=[v])
        model.end_episode()
    return model


@pytest.fixture(scope="module")
def linear() -> SapSom:
    return trained(lambda x, v: A @ x + B[:, 0] * v)


@pytest.fixture(scope="module")
def pendulum() -> SapSom:
    return trained(pendulum_step, seed=3)


def test_the_readout_recovers_a_and_b_and_predicts_continuous_actions(linear: SapSom) -> None:
    for state in ([0.3, -0.2], [-0.6, 0.5]):
        lin = linear.linearise_input(state)
        assert lin["known"]
        np.testing.assert_allclose(lin["a"], A, atol=1e-3)
        np.testing.assert_allclose(lin["b"], B, atol=1e-3)
        np.testing.assert_allclose(lin["c"], 0.0, atol=1e-3)
    inputs = np.array([0.5, -1.0, 0.25])
    path = linear.predict_inputs([0.4, 0.1], inputs)
    x, expected = np.array([0.4, 0.1]), []
    for v in inputs:
        x = A @ x + B[:, 0] * v
        expected.append(x)
    np.testing.assert_allclose(path, expected, atol=1e-3)
    np.testing.assert_array_equal(linear.action_values, [[-1.0], [0.0], [1.0]])


def lqr_by_scipy(lin: dict, goal: np.ndarray, precision: np.ndarray, centre: np.ndarray,
                 beta: float, rho: float) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """``P`` and ``K`` of the affine, discounted LQR at the goal (the rule of
    :class:`ContinuousPlanner`), by scipy's Riccati solver."""
    a, b, c = lin["a"], lin["b"], lin["c"]
    d, m = b.shape
    drift = a @ goal + b @ centre + c - goal
    a_z = np.block([[a, drift[:, None]], [np.zeros((1, d)), np.ones((1, 1))]]) * np.sqrt(beta)
    b_z = np.vstack([b, np.zeros((1, m))]) * np.sqrt(beta)
    q = np.diag(np.append(precision, 0.0))
    r = rho * np.eye(m)
    p = scipy.linalg.solve_discrete_are(a_z, b_z, q, r)
    k = np.linalg.solve(r + b_z.T @ p @ b_z, b_z.T @ p @ a_z)
    return p, k


def test_lqr_solves_the_riccati_equation_scipy_solves_and_clips(pendulum: SapSom) -> None:
    goal = Goal(np.zeros(2), [1.0, 0.1], imprint=False)
    planner = pendulum.continuous_planner(goal, discount=0.95, action_cost=0.5)
    assert isinstance(planner, ContinuousPlanner)
    assert (planner.name, planner.discount, planner.action_cost) == ("lqr", 0.95, 0.5)
    lin = planner.linearisation()
    np.testing.assert_allclose(lin["a"], pendulum.linearise_input([0.0, 0.0])["a"])
    precision = np.asarray(goal.precision, dtype=np.float64)
    p, k = lqr_by_scipy(lin, np.zeros(2), precision, np.zeros(1), 0.95, 0.5)
    np.testing.assert_allclose(planner.cost_to_go, p, rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(planner.gain, k, rtol=1e-7, atol=1e-9)
    low, high = planner.bounds
    np.testing.assert_array_equal(low, [-1.0])
    np.testing.assert_array_equal(high, [1.0])
    for state in ([0.05, -0.1], [0.8, 2.0], [-0.9, -1.5]):
        z = np.append(np.float32(state).astype(np.float64), 1.0)
        expected = np.clip(-k @ z, -1.0, 1.0)
        np.testing.assert_allclose(planner.act(state), expected, rtol=1e-9, atol=1e-12)
    # A strong push is clipped to the box, and its nearest discrete action follows.
    far = [3.0, 8.0]
    assert -k @ np.append(far, 1.0) < -1.0
    assert planner.act(far)[0] == -1.0
    assert planner.act_discrete(far) == 0


def test_bounds_clamp_actions_to_a_box_other_than_the_action_values(
    pendulum: SapSom,
) -> None:
    """With ``bounds`` LQR pushes what its gain asks for up to the given box
    (the same gain), and iLQR's plan stays inside it."""
    goal = Goal(np.zeros(2), [1.0, 0.1], imprint=False)
    narrow = pendulum.continuous_planner(goal, discount=0.95, action_cost=0.5)
    wide = pendulum.continuous_planner(goal, discount=0.95, action_cost=0.5, bounds=([-4], [4]))
    np.testing.assert_array_equal(wide.gain, narrow.gain)
    np.testing.assert_array_equal(wide.bounds[0], [-4.0])
    np.testing.assert_array_equal(wide.bounds[1], [4.0])
    far = [3.0, 6.0]
    pushed = -narrow.gain @ np.append(np.float32(far).astype(np.float64), 1.0)
    assert -4.0 < pushed[0] < -1.0
    np.testing.assert_allclose(wide.act(far), pushed, rtol=1e-9)
    assert narrow.act(far)[0] == -1.0
    ilqr = pendulum.continuous_planner(goal, planner="ilqr", horizon=5, bounds=([-0.5], [0.2]))
    plan, _ = ilqr.plan(far, steps=5)
    assert np.all((plan >= -0.5) & (plan <= 0.2))
    for bounds, needle in (
        (([-1, -1], [1, 1]), "1 entries"),
        (([1.0], [-1.0]), "low <= high"),
        (([float("nan")], [1.0]), "finite"),
        ((["a"], [1.0]), "real numbers"),
    ):
        with pytest.raises(SapSomError, match=needle):
            pendulum.continuous_planner(goal, bounds=bounds)


def test_a_box_environment_clamps_planned_actions_to_its_space() -> None:
    """An agent explores with small torques but controls with the whole space:
    :meth:`Planning.continuous_settings` with the environment gives its box."""
    agent = SapSomAgent(
        env_id="Pendulum-v1", rows=3, cols=3, actions=[-0.5, 0.0, 0.5], exploration_steps=20
    )
    agent.pretrain(2).learn(3)
    env = agent.env
    assert isinstance(env, GymnasiumEnvironment)
    settings = Planning("lqr", continuous=True).continuous_settings(env)
    np.testing.assert_array_equal(settings["bounds"][0], [-2.0])
    np.testing.assert_array_equal(settings["bounds"][1], [2.0])
    assert "bounds" not in Planning("lqr", continuous=True).continuous_settings()
    goal = Goal([1.0, 0.0, 0.0], [1.0, 1.0, 0.1], imprint=False)
    planner = agent.model.continuous_planner(goal, **settings)
    np.testing.assert_array_equal(planner.bounds[1], [2.0])


def ilqr_by_numpy(model: SapSom, planner: ContinuousPlanner, goal: Goal, u0: np.ndarray,
                  horizon: int, iterations: int) -> tuple[np.ndarray, float]:  # fmt: skip
    """iLQR as :class:`ContinuousPlanner` documents it, in numpy: the
    model's linearisations along the rollout, its predictions for the
    forward passes, LQR's ``P`` (from scipy) as the terminal cost."""
    beta, rho = planner.discount, planner.action_cost
    target = np.asarray(goal.target, dtype=np.float64)
    precision = np.asarray(goal.precision, dtype=np.float64)
    low, high = planner.bounds
    centre = model.action_values.mean(axis=0)
    p, k_lqr = lqr_by_scipy(planner.linearisation(), target, precision, centre, beta, rho)
    d, m = len(target), len(centre)

    def z(x: np.ndarray) -> np.ndarray:
        return np.append(x - target, 1.0)

    def step(x: np.ndarray, v: np.ndarray) -> np.ndarray:
        return model.predict_inputs(x.astype(np.float32), v[None, :])[0].astype(np.float64)

    def rollout(actions: list[np.ndarray]) -> tuple[list[np.ndarray], float]:
        states, cost = [u0], 0.0
        for t, v in enumerate(actions):
            e, w = states[-1] - target, v - centre
            cost += beta**t * (e @ (precision * e) + rho * w @ w)
            states.append(step(states[-1], v))
        cost += beta**horizon * z(states[-1]) @ p @ z(states[-1])
        return states, cost

    actions, x = [], u0
    for _ in range(horizon):
        v = np.clip(centre - k_lqr @ z(x), low, high)
        x = step(x, v)
        actions.append(v)
    states, cost = rollout(actions)
    for _ in range(iterations):
        v_x = 2 * beta**horizon * (p[:d, :d] @ (states[-1] - target) + p[:d, d])
        v_xx = 2 * beta**horizon * p[:d, :d]
        ks, kk = [None] * horizon, [None] * horizon
        for t in reversed(range(horizon)):
            lin = model.linearise_input(states[t].astype(np.float32))
            a, b = lin["a"], lin["b"]
            wt = beta**t
            q_x = 2 * wt * precision * (states[t] - target) + a.T @ v_x
            q_v = 2 * wt * rho * (actions[t] - centre) + b.T @ v_x
            q_xx = 2 * wt * np.diag(precision) + a.T @ v_xx @ a
            q_vv = 2 * wt * rho * np.eye(m) + b.T @ v_xx @ b
            q_vx = b.T @ v_xx @ a
            ks[t] = -np.linalg.solve(q_vv, q_v)
            kk[t] = -np.linalg.solve(q_vv, q_vx)
            v_x = q_x + kk[t].T @ q_vv @ ks[t] + kk[t].T @ q_v + q_vx.T @ ks[t]
            v_xx = q_xx + kk[t].T @ q_vv @ kk[t] + kk[t].T @ q_vx + q_vx.T @ kk[t]
            v_xx = (v_xx + v_xx.T) / 2
        alpha, accepted = 1.0, None
        for _ in range(10):
            trial, x = [], u0
            for t in range(horizon):
                v = np.clip(actions[t] + alpha * ks[t] + kk[t] @ (x - states[t]), low, high)
                x = step(x, v)
                trial.append(v)
            trial_states, trial_cost = rollout(trial)
            if trial_cost < cost:
                accepted = (trial, trial_states, trial_cost)
                break
            alpha /= 2
        if accepted is None:
            break
        gain = cost - accepted[2]
        actions, states, cost = accepted
        if gain <= 1e-9 * abs(cost):
            break
    return np.array(actions), cost


@pytest.mark.parametrize("start", [[1.2, 0.0], [-0.7, 1.5], [0.3, -2.0]])
def test_ilqr_plans_what_numpy_ilqr_plans(pendulum: SapSom, start: list[float]) -> None:
    goal = Goal(np.zeros(2), [1.0, 0.1], imprint=False)
    planner = pendulum.continuous_planner(goal, planner="ilqr", horizon=12, iterations=8)
    assert (planner.name, planner.horizon, planner.iterations) == ("ilqr", 12, 8)
    u0 = np.float32(start).astype(np.float64)
    expected, expected_cost = ilqr_by_numpy(pendulum, planner, goal, u0, 12, 8)
    actions, cost = planner.plan(start)
    assert actions.shape == (12, 1)
    np.testing.assert_allclose(actions, expected, rtol=1e-5, atol=1e-6)
    assert cost == pytest.approx(expected_cost, rel=1e-6)
    np.testing.assert_allclose(planner.act(start), expected[0], rtol=1e-5, atol=1e-6)
    # iLQR improves on LQR's own rollout, and stays inside the box.
    _, lqr_cost = pendulum.continuous_planner(goal).plan(start, steps=12)
    assert cost <= lqr_cost
    assert np.all(np.abs(actions) <= 1.0)


def test_ilqr_brings_the_pendulum_to_the_goal(pendulum: SapSom) -> None:
    """Closed loop on the true pendulum: iLQR's actions, replanned each step,
    bring it from 0.8 rad near upright-at-rest (the goal at 0)."""
    goal = Goal(np.zeros(2), [1.0, 0.1], imprint=False)
    planner = pendulum.continuous_planner(goal, planner="ilqr", horizon=10)
    x = np.array([0.8, 0.0])
    for _ in range(60):
        x = pendulum_step(x, float(planner.act(x.astype(np.float32))[0]))
    assert abs(x[0]) < 0.05, x
    assert abs(x[1]) < 0.2, x


def test_models_files_keep_the_action_values_and_their_readout(pendulum: SapSom, tmp_path) -> None:
    path = tmp_path / "model.safetensors"
    pendulum.save(path)
    loaded = SapSom.load(path)
    np.testing.assert_array_equal(loaded.action_values, pendulum.action_values)
    goal = Goal(np.zeros(2), [1.0, 0.1], imprint=False)
    for model in (pendulum, loaded):
        lin = model.linearise_input([0.2, -0.3])
        assert lin["b"].shape == (2, 1)
    np.testing.assert_array_equal(
        loaded.continuous_planner(goal, planner="ilqr").act([0.5, 0.5]),
        pendulum.continuous_planner(goal, planner="ilqr").act([0.5, 0.5]),
    )
    assert SapSom(n_actions=2).action_values is None


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"action_values": [1.0, float("nan")]}, "finite"),
        ({"action_values": [[1.0, 2.0, 3.0]]}, "rows"),
        ({"action_values": [[[1.0]], [[2.0]]]}, "1-d array"),
        ({"action_values": [1.0, 2.0], "learn_readouts": False}, "learn_readouts"),
    ],
)
def test_bad_action_values_are_refused(kwargs: dict, needle: str) -> None:
    with pytest.raises(SapSomError, match=needle):
        SapSom(n_actions=2, **kwargs)


def test_continuous_calls_on_bad_input_raise_clear_errors(pendulum: SapSom) -> None:
    plain = SapSom(rows=2, cols=2, dim=2, n_actions=2)
    goal = Goal(np.zeros(2), [1.0, 1.0], imprint=False)
    plain.begin_episode([0.0, 0.0])
    with pytest.raises(SapSomError, match="no action values"):
        plain.observe(0, [0.1, 0.0], action_input=[0.5])
    with pytest.raises(SapSomError, match="no action values"):
        plain.continuous_planner(goal)
    with pytest.raises(SapSomError, match="no action values"):
        plain.linearise_input([0.0, 0.0])
    with pytest.raises(SapSomError, match="components"):
        pendulum.predict_inputs([0.0, 0.0], np.zeros((3, 2)))
    with pytest.raises(SapSomError, match="finite"):
        pendulum.predict_inputs([0.0, 0.0], [float("inf")])
    with pytest.raises(SapSomError, match="lqr"):
        pendulum.continuous_planner(goal, planner="mpc")
    with pytest.raises(SapSomError, match="no horizon"):
        pendulum.continuous_planner(goal, horizon=3)
    with pytest.raises(SapSomError, match="horizon"):
        pendulum.continuous_planner(goal, planner="ilqr", horizon=0)
    with pytest.raises(SapSomError, match="discount"):
        pendulum.continuous_planner(goal, discount=1.5)
    with pytest.raises(SapSomError, match="names units"):
        pendulum.continuous_planner(goal, readout="mode")
    for readout in ("displacement", "displacement_density"):
        with pytest.raises(SapSomError, match="input matrix"):
            pendulum.continuous_planner(goal, readout=readout)
    planner = pendulum.continuous_planner(goal)
    with pytest.raises(SapSomError, match="state"):
        planner.act([0.0, 0.0, 0.0])
    with pytest.raises(SapSomError, match="steps"):
        planner.plan([0.0, 0.0], steps=0)


def one_input_on_the_right(*, varied_on_the_left: bool = True) -> SapSom:
    """A 1 x 2 map held still at (-1, 0) and (1, 0) (learning rate 0, a
    width too narrow for one unit's readout to learn from the other's
    transitions) that learned the linear system: the right unit's
    transitions all took the middle action (v = 0); the left unit's took
    every action and inputs in [-1, 1] (or, without ``varied_on_the_left``,
    the middle action too)."""
    model = SapSom(rows=1, cols=2, dim=2, n_actions=3, seed=0, readout_ridge=0.0,
                   action_values=[-1.0, 0.0, 1.0], sigma0=0.1, sigma_min=0.1,
                   som_learning_rate=0.0)  # fmt: skip
    model.codebook = [[-1.0, 0.0], [1.0, 0.0]]
    rng = np.random.default_rng(0)
    for episode in range(200):
        right = episode % 2 == 1
        x = rng.normal([1.0 if right else -1.0, 0.0], 0.3)
        varied = varied_on_the_left and not right
        a = int(rng.integers(3)) if varied else 1
        v = rng.uniform(-1.0, 1.0) if varied else 0.0
        model.begin_episode(x.astype(np.float32))
        model.observe(a, (A @ x + B[:, 0] * v).astype(np.float32), action_input=[v])
        model.end_episode()
    return model


def test_lqr_linearises_at_the_nearest_unit_that_moves_with_the_action() -> None:
    """At a goal whose unit has data but no input matrix (its transitions all
    took one action), LQR on that unit would never act: it takes the map of
    the nearest unit whose readout moves the state with the action."""
    model = one_input_on_the_right()
    right, left = model.linearise_input([1.0, 0.0]), model.linearise_input([-1.0, 0.0])
    assert right["known"], "the goal's unit must have data"
    assert not right["b"].any(), "the goal's unit must have no B"
    np.testing.assert_allclose(left["b"], B, atol=1e-6)
    planner = model.continuous_planner(Goal([1.0, 0.0], [1.0, 1.0], imprint=False))
    at_goal = planner.linearisation()
    for key in ("a", "b", "c"):
        np.testing.assert_array_equal(at_goal[key], left[key])
    reference = model.continuous_planner(Goal([-1.0, 0.0], [1.0, 1.0], imprint=False))
    # The same map at both goals: the same feedback on the error (the drift
    # moves only the constant's column).
    assert np.abs(planner.gain[:, :2]).max() > 0.1
    np.testing.assert_allclose(planner.gain[:, :2], reference.gain[:, :2], rtol=1e-9)


def test_a_readout_that_never_saw_the_action_vary_is_refused() -> None:
    model = one_input_on_the_right(varied_on_the_left=False)
    assert not model.linearise_input([-1.0, 0.0])["b"].any()
    with pytest.raises(SapSomError, match="moves the state with the action"):
        model.continuous_planner(Goal([1.0, 0.0], [1.0, 1.0], imprint=False))


def test_an_agent_on_a_box_space_learns_its_action_values_and_controls_continuously() -> None:
    """Pendulum's torques reach the planner as inputs and the environment as
    continuous actions, recorded beside the nearest model action; control
    with learning streams them into the readout on (u, v)."""
    agent = SapSomAgent(
        env_id="Pendulum-v1", rows=4, cols=4, actions=[-2.0, 0.0, 2.0], exploration_steps=30
    )
    np.testing.assert_array_equal(agent.model.action_values, [[-2.0], [0.0], [2.0]])
    agent.pretrain(2).learn(4)
    goal = Goal([1.0, 0.0, 0.0], [1.0, 1.0, 0.1], imprint=False)
    planning = Planning("ilqr", horizon=4, iterations=3)
    (episode,) = agent.control(goal, [7], planning=planning, max_steps=12)
    assert episode.inputs is not None
    assert episode.inputs.shape == (12, 1)
    assert np.all(np.abs(episode.inputs) <= 2.0)
    nearest = np.abs(agent.model.action_values[:, 0][None, :] - episode.inputs).argmin(axis=1)
    np.testing.assert_array_equal(episode.actions, nearest)
    before = agent.model.transitions_trained
    agent.control(goal, [8], planning=replace(planning, continuous=True, planner="lqr",
                                              horizon=None, iterations=None),
                  max_steps=5, learn=True)  # fmt: skip
    assert agent.model.transitions_trained == before + 5
    torque = agent.predict(episode.states[0], goal, planning=planning)
    assert isinstance(torque, np.ndarray)
    assert torque.shape == (1,)
    with pytest.raises(SapSomError, match="babbling"):
        agent.babble(10, lambda _: goal, planning=planning)
    with pytest.raises(SapSomError, match="continuous"):
        Planning("ilqr").as_dict()
    with pytest.raises(SapSomError, match="'lqr' or 'ilqr'"):
        Planning("mpc", continuous=True).continuous_settings()


def test_continuous_planning_on_a_discrete_space_takes_the_nearest_action() -> None:
    """CartPole has no Box space: a model given action values (the force of
    each push) is controlled by the action nearest the planned force."""
    agent = SapSomAgent(rows=4, cols=4, action_values=[-10.0, 10.0], backend="native")
    agent.pretrain(2).learn(6)
    goal = Goal([0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 1.0], imprint=False)
    (episode,) = agent.control(goal, [3], planning=Planning("lqr", continuous=True), max_steps=20)
    assert episode.inputs is None
    assert set(episode.actions.tolist()) <= {0, 1}
    assert episode.steps >= 1


def test_action_values_add_a_readout_and_change_nothing_else() -> None:
    """The same episodes learned with and without action values: the map, the
    transitions and the per-action readouts are bit for bit the same."""
    rng = np.random.default_rng(4)
    plain = SapSom(rows=4, cols=4, dim=2, n_actions=3, seed=2)
    valued = SapSom(rows=4, cols=4, dim=2, n_actions=3, seed=2, action_values=[-1.0, 0.0, 1.0])
    for _ in range(20):
        actions = rng.integers(3, size=10)
        states = [rng.uniform(-1, 1, size=2)]
        for a in actions:
            states.append(pendulum_step(states[-1], float(a) - 1.0))
        episode = np.asarray(states, np.float32)
        plain.train_episode(episode, actions)
        valued.train_episode(episode, actions)
    np.testing.assert_array_equal(plain.codebook, valued.codebook)
    np.testing.assert_array_equal(plain.transitions, valued.transitions)
    for name, values in plain.readout_stats.items():
        np.testing.assert_array_equal(values, valued.readout_stats[name])
    assert valued.linearise_input([0.0, 0.0])["known"]
