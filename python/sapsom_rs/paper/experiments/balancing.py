"""Balancing (paper Fig 4a, b and section 4.3.1): keep the pole upright.

Goal ``u_g = (0, 0, 0, 0)``, ``pi_g = (0, 0, 1, 1)``, greedy one-step
planning, 100 episodes capped at 200 steps. The paper: 61 / 100 reached 200
steps, 188 steps on average. Episodes that end early end by the pole falling
or by the cart leaving the track (``|x| > 2.4``); the latter are counted as
cart exits.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from sapsom_rs._core import Goal
from sapsom_rs.agent import SapSomAgent
from sapsom_rs.env import seeds_for
from sapsom_rs.paper.experiments.common import X, array_to_json

BALANCE_TARGET = (0.0, 0.0, 0.0, 0.0)
BALANCE_PRECISION = (0.0, 0.0, 1.0, 1.0)
#: CartPole terminates when the cart is farther than this from the centre.
TRACK_HALF_LENGTH = 2.4


@dataclass(frozen=True)
class BalancingConfig:
    episodes: int = 100
    max_steps: int = 200
    imprint: bool = True
    traces: int = 5
    #: ``pi_g`` of the balance goal (the paper's by default: the pole only).
    precision: tuple[float, ...] = BALANCE_PRECISION


@dataclass(frozen=True)
class BalancingResult:
    steps: list[int]
    max_steps: int
    #: The states of the first few episodes (Fig 4a, b).
    traces: list[npt.NDArray[np.float64]]
    #: Whether each episode ended by the cart leaving the track.
    exits: list[bool]

    @property
    def episodes(self) -> int:
        return len(self.steps)

    @property
    def success_rate(self) -> float:
        return float(np.mean(np.asarray(self.steps) >= self.max_steps))

    @property
    def mean_steps(self) -> float:
        return float(np.mean(self.steps))

    @property
    def cart_exits(self) -> int:
        return int(np.sum(self.exits))

    def to_dict(self) -> dict[str, Any]:
        return {
            "episodes": self.episodes,
            "success_rate": self.success_rate,
            "mean_steps": self.mean_steps,
            "max_steps": self.max_steps,
            "cart_exits": self.cart_exits,
            "steps": self.steps,
            "exits": self.exits,
            "traces": [array_to_json(t) for t in self.traces],
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> BalancingResult:
        traces = [np.asarray(t, dtype=np.float64).reshape(-1, 4) for t in d["traces"]]
        exits = d.get("exits", [False] * len(d["steps"]))
        return cls(list(d["steps"]), int(d["max_steps"]), traces, [bool(e) for e in exits])


def _left_track(state: npt.NDArray[np.float32]) -> bool:
    """Whether the cart of this final observation is beyond the track's end
    (with a float32 margin: the observation is the float64 state rounded)."""
    return abs(float(state[X])) > TRACK_HALF_LENGTH - 1e-5


def run(agent: SapSomAgent, config: BalancingConfig, *, seed: int) -> BalancingResult:
    goal = Goal(BALANCE_TARGET, config.precision, imprint=config.imprint)
    seeds = seeds_for(seed, "balancing", config.episodes)
    episodes = agent.control(goal, seeds, max_steps=config.max_steps)
    return BalancingResult(
        [e.steps for e in episodes],
        config.max_steps,
        [e.states.astype(np.float64) for e in episodes[: config.traces]],
        [e.terminated and _left_track(e.states[-1]) for e in episodes],
    )
