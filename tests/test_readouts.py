"""The continuous readouts against numpy computations of the same rules.

Small maps, a few episodes: every statistic, Jacobian, prediction and rollout
decision of the Rust core is recomputed here from first principles.
"""

from __future__ import annotations

import itertools
import json
import subprocess
import sys
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest
from sapsom_rs import CartPole, Goal, SapSom, SapSomError
from sapsom_rs.env import Episode
from sapsom_rs.linear_baseline import LinearDynamics
from sapsom_rs.paper.experiments import pendulum_prediction

FLOOR = 1e-3  # READOUT_FLOOR of rust/readout.rs
RIDGE = 0.01


def _episodes(n: int, seed: int) -> list[tuple[npt.NDArray[np.float32], list[int]]]:
    pole = CartPole(seed=seed)
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        states = [np.asarray(pole.reset(seed=seed * 1000 + k), dtype=np.float32)]
        actions: list[int] = []
        while True:
            a = int(rng.integers(2))
            obs, fell = pole.step(a)
            actions.append(a)
            states.append(np.asarray(obs, dtype=np.float32))
            if fell or len(actions) >= 60:
                break
        out.append((np.array(states), actions))
    return out


@pytest.fixture(scope="module")
def learned() -> tuple[SapSom, list[Any]]:
    """A 4x4 model trained by streaming, and every (action, u, d, h_s) sample the
    readouts should have learned, with h from the recognition of u before its
    presentation (the order training uses)."""
    model = SapSom(rows=4, cols=4, seed=3, readout_ridge=RIDGE)
    for states, _ in _episodes(5, seed=1):
        model.pretrain_episode(states, sigma=2.0, eta=0.2)
    samples = []
    for states, actions in _episodes(12, seed=2):
        h_prev = None
        for t, u in enumerate(states):
            p = model.recognition_density(u).astype(np.float64)
            h = p / p.max()
            if t == 0:
                model.begin_episode(u)
            else:
                model.observe(actions[t - 1], u)
                samples.append((actions[t - 1], states[t - 1], u - states[t - 1], h_prev))
            h_prev = h
        model.end_episode()
    return model, samples


def _reference_stats(
    samples: list[Any], n_actions: int, n_units: int, dim: int
) -> dict[str, npt.NDArray[np.float64]]:
    """Two-pass weighted means and scatters per (action, unit)."""
    w = np.zeros((n_actions, n_units))
    mu_u = np.zeros((n_actions, n_units, dim))
    mu_d = np.zeros((n_actions, n_units, dim))
    s_uu = np.zeros((n_actions, n_units, dim, dim))
    s_du = np.zeros((n_actions, n_units, dim, dim))
    for a in range(n_actions):
        mine = [(u, d, h) for b, u, d, h in samples if b == a]
        if not mine:
            continue
        us = np.array([m[0] for m in mine], dtype=np.float64)
        ds = np.array([m[1] for m in mine], dtype=np.float64)
        hs = np.array([m[2] for m in mine])
        hs = np.where(hs >= FLOOR, hs, 0.0)
        for s in range(n_units):
            h = hs[:, s]
            if h.sum() == 0:
                continue
            w[a, s] = h.sum()
            mu_u[a, s] = h @ us / h.sum()
            mu_d[a, s] = h @ ds / h.sum()
            cu, cd = us - mu_u[a, s], ds - mu_d[a, s]
            s_uu[a, s] = (cu * h[:, None]).T @ cu
            s_du[a, s] = (cd * h[:, None]).T @ cu
    return {
        "weight": w,
        "mean_state": mu_u,
        "mean_displacement": mu_d,
        "state_scatter": s_uu,
        "cross_scatter": s_du,
    }


def test_statistics_are_the_weighted_means_and_scatters(learned: Any) -> None:
    model, samples = learned
    stats = model.readout_stats
    reference = _reference_stats(samples, model.n_actions, model.n_units, model.dim)
    assert stats["weight"].sum() > 0
    for key, expected in reference.items():
        np.testing.assert_allclose(stats[key], expected, rtol=2e-5, atol=1e-9, err_msg=key)


def test_local_maps_solve_the_ridge_regression(learned: Any) -> None:
    model, _ = learned
    stats, maps = model.readout_stats, model.local_maps()
    np.testing.assert_array_equal(maps["known"], stats["weight"] > 0)
    for a, s in itertools.product(range(model.n_actions), range(model.n_units)):
        if not maps["known"][a, s]:
            continue
        s_uu, s_du = stats["state_scatter"][a, s], stats["cross_scatter"][a, s]
        system = s_uu + RIDGE * np.diag(np.diag(s_uu))
        usable = np.diag(system) > 1e-12 * np.diag(system).max()
        expected = np.zeros_like(s_du)
        if usable.any():
            sub = np.ix_(usable, usable)
            expected[:, usable] = np.linalg.solve(system[sub], s_du[:, usable].T).T
        np.testing.assert_allclose(maps["jacobian"][a, s], expected, rtol=1e-3, atol=1e-5)
        np.testing.assert_allclose(maps["anchor"][a, s], stats["mean_state"][a, s], rtol=1e-6)
        np.testing.assert_allclose(
            maps["offset"][a, s], stats["mean_displacement"][a, s], rtol=1e-6, atol=1e-9
        )


def _numpy_rollout(model: SapSom, u: npt.ArrayLike, actions: list[int], readout: str) -> Any:
    maps = model.local_maps()
    current = np.asarray(u, dtype=np.float32)
    out = []
    for a in actions:
        if readout.endswith("_density"):
            p = model.recognition_density(current).astype(np.float64)
            units = [s for s in np.flatnonzero(p > 0) if maps["known"][a, s]]
            weights = p[units] / p[units].sum()
        else:
            units, weights = [model.winner(current)], np.ones(1)
        motion = np.zeros(model.dim)
        for s, wgt in zip(units, weights, strict=True):
            d = maps["offset"][a, s].astype(np.float64)
            if "local_linear" in readout:
                d = d + maps["jacobian"][a, s] @ (current - maps["anchor"][a, s])
            motion += wgt * d
        current = (current + motion).astype(np.float32)
        out.append(current)
    return np.array(out)


@pytest.mark.parametrize(
    "readout", ["displacement", "local_linear", "displacement_density", "local_linear_density"]
)
def test_rollouts_feed_predictions_back_through_recognition(learned: Any, readout: str) -> None:
    model, _ = learned
    rng = np.random.default_rng(5)
    for _ in range(10):
        u = rng.normal(0, [0.05, 0.3, 0.05, 0.3]).astype(np.float32)
        actions = rng.integers(2, size=5).tolist()
        ours = model.predict(u, actions, readout=readout)
        np.testing.assert_allclose(ours, _numpy_rollout(model, u, actions, readout), atol=2e-5)


def test_rollout_planners_pick_the_best_enumerated_sequence(learned: Any) -> None:
    model, _ = learned
    goal = Goal([0.0, 0.0, 0.02, 0.0], [0.0, 0.0, 1.0, 1.0], imprint=False)
    rng = np.random.default_rng(7)
    for kind, horizon, discount in [("search", 3, None), ("path", 3, 0.9)]:
        planner = model.planner(
            goal, planner=kind, horizon=horizon, discount=discount, readout="local_linear"
        )
        assert planner.readout == "local_linear"
        for _ in range(8):
            u = rng.normal(0, [0.05, 0.3, 0.05, 0.3]).astype(np.float32)
            best, best_cost = None, np.inf
            for seq in itertools.product(range(2), repeat=horizon):
                states = model.predict(u, list(seq), readout="local_linear").astype(np.float64)
                costs = ((states - goal.target) ** 2 * goal.precision).sum(axis=1)
                cost = (
                    costs[-1] if kind == "search" else sum(0.9**k * c for k, c in enumerate(costs))
                )
                if cost < best_cost - 1e-12:
                    best, best_cost = seq, cost
            assert planner.act(u) == best[0]
            plan = planner.plan(u)
            assert plan.cost == pytest.approx(best_cost, rel=1e-5, abs=1e-12)
            np.testing.assert_allclose(
                plan.states, model.predict(u, plan.actions, readout="local_linear"), atol=1e-6
            )


def test_planning_refuses_what_it_cannot_do(learned: Any) -> None:
    model, _ = learned
    goal = Goal([0.0] * 4, [0.0, 0.0, 1.0, 1.0])
    with pytest.raises(SapSomError, match="not the value planner"):
        model.planner(goal, planner="value", readout="local_linear")
    with pytest.raises(SapSomError, match='not "expectation"'):
        model.planner(goal, readout="expectation")  # type: ignore[arg-type]
    with pytest.raises(SapSomError, match="more than 65536"):
        model.planner(goal, horizon=17, readout="local_linear")
    rollout = model.planner(goal, horizon=2, readout="local_linear")
    with pytest.raises(SapSomError, match="searches every action sequence at each decision"):
        rollout.save_policy("never-written.bin")
    bare = SapSom(rows=3, cols=3, learn_readouts=False)
    assert bare.readout_stats == {}
    with pytest.raises(SapSomError, match="learn_readouts"):
        bare.predict([0.0] * 4, [0], readout="local_linear")


def test_readouts_survive_the_file(learned: Any, tmp_path: Any) -> None:
    model, _ = learned
    model.save(tmp_path / "m.safetensors")
    loaded = SapSom.load(tmp_path / "m.safetensors")
    for key, value in model.readout_stats.items():
        np.testing.assert_array_equal(loaded.readout_stats[key], value)
    assert loaded.readout_ridge == RIDGE
    u = [0.01, 0.1, -0.02, 0.2]
    np.testing.assert_array_equal(
        loaded.predict(u, [0, 1, 1], readout="local_linear"),
        model.predict(u, [0, 1, 1], readout="local_linear"),
    )


def test_the_linear_baseline_is_lstsq_per_action() -> None:
    rng = np.random.default_rng(0)
    a_true = np.array([[[1.0, 0.02], [-0.1, 0.99]], [[1.0, 0.02], [0.1, 0.99]]])
    b_true = np.array([[0.0, -0.2], [0.0, 0.2]])
    episodes = []
    for _ in range(5):
        u = rng.normal(size=2)
        states, actions = [u], []
        for _ in range(20):
            a = int(rng.integers(2))
            u = a_true[a] @ u + b_true[a] + rng.normal(0, 1e-3, size=2)
            states.append(u)
            actions.append(a)
        episodes.append(Episode(np.array(states), np.array(actions), False))
    fitted = LinearDynamics.fit(episodes, dim=2, n_actions=2)
    for a in range(2):
        x = np.vstack([e.states[:-1][e.actions == a] for e in episodes])
        y = np.vstack([e.states[1:][e.actions == a] for e in episodes])
        design = np.hstack([x, np.ones((len(x), 1))])
        expected = np.linalg.lstsq(design, y, rcond=None)[0]
        np.testing.assert_allclose(fitted.coefficients[a], expected, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(fitted.coefficients[a][:2].T, a_true[a], atol=0.01)
    u0 = np.array([0.3, -0.1])
    expected_path = []
    u = u0
    for a in [0, 1, 1]:
        u = u @ fitted.coefficients[a][:2] + fitted.coefficients[a][2]
        expected_path.append(u)
    np.testing.assert_allclose(fitted.predict(u0, [0, 1, 1]), expected_path)
    with pytest.raises(SapSomError, match="no transition with action 1"):
        LinearDynamics.fit([Episode(np.zeros((3, 2)), np.array([0, 0]), False)], dim=2, n_actions=2)


def test_the_pendulum_study_runs_and_the_local_maps_follow_the_swing() -> None:
    """The nonlinear-regime protocol at its quick budget (the study's figures
    come from the full one, see README)."""
    result = pendulum_prediction.run(pendulum_prediction.PendulumConfig.quick(), seed=0)
    angle = result["rmse_angle"]
    assert set(angle) == set(pendulum_prediction.PREDICTORS)
    assert all(len(v) == 7 and all(np.isfinite(v)) for v in angle.values())
    # Even 20 training episodes on an 8 x 8 map beat the global linear model.
    assert angle["local_linear"][-1] < angle["linear_baseline"][-1]


def test_the_pendulum_study_runs_by_the_command_benchmarks_gives(tmp_path: Any) -> None:
    """``python -m sapsom_rs.paper.experiments.pendulum_prediction`` (BENCHMARKS.md)
    runs the study and writes what :func:`pendulum_prediction.run` computes."""
    out = tmp_path / "seeds.json"
    command = ["-m", "sapsom_rs.paper.experiments.pendulum_prediction", "--quick", "--seeds", "0"]
    done = subprocess.run(
        [sys.executable, *command, "--json", str(out)], capture_output=True, text=True, check=True
    )
    assert "linear baseline / local linear at horizon 7" in done.stdout
    (seed,) = json.loads(out.read_text())
    quick = pendulum_prediction.run(pendulum_prediction.PendulumConfig.quick(), seed=0)
    assert seed["rmse_angle"] == quick["rmse_angle"]
