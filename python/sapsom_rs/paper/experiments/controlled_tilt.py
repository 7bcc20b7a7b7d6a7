"""Controlled tilt (paper Fig 4, Fig 5a): let the pole fall at a chosen speed.

Goal ``u_g = (0, 0, 0.2, theta_dot_g)``, ``pi_g = (0, 0, 1, 1)`` for
``theta_dot_g = 0, 0.25, ..., 5``, 20 runs each: the angular velocity right
after the episode ends (the pole reaching the 12-degree border), the action
excess ``(n_left - n_right) / (n_left + n_right)`` and the steps until done.
The paper's agent tracked the goal closely for 0.25 .. 1.5; the goal
``(-0.2, -5)`` drove it to about -2.5 with all pushes one way.

With ``imprint=True`` (the paper's) the target is the codebook vector of the
goal's winning unit, which the map's edge caps near theta_dot 2 (measured on the reference code);
``imprint=False`` plans for the raw goal.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from sapsom_rs._core import Goal
from sapsom_rs.agent import SapSomAgent
from sapsom_rs.env import Episode, Planning, seeds_for
from sapsom_rs.paper.experiments.common import THETA_DOT, array_to_json, goal_grid, mean_std

PRECISION = (0.0, 0.0, 1.0, 1.0)


@dataclass(frozen=True)
class ControlledTiltConfig:
    theta_goal: float = 0.2
    theta_dot_goals: tuple[float, ...] = field(default_factory=lambda: tuple(goal_grid(0, 5, 0.25)))
    runs: int = 20
    max_steps: int = 200
    imprint: bool = True
    #: The paper's fast tilt to the left, (theta_g, theta_dot_g) = (-0.2, -5), and its runs.
    fast_goal: tuple[float, float] = (-0.2, -5.0)
    fast_runs: int = 5
    #: Goal theta_dot of the moderate traces of Fig 4a, b, and how many.
    trace_goal: float = 0.5
    traces: int = 5
    #: The planner (None: the agent's). The goal is reached where the episode
    #: ends, so it says ``at_end="stop"`` (no effect without learned ends).
    planning: Planning | None = None


def action_excess(actions: npt.NDArray[np.int64]) -> float:
    """``(n_left - n_right) / (n_left + n_right)``; NaN for no actions."""
    if len(actions) == 0:
        return float("nan")
    left = int(np.sum(actions == 0))
    return (left - (len(actions) - left)) / len(actions)


@dataclass(frozen=True)
class TiltRow:
    goal_theta_dot: float
    final_theta_dot: list[float]
    action_excess: list[float]
    steps: list[int]

    def to_dict(self) -> dict[str, Any]:
        final_mean, final_std = mean_std(self.final_theta_dot)
        return {
            "goal_theta_dot": self.goal_theta_dot,
            "final_theta_dot_mean": final_mean,
            "final_theta_dot_std": final_std,
            "action_excess_mean": mean_std(self.action_excess)[0],
            "steps_mean": float(np.mean(self.steps)),
            "final_theta_dot": self.final_theta_dot,
            "action_excess": self.action_excess,
            "steps": self.steps,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TiltRow:
        return cls(
            float(d["goal_theta_dot"]),
            list(d["final_theta_dot"]),
            list(d["action_excess"]),
            list(d["steps"]),
        )


def _row(goal_theta_dot: float, episodes: list[Episode]) -> TiltRow:
    return TiltRow(
        goal_theta_dot,
        [float(e.states[-1, THETA_DOT]) for e in episodes],
        [action_excess(e.actions) for e in episodes],
        [e.steps for e in episodes],
    )


@dataclass(frozen=True)
class ControlledTiltResult:
    theta_goal: float
    imprint: bool
    rows: list[TiltRow]
    fast: TiltRow
    fast_goal_theta: float
    #: States of a few episodes of the moderate goal and of the fast goal (Fig 4a, b).
    traces_moderate: list[npt.NDArray[np.float64]]
    traces_fast: list[npt.NDArray[np.float64]]

    def to_dict(self) -> dict[str, Any]:
        return {
            "theta_goal": self.theta_goal,
            "imprint": self.imprint,
            "rows": [r.to_dict() for r in self.rows],
            "fast": {**self.fast.to_dict(), "goal_theta": self.fast_goal_theta},
            "traces_moderate": [array_to_json(t) for t in self.traces_moderate],
            "traces_fast": [array_to_json(t) for t in self.traces_fast],
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ControlledTiltResult:
        def traces(key: str) -> list[npt.NDArray[np.float64]]:
            return [np.asarray(t, dtype=np.float64).reshape(-1, 4) for t in d[key]]

        return cls(
            float(d["theta_goal"]),
            bool(d["imprint"]),
            [TiltRow.from_dict(r) for r in d["rows"]],
            TiltRow.from_dict(d["fast"]),
            float(d["fast"]["goal_theta"]),
            traces("traces_moderate"),
            traces("traces_fast"),
        )


def run(agent: SapSomAgent, config: ControlledTiltConfig, *, seed: int) -> ControlledTiltResult:
    seeds = seeds_for(seed, "controlled-tilt", config.runs)

    def episodes(theta: float, theta_dot: float, seeds: list[int]) -> list[Episode]:
        goal = Goal((0.0, 0.0, theta, theta_dot), PRECISION, imprint=config.imprint, at_end="stop")
        return agent.control(goal, seeds, planning=config.planning, max_steps=config.max_steps)

    rows, moderate = [], []
    for goal_theta_dot in config.theta_dot_goals:
        runs = episodes(config.theta_goal, goal_theta_dot, seeds)
        rows.append(_row(goal_theta_dot, runs))
        if goal_theta_dot == config.trace_goal:
            moderate = [e.states.astype(np.float64) for e in runs[: config.traces]]
    if not moderate:
        runs = episodes(config.theta_goal, config.trace_goal, seeds[: config.traces])
        moderate = [e.states.astype(np.float64) for e in runs]
    fast_theta, fast_theta_dot = config.fast_goal
    fast_runs = episodes(fast_theta, fast_theta_dot, seeds_for(seed, "fast-tilt", config.fast_runs))
    return ControlledTiltResult(
        config.theta_goal,
        config.imprint,
        rows,
        _row(fast_theta_dot, fast_runs),
        fast_theta,
        moderate,
        [e.states.astype(np.float64) for e in fast_runs[: config.traces]],
    )
