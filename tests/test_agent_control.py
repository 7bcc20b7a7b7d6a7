"""The agent's planning, goal babbling and control with learning, and the recipes.

Small maps and budgets; each test checks values against an independent
computation (the native control loops, a hand-written schedule, counters).
"""

from __future__ import annotations

from dataclasses import fields, replace

import numpy as np
import pytest
from sapsom_rs import Goal, SapSom, SapSomError, exponential_schedule
from sapsom_rs.agent import SapSomAgent
from sapsom_rs.env import (
    CARTPOLE_MIRROR,
    NativeEnvironment,
    Planning,
    Symmetry,
    control_episodes,
)
from sapsom_rs.loops import _learning_rollout, _table_decision
from sapsom_rs.recipes import IMPROVED, PAPER, Babbling, ablations, train_agent

BALANCE = Goal([0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 1.0], imprint=False)
VALUE = Planning("value", discount=0.9)


def small(recipe=PAPER, **changes):  # type: ignore[no-untyped-def]
    return replace(recipe, rows=6, cols=6, **changes).scaled(
        pretrain_episodes=20, train_episodes=60
    )


@pytest.fixture(scope="module")
def trained() -> SapSomAgent:
    return train_agent(small(IMPROVED), seed=3, backend="native")


def test_train_agent_is_the_papers_schedule() -> None:
    agent = train_agent(small(), seed=2, backend="native")
    by_hand = SapSomAgent(rows=6, cols=6, seed=2, backend="native").pretrain(20).learn(60)
    assert PAPER.symmetry is None
    assert agent.model.to_bytes() == by_hand.model.to_bytes()
    assert agent.env_steps == by_hand.env_steps
    assert agent.env_steps == agent.model.steps_trained - 80, "one state more than steps"


def test_the_improved_recipe_reaches_the_model_and_the_agent(trained: SapSomAgent) -> None:
    np.testing.assert_array_equal(trained.model.recognition_weights, IMPROVED.recognition_weights)
    assert trained.planning == IMPROVED.planning
    assert trained.goals_in_metric
    planned = trained.planned(BALANCE)
    np.testing.assert_array_equal(planned.precision, [0, 0, 100, 1])
    np.testing.assert_array_equal(planned.target, BALANCE.target)
    state = np.array([0.01, 0.0, 0.02, -0.1], dtype=np.float32)
    improved = IMPROVED.planning.as_dict()
    assert trained.predict(state, BALANCE) == trained.model.act(state, planned, **improved)
    paper = trained.predict(state, BALANCE, planning=Planning())
    assert paper == trained.model.act(state, planned)
    trained.goals_in_metric = False
    assert trained.planned(BALANCE) is BALANCE
    trained.goals_in_metric = True


def test_ablations_change_one_ingredient_each() -> None:
    variants = ablations(IMPROVED)
    assert [v.name for v in variants] == [
        "paper's search planner",
        "paper's Euclidean metric",
        "without the mirror symmetry",
        "goal precision in raw units",
        "plus curious exploration",
        "plus goal babbling",
        "plus learning during control",
    ]
    for variant in variants:
        changed = [
            f.name
            for f in fields(IMPROVED)
            if f.name != "name" and getattr(variant, f.name) != getattr(IMPROVED, f.name)
        ]
        assert len(changed) == 1, (variant.name, changed)
    everything = replace(IMPROVED, curiosity=0.5, babbling=Babbling(), learn_during_control=True)
    names = [v.name for v in ablations(everything)]
    assert names[4:] == [
        "random pushes only",
        "without goal babbling",
        "without learning during control",
    ]


def test_control_with_learning_in_python_is_the_native_loop(trained: SapSomAgent) -> None:
    """The loop the gymnasium backend runs, here on the native CartPole, against
    ``SapSom.control_cartpole_online``: the same actions and the same learned model."""
    python_model = SapSom.from_bytes(trained.model.to_bytes())
    native_model = SapSom.from_bytes(trained.model.to_bytes())
    env = NativeEnvironment()
    seeds = [11, 12]
    episodes = [
        _learning_rollout(
            python_model,
            env,
            env.reset(s),
            _table_decision(python_model, BALANCE, VALUE.spec()),
            80,
        )
        for s in seeds
    ]
    run = native_model.control_cartpole_online(BALANCE, seeds, max_steps=80, **VALUE.as_dict())
    for i, episode in enumerate(episodes):
        assert episode.steps == run.steps[i]
        np.testing.assert_array_equal(episode.actions, run.actions[i, : run.steps[i]])
    assert python_model.to_bytes() == native_model.to_bytes()
    assert python_model.episodes_trained == trained.model.episodes_trained + 2


def test_control_plans_for_the_goal_in_the_metric(trained: SapSomAgent) -> None:
    episodes = trained.control(BALANCE, [8, 9], max_steps=40)
    planner = trained.model.planner(trained.planned(BALANCE), **IMPROVED.planning.as_dict())
    for e in episodes:
        np.testing.assert_array_equal(e.actions, planner.act_batch(e.states[:-1]))


def test_agent_control_learns_only_when_asked(trained: SapSomAgent) -> None:
    agent = SapSomAgent.from_model(
        SapSom.from_bytes(trained.model.to_bytes()), backend="native", planning=VALUE
    )
    before = agent.model.to_bytes()
    frozen = agent.control(BALANCE, [1, 2], max_steps=30)
    assert agent.model.to_bytes() == before
    assert agent.env_steps == 0
    learned = agent.control(BALANCE, [1, 2], max_steps=30, learn=True)
    assert agent.model.to_bytes() != before
    assert agent.env_steps == sum(e.steps for e in learned)
    # The first decision of each is the same: nothing was learned before it.
    assert [e.actions[0] for e in learned] == [e.actions[0] for e in frozen]
    default = SapSomAgent.from_model(SapSom.from_bytes(before), backend="native", planning=VALUE)
    default.learn_during_control = True
    again = default.control(BALANCE, [1, 2], max_steps=30)
    assert [e.steps for e in again] == [e.steps for e in learned]


def test_control_episodes_native_matches_the_planner(trained: SapSomAgent) -> None:
    planner = trained.model.planner(BALANCE, **VALUE.as_dict())
    episodes = control_episodes(
        trained.model, BALANCE, [5, 6], backend="native", planning=VALUE, max_steps=40
    )
    for e in episodes:
        np.testing.assert_array_equal(e.actions, planner.act_batch(e.states[:-1]))


def test_goal_babbling_spends_its_budget_and_is_seeded() -> None:
    babbling = Babbling(env_steps=700, max_steps=90, epsilon=0.2)
    runs = []
    for _ in range(2):
        agent = train_agent(small(IMPROVED, symmetry=None), seed=4, backend="native")
        before_steps, before_states = agent.env_steps, agent.model.steps_trained
        episodes_before = agent.model.episodes_trained
        lengths: list[int] = []
        agent.babble(
            babbling.env_steps,
            babbling.goals,
            epsilon=babbling.epsilon,
            max_steps=babbling.max_steps,
            callback=lambda _, stats, out=lengths: out.append(stats.transitions),
        )
        assert agent.env_steps - before_steps == 700 == sum(lengths)
        assert max(lengths) <= 90
        episodes = agent.model.episodes_trained - episodes_before
        assert episodes == len(lengths)
        assert agent.model.steps_trained - before_states == 700 + episodes
        runs.append(agent.model.to_bytes())
    assert runs[0] == runs[1], "one seed fixes babbling too"


def test_babbling_goals_are_the_balance_goal_or_raw_tilts() -> None:
    babbling = Babbling(balance_share=0.5)
    rng = np.random.default_rng(0)
    goals = [babbling.goals(rng) for _ in range(200)]
    balance = [g for g in goals if not np.any(g.target)]
    assert 60 < len(balance) < 140
    for g in goals:
        assert not g.imprint
        np.testing.assert_array_equal(g.precision, [0, 0, 1, 1])
        assert abs(g.target[2]) <= 0.2
        assert abs(g.target[3]) <= 2.0


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"env_steps": 0}, "env_steps"),
        ({"env_steps": 10, "max_steps": 0}, "max_steps"),
        ({"env_steps": 10, "epsilon": 1.5}, "epsilon"),
    ],
)
def test_bad_babbling_arguments_are_refused(
    trained: SapSomAgent, kwargs: dict[str, float], message: str
) -> None:
    with pytest.raises(SapSomError, match=message):
        trained.babble(goals=Babbling().goals, **kwargs)  # type: ignore[arg-type]


def test_curious_exploration_picks_the_most_novel_action() -> None:
    model = SapSom(rows=4, cols=4, seed=0)
    state = np.zeros(4, dtype=np.float32)
    np.testing.assert_array_equal(model.novelty(state), [1.0, 1.0])
    assert model.curious_action(state) == 0
    pushes_left = np.array([[0, 0, 0, 0], [0, -0.2, 0, 0.3]], dtype=np.float32)
    for _ in range(30):
        model.train_episode(pushes_left, [0])
    novelty = model.novelty(state)
    column = model.transitions[:, :, model.winner(state)]
    n = model.n_units
    expected = 1 - (column.max(axis=1) - np.float32(1 / n)) / (1 - np.float32(1 / n))
    np.testing.assert_allclose(novelty, np.clip(expected, 0, 1), rtol=1e-6)
    assert novelty[0] < novelty[1] == 1.0
    assert model.curious_action(state) == 1


def test_curiosity_zero_is_the_papers_exploration_and_one_is_all_curious() -> None:
    paper = SapSomAgent(rows=5, cols=5, seed=1, backend="native").pretrain(5).learn(10)
    zero = SapSomAgent(rows=5, cols=5, seed=1, backend="native").pretrain(5)
    zero.learn(10, curiosity=0.0)
    assert zero.model.to_bytes() == paper.model.to_bytes()
    curious = SapSomAgent(rows=5, cols=5, seed=1, backend="native").pretrain(5)
    curious.learn(10, curiosity=0.5)
    assert curious.model.to_bytes() != paper.model.to_bytes()
    assert curious.env_steps == curious.model.steps_trained - 15
    with pytest.raises(SapSomError, match="curiosity"):
        curious.learn(1, curiosity=1.5)


def test_a_symmetry_learns_each_episode_and_its_mirror_image() -> None:
    mirrored = SapSomAgent(rows=5, cols=5, seed=3, backend="native", symmetry=CARTPOLE_MIRROR)
    mirrored.pretrain(4).learn(6)
    # By hand: the same random episodes (the same seed), each followed by its mirror.
    plain = SapSomAgent(rows=5, cols=5, seed=3, backend="native")
    by_hand = SapSom(rows=5, cols=5, seed=3)
    sigmas, etas = exponential_schedule(8.0, 0.1, 4), exponential_schedule(0.3, 0.01, 4)
    for k in range(4):
        e = plain._explore()
        by_hand.pretrain_episode(e.states, sigma=sigmas[k], eta=etas[k])
        by_hand.pretrain_episode(-e.states, sigma=sigmas[k], eta=etas[k])
    for _ in range(6):
        e = plain._explore()
        by_hand.train_episode(e.states, e.actions)
        by_hand.train_episode(-e.states, 1 - e.actions)
    assert mirrored.model.to_bytes() == by_hand.to_bytes()
    assert mirrored.env_steps == plain.env_steps, "mirror images are not environment steps"
    assert mirrored.model.episodes_trained == 12


def test_a_symmetry_must_fit_the_model() -> None:
    with pytest.raises(SapSomError, match="permutation of the 2 actions"):
        SapSomAgent(rows=4, cols=4, backend="native", symmetry=Symmetry((-1.0,) * 4, (0, 0)))
    with pytest.raises(SapSomError, match="4 signs"):
        SapSomAgent(rows=4, cols=4, backend="native", symmetry=Symmetry((-1.0,) * 3, (1, 0)))
