"""The value planner on a chain synthesised from the readouts, and with a local
LQR: the synthesis against a float64 numpy walk of the same rule (on the
readout's own predictions), value iteration on the synthesised chain, the
region where LQR holds on a system whose region is known, Pendulum's resting
state, and the planner specification those options travel in.
"""

from __future__ import annotations

import pickle
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from sapsom_rs import Goal, PlannerSpec, SapSom
from test_model_control import train

UPRIGHT = Goal([0.0, 0.0, 0.0, 0.0], [1.0, 1.0, 100.0, 1.0], imprint=False, at_end="stay")


def trained(**options: object) -> SapSom:
    """A 6 x 6 map learned from 40 random-push episodes of the native
    CartPole, with ``options`` for the model."""
    model = SapSom(rows=6, cols=6, seed=4, readout_ridge=1e-6, learn_termination=True, **options)  # type: ignore[arg-type]
    return train(model, 40, seed=2)


@pytest.fixture(scope="module")
def cartpole() -> SapSom:
    return trained()


@pytest.fixture(scope="module")
def cartpole_forces() -> SapSom:
    """The same pushes, learned by a model that knows the force each action
    stands for (so it learns the readout on ``(u, v)`` too)."""
    return trained(action_values=[-1.0, 1.0])


def follow(
    model: SapSom,
    x: np.ndarray,
    s: int,
    a: int,
    *,
    hold: int,
    max_hold: int,
    discount: float,
    step_cost: float = 0.0,
    goal: Goal = UPRIGHT,
    action_input: bool = False,
) -> tuple[float, int, float, np.ndarray]:
    """The module's rule in float64 on the readout's own steps (each
    action's own, or with ``action_input`` the readout on ``(u, v_a)``): the
    discounted cost (each step's goal distance plus ``step_cost``), the
    landing unit, the discounted surviving mass and the landing state."""
    target = goal.target.astype(np.float64)
    precision = goal.precision.astype(np.float64)
    ends = model.ends
    assert ends is not None
    # What an end costs: the unit's cost at every step left, or nothing.
    stay = 1.0 / (1.0 - discount) if goal.at_end == "stay" else 0.0
    cost, mass, beta, unit, current = 0.0, 1.0, 1.0, s, x
    for step in range(1, max_hold + 1):
        if action_input:
            v = model.action_values[a][None, :]
            nxt = model.predict_inputs(current, v, readout="local_linear")[0]
        else:
            nxt = model.predict(current, [a], readout="local_linear")[0]
        unit = model.winner(nxt)
        tau = float(ends[unit])
        c = float(np.sum(precision * (nxt.astype(np.float64) - target) ** 2)) + step_cost
        cost += beta * mass * c * (1.0 - tau + tau * stay)
        mass *= 1.0 - tau
        beta *= discount
        current = nxt
        if (step >= hold and unit != s) or mass <= 0.0:
            break
    return cost, unit, beta * mass, current


@pytest.mark.parametrize(
    ("hold", "max_hold", "step_cost", "at_end"),
    [
        (1, 1, 0.0, "stay"),
        (2, 2, 0.0, "stay"),
        (2, 6, 0.0, "stay"),
        (2, 6, 3.0, "stay"),
        (2, 6, 3.0, "stop"),
    ],
)
def test_the_synthesised_chain_follows_each_prototype_by_the_rule(
    cartpole: SapSom, hold: int, max_hold: int, step_cost: float, at_end: str
) -> None:
    discount = 0.95
    goal = Goal(UPRIGHT.target, UPRIGHT.precision, imprint=False, at_end=at_end)
    planner = cartpole.planner(
        goal,
        "value",
        chain="readout",
        samples=1,
        hold=hold,
        max_hold=max_hold,
        discount=discount,
        step_cost=step_cost,
    )
    chain = planner.readout_chain
    assert chain is not None
    n, k = cartpole.n_units, cartpole.n_actions
    np.testing.assert_array_equal(chain["points"], cartpole.codebook.reshape(n, -1))
    np.testing.assert_array_equal(chain["point_units"], np.arange(n))
    for s in range(n):
        for a in range(k):
            cost, landing, mass, _ = follow(
                cartpole,
                chain["points"][s],
                s,
                a,
                hold=hold,
                max_hold=max_hold,
                discount=discount,
                step_cost=step_cost,
                goal=goal,
            )
            np.testing.assert_allclose(chain["cost"][a, s], cost, rtol=1e-9, atol=1e-12)
            expected = np.zeros(n)
            expected[landing] = mass
            np.testing.assert_allclose(chain["landing"][a, :, s], expected, rtol=1e-9, atol=1e-12)
    assert (chain["landing"].sum(axis=1) <= discount + 1e-12).all()


@pytest.mark.parametrize("action_input", [False, True])
def test_a_chain_steps_by_the_readout_that_takes_the_action_as_an_input(
    cartpole_forces: SapSom, action_input: bool
) -> None:
    model, discount = cartpole_forces, 0.95
    planner = model.planner(
        UPRIGHT,
        "value",
        chain="readout",
        samples=1,
        hold=2,
        max_hold=6,
        discount=discount,
        action_input=action_input,
    )
    assert planner.spec.action_input is action_input
    chain = planner.readout_chain
    assert chain is not None
    for s in range(model.n_units):
        for a in range(model.n_actions):
            cost, landing, mass, _ = follow(
                model,
                chain["points"][s],
                s,
                a,
                hold=2,
                max_hold=6,
                discount=discount,
                action_input=action_input,
            )
            np.testing.assert_allclose(chain["cost"][a, s], cost, rtol=1e-9, atol=1e-12)
            assert chain["landing"][a, landing, s] == pytest.approx(mass, rel=1e-9, abs=1e-12)
    # The two readouts are different fits: the chains differ.
    spec = planner.spec.to_dict() | {"action_input": not action_input}
    other = model.planner(UPRIGHT, PlannerSpec(**spec)).readout_chain
    assert other is not None
    assert not np.allclose(other["cost"], chain["cost"])


def test_a_chain_on_the_action_input_needs_action_values(cartpole: SapSom) -> None:
    with pytest.raises(ValueError, match="no action values"):
        cartpole.planner(UPRIGHT, "value", chain="readout", action_input=True)


def test_the_values_are_the_fixed_point_of_the_semi_markov_chain(cartpole: SapSom) -> None:
    planner = cartpole.planner(UPRIGHT, "value", chain="readout", hold=2, max_hold=4)
    chain = planner.readout_chain
    assert chain is not None
    cost, landing = chain["cost"], chain["landing"]
    v = np.zeros(cartpole.n_units)
    for _ in range(20_000):
        q = cost + np.einsum("ajs,j->as", landing, v)
        new = q.min(axis=0)
        if np.max(np.abs(new - v)) < 1e-12:
            break
        v = new
    q = cost + np.einsum("ajs,j->as", landing, v)
    # Value iteration stops within 1e-4 of the largest value (its bound).
    tolerance = 1e-4 * np.abs(v).max()
    np.testing.assert_allclose(planner.values, v, rtol=0, atol=tolerance)
    np.testing.assert_allclose(planner.q_values, q, rtol=0, atol=2 * tolerance)
    np.testing.assert_array_equal(planner.policy, np.argmin(planner.q_values, axis=0))


@pytest.mark.parametrize("chain", ["counted", "readout"])
def test_a_step_cost_is_paid_on_every_step(cartpole: SapSom, chain: str) -> None:
    # With at_end="stay" every step pays kappa, ended or not: the values
    # shift by kappa / (1 - beta) and the plan stays (kappa = 0: the paper's).
    kappa, discount = 2.0, 0.9
    paper = cartpole.planner(UPRIGHT, "value", chain=chain, discount=discount)
    timed = cartpole.planner(UPRIGHT, "value", chain=chain, discount=discount, step_cost=kappa)
    assert paper.spec.step_cost == 0.0
    assert timed.spec.step_cost == kappa
    np.testing.assert_allclose(timed.costs, paper.costs + kappa, rtol=1e-12)
    tolerance = 1e-4 * np.abs(timed.values).max()
    np.testing.assert_allclose(
        timed.values, paper.values + kappa / (1 - discount), rtol=0, atol=2 * tolerance
    )
    gap = np.sort(paper.q_values, axis=0)
    clear = gap[1] - gap[0] > 4 * tolerance
    assert clear.sum() > cartpole.n_units // 2
    np.testing.assert_array_equal(timed.policy[clear], paper.policy[clear])


def test_a_unit_s_draws_are_in_its_cell_and_seeded(cartpole: SapSom) -> None:
    def chain(seed: int) -> dict[str, np.ndarray]:
        out = cartpole.planner(UPRIGHT, "value", chain="readout", samples=8, seed=seed)
        assert out.readout_chain is not None
        return out.readout_chain

    first, again, other = chain(1), chain(1), chain(2)
    for key in ("cost", "landing", "points"):
        np.testing.assert_array_equal(first[key], again[key])
    assert not np.array_equal(first["points"], other["points"])
    np.testing.assert_array_equal(cartpole.winners(first["points"]), first["point_units"])
    units = first["point_units"]
    assert (np.diff(units) >= 0).all()
    assert set(units) == set(range(cartpole.n_units))
    # Each unit's first point is its codebook vector.
    starts = np.searchsorted(units, np.arange(cartpole.n_units))
    np.testing.assert_array_equal(first["points"][starts], cartpole.codebook.reshape(36, 4))


def test_a_blend_mixes_in_the_counted_column_by_its_support(cartpole: SapSom) -> None:
    alone = cartpole.planner(UPRIGHT, "value", chain="readout", samples=1).readout_chain
    light = cartpole.planner(UPRIGHT, "value", chain="readout", samples=1, blend=1e9).readout_chain
    heavy = cartpole.planner(UPRIGHT, "value", chain="readout", samples=1, blend=1e-9).readout_chain
    assert alone is not None
    assert light is not None
    assert heavy is not None
    # A support far above every count keeps the readouts' chain; far below,
    # the counted chain wherever it has data.
    np.testing.assert_allclose(light["landing"], alone["landing"], atol=1e-6)
    counted = np.clip(cartpole.transitions, 0.0, None)
    trained = counted.sum(axis=1) > 0
    for a, s in zip(*np.nonzero(trained), strict=True):
        column = counted[a, :, s] / counted[a, :, s].sum()
        kept = np.nonzero(column >= 1e-3)[0]
        assert set(np.nonzero(heavy["landing"][a, :, s] > 1e-9)[0]) <= set(kept)


# -- the local LQR and its region ----------------------------------------------------------


def unstable_model() -> SapSom:
    """``x' = 1.1 x + 0.1 a``, ``a`` in {-1, 0, 1}: with pushes of at most
    0.1, the goal 0 is reachable from exactly ``|x| < 1``."""
    rng = np.random.default_rng(0)
    model = SapSom(rows=1, cols=24, dim=1, n_actions=3, seed=1, readout_ridge=1e-9)
    for _ in range(300):
        x = [rng.uniform(-2.0, 2.0)]
        actions = rng.integers(3, size=20)
        for a in actions:
            x.append(1.1 * x[-1] + 0.1 * (a - 1))
        states = np.array(x, dtype=np.float32)[:, None]
        keep = np.abs(states[:, 0]) <= 2.5
        n = int(np.argmin(keep)) if not keep.all() else len(states)
        if n >= 2:
            model.train_episode(states[:n], actions[: n - 1])
    return model


def test_the_local_lqr_region_is_where_the_goal_can_be_held() -> None:
    model = unstable_model()
    goal = Goal([0.0], [1.0], imprint=False)
    planner = model.planner(goal, "value", chain="readout", local="lqr", discount=0.99)
    level = planner.region
    assert level is not None
    assert np.isfinite(level)
    assert planner.cost_to_go is not None
    p = planner.cost_to_go["p"]
    xs = np.linspace(-2.0, 2.0, 4001)
    inside = xs[(p[0, 0] * xs**2 + 2 * p[0, 1] * xs + p[1, 1]) <= level]
    # The true region is |x| < 1: the estimate is on the model's points, so
    # it reaches up to the last point inside it.
    assert 0.8 <= -inside.min() <= 1.0 + 1e-3
    assert 0.8 <= inside.max() <= 1.0 + 1e-3
    # Inside, LQR decides: it pushes towards the goal, and holds it there.
    for x, expected in ((0.5, 0), (-0.5, 2)):
        assert planner.act([x]) == expected
    x = np.array([0.7])
    for _ in range(200):
        x = 1.1 * x + 0.1 * (planner.act(x.astype(np.float32)) - 1)
    assert abs(x[0]) < 0.1


def test_without_a_local_lqr_there_is_no_region(cartpole: SapSom) -> None:
    assert cartpole.planner(UPRIGHT, "value", chain="readout").region is None
    assert cartpole.planner(UPRIGHT, "lqr").region is None


# -- Pendulum: rest is not a fixed point -------------------------------------------------------


@pytest.mark.parametrize(
    "chain",
    [
        {"chain": "readout", "hold": 2, "max_hold": 20},
        {"chain": "points", "hold": 1, "samples": 8},
    ],
)
def test_the_resting_pendulum_is_not_a_fixed_point_of_the_plan(chain: dict[str, object]) -> None:
    env = gym.make("Pendulum-v1")
    rng = np.random.default_rng(3)
    model = SapSom(rows=10, cols=10, dim=3, n_actions=3, seed=2, readout_ridge=1e-6)
    torques = np.array([-2.0, 0.0, 2.0], dtype=np.float32)
    for episode in range(40):
        obs, _ = env.reset(seed=100 + episode)
        states, actions = [obs], []
        for _ in range(100):
            a = int(rng.integers(3))
            obs, *_ = env.step(torques[a : a + 1])
            states.append(obs)
            actions.append(a)
        model.train_episode(np.array(states), np.array(actions))
    goal = Goal([1.0, 0.0, 0.0], [1.0, 1.0, 0.1], imprint=False)
    planner = model.planner(goal, "value", discount=0.99, **chain)  # type: ignore[arg-type]
    env.reset(seed=0)
    env.unwrapped.state = np.array([np.pi, 0.0])
    obs = np.array([-1.0, 0.0, 0.0], dtype=np.float32)
    angles = []
    for _ in range(150):
        a = planner.act(obs)
        obs, *_ = env.step(torques[a : a + 1])
        angles.append(np.arctan2(obs[1], obs[0]))
    # From rest at the bottom the plan pumps: the pendulum swings well away.
    assert np.max(np.abs(np.pi - np.abs(angles))) > 1.0
    env.close()


# -- the specification ---------------------------------------------------------------------


def test_a_spec_fills_in_its_defaults_and_round_trips() -> None:
    spec = PlannerSpec("value", chain="readout", local="lqr")
    assert (spec.planner, spec.chain, spec.hold, spec.max_hold, spec.samples) == (
        "value",
        "readout",
        2,
        2,
        16,
    )
    assert spec.readout == "local_linear"
    assert spec.local == "lqr"
    assert spec.seed == 0
    assert pickle.loads(pickle.dumps(spec)) == spec
    assert PlannerSpec(**spec.to_dict()) == spec
    assert spec != PlannerSpec("value", chain="readout", hold=3)
    assert spec.step_cost == 0.0
    assert PlannerSpec("lqr").step_cost is None
    timed = PlannerSpec("value", chain="readout", step_cost=0.5)
    assert pickle.loads(pickle.dumps(timed)) == timed == PlannerSpec(**timed.to_dict())
    assert timed != spec
    assert spec.action_input is False
    assert PlannerSpec("value").action_input is None
    pooled = PlannerSpec("value", chain="readout", action_input=True)
    assert pickle.loads(pickle.dumps(pooled)) == pooled == PlannerSpec(**pooled.to_dict())
    assert pooled != spec
    assert "readout" in repr(spec)
    assert PlannerSpec("value").chain == "counted"
    assert PlannerSpec("value").readout == "mode"


def test_a_spec_and_its_keywords_plan_the_same(cartpole: SapSom) -> None:
    spec = PlannerSpec("value", chain="readout", samples=4)
    by_spec = cartpole.planner(UPRIGHT, spec)
    by_keywords = cartpole.planner(UPRIGHT, "value", chain="readout", samples=4)
    assert by_spec.spec == spec == by_keywords.spec
    np.testing.assert_array_equal(by_spec.values, by_keywords.values)
    state = np.zeros(4, dtype=np.float32)
    assert cartpole.act(state, UPRIGHT, spec) == by_spec.act(state)
    with pytest.raises(TypeError, match="carries its options"):
        cartpole.planner(UPRIGHT, spec, samples=4)


@pytest.mark.parametrize(
    ("name", "options", "match"),
    [
        ("search", {"chain": "readout"}, "only the value planner"),
        ("value", {"hold": 3}, "readout chain"),
        ("value", {"chain": "readout", "horizon": 5}, "no horizon"),
        ("value", {"chain": "readout", "hold": 0}, "hold must be"),
        ("value", {"chain": "readout", "hold": 4, "max_hold": 2}, "max_hold"),
        ("value", {"chain": "readout", "samples": 0}, "samples"),
        ("value", {"chain": "readout", "blend": -1.0}, "blend"),
        ("value", {"chain": "sideways"}, "chain"),
        ("value", {"local": "pid"}, "local"),
        ("lqr", {"local": "lqr"}, "only the value planner"),
        ("search", {"action_cost": 0.1}, "action cost"),
        ("mpc", {"step_cost": 1.0}, "only the value planner takes a step cost"),
        ("value", {"step_cost": -1.0}, "step_cost must be"),
        ("value", {"step_cost": float("nan")}, "step_cost must be"),
        ("value", {"step_cost": float("inf")}, "step_cost must be"),
        ("value", {"action_input": True}, "readout chain"),
        ("mpc", {"action_input": False}, "readout chain"),
    ],
)
def test_a_spec_refuses_what_its_planner_does_not_take(
    name: str, options: dict[str, object], match: str
) -> None:
    with pytest.raises(ValueError, match=match):
        PlannerSpec(name, **options)  # type: ignore[arg-type]


def test_a_hybrid_says_why_it_has_no_policy_artifact(cartpole: SapSom, tmp_path: Path) -> None:
    planner = cartpole.planner(UPRIGHT, "value", chain="readout", local="lqr")
    with pytest.raises(ValueError, match="switches between its table and LQR"):
        planner.save_policy(tmp_path / "policy.bin")
    assert not (tmp_path / "policy.bin").exists()
    # The table alone exports.
    cartpole.planner(UPRIGHT, "value", chain="readout").save_policy(tmp_path / "policy.bin")
    assert (tmp_path / "policy.bin").stat().st_size > 0
