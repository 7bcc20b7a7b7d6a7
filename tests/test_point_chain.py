"""The value planner on the point chain: its points' values against a float64
numpy solve of the same rule (the readout chain's follows, Shepard's weights
over the nearest points, value iteration), its decisions and unit tables from
those values, and what it refuses (Pendulum's resting state is
tested beside the readout chain's).
"""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np
import pytest
from sapsom_rs import Goal, PlannerSpec, SapSom
from test_readout_chain import UPRIGHT, follow, trained


@pytest.fixture(scope="module")
def cartpole() -> SapSom:
    return trained()


@pytest.fixture(scope="module")
def weighted() -> SapSom:
    """The same pushes, recognised in a weighted metric."""
    return trained(recognition_weights=[1.0, 0.5, 4.0, 1.0])


@pytest.fixture(scope="module")
def forces() -> SapSom:
    """The same pushes, learned by a model that knows the force each action
    stands for (its readout on ``(u, v)``, which ``action_input`` steps by)."""
    return trained(action_values=[-1.0, 1.0])


def shepard(model: SapSom, points: np.ndarray, y: np.ndarray, k: int) -> dict[int, float]:
    """The ``k`` points nearest ``y`` in the recognition metric (ties by
    index) and their inverse-distance weights; a point at distance 0 alone."""
    weights = model.recognition_weights
    lam = np.ones(points.shape[1]) if weights is None else np.asarray(weights, np.float64)
    d = (lam * (points.astype(np.float64) - y.astype(np.float64)) ** 2).sum(axis=1)
    near = np.lexsort((np.arange(len(d)), d))[:k]
    if d[near[0]] == 0.0:
        return {int(near[0]): 1.0}
    w = 1.0 / d[near]
    return {int(j): float(v) for j, v in zip(near, w / w.sum(), strict=True)}


@pytest.mark.parametrize(("hold", "max_hold", "at_end"), [(1, 1, "stay"), (2, 4, "stop")])
@pytest.mark.parametrize("model_name", ["cartpole", "weighted", "forces"])
def test_the_point_values_are_the_fixed_point_of_the_numpy_rule(
    request: pytest.FixtureRequest, model_name: str, hold: int, max_hold: int, at_end: str
) -> None:
    """Each action's own readout in the plain and the weighted metric; the
    readout on ``(u, v_a)`` (``action_input``) with a step cost."""
    model = request.getfixturevalue(model_name)
    discount, k = 0.95, 3
    goal = Goal(UPRIGHT.target, UPRIGHT.precision, imprint=False, at_end=at_end)
    options: dict[str, object] = {
        "samples": 4,
        "hold": hold,
        "max_hold": max_hold,
        "discount": discount,
    }
    if model_name == "forces":
        options |= {"action_input": True, "step_cost": 2.0}
    planner = model.planner(goal, "value", chain="points", neighbours=k, **options)
    chain = planner.point_chain
    assert chain is not None
    assert planner.readout_chain is None
    # The points are the readout chain's of the same synthesis.
    readout = model.planner(goal, "value", chain="readout", **options).readout_chain
    assert readout is not None
    points, units = chain["points"], readout["point_units"]
    np.testing.assert_array_equal(points, readout["points"])
    n_points, n_actions = len(points), model.n_actions
    rule = {"hold": hold, "max_hold": max_hold, "discount": discount, "goal": goal}
    rule |= {key: options[key] for key in ("action_input", "step_cost") if key in options}

    def outcome(x: np.ndarray, s: int, a: int) -> tuple[float, dict[int, float]]:
        cost, _, mass, landing = follow(model, x, s, a, **rule)
        if mass <= 0.0:
            return cost, {}
        return cost, {j: mass * w for j, w in shepard(model, points, landing, k).items()}

    cost = np.zeros((n_actions, n_points))
    landing = np.zeros((n_actions, n_points, n_points))
    for i in range(n_points):
        for a in range(n_actions):
            cost[a, i], weights = outcome(points[i], int(units[i]), a)
            for j, m in weights.items():
                landing[a, i, j] = m
    assert (landing.sum(axis=2) <= discount + 1e-12).all()
    v = np.zeros(n_points)
    for _ in range(20_000):
        new = (cost + landing @ v).min(axis=0)
        if np.max(np.abs(new - v)) < 1e-12:
            break
        v = new
    # Value iteration stops within 1e-4 of the largest value (its bound).
    tolerance = 1e-4 * np.abs(v).max()
    np.testing.assert_allclose(chain["values"], v, rtol=0, atol=tolerance)

    # The unit tables: the decision's action values at every codebook vector.
    codebook = model.codebook.reshape(model.n_units, -1)
    for s, w in enumerate(codebook):
        for a in range(n_actions):
            c, weights = outcome(w, s, a)
            q = c + sum(m * v[j] for j, m in weights.items())
            assert planner.q_values[a, s] == pytest.approx(q, abs=2 * tolerance)
    # A decision from a state off the codebook follows the state itself.
    rng = np.random.default_rng(5)
    for u in rng.normal(0.0, [0.3, 0.5, 0.05, 0.5], size=(20, 4)).astype(np.float32):
        s = model.winner(u)
        q = [
            c + sum(m * v[j] for j, m in weights.items())
            for c, weights in (outcome(u, s, a) for a in range(n_actions))
        ]
        np.testing.assert_allclose(planner.action_values(u), q, rtol=0, atol=2 * tolerance)
        if np.sort(q)[1] - np.min(q) > 4 * tolerance:
            assert planner.act(u) == int(np.argmin(q))


def test_outside_its_region_a_local_lqr_leaves_the_decision_to_the_points(
    cartpole: SapSom,
) -> None:
    alone = cartpole.planner(UPRIGHT, "value", chain="points", samples=4)
    hybrid = cartpole.planner(UPRIGHT, "value", chain="points", samples=4, local="lqr")
    level, ctg = hybrid.region, hybrid.cost_to_go
    assert level is not None
    assert ctg is not None
    p, g = ctg["p"], hybrid.target.astype(np.float64)
    rng = np.random.default_rng(2)
    outside = 0
    for u in rng.normal(0.0, [0.5, 1.0, 0.15, 1.0], size=(60, 4)).astype(np.float32):
        z = np.append(u.astype(np.float64) - g, 1.0)
        if z @ p @ z > 2 * level:
            outside += 1
            assert hybrid.act(u) == alone.act(u)
    assert outside > 10


def test_a_table_planner_s_action_values_are_its_winner_s_column(cartpole: SapSom) -> None:
    planner = cartpole.planner(UPRIGHT, "value", chain="readout", samples=4)
    for u in np.random.default_rng(1).normal(0.0, 0.2, size=(10, 4)).astype(np.float32):
        s = cartpole.winner(u)
        np.testing.assert_array_equal(planner.action_values(u), planner.q_values[:, s])
    u = np.zeros(4, dtype=np.float32)
    for refused in (
        cartpole.planner(UPRIGHT, "lqr"),
        cartpole.planner(UPRIGHT, "value", chain="readout", neighbours=4),
    ):
        with pytest.raises(ValueError, match="keeps no action values"):
            refused.action_values(u)
    with pytest.raises(ValueError, match="state"):
        planner.action_values(np.zeros(3))


def test_a_point_chain_refuses_more_landings_than_it_can_hold(cartpole: SapSom) -> None:
    with pytest.raises(ValueError, match="landings"):
        cartpole.planner(UPRIGHT, "value", chain="points", samples=1024, neighbours=1024)


@pytest.mark.parametrize("action_input", [False, True])
def test_a_point_chain_plans_the_decisions_it_makes(forces: SapSom, action_input: bool) -> None:
    """A plan steps the readout the chain steps: each action's own, or the
    one on ``(u, v_a)``."""
    planner = forces.planner(UPRIGHT, "value", chain="points", samples=4, action_input=action_input)
    assert planner.spec.action_input is action_input
    u = np.array([0.0, 0.1, 0.02, -0.1], dtype=np.float32)
    plan = forces.planner(UPRIGHT, planner.spec).plan(u, steps=5)
    assert plan.actions[0] == planner.act(u)
    states = np.asarray(plan.states)
    assert states.shape == (5, 4)
    np.testing.assert_array_equal(plan.actions[1], planner.act(states[0]))
    a = plan.actions[0]
    own, pooled = steps_of(forces, u, a)
    assert not np.allclose(own, pooled, rtol=0, atol=1e-4)
    np.testing.assert_allclose(states[0], pooled if action_input else own, rtol=0, atol=1e-6)
    with pytest.raises(ValueError, match="give steps"):
        planner.plan(u)


def steps_of(model: SapSom, u: np.ndarray, a: int) -> tuple[np.ndarray, np.ndarray]:
    """One step from ``u`` under action ``a``: by the action's own readout, and
    by the readout on ``(u, v_a)``."""
    own = model.predict(u, [a], readout="local_linear")[0]
    pooled = model.predict_inputs(u, model.action_values[a][None, :], readout="local_linear")[0]
    return own, pooled


def test_a_hybrid_plans_each_decision_on_the_readout_its_controller_uses(forces: SapSom) -> None:
    """With ``action_input`` the point chain's decisions are planned on the
    readout on ``(u, v_a)``, LQR's (inside its region) on each action's own,
    which LQR was compiled on."""
    hybrid = forces.planner(
        UPRIGHT, "value", chain="points", samples=4, local="lqr", action_input=True
    )
    level, ctg = hybrid.region, hybrid.cost_to_go
    assert level is not None
    assert ctg is not None
    p, g = ctg["p"], hybrid.target.astype(np.float64)
    rng = np.random.default_rng(3)
    starts = np.concatenate(
        [
            rng.normal(0.0, [0.5, 1.0, 0.15, 1.0], size=(40, 4)),
            g + rng.normal(0.0, [0.01, 0.01, 0.002, 0.01], size=(20, 4)),
        ]
    ).astype(np.float32)
    seen = set()
    for u in starts:
        z = np.append(u.astype(np.float64) - g, 1.0)
        v = z @ p @ z
        if abs(v - level) < 1e-3 * max(level, 1.0):
            continue  # too near the region's border for float32's cost-to-go
        plan = hybrid.plan(u, steps=1)
        own, pooled = steps_of(forces, u, plan.actions[0])
        assert not np.allclose(own, pooled, rtol=0, atol=1e-4)
        np.testing.assert_allclose(
            np.asarray(plan.states)[0], own if v <= level else pooled, rtol=0, atol=1e-6
        )
        seen.add(bool(v <= level))
    assert seen == {True, False}


def test_a_point_spec_defaults_and_round_trips() -> None:
    spec = PlannerSpec("value", chain="points", local="lqr")
    assert (spec.chain, spec.neighbours, spec.hold, spec.samples) == ("points", 16, 2, 16)
    assert spec.readout == "local_linear"
    assert pickle.loads(pickle.dumps(spec)) == spec == PlannerSpec(**spec.to_dict())
    assert spec != PlannerSpec("value", chain="readout", local="lqr", neighbours=16)


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"blend": 10.0}, "point chain"),
        ({"horizon": 5}, "no horizon"),
        ({"neighbours": 0}, "neighbours must be"),
    ],
)
def test_a_point_chain_refuses_what_it_does_not_take(
    options: dict[str, object], match: str
) -> None:
    with pytest.raises(ValueError, match=match):
        PlannerSpec("value", chain="points", **options)  # type: ignore[arg-type]


def test_a_point_chain_says_why_it_has_no_policy_artifact(cartpole: SapSom, tmp_path: Path) -> None:
    planner = cartpole.planner(UPRIGHT, "value", chain="points", samples=2)
    with pytest.raises(ValueError, match="nearest-neighbour search"):
        planner.save_policy(tmp_path / "policy.bin")
    assert not (tmp_path / "policy.bin").exists()


def test_a_point_chain_on_the_action_input_needs_action_values(cartpole: SapSom) -> None:
    with pytest.raises(ValueError, match="no action values"):
        cartpole.planner(UPRIGHT, "value", chain="points", action_input=True)
