"""Tracking a trajectory goal: time-varying LQR against a float64 numpy
computation of the same recursion on a small linear system (discrete and
continuous actions), the tracking of that system's demonstrated path, the
search over the moving window and its tail, and the trajectory's own checks."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
from sapsom_rs import SapSom, SapSomError, Trajectory
from test_continuous_actions import A, B, trained

BETA, RHO = 0.98, 0.1


@pytest.fixture(scope="module")
def linear() -> SapSom:
    return trained(lambda x, v: A @ x + B[:, 0] * v)


def reachable_path(steps: int = 60) -> tuple[np.ndarray, np.ndarray]:
    """A path the system makes under a smooth push (rounded to the float32
    a trajectory holds), and that push."""
    pushes = 0.8 * np.sin(np.arange(steps) * 2 * np.pi / 30)
    x = [np.array([0.2, 0.0])]
    for v in pushes:
        x.append(A @ x[-1] + B[:, 0] * v)
    return np.array(x).astype(np.float32).astype(np.float64), pushes


def affine(a: np.ndarray, drift: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    d, m = b.shape
    f = np.zeros((d + 1, d + 1))
    f[:d, :d], f[:d, d], f[d, d] = a, drift, 1.0
    g = np.zeros((d + 1, m))
    g[:d] = b
    return np.sqrt(BETA) * f, np.sqrt(BETA) * g


def numpy_tracking(
    systems: list[tuple[np.ndarray, np.ndarray, np.ndarray]],
    hold: np.ndarray,
    precisions: np.ndarray,
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """``P_t`` and ``K_t`` by the backward recursion in float64 from the
    terminal ``hold``: ``K = (R + G'PG)^-1 G'PF``, ``P = Q + F'P(F - GK)``."""
    m = systems[0][2].shape[1]
    r = RHO * np.eye(m)
    p = hold
    costs, gains = [p], []
    for t in range(len(systems) - 1, -1, -1):
        f, g = affine(*systems[t])
        k = np.linalg.solve(r + g.T @ p @ g, g.T @ p @ f)
        q = np.diag(np.append(precisions[t], 0.0))
        p = q + f.T @ p @ (f - g @ k)
        p = (p + p.T) / 2
        costs.insert(0, p)
        gains.insert(0, k)
    return costs, gains


def test_continuous_tracking_is_the_float64_recursion(linear: SapSom) -> None:
    path, _ = reachable_path(20)
    precision = np.array([1.0, 0.2])
    trajectory = Trajectory(path, precision)
    tracker = linear.tracker(trajectory, continuous=True, discount=BETA, action_cost=RHO)
    centre = np.array([0.0])  # the mean of the action values -1, 0, 1
    systems = []
    for t in range(len(path) - 1):
        lin = linear.linearise_input(path[t])
        drift = lin["a"] @ path[t] + lin["b"] @ centre + lin["c"] - path[t + 1]
        systems.append((lin["a"], drift, lin["b"]))
    end = tracker.cost_to_go(len(path) - 1)
    np.testing.assert_allclose(end, np.diag(np.append(precision, 0.0)), rtol=1e-7)
    costs, gains = numpy_tracking(systems, end, np.tile(precision, (len(path), 1)))
    for t in range(len(path) - 1):
        np.testing.assert_allclose(tracker.cost_to_go(t), costs[t], rtol=1e-6, atol=1e-9)
        np.testing.assert_allclose(tracker.gain(t), gains[t], rtol=1e-6, atol=1e-9)
        # The decision is the gain's: clip(v_bar - K z).
        u = path[t] + np.array([0.05, -0.1])
        z = np.append(u - path[t], 1.0)
        expected = np.clip(centre - gains[t] @ z, -1.0, 1.0)
        np.testing.assert_allclose(tracker.act(u.astype(np.float32), t), expected, atol=1e-5)


def test_discrete_tracking_is_the_float64_recursion_on_the_relaxation(linear: SapSom) -> None:
    path, _ = reachable_path(15)
    precision = np.array([1.0, 0.5])
    tracker = linear.tracker(Trajectory(path, precision), discount=BETA, action_cost=RHO)
    systems = []
    for t in range(len(path) - 1):
        lin = linear.linearise(path[t])
        effects = np.array([lin["a"][a] @ path[t] + lin["c"][a] for a in range(3)])
        mean = effects.mean(axis=0)
        a = lin["a"].mean(axis=0)
        systems.append((a, mean - path[t + 1], (effects - mean).T))
    end = tracker.cost_to_go(len(path) - 1)
    costs, _ = numpy_tracking(systems, end, np.tile(precision, (len(path), 1)))
    for t in range(len(path) - 1):
        np.testing.assert_allclose(tracker.cost_to_go(t), costs[t], rtol=1e-6, atol=1e-9)
        # A decision predicts each action one step ahead and takes the lowest V_{t+1}.
        u = path[t] + np.array([-0.05, 0.1])
        lin = linear.linearise(u)
        z = [np.append(lin["a"][a] @ u + lin["c"][a] - path[t + 1], 1.0) for a in range(3)]
        values = [zi @ costs[t + 1] @ zi for zi in z]
        assert tracker.act(u.astype(np.float32), t) == int(np.argmin(values))
    with pytest.raises(SapSomError, match="no gain"):
        tracker.gain(0)


def run(linear: SapSom, tracker, start: np.ndarray, steps: int) -> np.ndarray:
    """The true system driven by ``tracker`` from ``start``: the model action's
    value for a discrete tracker, the action itself for a continuous one."""
    x = [start]
    for t in range(steps):
        action = tracker.act(x[-1].astype(np.float32), t)
        v = float(action[0]) if tracker.continuous else float(linear.action_values[action, 0])
        x.append(A @ x[-1] + B[:, 0] * v)
    return np.array(x)


@pytest.mark.parametrize(("continuous", "tolerance"), [(True, 0.01), (False, 0.03)])
def test_a_demonstrated_path_of_a_known_system_is_tracked(
    linear: SapSom, continuous: bool, tolerance: float
) -> None:
    path, _ = reachable_path(60)
    amplitude = np.ptp(path[:, 0])
    tracker = linear.tracker(
        Trajectory(path, [1.0, 1.0]), continuous=continuous, discount=0.99, action_cost=1e-4
    )
    # From the path's own start, and from a start off it: both join the path
    # (three discrete pushes track it less closely than a continuous one).
    for offset in (0.0, 0.15):
        driven = run(linear, tracker, path[0] + np.array([offset, 0.0]), len(path) - 1)
        rmse = np.sqrt(np.mean((driven[20:, 0] - path[20:, 0]) ** 2))
        assert rmse < tolerance * amplitude, (offset, rmse, amplitude)
    # The nominal action alone (no tracking) does not follow it.
    idle = [path[0]]
    for _ in range(len(path) - 1):
        idle.append(A @ idle[-1])
    assert np.sqrt(np.mean((np.array(idle)[20:, 0] - path[20:, 0]) ** 2)) > 0.2 * amplitude


def test_the_search_over_the_window_tracks_from_off_the_path(linear: SapSom) -> None:
    path, _ = reachable_path(40)
    trajectory = Trajectory(path, [1.0, 1.0])
    mpc = linear.tracker(
        trajectory, planner="mpc", horizon=8, samples=64, discount=0.99, action_cost=1e-4
    )
    assert (mpc.name, mpc.horizon, mpc.samples) == ("mpc", 8, 64)
    searched = run(linear, mpc, path[0] + np.array([0.3, 0.0]), len(path) - 1)
    rmse = np.sqrt(np.mean((searched[20:, 0] - path[20:, 0]) ** 2))
    assert rmse < 0.05 * np.ptp(path[:, 0])
    # Repeatable: the draws are seeded by the state.
    again = run(linear, mpc, path[0] + np.array([0.3, 0.0]), len(path) - 1)
    np.testing.assert_array_equal(searched, again)
    with pytest.raises(SapSomError, match="time-varying LQR only"):
        linear.tracker(trajectory, planner="mpc", continuous=True)


def test_the_search_s_tail_is_time_varying_lqr_scored_to_its_end(linear: SapSom) -> None:
    """With ``H = 1`` the search chooses the first action only, and a tail of
    ``L`` steps carries each on by time-varying LQR's decisions: ``J(a) =
    sum_{k<L} beta^k d_{t+k+1}(u_{k+1}) + beta^L V_{t+L+1}(u_{L+1})``, ``u_1``
    the prediction of ``a``, computed here from the model's own predictions."""
    path, _ = reachable_path(40)
    trajectory = Trajectory(path, [1.0, 1.0])
    tail = 6
    settings = {"discount": BETA, "action_cost": RHO}
    mpc = linear.tracker(trajectory, planner="mpc", horizon=1, samples=32, tail=tail, **settings)
    lqr = linear.tracker(trajectory, **settings)
    assert (mpc.tail, lqr.tail, linear.ends) == (tail, None, None)

    def step(x: np.ndarray, a: int) -> np.ndarray:
        return linear.predict(x, [a], readout="local_linear")[0]

    untailed = linear.tracker(trajectory, planner="mpc", horizon=1, samples=32, **settings)
    changed = 0
    for t, offset in [(3, (0.1, -0.05)), (20, (0.3, 0.2)), (36, (0.3, 0.1)), (36, (-0.3, 0.3))]:
        u = (path[t] + np.array(offset)).astype(np.float32)
        costs = []
        for a in range(3):
            x, cost = step(u, a), 0.0
            for k in range(1, tail + 1):
                cost += BETA ** (k - 1) * trajectory.distance(t + k, x)
                x = step(x, lqr.act(x, t + k))
            costs.append(cost + BETA**tail * lqr.value(t + tail + 1, x))
        ranked = np.sort(costs)
        assert ranked[1] - ranked[0] > 1e-6 * ranked[0], costs  # no near-tie to misjudge
        decision = mpc.act(u, t)
        assert decision == int(np.argmin(costs)), (t, costs)
        changed += decision != untailed.act(u, t)
    assert changed >= 2  # near the path's end the tail sees what one step does not
    with pytest.raises(SapSomError, match="lqr tracker takes no tail"):
        linear.tracker(trajectory, tail=3)
    with pytest.raises(SapSomError, match=r"tail must be in 0\.\.=1000"):
        linear.tracker(trajectory, planner="mpc", tail=1001)


def test_a_trajectory_checks_what_it_is_given() -> None:
    with pytest.raises(SapSomError, match="at least 2 targets"):
        Trajectory(np.zeros((1, 2)), [1.0, 1.0])
    with pytest.raises(SapSomError, match="2-d array"):
        Trajectory(np.zeros(4), [1.0])
    with pytest.raises(SapSomError, match="row 2 component 0"):
        Trajectory(np.zeros((3, 2)), [[1, 1], [1, 1], [-1, 1]])
    with pytest.raises(SapSomError, match="finite"):
        Trajectory(np.full((3, 2), np.nan), [1.0, 1.0])
    path = Trajectory(np.arange(10.0).reshape(5, 2), [2.0, 0.0])
    assert (len(path), path.steps, path.dim) == (5, 4, 2)
    assert path.distance(1, [2.0, 9.0]) == 0.0
    assert path.locate([4.1, 0.0], 0, 10) == 2
    again = pickle.loads(pickle.dumps(path))
    np.testing.assert_array_equal(again.targets, path.targets)
    np.testing.assert_array_equal(again.precisions, path.precisions)


def test_a_tracker_refuses_a_trajectory_of_another_dimension(linear: SapSom) -> None:
    with pytest.raises(SapSomError, match="dimension 3, the model 2"):
        linear.tracker(Trajectory(np.zeros((4, 3)), [1.0, 1.0, 1.0]))
    with pytest.raises(SapSomError, match="lqr tracker takes no horizon"):
        linear.tracker(Trajectory(np.zeros((4, 2)), [1.0, 1.0]), horizon=3)
    with pytest.raises(SapSomError, match='must be "lqr" or "mpc"'):
        linear.tracker(Trajectory(np.zeros((4, 2)), [1.0, 1.0]), planner="ilqr")
