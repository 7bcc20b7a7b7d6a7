"""The goal as a rest point: continuous LQR on one fit pooled over the units
nearest the goal, its region on the model, and the chain switched to it,
against float64 numpy computations of the same rules."""

from __future__ import annotations

import numpy as np
import pytest
from sapsom_rs import Goal, SapSom, SapSomError
from sapsom_rs.agent import SapSomAgent
from sapsom_rs.env import GymnasiumEnvironment, Planning
from sapsom_rs.hold import RestHold
from sapsom_rs.loops import control_episodes, rollout
from test_continuous_actions import pendulum_step, trained

GOAL = Goal([0.0, 0.0], [1.0, 0.1], imprint=False)


@pytest.fixture(scope="module")
def pendulum() -> SapSom:
    return trained(pendulum_step, seed=5)


def pooled_at_rest(model: SapSom, goal: Goal, share: float) -> dict[str, np.ndarray]:
    """``A``, ``B``, ``c`` of the rule of ``continuous_planner(pool=share)``
    from the model's statistics, in float64."""
    st = {k: v[0] for k, v in model.action_readout_stats.items()}
    w, mu_x, mu_d, s_xx, s_dx = (st[k] for k in ("weight", "mean_state", "mean_displacement",
                                                  "state_scatter", "cross_scatter"))  # fmt: skip
    g, pi = np.asarray(goal.target, np.float64), np.asarray(goal.precision, np.float64)

    def pool(units: list[int]) -> tuple[float, np.ndarray, np.ndarray]:
        total = w[units].sum()
        mx = (w[units, None] * mu_x[units]).sum(0) / total
        md = (w[units, None] * mu_d[units]).sum(0) / total
        sxx = sum(s_xx[s] + w[s] * np.outer(mu_x[s] - mx, mu_x[s] - mx) for s in units)
        sdx = sum(s_dx[s] + w[s] * np.outer(mu_d[s] - md, mu_x[s] - mx) for s in units)
        return total, sxx, sdx

    n = len(w)
    w_all, sxx_all, _ = pool(list(range(n)))
    distance = ((model.codebook.astype(np.float64) - g) ** 2 * pi).sum(1)
    order = sorted(range(n), key=lambda s: (distance[s], s))
    units, held = [], 0.0
    for s in order:
        if held >= share * w_all:
            break
        held += w[s]
        units.append(s)
    w_near, sxx, sdx = pool(units)
    ridge = 0.02 * w_near * np.diag(sxx_all) / w_all
    j = sdx @ np.linalg.inv(sxx + np.diag(ridge))
    d = len(g)
    a = np.eye(d) + j[:, :d]
    b = j[:, d:]
    centre = model.action_values.mean(axis=0)
    return {"a": a, "b": b, "c": g - a @ g - b @ centre}


@pytest.mark.parametrize("share", [0.05, 0.3, 1.0])
def test_the_pooled_fit_at_rest_is_numpys_on_the_same_statistics(
    pendulum: SapSom, share: float
) -> None:
    planner = pendulum.continuous_planner(GOAL, pool=share)
    lin = planner.linearisation()
    expected = pooled_at_rest(pendulum, GOAL, share)
    for key in ("a", "b", "c"):
        np.testing.assert_allclose(lin[key], expected[key], rtol=1e-4, atol=1e-5)
    assert np.abs(expected["b"]).max() > 0.01, "the fit must move the state with the torque"


def test_at_rest_the_goal_is_a_fixed_point_that_lqr_leaves_alone(pendulum: SapSom) -> None:
    planner = pendulum.continuous_planner(GOAL, pool=0.3)
    lin = planner.linearisation()
    g = np.zeros(2)
    np.testing.assert_allclose(lin["a"] @ g + lin["b"] @ [0.0] + lin["c"], g, atol=1e-12)
    np.testing.assert_allclose(planner.gain[:, -1], 0.0, atol=1e-9)
    np.testing.assert_allclose(planner.act(g), [0.0], atol=1e-9)
    assert planner.excess(g) == pytest.approx(0.0, abs=1e-9)
    assert planner.excess([0.5, 0.0]) > 0.0
    # The unit's own fit at the same goal is another model.
    unit = pendulum.continuous_planner(GOAL).linearisation()
    assert not np.allclose(unit["a"], lin["a"])


def settled_by_numpy(planner) -> tuple[np.ndarray, np.ndarray, float]:
    """The unclamped loop's rest point ``e*``, the Lyapunov matrix ``L`` of
    ``F^T L F - L = -I`` (by the Kronecker form, not the core's doubling)
    and the level ``gamma`` up to which no action is clamped."""
    lin, k = planner.linearisation(), planner.gain
    low, high = planner.bounds
    d = lin["a"].shape[0]
    k_e, offset = k[:, :d], k[:, d]
    f = lin["a"] - lin["b"] @ k_e
    drift = lin["c"]  # A g + B v_bar + c - g with the goal g = 0 and v_bar = 0
    lyapunov = np.linalg.solve(np.eye(d * d) - np.kron(f.T, f.T), np.eye(d).ravel())
    lyapunov = lyapunov.reshape(d, d)
    rest = np.linalg.solve(np.eye(d) - f, drift - lin["b"] @ offset)
    held = -k_e @ rest - offset
    margin = np.minimum(high - held, held - low)
    reach = np.einsum("ji,ik,jk->j", k_e, np.linalg.inv(lyapunov), k_e)
    return rest, lyapunov, float(np.min(margin**2 / reach))


def region_by_numpy(planner, starts: np.ndarray, horizon: int, share: float) -> float:
    """The rule of :meth:`ContinuousPlanner.region`, in float64."""
    lin, p, k = planner.linearisation(), planner.cost_to_go, planner.gain
    low, high = planner.bounds
    g = np.zeros(2)
    rest, lyapunov, gamma = settled_by_numpy(planner)

    def excess(u: np.ndarray) -> float:
        z = np.append(u - g, 1.0)
        return float(z @ p @ z - p[-1, -1])

    def settled(u: np.ndarray) -> bool:
        x = u - g - rest
        return bool(x @ lyapunov @ x <= gamma)

    runs = []
    for x in starts.astype(np.float32).astype(np.float64):
        u, first = x.copy(), excess(x)
        settles = settled(u)
        for _ in range(horizon):
            v = np.clip(-k @ np.append(u - g, 1.0), low, high)
            u = lin["a"] @ u + lin["b"] @ v + lin["c"]
            settles = settles or settled(u)
        runs.append((first, settles or excess(u) < first * 0.1))
    runs.sort(key=lambda r: r[0])
    level, converged = -np.inf, 0
    for i, (first, ok) in enumerate(runs):
        converged += ok
        if ok and converged >= share * (i + 1):
            level = first
    return level


def test_the_region_is_where_the_clamped_loop_converges(pendulum: SapSom) -> None:
    planner = pendulum.continuous_planner(GOAL, pool=0.3, action_cost=0.5)
    starts = np.random.default_rng(0).uniform([-3.0, -6.0], [3.0, 6.0], size=(400, 2))
    level = planner.region(starts, horizon=60, share=0.9)
    assert level == pytest.approx(region_by_numpy(planner, starts, 60, 0.9), rel=1e-9)
    inside = [u for u in starts if planner.excess(u) <= level]
    assert 0 < len(inside) < len(starts), "the box must bound the region"
    # Stricter asks give smaller regions.
    assert planner.region(starts, horizon=60, share=1.0) <= level
    assert planner.region(starts) == planner.region(starts, horizon=100, share=0.8)


def test_a_start_where_no_action_is_clamped_converges_however_slowly(pendulum: SapSom) -> None:
    """Inside the ellipsoid on which LQR's loop is never clamped every start
    converges, even in one step, where its cost has not yet fallen to a
    tenth; outside it and far from the goal, one step proves nothing."""
    planner = pendulum.continuous_planner(GOAL, pool=0.3, action_cost=0.5)
    rest, lyapunov, gamma = settled_by_numpy(planner)
    starts = np.random.default_rng(1).uniform([-3.0, -6.0], [3.0, 6.0], size=(2000, 2))
    starts = starts.astype(np.float32)
    quad = np.einsum("ni,ij,nj->n", starts - rest, lyapunov, starts - rest)
    settled, far = starts[quad <= gamma * 0.99], starts[quad > gamma * 1.01]
    assert len(settled) > 10
    assert len(far) > 10
    excess = np.array([planner.excess(u) for u in settled])
    assert planner.region(settled, horizon=1, share=1.0) == pytest.approx(excess.max())
    # The clamp binds somewhere just outside: the ellipsoid reaches the box.
    edge = far[np.argsort(quad[quad > gamma * 1.01])[:50]]
    assert np.abs(np.array([planner.act(u) for u in edge])).max() == pytest.approx(
        planner.bounds[1][0], rel=0.05
    )


def test_bad_pools_and_regions_raise_clear_errors(pendulum: SapSom) -> None:
    for share in (0.0, -0.1, 1.5, float("nan")):
        with pytest.raises(SapSomError, match="pooled share"):
            pendulum.continuous_planner(GOAL, pool=share)
    planner = pendulum.continuous_planner(GOAL, pool=0.3)
    with pytest.raises(SapSomError, match="share"):
        planner.region(np.zeros((3, 2)), share=0.0)
    with pytest.raises(SapSomError, match="horizon"):
        planner.region(np.zeros((3, 2)), horizon=0)
    with pytest.raises(SapSomError, match="shape"):
        planner.region(np.zeros((3, 3)))
    with pytest.raises(SapSomError, match="finite"):
        planner.region([[np.nan, 0.0]])
    with pytest.raises(SapSomError, match="action values"):
        SapSom(rows=2, cols=2, dim=2, n_actions=3).continuous_planner(GOAL, pool=0.3)


def test_the_hold_is_lqr_inside_its_region_and_the_chain_outside(pendulum: SapSom) -> None:
    chain = pendulum.planner(GOAL, "value")
    starts = np.random.default_rng(1).uniform([-3.0, -6.0], [3.0, 6.0], size=(400, 2))
    hold = RestHold(pendulum, GOAL, chain, starts, 0.3, action_cost=0.5)
    assert hold.lqr.action_cost == 0.5
    assert hold.level == hold.lqr.region(starts)
    near, far = np.array([0.05, 0.0]), np.array([3.0, 6.0])
    assert hold.holds(near)
    assert not hold.holds(far)
    np.testing.assert_array_equal(hold.act(near), hold.lqr.act(near))
    assert hold.act(far) == chain.act(far)


@pytest.mark.parametrize(
    "kwargs",
    [{"rest_pool": 0.0}, {"rest_pool": 1.5}, {"rest_pool": float("nan")},
     {"planner": "lqr", "continuous": True, "rest_pool": 0.1}],
)  # fmt: skip
def test_a_planning_with_a_bad_rest_pool_is_refused(kwargs: dict) -> None:
    kwargs = {"planner": "value", **kwargs}
    with pytest.raises(SapSomError, match="rest_pool"):
        Planning(**kwargs)


def test_control_loops_refuse_a_planning_with_the_rest_hold(pendulum: SapSom) -> None:
    planning = Planning("value", rest_pool=0.1, action_cost=0.3)
    # The hold's LQR takes the action cost; the chain's spec takes neither.
    assert "rest_pool" not in planning.as_dict()
    assert "action_cost" not in planning.as_dict()
    assert planning.spec().planner == "value"
    with pytest.raises(SapSomError, match="rest hold"):
        control_episodes(pendulum, GOAL, [0], backend="gymnasium", env_id="Pendulum-v1",
                         planning=planning, max_steps=5, learn=False)  # fmt: skip


def test_an_episode_mixing_model_actions_and_forces_records_an_input_for_every_step() -> None:
    """The hold answers action indices outside its region and forces inside:
    the episode's inputs stay aligned with its actions."""
    env = GymnasiumEnvironment("Pendulum-v1", actions=[-2.0, 0.0, 2.0])
    first = env.reset(0)
    choices = iter([0, np.array([0.7]), 2, np.array([-1.3]), 1])
    episode = rollout(env, first, lambda _: next(choices), 5)
    assert episode.inputs is not None
    np.testing.assert_array_equal(episode.inputs, [[-2.0], [0.7], [2.0], [-1.3], [0.0]])
    np.testing.assert_array_equal(episode.actions, [0, 1, 2, 0, 1])
    # An episode of model actions alone records none, as before.
    first = env.reset(0)
    assert rollout(env, first, lambda _: 1, 3).inputs is None


def test_an_agent_decides_by_the_hold_it_is_planned_with() -> None:
    """Pendulum's agent with the rest hold: its decider and predict push
    LQR's force at the top and an action index far from it, and a planning
    without the hold answers indices only."""
    agent = SapSomAgent(env_id="Pendulum-v1", rows=4, cols=4, actions=[-2.0, 0.0, 2.0],
                        exploration_steps=50, seed=2)  # fmt: skip
    agent.pretrain(2).learn(20)
    goal = Goal([1.0, 0.0, 0.0], [1.0, 1.0, 0.1], imprint=False)
    planning = Planning("value", rest_pool=0.3)
    decide = agent.decider(goal, planning=planning)
    hold = decide.__self__
    assert isinstance(hold, RestHold)
    starts = np.vstack([e.states for e in agent.explored])
    assert hold.level == hold.lqr.region(starts), "the region comes from the explored states"
    top, side = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    np.testing.assert_allclose(decide(top), hold.lqr.act(top))
    np.testing.assert_allclose(agent.predict(top, goal, planning=planning), decide(top))
    # A level below the side's excess leaves the side to the chain.
    hold.level = 0.5 * hold.lqr.excess(side)
    assert hold.holds(top)
    assert isinstance(decide(side), int)
    assert decide(side) == agent.decider(goal, planning=Planning("value"))(side)
    assert isinstance(agent.decider(goal, planning=Planning("value"))(top), int)
