"""Parity of the native CartPole (``sapsom_rs.CartPole``) with gymnasium's CartPole-v1.

SPEC section 2: the native port computes in float64 in gymnasium's order of operations,
so from the same state and the same actions both must produce bit-identical float64
states, bit-identical float32 observations and identical termination flags. The same must
hold for the episodes ``SapSom.control_cartpole`` runs natively: replayed on gymnasium,
step by step, they give the same states, and every recorded action is what ``act`` picks
on that step's observation.

Gymnasium is always used unwrapped (no time limit, no passive checker) and never stepped
after it reported termination, so it issues no warnings.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import gymnasium
import numpy as np
import pytest
import sapsom_rs
from sapsom_rs import CartPole, Goal, SapSom, SapSomError

X_THRESHOLD = 2.4
THETA_THRESHOLD = 12 * 2 * math.pi / 360  # 0.20943951023931953
MAX_STEPS = 500
BALANCE = Goal([0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 1.0])


@pytest.fixture
def env() -> Iterator[gymnasium.Env]:
    environment = gymnasium.make("CartPole-v1").unwrapped
    yield environment
    environment.close()


def gym_state(env: gymnasium.Env) -> np.ndarray:
    return np.asarray(env.unwrapped.state)


def run_both(
    env: gymnasium.Env,
    pole: CartPole,
    rng: np.random.Generator,
    max_steps: int = MAX_STEPS,
) -> tuple[int, bool]:
    """Steps both from their (equal) current states with the same random actions.

    Asserts bit-identical states, observations and flags at every step; returns the
    number of steps made and whether the episode terminated.
    """
    assert np.array_equal(pole.state, gym_state(env))
    for t in range(max_steps):
        action = int(rng.integers(2))
        gym_obs, _, gym_terminated, truncated, _ = env.step(action)
        obs, terminated = pole.step(action)
        assert not truncated
        assert obs.dtype == np.float32
        assert gym_obs.dtype == np.float32
        assert pole.state.dtype == np.float64
        assert np.array_equal(pole.state, gym_state(env)), (t, pole.state, gym_state(env))
        assert np.array_equal(obs, gym_obs), (t, obs, gym_obs)
        assert np.array_equal(pole.observation, gym_obs)
        assert terminated is bool(gym_terminated), (t, pole.state)
        if terminated:
            return t + 1, True
    return max_steps, False


# ------------------------------------------------------------------------- dynamics


def test_random_trajectories_are_bit_identical(env: gymnasium.Env) -> None:
    pole = CartPole(seed=0)
    lengths = []
    for k in range(200):
        env.reset(seed=k)
        pole.state = env.unwrapped.state
        steps, terminated = run_both(env, pole, np.random.default_rng(10_000 + k))
        assert terminated  # random pushes never balance for 500 steps
        lengths.append(steps)
    # Random episodes last about 22 steps (SPEC section 2).
    assert 15 < np.mean(lengths) < 30


def near_threshold_states(rng: np.random.Generator, n: int) -> Iterator[np.ndarray]:
    """Starts just inside one of the four limits, moving towards it or away."""
    for i in range(n):
        side = 1.0 if i % 2 == 0 else -1.0
        state = rng.uniform(-0.05, 0.05, size=4)
        if (i // 2) % 2 == 0:
            state[0] = side * (X_THRESHOLD - rng.uniform(0.0, 0.02))
            state[1] = rng.uniform(-1.0, 1.0)
        else:
            state[2] = side * (THETA_THRESHOLD - rng.uniform(0.0, 0.01))
            state[3] = rng.uniform(-0.5, 0.5)
        yield state


def test_near_threshold_trajectories_terminate_identically(env: gymnasium.Env) -> None:
    pole = CartPole(seed=0)
    rng = np.random.default_rng(2024)
    ends = {"x+": 0, "x-": 0, "theta+": 0, "theta-": 0}
    for k, start in enumerate(near_threshold_states(rng, 200)):
        env.reset(seed=k)
        env.unwrapped.state = start.copy()
        pole.state = start
        _, terminated = run_both(env, pole, rng)
        assert terminated
        x, _, theta, _ = pole.state
        if x > X_THRESHOLD:
            ends["x+"] += 1
        elif x < -X_THRESHOLD:
            ends["x-"] += 1
        elif theta > THETA_THRESHOLD:
            ends["theta+"] += 1
        else:
            assert theta < -THETA_THRESHOLD
            ends["theta-"] += 1
    # Termination was exercised beyond every one of the four limits.
    assert all(count > 5 for count in ends.values()), ends


@pytest.mark.parametrize(
    "start",
    [
        (X_THRESHOLD, 0.0, 0.0, 0.0),
        (-X_THRESHOLD, 0.0, 0.0, 0.0),
        (0.0, 0.0, THETA_THRESHOLD, 0.0),
        (0.0, 0.0, -THETA_THRESHOLD, 0.0),
    ],
)
@pytest.mark.parametrize("action", [0, 1])
def test_exactly_at_a_threshold_is_not_terminated(
    env: gymnasium.Env, start: tuple[float, ...], action: int
) -> None:
    # With zero velocity the first step keeps x (or theta) exactly on the limit, and the
    # test is strict: neither implementation terminates there.
    env.reset(seed=1)
    env.unwrapped.state = np.array(start, dtype=np.float64)
    pole = CartPole()
    pole.state = start
    gym_obs, _, gym_terminated, _, _ = env.step(action)
    obs, terminated = pole.step(action)
    assert np.array_equal(pole.state, gym_state(env))
    assert np.array_equal(obs, gym_obs)
    assert terminated is False
    assert gym_terminated is False
    assert pole.state[0] == start[0]
    assert pole.state[2] == start[2]


def test_one_step_from_rest_by_hand() -> None:
    # polemass_length = 0.1 * 0.5 = 0.05 (several public ports got it wrong).
    pole = CartPole()
    pole.state = [0.0, 0.0, 0.0, 0.0]
    pole.step(1)
    temp = 10.0 / 1.1
    theta_acc = -temp / (0.5 * (4.0 / 3.0 - 0.1 / 1.1))
    x_acc = temp - 0.05 * theta_acc / 1.1
    assert pole.state.tolist() == [0.0, 0.02 * x_acc, 0.0, 0.02 * theta_acc]


# ------------------------------------------------------------------------- resets and inputs


def test_reset_states_are_in_the_reset_box() -> None:
    pole = CartPole(seed=3)
    states = [pole.state]
    for _ in range(2000):
        pole.reset()
        states.append(pole.state)
    states = np.array(states)
    assert states.shape == (2001, 4)
    assert states.dtype == np.float64
    assert np.all(states >= -0.05)
    assert np.all(states < 0.05)
    # The box is actually filled, not a corner of it.
    assert states.min() < -0.045
    assert states.max() > 0.045
    assert np.all(np.abs(states.mean(axis=0)) < 0.005)


def test_reset_returns_the_observation_of_the_state() -> None:
    pole = CartPole(seed=8)
    obs = pole.reset()
    assert obs.dtype == np.float32
    assert obs.shape == (4,)
    assert np.array_equal(obs, pole.state.astype(np.float32))
    assert np.array_equal(obs, pole.observation)


def test_seeded_resets_are_reproducible() -> None:
    a, b = CartPole(seed=11), CartPole(seed=11)
    assert np.array_equal(a.state, b.state)
    assert np.array_equal(a.reset(), b.reset())
    assert np.array_equal(a.state, b.state)
    first = a.reset(seed=42)
    state = a.state
    a.reset()
    assert not np.array_equal(a.state, state)  # the stream moves on
    assert np.array_equal(a.reset(seed=42), first)
    assert np.array_equal(a.state, state)
    assert np.array_equal(b.reset(seed=42), first)
    # A new pole starts at the first reset of its seed's stream.
    assert np.array_equal(CartPole(seed=42).state, state)
    assert not np.array_equal(CartPole(seed=43).state, state)


@pytest.mark.parametrize("action", [2, -1, 0.5, 1.0, "1", None])
def test_invalid_actions_raise(action: object) -> None:
    pole = CartPole(seed=1)
    before = pole.state
    with pytest.raises(SapSomError):
        pole.step(action)  # type: ignore[arg-type]
    assert np.array_equal(pole.state, before)


@pytest.mark.parametrize("action", [True, np.int64(1), np.uint8(1), np.int8(1)])
def test_integer_like_actions_are_accepted(action: object) -> None:
    a, b = CartPole(seed=1), CartPole(seed=1)
    assert np.array_equal(a.step(action)[0], b.step(1)[0])  # type: ignore[arg-type]
    assert np.array_equal(a.state, b.state)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("entry", [0, 3])
def test_non_finite_state_raises(bad: float, entry: int) -> None:
    pole = CartPole(seed=1)
    before = pole.state
    value = [0.0, 0.0, 0.0, 0.0]
    value[entry] = bad
    with pytest.raises(SapSomError, match="finite"):
        pole.state = value
    assert np.array_equal(pole.state, before)


@pytest.mark.parametrize("shape", [(3,), (5,), (1, 4), (2, 2)])
def test_state_of_wrong_shape_raises(shape: tuple[int, ...]) -> None:
    pole = CartPole(seed=1)
    with pytest.raises(SapSomError, match="4 numbers"):
        pole.state = np.zeros(shape)


def test_state_round_trips_exactly() -> None:
    pole = CartPole()
    value = np.array([0.1, -1e-300, np.nextafter(0.2, 1.0), 5.0])
    pole.state = value
    assert np.array_equal(pole.state, value)
    assert pole.state is not pole.state  # a copy each time


# ------------------------------------------------------------------------- native control


def random_episodes(n: int, seed: int) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    env = gymnasium.make("CartPole-v1").unwrapped
    rng = np.random.default_rng(seed)
    for i in range(n):
        obs, _ = env.reset(seed=seed * 1000 + i)
        states, actions = [obs], []
        while True:
            action = int(rng.integers(2))
            obs, _, terminated, _, _ = env.step(action)
            states.append(obs)
            actions.append(action)
            if terminated:
                break
        yield np.array(states), np.array(actions)
    env.close()


@pytest.fixture(scope="module")
def model() -> SapSom:
    som = SapSom(rows=8, cols=8, seed=1)
    for states, actions in random_episodes(200, seed=5):
        som.train_episode(states, actions)
    assert som.episodes_trained == 200
    return som


def replay_on_gymnasium(
    model: SapSom, goal: Goal, result: sapsom_rs.ControlResult, starts: np.ndarray
) -> None:
    env = gymnasium.make("CartPole-v1").unwrapped
    max_steps = result.actions.shape[1]
    for i, start in enumerate(starts):
        steps = int(result.steps[i])
        states, actions = result.states[i], result.actions[i]
        assert 1 <= steps <= max_steps
        assert np.array_equal(states[0], start)
        env.reset(seed=i)
        env.unwrapped.state = start.copy()
        obs = np.asarray(start, dtype=np.float64).astype(np.float32)
        for t in range(steps):
            action = int(actions[t])
            assert action == model.act(obs, goal), (i, t)
            obs, _, terminated, _, _ = env.step(action)
            assert np.array_equal(states[t + 1], gym_state(env)), (i, t)
            assert np.array_equal(obs, states[t + 1].astype(np.float32))
            if t + 1 < steps:
                assert not terminated, (i, t)
        assert bool(terminated) is bool(result.terminated[i])
        if not result.terminated[i]:
            assert steps == max_steps
        # Padding after the end.
        assert np.all(np.isnan(states[steps + 1 :]))
        assert not np.any(np.isnan(states[: steps + 1]))
        assert np.all(actions[steps:] == -1)
        assert np.all((actions[:steps] == 0) | (actions[:steps] == 1))
    env.close()


@pytest.mark.parametrize("max_steps", [200, 25])
def test_control_traces_replay_on_gymnasium(model: SapSom, max_steps: int) -> None:
    n = 40
    rng = np.random.default_rng(max_steps)
    starts = rng.uniform(-0.05, 0.05, size=(n, 4))
    starts[:5, 2] = rng.uniform(-0.2, 0.2, size=5)  # some hard starts that fall quickly
    codebook, transitions = model.codebook, model.transitions
    result = model.control_cartpole(
        BALANCE, np.arange(n), max_steps=max_steps, initial_states=starts
    )
    assert len(result) == n
    assert result.steps.shape == (n,)
    assert result.steps.dtype == np.int64
    assert result.terminated.shape == (n,)
    assert result.terminated.dtype == np.bool_
    assert result.states.shape == (n, max_steps + 1, 4)
    assert result.states.dtype == np.float64
    assert result.actions.shape == (n, max_steps)
    assert result.actions.dtype == np.int64
    replay_on_gymnasium(model, BALANCE, result, starts)
    # Both endings occur: some episodes fall, some reach the cap.
    assert result.terminated.any()
    assert not result.terminated.all()
    # Control never learns.
    assert np.array_equal(model.codebook, codebook)
    assert np.array_equal(model.transitions, transitions)


def test_control_from_seeded_resets(model: SapSom) -> None:
    seeds = np.arange(100, 130)
    result = model.control_cartpole(BALANCE, seeds, max_steps=200)
    # Without initial states each episode starts at the first reset of its seed's stream.
    starts = np.array([CartPole(seed=int(s)).state for s in seeds])
    replay_on_gymnasium(model, BALANCE, result, starts)
    again = model.control_cartpole(BALANCE, seeds, max_steps=200)
    assert np.array_equal(again.steps, result.steps)
    assert np.array_equal(again.actions, result.actions)
    assert np.array_equal(again.states, result.states, equal_nan=True)
    # A trained map balances far longer than random pushes (about 22 steps).
    assert result.steps.mean() > 50


def test_control_with_another_goal_replays(model: SapSom) -> None:
    goal = Goal([0.0, 0.0, 0.1, 0.5], [0.0, 0.0, 1.0, 1.0], imprint=False)
    starts = np.random.default_rng(9).uniform(-0.05, 0.05, size=(10, 4))
    result = model.control_cartpole(goal, np.zeros(10, dtype=np.int64), initial_states=starts)
    replay_on_gymnasium(model, goal, result, starts)


def test_control_with_horizon_two_replays(model: SapSom) -> None:
    starts = np.random.default_rng(10).uniform(-0.05, 0.05, size=(10, 4))
    result = model.control_cartpole(
        BALANCE, np.arange(10), horizon=2, max_steps=60, initial_states=starts
    )
    for i in range(10):
        for t in range(int(result.steps[i])):
            obs = result.states[i, t].astype(np.float32)
            assert result.actions[i, t] == model.act(obs, BALANCE, horizon=2)


def test_control_rejects_bad_initial_states(model: SapSom) -> None:
    with pytest.raises(SapSomError, match="initial_states"):
        model.control_cartpole(BALANCE, [0, 1], initial_states=np.zeros((3, 4)))
    with pytest.raises(SapSomError, match="initial_states"):
        model.control_cartpole(BALANCE, [0], initial_states=np.zeros((1, 3)))
    with pytest.raises(SapSomError, match="finite"):
        model.control_cartpole(BALANCE, [0], initial_states=[[0.0, math.nan, 0.0, 0.0]])
    with pytest.raises(SapSomError, match="max_steps"):
        model.control_cartpole(BALANCE, [0], max_steps=0)
