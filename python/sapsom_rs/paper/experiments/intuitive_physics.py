"""Intuitive physics (paper Fig 2a, 2b): real vs predicted one-step motion.

For every state ``u_t`` of a few random episodes and the action ``a_t`` taken,
the real motion is ``u_{t+1} - u_t`` and the predicted motion
``u_hat_{t+1} - u_t`` with ``u_hat_{t+1}`` the mode prediction. Fig 2b shows
the predicted motion under a virtual left and a virtual right push from the
same states. Learning is off (prediction never learns).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from sapsom_rs.agent import SapSomAgent
from sapsom_rs.env import ReadoutName, make_environment, random_episode, seeds_for
from sapsom_rs.paper.experiments.common import THETA, THETA_DOT, array_to_json

LEFT, RIGHT = 0, 1


@dataclass(frozen=True)
class IntuitivePhysicsConfig:
    """The paper's protocol: five complete random episodes."""

    episodes: int = 5


@dataclass(frozen=True)
class IntuitivePhysicsResult:
    """One row per step of the episodes (M rows in all)."""

    episode: npt.NDArray[np.int64]
    states: npt.NDArray[np.float64]
    actions: npt.NDArray[np.int64]
    real_next: npt.NDArray[np.float64]
    predicted_next: npt.NDArray[np.float64]
    predicted_left: npt.NDArray[np.float64]
    predicted_right: npt.NDArray[np.float64]

    @property
    def theta_dot_sign_agreement(self) -> float:
        """Fraction of steps where the predicted change of theta_dot has the
        sign of the real one (a push's effect on the pole)."""
        real = np.sign(self.real_next[:, THETA_DOT] - self.states[:, THETA_DOT])
        predicted = np.sign(self.predicted_next[:, THETA_DOT] - self.states[:, THETA_DOT])
        return float(np.mean(real == predicted))

    @property
    def left_push_raises_theta_dot(self) -> float:
        """Fraction of states where a virtual left push is predicted to leave
        theta_dot higher than a right push (the paper's Fig 2b reading)."""
        left = self.predicted_left[:, THETA_DOT]
        right = self.predicted_right[:, THETA_DOT]
        return float(np.mean(left > right))

    @property
    def direction_rmse(self) -> tuple[float, float]:
        """RMSE of the predicted vs real one-step change of theta and theta_dot."""
        real = self.real_next - self.states
        predicted = self.predicted_next - self.states
        err = np.sqrt(np.mean((real - predicted) ** 2, axis=0))
        return float(err[THETA]), float(err[THETA_DOT])

    def to_dict(self) -> dict[str, Any]:
        theta_rmse, theta_dot_rmse = self.direction_rmse
        return {
            "steps": len(self.actions),
            "theta_dot_sign_agreement": self.theta_dot_sign_agreement,
            "left_push_raises_theta_dot": self.left_push_raises_theta_dot,
            "delta_theta_rmse": theta_rmse,
            "delta_theta_dot_rmse": theta_dot_rmse,
            "episode": self.episode.tolist(),
            "states": array_to_json(self.states),
            "actions": self.actions.tolist(),
            "real_next": array_to_json(self.real_next),
            "predicted_next": array_to_json(self.predicted_next),
            "predicted_left": array_to_json(self.predicted_left),
            "predicted_right": array_to_json(self.predicted_right),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> IntuitivePhysicsResult:
        def rows(key: str) -> npt.NDArray[np.float64]:
            return np.asarray(d[key], dtype=np.float64).reshape(-1, 4)

        return cls(
            np.asarray(d["episode"], dtype=np.int64),
            rows("states"),
            np.asarray(d["actions"], dtype=np.int64),
            rows("real_next"),
            rows("predicted_next"),
            rows("predicted_left"),
            rows("predicted_right"),
        )


def run(
    agent: SapSomAgent,
    config: IntuitivePhysicsConfig,
    *,
    seed: int,
    readout: ReadoutName = "mode",
) -> IntuitivePhysicsResult:
    """Real vs predicted motion over ``config.episodes`` random episodes,
    predicted by ``readout`` (the paper's mode by default)."""
    env = make_environment(agent.backend, agent.env_id, seed)
    rng = np.random.default_rng(seeds_for(seed, "intuitive-physics-actions", 1)[0])
    model = agent.model
    names = ("episode", "states", "actions", "real_next", "predicted_next")
    columns: dict[str, list[Any]] = {k: [] for k in (*names, "predicted_left", "predicted_right")}
    for k, reset_seed in enumerate(seeds_for(seed, "intuitive-physics", config.episodes)):
        episode = random_episode(env, rng, seed=reset_seed)
        for t, action in enumerate(episode.actions.tolist()):
            u = episode.states[t]
            columns["episode"].append(k)
            columns["states"].append(u)
            columns["actions"].append(action)
            columns["real_next"].append(episode.states[t + 1])
            for name, a in (
                ("predicted_next", action),
                ("predicted_left", LEFT),
                ("predicted_right", RIGHT),
            ):
                columns[name].append(model.predict(u, [a], readout=readout)[0])
    return IntuitivePhysicsResult.from_dict(columns)
