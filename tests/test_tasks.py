"""SapSom beyond CartPole: the generic agent (spaces, discretization, action
repeat, held exploration, learned ends, observation scaling), the task
registry, tabular Q-learning, and ``sapsom solve`` end to end on a tiny
environment this module registers with gymnasium, and on every registered
task's quick budget."""

from __future__ import annotations

import json
import pickle
from dataclasses import replace
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
import pytest
from sapsom_rs import Goal, SapSom, SapSomError, cli, tasks
from sapsom_rs.agent import SapSomAgent, learned_scale, scale_weights
from sapsom_rs.env import Episode, GymnasiumEnvironment, Planning, random_episode, rollout
from sapsom_rs.recipes import Recipe
from sapsom_rs.tasks import figures, solve
from sapsom_rs.tasks.tabular import QLearningSettings, learn_q

WALK_ID = "SapsomTestWalk-v0"


class Walk(gymnasium.Env[np.ndarray, np.int64]):
    """A cart on a rail: position in [-1, 1] and velocity; action 0 brakes
    left, 1 coasts, 2 pushes right; the episode terminates at the right wall
    (x >= 0.9). Reward -1 per step (scored only)."""

    metadata = {"render_modes": ["rgb_array"]}  # noqa: RUF012 (gymnasium's convention)

    def __init__(self, render_mode: str | None = None) -> None:
        self.render_mode = render_mode
        self.observation_space = gymnasium.spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.action_space = gymnasium.spaces.Discrete(3)
        self.state = np.zeros(2)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self.state = np.array([self.np_random.uniform(-0.6, -0.2), 0.0])
        return self.state.astype(np.float32), {}

    #: Steps made by every Walk so far (to check the agents' counts).
    made = 0

    def step(self, action: np.int64) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        Walk.made += 1
        x, v = self.state
        v = float(np.clip(0.8 * v + 0.02 * (int(action) - 1), -0.1, 0.1))
        x = float(np.clip(x + v, -1.0, 1.0))
        self.state = np.array([x, v])
        return self.state.astype(np.float32), -1.0, x >= 0.9, False, {}

    def render(self) -> np.ndarray:
        """The cart as a white column on a 40 x 100 black strip."""
        frame = np.zeros((40, 100, 3), np.uint8)
        column = int(np.clip((self.state[0] + 1.0) * 49.5, 0, 99))
        frame[:, column] = 255
        return frame


gymnasium.register(id=WALK_ID, entry_point=Walk, max_episode_steps=200)

WALK = tasks.Task(
    env_id=WALK_ID,
    target=(0.9, 0.0),
    precision=(1.0, 0.0),
    max_steps=100,
    success=tasks.terminates,
    recipe=Recipe(
        name="walk",
        rows=8,
        cols=8,
        pretrain_episodes=30,
        train_episodes=60,
        scale="auto",
        exploration_steps=60,
        hold=4.0,
        learn_termination=True,
        planning=Planning("value", discount=0.95),
        imprint=False,
        goals_in_metric=True,
    ),
    description="walk to the right wall",
    observation_names=("position", "velocity"),
    quick=(10, 20),
    state_of=tasks.observed_state,
    target_success=0.9,
)


@pytest.fixture(scope="module", autouse=True)
def _walk_task() -> Any:
    tasks.register(WALK, overwrite=True)
    yield
    tasks.TASKS.pop(WALK_ID, None)


def test_spaces_give_the_models_dimensions() -> None:
    agent = SapSomAgent(env_id="Acrobot-v1", rows=4, cols=4, progress=False)
    assert (agent.model.dim, agent.model.n_actions) == (6, 3)
    pendulum = SapSomAgent(env_id="Pendulum-v1", actions=[-2, 0, 2], rows=4, cols=4)
    assert (pendulum.model.dim, pendulum.model.n_actions) == (3, 3)
    with pytest.raises(SapSomError, match="dim 6, not 4"):
        SapSomAgent(env_id="Acrobot-v1", dim=4)


@pytest.mark.parametrize(
    ("env_id", "actions", "match"),
    [
        ("Pendulum-v1", None, "needs a discretization"),
        ("Pendulum-v1", [-2], "needs a discretization"),
        ("Pendulum-v1", [-3, 0, 2], "outside the action space"),
        ("CartPole-v1", [0, 1], "takes no discretization"),
        ("FrozenLake-v1", None, "flat Box observation space"),
    ],
)
def test_spaces_and_discretizations_are_checked(
    env_id: str, actions: list[float] | None, match: str
) -> None:
    with pytest.raises(SapSomError, match=match):
        GymnasiumEnvironment(env_id, actions=actions)


def test_the_discretization_and_the_repeat_drive_the_environment() -> None:
    env = GymnasiumEnvironment("Pendulum-v1", actions=[-2, 0, 2], action_repeat=3)
    env.reset(5)
    env.state = [np.pi, 0.0]  # hanging down, at rest
    obs, terminated = env.step(2)
    assert env.steps == 3
    assert not terminated
    reference = gymnasium.make("Pendulum-v1").unwrapped
    reference.reset(seed=5)
    reference.state = np.array([np.pi, 0.0])
    for _ in range(3):
        expected, *_ = reference.step(np.array([2.0], np.float32))
    np.testing.assert_array_equal(obs, expected)
    assert obs[2] > 0  # the torque turned it


def test_an_observation_map_gives_the_models_state() -> None:
    seen: list[np.ndarray | None] = []

    def angle(obs: np.ndarray, previous: np.ndarray | None) -> np.ndarray:
        seen.append(previous)
        return np.array([np.arctan2(obs[1], obs[0]), obs[2]])

    env = GymnasiumEnvironment("Pendulum-v1", actions=[-2, 0, 2], observation=angle)
    assert env.dim == 2
    first = env.reset(3)
    assert seen[-1] is None
    np.testing.assert_allclose(first, angle(env.observation_given, None), rtol=1e-6)
    obs, _ = env.step(2)
    assert seen[-1] is first  # the previous state, given to the map
    assert obs.dtype == np.float32
    np.testing.assert_allclose(obs, angle(env.observation_given, None), rtol=1e-6)
    env.reset(4)
    assert seen[-1] is None
    agent = SapSomAgent(
        env_id="Pendulum-v1",
        actions=[-2, 0, 2],
        observation=angle,
        rows=3,
        cols=3,
        exploration_steps=5,
    )
    assert agent.model.dim == 2
    assert agent._explore().states.shape[1] == 2
    with pytest.raises(SapSomError, match="flat, non-empty state"):
        GymnasiumEnvironment("Pendulum-v1", actions=[-2, 2], observation=lambda o, _: o[:0])
    with pytest.raises(SapSomError, match="native backend"):
        SapSomAgent(backend="native", observation=angle)


def test_limited_environment_truncates_and_records_rewards() -> None:
    env = GymnasiumEnvironment("Pendulum-v1", actions=[-2, 0, 2], action_repeat=4, max_steps=10)
    first = env.reset(1)
    episode = rollout(env, first, lambda _: 1, 100)
    assert env.steps == 10
    assert env.truncated
    assert not episode.terminated
    assert episode.steps == 3
    assert episode.rewards is not None
    assert len(episode.rewards) == 3
    assert np.all(episode.rewards < 0)


def test_held_exploration_keeps_actions_and_hold_one_is_the_papers_stream() -> None:
    env = GymnasiumEnvironment("CartPole-v1")
    papers = random_episode(env, np.random.default_rng(3), seed=9)
    rng = np.random.default_rng(3)
    env.reset(9)
    expected = []
    while True:
        expected.append(int(rng.integers(2)))
        _, terminated = env.step(expected[-1])
        if terminated:
            break
    assert papers.actions.tolist() == expected
    held = random_episode(
        GymnasiumEnvironment("MountainCar-v0"),
        np.random.default_rng(3),
        seed=9,
        n_actions=3,
        max_steps=400,
        hold=20.0,
    )
    switches = int(np.count_nonzero(np.diff(held.actions)))
    assert held.steps == 400
    assert 5 < switches < 60
    with pytest.raises(SapSomError, match="hold"):
        random_episode(env, np.random.default_rng(0), hold=0.5)


def test_scales_become_recognition_weights() -> None:
    assert scale_weights([2.0, 0.5, 0.0]) == [0.25, 4.0, 0.0]
    for bad in ([0.0, 0.0], [1.0, np.inf], [-1.0, 1.0], [[1.0]]):
        with pytest.raises(SapSomError, match="scales"):
            scale_weights(bad)
    given = SapSomAgent(env_id="MountainCar-v0", scale=[0.2, 0.01], rows=4, cols=4)
    np.testing.assert_allclose(given.model.recognition_weights, [25.0, 1e4])
    with pytest.raises(SapSomError, match="not both"):
        SapSomAgent(scale=[1, 1, 1, 1], recognition_weights=[1, 1, 1, 1])
    with pytest.raises(SapSomError, match="scale must be"):
        SapSomAgent(scale="sometimes")  # type: ignore[arg-type]


def test_learned_scale_round_trips_through_the_model_file(tmp_path: Path) -> None:
    agent = SapSomAgent(
        env_id="MountainCar-v0", scale="auto", exploration_steps=100, hold=5.0, rows=6, cols=6
    )
    agent.pretrain(5)
    scale = np.asarray(agent.scale)
    np.testing.assert_allclose(agent.model.recognition_weights, 1.0 / scale**2, rtol=1e-12)
    assert 0.0 < scale[1] < 0.07 < scale[0] < 1.0  # velocity and position spreads
    agent.learn(5)
    # the scale pools the states of every episode: std of (0, 2, 4) and (0, 0, 3)
    pooled = learned_scale(
        [
            Episode(np.array([[0.0, 0.0], [2.0, 0.0]], np.float32), np.zeros(1, np.int64), False),
            Episode(np.array([[4.0, 3.0]], np.float32), np.zeros(0, np.int64), True),
        ]
    )
    np.testing.assert_allclose(pooled, [np.sqrt(8 / 3), np.sqrt(2.0)])
    agent.save(tmp_path / "car.safetensors")
    loaded = SapSomAgent.load(tmp_path / "car.safetensors", env_id="MountainCar-v0")
    np.testing.assert_array_equal(loaded.model.recognition_weights, agent.model.recognition_weights)
    goal = Goal([0.5, 0.0], [1.0, 0.0], imprint=False).in_metric(agent.model.recognition_weights)
    states = np.vstack([e.states for e in agent.explored])
    planner = agent.model.planner(goal, planner="value", discount=0.9)
    assert (
        loaded.model.planner(goal, planner="value", discount=0.9).act_batch(states).tolist()
        == planner.act_batch(states).tolist()
    )
    np.testing.assert_array_equal(
        loaded.model.predict(states[0], [2, 2, 0]), agent.model.predict(states[0], [2, 2, 0])
    )
    again = SapSomAgent(env_id="MountainCar-v0", scale="auto", exploration_steps=20)
    again.model.pretrain_episode(states[:5], sigma=1.0, eta=0.1)
    with pytest.raises(SapSomError, match="before any training"):
        again.pretrain(1)


def test_the_agent_tells_the_model_which_episodes_terminated() -> None:
    def trained(**options: Any) -> SapSomAgent:
        agent = SapSomAgent(
            env_id=WALK_ID, exploration_steps=200, hold=8.0, rows=5, cols=5, **options
        )
        return agent.pretrain(20).learn(40)

    learning, paper = trained(learn_termination=True), trained()
    # the same exploration: it does not depend on the model
    assert learning.env_steps == paper.env_steps
    assert sum(e.terminated for e in learning.explored) > 10
    assert paper.model.ends is None
    ends = learning.model.ends
    assert ends is not None
    wall = learning.model.winner([0.95, 0.1])
    start = learning.model.winner([-0.4, 0.0])
    assert ends[wall] >= 0.5 * ends.max() > 0.0, ends
    assert ends[start] < ends[wall] / 10, ends
    np.testing.assert_array_equal(learning.model.transitions, paper.model.transitions)
    # The value planner on the chain with ends, against numpy: an end costs
    # its unit's cost at every step left ("stay") or nothing more ("stop").
    beta = 0.9
    tau = ends.astype(np.float64)
    chain = np.clip(learning.model.transitions.astype(np.float64), 0, None)
    chain /= chain.sum(axis=1, keepdims=True)
    for at_end, after in (("stay", 1 / (1 - beta)), ("stop", 0.0)):
        goal = Goal([0.9, 0.0], [1.0, 0.0], imprint=False, at_end=at_end)
        planner = learning.model.planner(goal, planner="value", discount=beta)
        costs = planner.costs
        values = np.zeros_like(costs)
        for _ in range(3000):
            z = (1 - tau) * (costs + beta * values) + tau * costs * after
            values = np.einsum("ans,n->as", chain, z).min(axis=0)
        np.testing.assert_allclose(planner.values, values, rtol=2e-3, atol=1e-4)
    # without learned ends at_end changes nothing
    plain = [
        paper.model.planner(Goal([0.9, 0.0], [1.0, 0.0], at_end=e), planner="value").values
        for e in ("stay", "stop")
    ]
    np.testing.assert_array_equal(*plain)


def test_goals_carry_what_an_end_costs() -> None:
    goal = Goal([0.5, 0.0], [1.0, 0.0], imprint=False, at_end="stop")
    assert goal.at_end == "stop"
    assert Goal([0.5], [1.0]).at_end == "stay"
    assert pickle.loads(pickle.dumps(goal)).at_end == "stop"
    assert goal.in_metric([2.0, 1.0]).at_end == "stop"
    assert "at_end='stop'" in repr(goal)
    assert "at_end" not in repr(Goal([0.5], [1.0]))
    assert goal != Goal([0.5, 0.0], [1.0, 0.0], imprint=False)
    with pytest.raises(SapSomError, match="at_end must be"):
        Goal([0.5], [1.0], at_end="never")  # type: ignore[arg-type]


def test_environment_steps_are_counted_exactly_with_repeats() -> None:
    agent = SapSomAgent(
        env_id=WALK_ID, action_repeat=3, exploration_steps=40, hold=8.0, rows=4, cols=4
    )
    before = Walk.made
    agent.pretrain(10).learn(20)
    assert sum(e.terminated for e in agent.explored) > 5  # some ended inside a repeat
    assert agent.env_steps == Walk.made - before


def test_registry() -> None:
    assert {
        "CartPole-v1",
        "MountainCar-v0",
        "Acrobot-v1",
        "Pendulum-v1",
        "InvertedPendulum-v5",
        "InvertedDoublePendulum-v5",
        "Reacher-v5",
        "LunarLander-v3",
    } <= set(tasks.TASKS)
    assert tasks.get(WALK_ID) is WALK
    with pytest.raises(SapSomError, match="no task is registered"):
        tasks.get("Nothing-v0")
    with pytest.raises(SapSomError, match="is registered"):
        tasks.register(WALK)
    with pytest.raises(SapSomError, match="components"):
        tasks.Task(WALK_ID, (0.0,), (1.0, 0.0), 10, tasks.terminates, WALK.recipe)
    with pytest.raises(SapSomError, match="3 observation names for 2 components"):
        replace(WALK, observation_names=("x", "v", "a"))
    assert replace(WALK, observation_names=()).component_names() == ("u[0]", "u[1]")
    # What a Discrete space's actions stand for reaches the model; a Box's are its own.
    assert tasks.get("Acrobot-v1").model_options() == {"action_values": [[-1.0], [0.0], [1.0]]}
    assert WALK.model_options() == {}
    with pytest.raises(SapSomError, match="their own values"):
        replace(tasks.get("Pendulum-v1"), action_values=(-2.0, 0.0, 2.0))
    upright = np.array([[1.0, 0.0, 0.0]] * 8, np.float32)
    down = upright * [-1, 1, 1]
    episode = Episode(np.vstack([down[:4], upright]), np.zeros(11, np.int64), False)
    assert tasks.upright_at_end(episode)
    assert not tasks.upright_at_end(Episode(np.vstack([upright, down[:4]]), episode.actions, False))
    np.testing.assert_allclose(
        tasks.acrobot_state(np.array([0.0, 1.0, -1.0, 0.0, 0.5, -0.5], np.float32)),
        [np.pi / 2, np.pi, 0.5, -0.5],
    )


def test_a_goal_drawn_per_episode_is_compiled_for_each_episode() -> None:
    """A task whose goal the environment draws: each evaluation episode gets
    the goal of its own first observation, and the policy compiled for it."""
    drawn = replace(WALK, goal_of=lambda given, state: (float(given[0]) + 1.0, 0.0))
    compiled: list[Goal] = []

    def policy_for(goal: Goal) -> Any:
        compiled.append(goal)
        return lambda _: 2

    scored = solve.evaluate(drawn, policy_for, range(5))
    assert compiled == scored.goals
    firsts = [e.states[0, 0] for e in scored.episodes]
    np.testing.assert_allclose([g.target[0] for g in scored.goals], np.add(firsts, 1.0), rtol=1e-6)
    assert len({float(g.target[0]) for g in scored.goals}) == 5
    once: list[Goal] = []
    solve.evaluate(WALK, lambda goal: once.append(goal) or (lambda _: 2), range(5))
    assert len(once) == 1  # one goal: compiled once
    with pytest.raises(SapSomError, match="draws its goal each episode"):
        drawn.goal()
    with pytest.raises(SapSomError, match="gave 1 components, not 2"):
        replace(WALK, goal_of=lambda given, state: (0.0,)).goal(np.zeros(2), np.zeros(2))


def test_practice_learns_from_the_agents_own_control() -> None:
    practising = replace(WALK, recipe=replace(WALK.recipe, practice_episodes=4, practice_steps=30))
    plain, _ = solve.run(solve.SolveConfig(WALK_ID, seed=3, episodes=2), task=WALK)
    results, solved = solve.run(solve.SolveConfig(WALK_ID, seed=3, episodes=2), task=practising)
    assert results["training"]["episodes"] == plain["training"]["episodes"] + 4
    added = results["training"]["env_steps"] - plain["training"]["env_steps"]
    assert 4 <= added <= 4 * 30
    assert solved.agent.model.episodes_trained > len(solved.agent.explored)
    drawn = replace(practising, goal_of=lambda given, state: (0.9, 0.0))
    with pytest.raises(SapSomError, match="cannot practise"):
        solve.run(solve.SolveConfig(WALK_ID, seed=3, episodes=2), task=drawn)


def test_reachers_state_and_goal() -> None:
    """q1 is unwrapped across the +-pi line; the goal's joint angles put the
    arm's fingertip on the target (forward kinematics of the links), on the
    turn of q1 nearest the state."""

    def observation(q1: float, q2: float) -> np.ndarray:
        return np.array(
            [np.cos(q1), np.cos(q2), np.sin(q1), np.sin(q2), 0.0, 0.0, 0.5, -0.5, 0.0, 0.0],
            np.float32,
        )

    first = tasks.reacher_joints(observation(3.1, 0.2), None).astype(np.float32)
    np.testing.assert_allclose(first, [3.1, 0.2, 0.5, -0.5], rtol=1e-5)
    crossed = tasks.reacher_joints(observation(3.2, 0.2), first)
    assert crossed[0] == pytest.approx(3.2, abs=1e-5)  # not 3.2 - 2 pi
    l1, l2 = tasks.REACHER_LINKS
    for target, state in (((0.12, 0.08), (0.0, 0.0)), ((-0.15, -0.02), (2 * np.pi, 1.0))):
        given = np.zeros(10, np.float32)
        given[4:6] = target
        q1, q2, v1, v2 = tasks.reacher_goal(given, np.array([*state, 0.0, 0.0], np.float32))
        tip = (l1 * np.cos(q1) + l2 * np.cos(q1 + q2), l1 * np.sin(q1) + l2 * np.sin(q1 + q2))
        np.testing.assert_allclose(tip, target, atol=1e-6)
        assert abs(q1 - state[0]) <= np.pi + 1e-9
        assert (v1, v2) == (0.0, 0.0)
    ended = Episode(np.zeros((3, 4), np.float32), np.zeros(2, np.int64), False)
    assert not tasks.reaches(ended)
    assert tasks.reaches(replace(ended, rewards=np.array([-0.5, -0.01])))
    assert not tasks.reaches(replace(ended, rewards=np.array([-0.01, -0.05])))


def test_reachers_geometry_is_the_environments() -> None:
    pytest.importorskip("mujoco", reason="Reacher needs the tasks extra")
    env = gymnasium.make("Reacher-v5").unwrapped
    env.reset(seed=0)
    given = np.asarray(env._get_obs(), np.float32)
    q1, q2, _, _ = tasks.reacher_goal(given, np.zeros(4, np.float32))
    env.set_state(np.array([q1, q2, *env.data.qpos[2:]]), np.zeros(env.model.nv))
    tip = env.get_body_com("fingertip")[:2]
    np.testing.assert_allclose(tip, given[4:6], atol=1e-4)


def test_the_landers_flight_state_and_landing() -> None:
    """The flight state drops the leg contacts; a landing is an episode that
    ended at rest (its last reward holds the +100), not a crash's -100 or a time-out."""
    obs = np.array([0.1, 1.2, -0.3, -0.4, 0.05, -0.06, 1.0, 0.0], np.float32)
    state = tasks.lander_flight_state(obs, None)
    np.testing.assert_array_equal(state, obs[:6])
    assert state.dtype == np.float64
    rest = Episode(
        np.zeros((3, 6), np.float32), np.zeros(2, np.int64), True, np.array([-2.0, 99.0])
    )
    assert tasks.lands(rest)
    assert not tasks.lands(replace(rest, rewards=np.array([-2.0, -100.0])))
    assert not tasks.lands(replace(rest, terminated=False))
    assert not tasks.lands(replace(rest, rewards=None))


def test_tabular_q_learning_bins_and_learns_on_the_reward() -> None:
    env = GymnasiumEnvironment(WALK_ID, max_steps=100)
    with pytest.raises(SapSomError, match="low <= high"):
        learn_q(env, 10, low=[0.0, 0.0], high=[-1.0, 1.0], seed=0)
    table = learn_q(
        env, 20_000, low=[-1.0, -0.1], high=[1.0, 0.1], seed=0, settings=QLearningSettings(bins=6)
    )
    assert table.index([-1.0, -0.1]) == 0
    assert table.index([5.0, 5.0]) == 35
    assert table.index([0.0, 0.0]) == 3 * 6 + 3
    assert table.ends[-1] == 20_000
    scored = solve.evaluate(WALK, lambda _: table.act, range(20))
    assert scored.scores(WALK)["success_rate"] == 1.0  # the walk is easy with a reward


def test_solve_reaches_the_goal_of_a_registered_environment(tmp_path: Path) -> None:
    results, solved = solve.run(solve.SolveConfig(WALK_ID, seed=1, episodes=30))
    assert results["env_id"] == WALK_ID
    assert results["seed"] == 1
    assert results["training"]["env_steps"] == solved.agent.env_steps > 0
    assert results["training"]["episodes"] == 90
    ev = results["evaluation"]
    assert set(ev) >= {"episodes", "success_rate", "mean_steps", "mean_return"}
    assert ev["episodes"] == 30
    assert ev["success_rate"] >= 0.9, ev
    assert ev["mean_return"] == pytest.approx(-ev["mean_steps"])
    assert results["baselines"]["random"]["success_rate"] < ev["success_rate"]
    assert results["baselines"]["q_learning"]["env_steps"] == results["training"]["env_steps"]
    written = solve.write_outputs(results, solved, tmp_path)
    written += figures.save_all(solved, tmp_path)
    names = {p.name for p in written}
    assert {"results.json", "report.md", "model.safetensors", "episode.gif"} <= names
    assert {f"{s}.png" for s in ("learning_curves", "codebook", "traces")} <= names
    assert json.loads((tmp_path / "results.json").read_text())["evaluation"] == ev
    report = (tmp_path / "report.md").read_text()
    assert "| SapSom (no reward) | 30 |" in report
    assert "Goal: position 0.9 (precision 1), velocity 0 (precision 0);" in report
    loaded = SapSom.load(tmp_path / "model.safetensors")
    assert loaded.recognition_weights is not None


def test_solve_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["solve", WALK_ID, "--seed", "2", "--out", str(tmp_path), "--episodes", "5"]
    assert cli.main([*argv, "--quick", "--no-figures", "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert f"{WALK_ID} seed 2: success" in out
    assert json.loads((tmp_path / "results.json").read_text())["quick"] is True
    assert cli.main(["solve", "Nothing-v0", "--out", str(tmp_path)]) == 1
    assert "no task is registered" in capsys.readouterr().err


def test_solve_evaluates_the_tasks_own_number_of_episodes_unless_told() -> None:
    few = replace(WALK, evaluation_episodes=4)
    results, _ = solve.run(solve.SolveConfig(WALK_ID, seed=2, quick=True), task=few)
    assert results["evaluation"]["episodes"] == 4
    results, _ = solve.run(solve.SolveConfig(WALK_ID, seed=2, episodes=3, quick=True), task=few)
    assert results["evaluation"]["episodes"] == 3
    assert tasks.get("dm_control/cartpole-swingup-v0").evaluation_episodes == 10
    assert tasks.get("MountainCar-v0").evaluation_episodes == 100
    with pytest.raises(SapSomError, match="evaluation_episodes"):
        replace(WALK, evaluation_episodes=0)
    with pytest.raises(SapSomError, match="episodes must be >= 1"):
        solve.SolveConfig(WALK_ID, episodes=0)


#: The observation's components as gymnasium's documentation of each environment names them.
OBSERVATIONS = {
    "CartPole-v1": ("x", "x_dot", "theta", "theta_dot"),
    "MountainCar-v0": ("position", "velocity"),
    "Acrobot-v1": (
        "cos(theta1)",
        "sin(theta1)",
        "cos(theta2)",
        "sin(theta2)",
        "theta1_dot",
        "theta2_dot",
    ),
    "Pendulum-v1": ("cos(theta)", "sin(theta)", "theta_dot"),
    "InvertedPendulum-v5": ("x", "theta", "x_dot", "theta_dot"),
    "InvertedDoublePendulum-v5": ("x", "theta1", "theta2", "x_dot", "theta1_dot", "theta2_dot"),
    "Reacher-v5": ("q1", "q2", "q1_dot", "q2_dot"),
    "LunarLander-v3": ("x", "y", "vx", "vy", "angle", "angular_velocity"),
}


@pytest.mark.parametrize("env_id", sorted(OBSERVATIONS))
def test_every_task_runs_its_quick_budget(env_id: str) -> None:
    if env_id.startswith(("Inverted", "Reacher")):
        pytest.importorskip("mujoco", reason="the MuJoCo tasks need the tasks extra")
    if env_id.startswith("LunarLander"):
        pytest.importorskip("Box2D", reason="LunarLander needs the tasks extra")
    results, solved = solve.run(solve.SolveConfig(env_id, episodes=3, quick=True))
    task = tasks.get(env_id)
    names = OBSERVATIONS[env_id]
    assert task.component_names() == names
    assert results["task"]["observation"] == list(names)
    assert len(names) == solved.agent.model.dim
    # The figures and the report name the components as the environment does.
    traced = figures.traces(solved)
    assert [ax.get_ylabel() for ax in traced.axes[: len(names)]] == list(names)
    i, j = figures.plot_dims(task)
    (ax,) = figures.codebook(solved).axes[:1]
    assert (ax.get_xlabel(), ax.get_ylabel()) == (names[i], names[j])
    goal = solve.report(results).split("Goal: ", 1)[1]
    assert [part.split(" ")[0] for part in goal.split(";")[0].split(", ")] == list(names)
    ev = results["evaluation"]
    assert ev["episodes"] == 3
    assert 0.0 <= ev["success_rate"] <= 1.0
    assert 1 <= ev["mean_steps"] <= task.max_steps
    assert len(solved.training_curve) == task.quick[0] + task.quick[1] * (1 + task.recipe.replays)
    practice = task.quick_recipe().practice_episodes
    assert results["training"]["episodes"] == sum(task.quick) + practice
    assert results["training"]["env_steps"] > 0
    assert "mean return" in solve.summary(results)
    if task.action_values is not None:
        np.testing.assert_array_equal(solved.agent.model.action_values[:, 0], task.action_values)


def test_a_study_runs_solve_over_seeds_with_task_overrides(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    grid = tmp_path / "solve.toml"
    grid.write_text(
        'experiment = "solve"\nseeds = "0-1"\n[base]\nenv_id = "Pendulum-v1"\nquick = true\n'
        'episodes = 2\n"recipe.rows" = 5\n[grid]\n"recipe.planning.discount" = [0.9, 0.99]\n'
    )
    argv = ["study", "solve", "--grid", str(grid), "--out", str(tmp_path / "s"), "--workers", "0"]
    assert cli.main([*argv, "--no-figures", "--no-progress"]) == 0
    summary = json.loads((tmp_path / "s" / "summary.json").read_text())
    text = json.dumps(summary)
    assert "sapsom.mean_return" in text
    assert "q_learning.mean_return" in text
    runs = sorted((tmp_path / "s" / "runs").glob("*.json"))
    assert len(runs) == 4
    assert {json.loads(r.read_text())["results"]["seed"] for r in runs} == {0, 1}
    with pytest.raises(SystemExit):
        cli.main(["study", "solve", "--seeds", "0", "--env"])
    assert cli.main(["study", "solve", "--seeds", "0", "--out", str(tmp_path / "x")]) == 1
    assert "solve needs env_id" in capsys.readouterr().err
