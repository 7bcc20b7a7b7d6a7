"""The swing-up tasks beyond the classic ones: an environment keeps the
wrappers its user put on (gymnasium's own time limit and checks aside), an
observation space that is not a flat ``Box`` is refused unless a map reads
it, and ``sapsom solve`` runs MountainCarContinuous-v0 and dm_control's
cartpole swing-up (through shimmy, the ``tasks`` extra) on tiny budgets."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
import pytest
from sapsom_rs import SapSomError, cli, tasks
from sapsom_rs.agent import SapSomAgent
from sapsom_rs.env import Episode, GymnasiumEnvironment, rollout

DM_CARTPOLE = "dm_control/cartpole-swingup-v0"


def dm_control_cartpole(**kwargs: Any) -> gymnasium.Env[Any, Any]:
    """dm_control's cartpole swing-up as a user makes it (shimmy registers it on import)."""
    pytest.importorskip("shimmy", reason="dm_control's tasks need the tasks extra")
    return gymnasium.make(DM_CARTPOLE, **kwargs)


def test_the_time_limit_is_dropped_and_other_wrappers_kept() -> None:
    # Pendulum's TimeLimit of 200 steps is peeled off: only the loops' caps end episodes.
    free = GymnasiumEnvironment("Pendulum-v1", actions=[-2, 0, 2])
    episode = rollout(free, free.reset(0), lambda _: 1, 250)
    assert episode.steps == 250
    assert not free.truncated
    given = GymnasiumEnvironment(env=gymnasium.make("Pendulum-v1"), actions=[-2, 0, 2])
    assert rollout(given, given.reset(0), lambda _: 1, 250).steps == 250
    # With max_steps a time limit of that many steps replaces it.
    capped = GymnasiumEnvironment(
        env=gymnasium.make("Pendulum-v1"), actions=[-2, 0, 2], max_steps=30
    )
    assert rollout(capped, capped.reset(0), lambda _: 1, 250).steps == 30
    assert capped.truncated
    # The user's own wrapper stays: the loops see the observations it gives.
    plain = gymnasium.make("Pendulum-v1")
    doubled = gymnasium.wrappers.TransformObservation(
        gymnasium.make("Pendulum-v1"),
        lambda o: 2.0 * o,
        gymnasium.spaces.Box(-16.0, 16.0, (3,), np.float32),
    )
    env = GymnasiumEnvironment(env=doubled, actions=[-2, 0, 2])
    first, _ = plain.reset(seed=7)
    np.testing.assert_allclose(env.reset(7), 2.0 * first, rtol=1e-6)
    expected, *_ = plain.step(np.array([2.0], np.float32))
    obs, _ = env.step(2)
    np.testing.assert_allclose(obs, 2.0 * expected, rtol=1e-6)


def test_an_agent_learns_through_the_users_flattening() -> None:
    flat = gymnasium.wrappers.FlattenObservation(dm_control_cartpole())
    agent = SapSomAgent(
        env=flat, actions=[-1, 0, 1], rows=3, cols=3, exploration_steps=20, progress=False
    )
    agent.pretrain(2).learn(1)
    assert (agent.model.dim, agent.model.n_actions) == (5, 3)
    assert agent.env_steps == 60
    states = agent.explored[-1].states
    # (x, cos, sin, x_dot, theta_dot), the pole hanging down at the start.
    assert states.shape == (21, 5)
    assert states[0, 1] == pytest.approx(-1.0, abs=1e-3)


def test_a_structured_observation_space_is_refused_or_mapped() -> None:
    with pytest.raises(SapSomError, match=r"flat Box observation space.*Dict.*FlattenObservation"):
        GymnasiumEnvironment(env=dm_control_cartpole(), actions=[-1, 0, 1])
    with pytest.raises(ValueError, match="FlattenObservation"):
        SapSomAgent(env=dm_control_cartpole(), actions=[-1, 0, 1])
    task = tasks.get(DM_CARTPOLE)
    env = task.environment()
    assert env.dim == 5
    first = env.reset(3)
    given = env.observation_given
    # The map reads the dict by name; observation_given is gymnasium's flattening of it.
    np.testing.assert_allclose(first, given, rtol=1e-6)
    assert first[1] == pytest.approx(-1.0, abs=1e-3)
    obs, terminated = env.step(2)
    assert not terminated
    assert env.steps == task.action_repeat
    assert obs[3] > first[3]  # pushed right: the cart speeds up to the right


def test_the_cartpoles_success_reads_the_poles_cosine() -> None:
    up = np.array([[0.0, 1.0, 0.0, 0.0, 0.0]] * 8, np.float32)
    down = np.array([[0.0, -1.0, 0.0, 0.0, 0.0]] * 4, np.float32)
    actions = np.zeros(11, np.int64)
    assert tasks.pole_upright_at_end(Episode(np.vstack([down, up]), actions, False))
    assert not tasks.pole_upright_at_end(Episode(np.vstack([up, down]), actions, False))


@pytest.mark.parametrize("env_id", ["MountainCarContinuous-v0", DM_CARTPOLE])
def test_solve_runs_a_swing_up_task_and_writes_its_results(env_id: str, tmp_path: Path) -> None:
    if env_id == DM_CARTPOLE:
        pytest.importorskip("shimmy", reason="dm_control's tasks need the tasks extra")
    argv = ["solve", env_id, "--seed", "1", "--out", str(tmp_path), "--episodes", "2"]
    assert cli.main([*argv, "--quick", "--no-figures", "--no-progress"]) == 0
    results = json.loads((tmp_path / "results.json").read_text())
    task = tasks.get(env_id)
    assert results["env_id"] == env_id
    # The continuous mountain car plans on the readout chain, the cartpole
    # swing-up on its points.
    chain = "points" if env_id == DM_CARTPOLE else "readout"
    assert results["task"]["recipe"]["planning"]["chain"] == chain == task.recipe.planning.chain
    assert results["training"]["episodes"] == sum(task.quick)
    steps = results["training"]["env_steps"]
    assert 0 < steps <= sum(task.quick) * task.recipe.exploration_steps * task.action_repeat
    ev = results["evaluation"]
    assert ev["episodes"] == 2
    assert 1 <= ev["mean_steps"] <= task.max_steps
    assert 0.0 <= ev["success_rate"] <= 1.0
    assert (tmp_path / "model.safetensors").exists()
