"""The paper's experiments on tiny budgets: shapes, sanity, and that a trained
agent does what the paper says it does, qualitatively."""

from __future__ import annotations

import numpy as np
import pytest
from sapsom_rs import Goal, SapSomError
from sapsom_rs.agent import SapSomAgent
from sapsom_rs.env import (
    GymnasiumEnvironment,
    NativeEnvironment,
    control_episodes,
    make_environment,
    random_episode,
    replay,
    rollout,
    seeds_for,
)
from sapsom_rs.paper.experiments import (
    balancing,
    controlled_tilt,
    intuitive_physics,
    prediction_error,
    tilted_balancing,
    virtual_episodes,
)
from sapsom_rs.paper.experiments.common import goal_grid, mean_std

SEED = 3


@pytest.fixture(scope="module", params=["gymnasium", "native"])
def agent(request: pytest.FixtureRequest) -> SapSomAgent:
    """A 10 x 10 map trained on a shortened schedule."""
    return (
        SapSomAgent(rows=10, cols=10, seed=SEED, backend=request.param, progress=False)
        .pretrain(150)
        .learn(600)
    )


def test_goal_grid_has_no_float_drift() -> None:
    assert goal_grid(0, 5, 0.25) == [k * 0.25 for k in range(21)]
    assert goal_grid(-0.2, 0.2, 0.025)[8] == 0.0
    assert len(goal_grid(-0.2, 0.2, 0.025)) == 17


def test_mean_std_leaves_out_nan() -> None:
    assert mean_std([1.0, float("nan"), 3.0]) == (2.0, 1.0)
    assert all(np.isnan(v) for v in mean_std([float("nan")]))


def test_seeds_differ_by_purpose_and_repeat() -> None:
    assert seeds_for(0, "balancing", 5) == seeds_for(0, "balancing", 5)
    assert seeds_for(0, "balancing", 5) != seeds_for(0, "controlled-tilt", 5)
    assert seeds_for(0, "balancing", 5) != seeds_for(1, "balancing", 5)
    assert len(set(seeds_for(0, "x", 100))) == 100


def test_random_episodes_end_by_termination_on_both_backends() -> None:
    for env in (GymnasiumEnvironment(), NativeEnvironment(1)):
        episode = random_episode(env, np.random.default_rng(0), seed=4)
        assert episode.terminated
        assert episode.states.shape == (episode.steps + 1, 4)
        assert episode.states.dtype == np.float32
        assert 5 <= episode.steps < 200


def test_replay_follows_the_same_dynamics_on_both_backends() -> None:
    start = np.array([0.01, -0.2, 0.03, 0.1])
    actions = [0, 1, 1, 0, 1, 1, 1, 0]
    gym_run = replay(GymnasiumEnvironment(), start, actions)
    native_run = replay(NativeEnvironment(), start, actions)
    np.testing.assert_array_equal(gym_run.states, native_run.states)


def test_unknown_backend_and_native_other_env_are_refused() -> None:
    with pytest.raises(SapSomError, match="backend"):
        make_environment("pybullet")  # type: ignore[arg-type]
    with pytest.raises(SapSomError, match="CartPole only"):
        make_environment("native", "Acrobot-v1")


def test_intuitive_physics(agent: SapSomAgent) -> None:
    result = intuitive_physics.run(
        agent, intuitive_physics.IntuitivePhysicsConfig(episodes=3), seed=1
    )
    m = len(result.actions)
    assert m > 20
    for array in (result.states, result.real_next, result.predicted_next, result.predicted_left):
        assert array.shape == (m, 4)
    np.testing.assert_array_equal(
        result.real_next[:-1][result.episode[:-1] == result.episode[1:]],
        result.states[1:][result.episode[:-1] == result.episode[1:]],
    )
    # The paper's Fig 2b reading: a left push raises theta_dot more than a right push.
    assert result.left_push_raises_theta_dot > 0.8
    assert result.theta_dot_sign_agreement > 0.7
    back = intuitive_physics.IntuitivePhysicsResult.from_dict(result.to_dict())
    np.testing.assert_array_equal(back.predicted_next, result.predicted_next)


def test_virtual_episodes(agent: SapSomAgent) -> None:
    config = virtual_episodes.VirtualEpisodesConfig(random_sequences=2, render=False)
    result = virtual_episodes.run(agent, config, seed=1)
    assert len(virtual_episodes.oscillation()) == 39
    assert result.left.predicted.shape == (9, 4)
    np.testing.assert_array_equal(result.left.real[0], result.right.real[0])
    # Pushing left tilts the pole right, in reality and in imagination.
    assert result.left.real[-1, 2] > result.right.real[-1, 2]
    assert result.left.predicted[-1, 2] > result.right.predicted[-1, 2]
    assert len(result.random) == 2
    assert result.render_skipped == "rendering switched off"
    assert result.oscillation.predicted.shape == (40, 4)
    back = virtual_episodes.VirtualEpisodesResult.from_dict(result.to_dict())
    assert back.to_dict() == result.to_dict()


def test_prediction_error(agent: SapSomAgent) -> None:
    config = prediction_error.PredictionErrorConfig(starts=30)
    result = prediction_error.run(agent, config, seed=1)
    assert set(result.rmse_theta) == set(prediction_error.PREDICTORS)
    assert all(len(v) == 7 for v in result.rmse_theta.values())
    assert result.counts[0] == 30
    mode = np.array(result.rmse_theta["mode"])
    assert np.all((mode > 0) & (mode < 0.1))
    # "State stays as it is" is nearly exact one step ahead (SPEC 3).
    assert result.rmse_theta["persistence"][0] < 0.002 < mode[0]


def test_balancing_beats_random_actions(agent: SapSomAgent) -> None:
    result = balancing.run(agent, balancing.BalancingConfig(episodes=20), seed=1)
    assert result.episodes == 20
    assert len(result.traces) == 5
    rng = np.random.default_rng(0)
    env = make_environment(agent.backend)
    random_steps = np.mean([random_episode(env, rng, seed=s).steps for s in range(50)])
    assert result.mean_steps > 2 * random_steps
    assert 0.0 <= result.success_rate <= 1.0


def test_controlled_tilt_falls_the_right_way(agent: SapSomAgent) -> None:
    config = controlled_tilt.ControlledTiltConfig(
        theta_dot_goals=(0.5, 1.0), runs=4, fast_runs=3, traces=2
    )
    result = controlled_tilt.run(agent, config, seed=1)
    assert [r.goal_theta_dot for r in result.rows] == [0.5, 1.0]
    for row in result.rows:
        assert all(v > 0 for v in row.final_theta_dot), "the pole falls to the right"
    assert all(v < 0 for v in result.fast.final_theta_dot), "the fast goal falls left"
    assert np.mean(result.fast.action_excess) < 0, "falling left needs right pushes"
    assert len(result.traces_moderate) == 2
    back = controlled_tilt.ControlledTiltResult.from_dict(result.to_dict())
    assert back.rows == result.rows


def test_action_excess() -> None:
    assert controlled_tilt.action_excess(np.array([0, 0, 0, 1])) == 0.5
    assert np.isnan(controlled_tilt.action_excess(np.array([], dtype=np.int64)))


def test_tilted_balancing(agent: SapSomAgent) -> None:
    config = tilted_balancing.TiltedBalancingConfig(theta_goals=(0.0, 0.15), runs=3, traces=2)
    result = tilted_balancing.run(agent, config, seed=1)
    assert [r.goal_theta for r in result.rows] == [0.0, 0.15]
    assert len(result.traces) == 2
    row = result.rows[0].to_dict()
    assert row["runs_reaching_window"] + np.sum(np.isnan(result.rows[0].mean_tilt)) == 3
    back = tilted_balancing.TiltedBalancingResult.from_dict(result.to_dict())
    assert back.rows[1].steps == result.rows[1].steps


def test_mean_tilt_window() -> None:
    from sapsom_rs.env import Episode

    states = np.zeros((121, 4), dtype=np.float32)
    states[:, 2] = np.arange(121) / 1000
    episode = Episode(states, np.zeros(120, dtype=np.int64), True)
    assert tilted_balancing.mean_tilt(episode, (50, 100)) == pytest.approx(0.075)
    short = Episode(states[:40], np.zeros(39, dtype=np.int64), True)
    assert np.isnan(tilted_balancing.mean_tilt(short, (50, 100)))


def test_control_is_the_same_on_both_backends(agent: SapSomAgent) -> None:
    """From the same start states, gymnasium and native control agree step
    for step (the native CartPole is gymnasium's, bit for bit)."""
    goal = Goal([0, 0, 0, 0], [0, 0, 1, 1])
    env = GymnasiumEnvironment()
    starts = []
    for s in range(5):
        env.reset(s)
        starts.append(env.state)
    native = agent.model.control_cartpole(goal, list(range(5)), initial_states=np.array(starts))
    for i, start in enumerate(starts):
        env.state = start
        first = np.asarray(env.state, dtype=np.float32)
        run = rollout(env, first, lambda obs: agent.model.act(obs, goal), 200)
        steps = int(native.steps[i])
        assert run.steps == steps
        np.testing.assert_array_equal(run.actions, native.actions[i, :steps])
        np.testing.assert_array_equal(run.states, native.states[i, : steps + 1].astype(np.float32))


def test_control_episodes_on_both_backends_have_the_same_shape(agent: SapSomAgent) -> None:
    goal = Goal([0, 0, 0, 0], [0, 0, 1, 1])
    episodes = control_episodes(agent.model, goal, [1, 2, 3], backend=agent.backend, max_steps=50)
    assert len(episodes) == 3
    for e in episodes:
        assert e.steps <= 50
        assert e.states.shape == (e.steps + 1, 4)
        assert e.terminated == (e.steps < 50) or e.steps == 50


def test_agent_runs_are_reproducible_to_the_bit() -> None:
    def train(seed: int) -> bytes:
        agent = SapSomAgent(rows=6, cols=6, seed=seed, progress=False).pretrain(20).learn(40)
        return agent.model.to_bytes()

    assert train(5) == train(5)
    assert train(5) != train(6)


def test_agent_save_load_and_imagine(tmp_path: object, agent: SapSomAgent) -> None:
    from pathlib import Path

    path = Path(str(tmp_path)) / "agent.safetensors"
    agent.save(path)
    loaded = SapSomAgent.load(path, backend=agent.backend)
    obs = np.array([0.0, 0.1, 0.02, -0.1], dtype=np.float32)
    goal = Goal([0, 0, 0, 0], [0, 0, 1, 1])
    assert loaded.predict(obs, goal) == agent.predict(obs, goal)
    np.testing.assert_array_equal(loaded.imagine(obs, [0, 1, 1]), agent.imagine(obs, [0, 1, 1]))
    assert agent.imagine(obs, [0, 1], readout="expectation").shape == (2, 4)


def test_agent_rejects_bad_budgets() -> None:
    agent = SapSomAgent(rows=4, cols=4, progress=False)
    with pytest.raises(SapSomError, match="episodes"):
        agent.pretrain(0)
    with pytest.raises(SapSomError, match="episodes"):
        agent.learn(-1)
    with pytest.raises(SapSomError, match="backend"):
        SapSomAgent(backend="mujoco")  # type: ignore[arg-type]


def test_callbacks_receive_every_episode() -> None:
    seen: list[tuple[int, int]] = []
    SapSomAgent(rows=4, cols=4, progress=False).pretrain(
        5, callback=lambda k, s: seen.append((k, s.states))
    ).learn(7, callback=lambda k, s: seen.append((k, s.transitions)))
    assert [k for k, _ in seen] == [0, 1, 2, 3, 4, 0, 1, 2, 3, 4, 5, 6]
    assert all(n > 0 for _, n in seen)
