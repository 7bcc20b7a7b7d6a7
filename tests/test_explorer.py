"""Exploration planned on the model (``SapSom.explorer``): its bonuses and
values against a float64 numpy value iteration of the same rule on the readout
chain's landings, its preference for options never tried, its errors, and the
agent's directed exploration episodes."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from sapsom_rs import Goal, PlannerSpec, SapSom, SapSomError
from sapsom_rs.agent import SapSomAgent
from sapsom_rs.env import Planning
from sapsom_rs.recipes import Directed, train_agent
from sapsom_rs.tasks.registry import get
from test_model_control import train

CHAIN_PLANNING = Planning("value", discount=0.9, chain="readout", hold=2, max_hold=4, samples=8)
CHAIN = CHAIN_PLANNING.spec()


@pytest.fixture(scope="module")
def cartpole() -> SapSom:
    return train(SapSom(rows=5, cols=5, seed=3, learn_termination=True), 30, seed=1)


def novelty_values(model: SapSom, support: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The module's rule in float64: the bonuses from the readouts' counts and
    value iteration ``U = max_a b + M U`` on the landings of the same chain."""
    anywhere = Goal(np.zeros(model.dim), np.zeros(model.dim), imprint=False)
    chain = model.planner(anywhere, CHAIN).readout_chain
    assert chain is not None
    np.testing.assert_array_equal(chain["cost"], 0.0)
    landing = chain["landing"].astype(np.float64)
    bonus = support / (model.readout_stats["weight"] + support)
    values = np.zeros(model.n_units)
    for _ in range(10_000):
        q = bonus + np.einsum("kjs,j->ks", landing, values)
        new = q.max(axis=0)
        if np.abs(new - values).max() < 1e-12:
            break
        values = new
    return bonus, q, new


@pytest.mark.parametrize("support", [1.0, 10.0])
def test_the_explorer_solves_the_novelty_values_of_the_readout_chain(
    cartpole: SapSom, support: float
) -> None:
    explorer = cartpole.explorer(CHAIN, support=support)
    bonus, q, values = novelty_values(cartpole, support)
    np.testing.assert_allclose(explorer.bonus, bonus, rtol=1e-12)
    # Value iteration stops within VALUE_TOLERANCE (1e-4) of the largest value.
    within = 1e-4 * values.max()
    np.testing.assert_allclose(explorer.values, values, rtol=0, atol=within)
    np.testing.assert_allclose(explorer.q_values, q, rtol=0, atol=within)
    # The policy is greedy in Q wherever one action is clearly the better.
    clear = np.sort(q, axis=0)[-1] - np.sort(q, axis=0)[-2] > 4 * within
    np.testing.assert_array_equal(explorer.policy[clear], q.argmax(axis=0)[clear])
    assert explorer.support == support
    assert explorer.iterations >= 1
    states = np.random.default_rng(0).normal(0.0, 0.05, size=(20, 4)).astype(np.float32)
    np.testing.assert_array_equal(
        explorer.act_batch(states), explorer.policy[cartpole.winners(states)]
    )
    assert explorer.act(states[0]) == explorer.policy[cartpole.winner(states[0])]


def test_an_option_never_tried_is_the_one_explored() -> None:
    # Only action 0 was ever pushed: action 1 earns the whole bonus everywhere.
    model = SapSom(rows=4, cols=4, seed=0)
    rng = np.random.default_rng(0)
    for _ in range(10):
        states = np.cumsum(rng.normal(0.0, 0.02, size=(30, 4)), axis=0).astype(np.float32)
        model.train_episode(states, np.zeros(29, np.int64), terminated=False)
    explorer = model.explorer(CHAIN, support=10.0)
    np.testing.assert_array_equal(explorer.bonus[1], 1.0)
    assert (explorer.bonus[0] < 1.0).all()
    np.testing.assert_array_equal(explorer.policy, 1)


@pytest.mark.parametrize(
    ("spec", "support", "message"),
    [
        (PlannerSpec("value"), 10.0, "readout chain"),
        (PlannerSpec("value", chain="readout", local="lqr"), 10.0, "local controller"),
        (PlannerSpec("search", horizon=2), 10.0, "readout chain"),
        (CHAIN, 0.0, "support"),
        (CHAIN, float("nan"), "support"),
    ],
)
def test_an_explorer_refuses_another_planner_and_a_bad_support(
    cartpole: SapSom, spec: PlannerSpec, support: float, message: str
) -> None:
    with pytest.raises(SapSomError, match=message):
        cartpole.explorer(spec, support=support)


def test_a_model_without_readouts_has_no_explorer() -> None:
    model = train(SapSom(rows=3, cols=3, seed=0, learn_readouts=False), 3, seed=0)
    with pytest.raises(SapSomError):
        model.explorer(CHAIN)


def test_directed_exploration_learns_its_episodes_and_is_seeded() -> None:
    def agent() -> SapSomAgent:
        a = SapSomAgent(
            env_id="MountainCar-v0",
            rows=5,
            cols=5,
            seed=7,
            exploration_steps=60,
            planning=CHAIN_PLANNING,
        )
        a.pretrain(2).learn(3)
        return a

    first, second = agent(), agent()
    before = first.env_steps
    # With epsilon 0 every action is the explorer's, compiled before the episode.
    explorer = first.model.explorer(CHAIN, support=5.0)
    seen: list[int] = []
    first.explore(1, support=5.0, epsilon=0.0, callback=lambda k, _: seen.append(k))
    episode = first.explored[-1]
    np.testing.assert_array_equal(episode.actions, explorer.act_batch(episode.states[:-1]))
    first.explore(1, support=5.0, epsilon=0.5, callback=lambda k, _: seen.append(k + 1))
    second.explore(1, support=5.0, epsilon=0.0).explore(1, support=5.0, epsilon=0.5)
    assert seen == [0, 1]
    assert len(first.explored) == 5
    assert first.env_steps == before + sum(len(e.actions) for e in first.explored[3:])
    for a, b in zip(first.explored, second.explored, strict=True):
        np.testing.assert_array_equal(a.actions, b.actions)
    for bad in ({"epsilon": 1.5}, {"support": -1.0}):
        with pytest.raises(SapSomError):
            first.explore(1, **bad)


def test_a_recipe_with_directed_exploration_explores_after_its_random_pushes() -> None:
    # MountainCar's recipe plans on the point chain; its explorer reads those points'
    # readout chain alone.
    task = get("MountainCar-v0")
    recipe = replace(task.recipe, directed=Directed(episodes=4, support=5.0))
    quick = recipe.scaled(pretrain_episodes=2, train_episodes=3)
    assert quick.directed == Directed(episodes=1, support=5.0)
    agent = train_agent(
        quick,
        seed=3,
        env_id=task.env_id,
        action_repeat=task.action_repeat,
        progress=False,
        **task.model_options(),
    )
    assert len(agent.explored) == quick.train_episodes + 1
    assert recipe.to_dict()["directed"] == {"episodes": 4, "support": 5.0, "epsilon": 0.2}
