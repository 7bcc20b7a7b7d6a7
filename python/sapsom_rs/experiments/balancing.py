"""Balancing (paper Fig 4a, b and section 4.3.1): keep the pole upright.

Goal ``u_g = (0, 0, 0, 0)``, ``pi_g = (0, 0, 1, 1)``, greedy one-step
planning, 100 episodes capped at 200 steps. The paper: 61 / 100 reached 200
steps, 188 steps on average.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from sapsom_rs._core import Goal
from sapsom_rs.agent import SapSomAgent
from sapsom_rs.env import seeds_for
from sapsom_rs.experiments.common import array_to_json

BALANCE_TARGET = (0.0, 0.0, 0.0, 0.0)
BALANCE_PRECISION = (0.0, 0.0, 1.0, 1.0)


@dataclass(frozen=True)
class BalancingConfig:
    episodes: int = 100
    max_steps: int = 200
    imprint: bool = True
    traces: int = 5


@dataclass(frozen=True)
class BalancingResult:
    steps: list[int]
    max_steps: int
    #: The states of the first few episodes (Fig 4a, b).
    traces: list[npt.NDArray[np.float64]]

    @property
    def episodes(self) -> int:
        return len(self.steps)

    @property
    def success_rate(self) -> float:
        return float(np.mean(np.asarray(self.steps) >= self.max_steps))

    @property
    def mean_steps(self) -> float:
        return float(np.mean(self.steps))

    def to_dict(self) -> dict[str, Any]:
        return {
            "episodes": self.episodes,
            "success_rate": self.success_rate,
            "mean_steps": self.mean_steps,
            "max_steps": self.max_steps,
            "steps": self.steps,
            "traces": [array_to_json(t) for t in self.traces],
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> BalancingResult:
        traces = [np.asarray(t, dtype=np.float64).reshape(-1, 4) for t in d["traces"]]
        return cls(list(d["steps"]), int(d["max_steps"]), traces)


def run(agent: SapSomAgent, config: BalancingConfig, *, seed: int) -> BalancingResult:
    goal = Goal(BALANCE_TARGET, BALANCE_PRECISION, imprint=config.imprint)
    seeds = seeds_for(seed, "balancing", config.episodes)
    episodes = agent.control(goal, seeds, max_steps=config.max_steps)
    return BalancingResult(
        [e.steps for e in episodes],
        config.max_steps,
        [e.states.astype(np.float64) for e in episodes[: config.traces]],
    )
