"""Tilted balancing (paper Fig 4c, d, Fig 5b): hold the pole at an angle.

Goal ``u_g = (0, 0, theta_g, 0)``, ``pi_g = (0, 0, 1, 1)`` for
``theta_g = -0.2, -0.175, ..., 0.2``, 20 runs each: the mean angle over steps
50 .. 100 (50 .. end for shorter runs; runs shorter than 50 steps have none)
and the steps survived. The paper: a clear positive trend with
``|achieved| < |goal|`` (0.15 gave about 0.08) and more than 100 steps
survived on average. ``imprint`` as in :mod:`controlled_tilt`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from sapsom_rs._core import Goal
from sapsom_rs.agent import SapSomAgent
from sapsom_rs.env import Episode, seeds_for
from sapsom_rs.paper.experiments.common import THETA, array_to_json, goal_grid, mean_std

PRECISION = (0.0, 0.0, 1.0, 1.0)


@dataclass(frozen=True)
class TiltedBalancingConfig:
    theta_goals: tuple[float, ...] = field(
        default_factory=lambda: tuple(goal_grid(-0.2, 0.2, 0.025))
    )
    runs: int = 20
    window: tuple[int, int] = (50, 100)
    max_steps: int = 200
    imprint: bool = True
    trace_goal: float = 0.15
    traces: int = 10


def mean_tilt(episode: Episode, window: tuple[int, int]) -> float:
    """Mean theta of the states after steps ``window[0] .. window[1]`` (as far
    as the episode got); NaN when it ended before ``window[0]``."""
    first, last = window
    thetas = episode.states[first : last + 1, THETA]
    return float(np.mean(thetas)) if len(thetas) else float("nan")


@dataclass(frozen=True)
class TiltedRow:
    goal_theta: float
    mean_tilt: list[float]
    steps: list[int]

    def to_dict(self) -> dict[str, Any]:
        tilt_mean, tilt_std = mean_std(self.mean_tilt)
        return {
            "goal_theta": self.goal_theta,
            "mean_tilt_mean": tilt_mean,
            "mean_tilt_std": tilt_std,
            "steps_mean": float(np.mean(self.steps)),
            "runs_reaching_window": int(np.sum(~np.isnan(self.mean_tilt))),
            "mean_tilt": self.mean_tilt,
            "steps": self.steps,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TiltedRow:
        return cls(float(d["goal_theta"]), list(d["mean_tilt"]), list(d["steps"]))


@dataclass(frozen=True)
class TiltedBalancingResult:
    imprint: bool
    window: tuple[int, int]
    rows: list[TiltedRow]
    trace_goal: float
    traces: list[npt.NDArray[np.float64]]

    def to_dict(self) -> dict[str, Any]:
        return {
            "imprint": self.imprint,
            "window": list(self.window),
            "rows": [r.to_dict() for r in self.rows],
            "trace_goal": self.trace_goal,
            "traces": [array_to_json(t) for t in self.traces],
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TiltedBalancingResult:
        first, last = d["window"]
        return cls(
            bool(d["imprint"]),
            (int(first), int(last)),
            [TiltedRow.from_dict(r) for r in d["rows"]],
            float(d["trace_goal"]),
            [np.asarray(t, dtype=np.float64).reshape(-1, 4) for t in d["traces"]],
        )


def run(agent: SapSomAgent, config: TiltedBalancingConfig, *, seed: int) -> TiltedBalancingResult:
    seeds = seeds_for(seed, "tilted-balancing", config.runs)

    def episodes(theta: float, seeds: list[int]) -> list[Episode]:
        goal = Goal((0.0, 0.0, theta, 0.0), PRECISION, imprint=config.imprint)
        return agent.control(goal, seeds, max_steps=config.max_steps)

    rows, traces = [], []
    for goal_theta in config.theta_goals:
        runs = episodes(goal_theta, seeds)
        rows.append(
            TiltedRow(
                goal_theta, [mean_tilt(e, config.window) for e in runs], [e.steps for e in runs]
            )
        )
        if goal_theta == config.trace_goal:
            traces = [e.states.astype(np.float64) for e in runs[: config.traces]]
    if not traces:
        traces = [e.states.astype(np.float64) for e in episodes(config.trace_goal, seeds)]
        traces = traces[: config.traces]
    return TiltedBalancingResult(config.imprint, config.window, rows, config.trace_goal, traces)
