"""``sapsom imitate``: demonstration files and their refusals, the tracking
metric, the episodes' layout (NaN after an early end), and a whole run on
CartPole from a shipped demonstration."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from sapsom_rs import SapSomError, Trajectory
from sapsom_rs.cli import main
from sapsom_rs.environment import GymnasiumEnvironment
from sapsom_rs.imitation import DemonstrationError, imitate, load, score

DEMOS = Path(__file__).resolve().parents[1] / "examples" / "demos"


def write(path: Path, **arrays: object) -> Path:
    np.savez(path, **arrays)  # type: ignore[arg-type]
    return path


# -- demonstration files ----------------------------------------------------------------


def test_a_shipped_demonstration_loads_with_what_it_says() -> None:
    demo = load(DEMOS / "pendulum_swing_hold.npz")
    assert demo.env_id == "Pendulum-v1"
    assert demo.observations.shape == (demo.steps + 1, 3)
    assert demo.score_from > 0
    assert demo.episode_steps >= demo.steps


@pytest.mark.parametrize(
    ("arrays", "message"),
    [
        ({"states": np.zeros((5, 4))}, "no 'observations' array"),
        ({"observations": np.zeros(5)}, r"shape \(T \+ 1, dim\)"),
        ({"observations": np.zeros((1, 4))}, "T >= 1"),
        ({"observations": np.array([[0.0, np.nan]] * 3)}, "row 0 is not"),
        ({"observations": np.array([["a", "b"]] * 3)}, "real numbers"),
        ({"observations": np.zeros((5, 4)), "score_from": 9}, "score_from must be in 0..=4"),
        ({"observations": np.zeros((5, 4)), "max_episode_steps": 2}, "shorter than"),
        ({"observations": np.zeros((5, 4)), "env_id": 3}, "env_id must be a str"),
    ],
)
def test_bad_contents_are_refused_with_a_value_error(
    tmp_path: Path, arrays: dict[str, object], message: str
) -> None:
    path = write(tmp_path / "demo.npz", **arrays)
    with pytest.raises(DemonstrationError, match=message) as info:
        load(path)
    assert isinstance(info.value, ValueError)


def test_unreadable_files_are_os_errors(tmp_path: Path) -> None:
    with pytest.raises(OSError, match="No such file"):
        load(tmp_path / "missing.npz")
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"not a zip archive")
    with pytest.raises(OSError, match=r"not an \.npz archive"):
        load(garbage)
    single = tmp_path / "single.npy"
    np.save(single, np.zeros((3, 4)))
    with pytest.raises(OSError, match=r"single \.npy array"):
        load(single)
    pickled = tmp_path / "pickled.npz"
    np.savez(pickled, observations=np.array([{"a": 1}], dtype=object))
    with pytest.raises(DemonstrationError, match="plain numeric array"):
        load(pickled)


def test_a_demonstration_of_another_task_is_refused(tmp_path: Path) -> None:
    demo = load(DEMOS / "cartpole_sway.npz")
    with pytest.raises(DemonstrationError, match="of CartPole-v1, not Pendulum-v1"):
        demo.check_for("Pendulum-v1", 3)
    unnamed = load(write(tmp_path / "demo.npz", observations=np.zeros((5, 3))))
    with pytest.raises(DemonstrationError, match="observes 4 numbers, the demonstration 3"):
        unnamed.check_for("CartPole-v1", 4)


def test_the_cli_reports_a_bad_demonstration_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = write(tmp_path / "demo.npz", observations=np.zeros((5, 3)))
    code = main(["imitate", "CartPole-v1", "--demo", str(path), "--out", str(tmp_path / "out")])
    assert code == 1
    assert "observes 4 numbers, the demonstration 3" in capsys.readouterr().err


# -- the metric ---------------------------------------------------------------------------


def test_the_metric_is_time_aligned_and_skips_what_ended() -> None:
    demo = np.zeros((4, 4))
    runs = np.zeros((2, 4, 4))
    runs[0, :, 0] = [0.0, 0.1, 0.2, 0.3]
    runs[1, :, 0] = [0.0, 0.3, np.nan, np.nan]
    runs[1, 2:] = np.nan
    out = score("CartPole-v1", demo, runs)
    assert (out["metric"], out["unit"]) == ("cart position", "m")
    expected = np.sqrt(np.mean([0.0, 0.01, 0.04, 0.09, 0.0, 0.09]))
    assert out["rmse"] == pytest.approx(expected)
    assert out["survival"] == 0.5
    assert out["scored_steps"] == 6
    from_two = score("CartPole-v1", demo, runs, score_from=2)
    assert from_two["rmse"] == pytest.approx(np.sqrt((0.04 + 0.09) / 2))


def test_the_pendulum_angle_error_wraps() -> None:
    angle = lambda t: [np.cos(t), np.sin(t), 0.0]  # noqa: E731
    demo = np.array([angle(np.pi - 0.05)] * 2)
    runs = np.array([[angle(-np.pi + 0.05)] * 2])
    assert score("Pendulum-v1", demo, runs)["rmse"] == pytest.approx(0.1)
    with pytest.raises(SapSomError, match="shape"):
        score("Pendulum-v1", demo, runs[0])


# -- the episodes -------------------------------------------------------------------------


class PushRight:
    """A stand-in tracker that always pushes right: the pole falls."""

    continuous = False

    def __init__(self) -> None:
        self.trajectory = Trajectory(np.zeros((60, 4)), [1.0, 1.0, 1.0, 1.0])
        self.seen: list[int] = []

    def act(self, state: np.ndarray, t: int) -> int:
        self.seen.append(t)
        return 1


def test_an_episode_that_ends_early_holds_nan_after_its_end() -> None:
    env = GymnasiumEnvironment("CartPole-v1", max_steps=500)
    tracker = PushRight()
    out = imitate(env, tracker, [1, 2], 59)  # type: ignore[arg-type]
    assert out.observations.shape == (2, 60, 4)
    for run in out.observations:
        alive = np.all(np.isfinite(run), axis=1)
        end = int(alive.sum())
        assert 5 < end < 60
        assert alive[:end].all()
        assert not alive[end:].any()
        assert abs(run[end - 1, 2]) > 0.2  # the pole fell
    assert tracker.seen[:5] == [0, 1, 2, 3, 4]
    with pytest.raises(SapSomError, match="alignment"):
        imitate(env, tracker, [1], 10, alignment="pace")  # type: ignore[arg-type]


class Balancer:
    """A stand-in planner for a guard: it rates pushing towards the pole's
    lean best, the other push by the lean's size, in units of 100 per radian."""

    def action_values(self, state: np.ndarray) -> np.ndarray:
        lean = 100.0 * abs(float(state[2]) + 0.5 * float(state[3]))
        towards = 1 if state[2] + 0.5 * state[3] > 0 else 0
        q = np.zeros(2)
        q[1 - towards] = lean
        return q


def test_a_guard_takes_over_only_what_costs_its_planner_more_than_the_margin() -> None:
    from sapsom_rs.imitation import Guard

    guard = Guard(Balancer(), margin=2.0)  # type: ignore[arg-type]
    leaning_right = np.array([0.0, 0.0, 0.05, 0.0], dtype=np.float32)
    assert guard.check(leaning_right, 0) == 1  # 5 above the best: taken over
    assert guard.check(leaning_right, 1) is None  # the planner's own choice
    slight = np.array([0.0, 0.0, 0.01, 0.0], dtype=np.float32)
    assert guard.check(slight, 0) is None  # 1 above the best: within the margin
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(SapSomError, match="margin"):
            Guard(Balancer(), margin=bad)  # type: ignore[arg-type]


def test_a_guarded_tracker_keeps_the_pole_up_and_counts_what_it_took_over() -> None:
    from sapsom_rs.imitation import Guard

    env = GymnasiumEnvironment("CartPole-v1", max_steps=500)
    guard = Guard(Balancer(), margin=2.0)  # type: ignore[arg-type]
    out = imitate(env, PushRight(), [1, 2], 59, guard=guard)  # type: ignore[arg-type]
    # Unguarded the pole falls within 60 steps (above); guarded it lasts.
    assert np.isfinite(out.observations).all()
    assert 0 < out.overridden < out.decisions
    continuous = PushRight()
    continuous.continuous = True  # type: ignore[misc]
    with pytest.raises(SapSomError, match="continuous"):
        imitate(env, continuous, [1], 10, guard=guard)  # type: ignore[arg-type]


# -- the lead-in --------------------------------------------------------------------------


def test_the_lead_in_plans_the_tasks_swing_up_on_a_lighter_chain() -> None:
    from sapsom_rs.imitation.run import (
        LEAD_CHAIN_SAMPLES,
        LEAD_POINT_NEIGHBOURS,
        lead_in,
        trajectory_of,
    )
    from sapsom_rs.tasks import get
    from sapsom_rs.tasks.solve import SolveConfig, train

    task = get("Pendulum-v1")
    agent = train(task, task.quick_recipe(), SolveConfig(task.env_id, quick=True), False)[0]
    demo = load(DEMOS / "pendulum_swing_hold.npz")
    lead = lead_in(task, agent, trajectory_of(task, agent, demo, "task"), demo)
    spec = lead.policy.__self__.spec  # type: ignore[attr-defined]
    # The task's own planner (its chain, holds and local controller), from fewer points a unit.
    planning = task.recipe.planning
    assert planning.samples != LEAD_CHAIN_SAMPLES
    assert spec.samples == LEAD_CHAIN_SAMPLES
    assert (spec.planner, spec.chain, spec.local) == ("value", planning.chain, planning.local)
    assert spec.chain == "points"
    assert spec.neighbours == LEAD_POINT_NEIGHBOURS != planning.neighbours
    assert spec.hold == (planning.hold or 2)
    assert lead.steps == demo.score_from > 0


def test_a_tasks_tail_and_action_cost_are_its_searchs_and_lqr_refuses_a_tail() -> None:
    from sapsom_rs.imitation.run import TASK_DEFAULTS, ImitateConfig

    demo = DEMOS / "pendulum_swing_hold.npz"
    pendulum = ImitateConfig("Pendulum-v1", demo).resolved()
    assert pendulum.tail == TASK_DEFAULTS["Pendulum-v1"]["tail"]
    assert pendulum.action_cost == TASK_DEFAULTS["Pendulum-v1"]["action_cost"] == 0.02
    # The task's tail and action cost go with its search: time-varying LQR
    # takes no tail and the tracker's own action cost.
    lqr = ImitateConfig("Pendulum-v1", demo, planner="lqr").resolved()
    assert lqr.tail is None
    assert lqr.action_cost is None
    assert ImitateConfig("Pendulum-v1", demo, action_cost=0.5).resolved().action_cost == 0.5
    assert ImitateConfig("Pendulum-v1", demo, tail=2).resolved().tail == 2
    with pytest.raises(SapSomError, match="tail is the search's"):
        ImitateConfig("Pendulum-v1", demo, planner="lqr", tail=3)
    with pytest.raises(SapSomError, match="tail is the search's"):
        ImitateConfig("CartPole-v1", demo, tail=3).resolved()


# -- a whole run --------------------------------------------------------------------------


def test_imitate_tracks_the_shipped_sway_and_writes_its_files(tmp_path: Path) -> None:
    out = tmp_path / "out"
    demo = DEMOS / "cartpole_sway.npz"
    arguments = ["--demo", str(demo), "--seed", "3", "--out", str(out), "--episodes", "3"]
    code = main(["imitate", "CartPole-v1", *arguments, "--no-progress"])
    assert code == 0
    results = json.loads((out / "results.json").read_text())
    tracking = results["tracking"]
    assert results["training"]["env_steps"] <= 2000
    assert tracking["survival"] == 1.0
    # The sway spans +-0.4 m: tracked within a few centimetres.
    assert tracking["metric"] == "cart position"
    assert tracking["rmse"] < 0.1
    episodes = np.load(out / "episodes.npz")["observations"]
    assert episodes.shape == (3, 501, 4)
    assert score("CartPole-v1", load(demo).observations, episodes)["rmse"] == tracking["rmse"]
    for name in ("report.md", "components.png", "imitation.gif"):
        assert (out / name).stat().st_size > 0
