"""Prediction error (paper Table 1): RMSE of the predicted pole angle.

From ``starts`` random start states (environment resets) under random action
sequences of length ``horizon``, the real theta after h steps is compared with
the prediction, for h = 1 .. horizon, by mode and by expectation. Beside
them: the "state stays as it is" predictor (theta_h = theta_0) and the map's
quantization error of theta (theta_h against the theta of its winner's
codebook vector), the floor of prediction by mode. A sequence whose pole
falls before ``horizon`` steps contributes only the steps it made.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from sapsom_rs.agent import SapSomAgent
from sapsom_rs.env import make_environment, replay, seeds_for
from sapsom_rs.experiments.common import THETA

#: The paper's Table 1 and the reference code's measured values (SPEC 3).
PAPER_RMSE = (0.0280, 0.0293, 0.0315, 0.0337, 0.0396, 0.0414, 0.0423)
REFERENCE_RMSE = (0.0284, 0.0338, 0.0368, 0.0407, 0.0444, 0.0468, 0.0463)

PREDICTORS = ("mode", "expectation", "persistence", "quantization")


@dataclass(frozen=True)
class PredictionErrorConfig:
    starts: int = 100
    horizon: int = 7


@dataclass(frozen=True)
class PredictionErrorResult:
    #: RMSE of theta per horizon 1..H for each of PREDICTORS.
    rmse_theta: dict[str, list[float]]
    #: Sequences still running at each horizon.
    counts: list[int]

    def to_dict(self) -> dict[str, Any]:
        return {**self.rmse_theta, "counts": self.counts}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> PredictionErrorResult:
        return cls({k: list(d[k]) for k in PREDICTORS}, list(d["counts"]))


def run(agent: SapSomAgent, config: PredictionErrorConfig, *, seed: int) -> PredictionErrorResult:
    env = make_environment(agent.backend, agent.env_id, seed)
    rng = np.random.default_rng(seeds_for(seed, "prediction-error-actions", 1)[0])
    model = agent.model
    h = config.horizon
    sq = {k: np.zeros(h) for k in PREDICTORS}
    counts = np.zeros(h, dtype=np.int64)
    for reset_seed in seeds_for(seed, "prediction-error", config.starts):
        env.reset(reset_seed)
        actions = rng.integers(2, size=h).tolist()
        real = replay(env, env.state, actions)
        u0 = real.states[0]
        steps = real.steps
        theta = real.states[1 : steps + 1, THETA].astype(np.float64)
        mode = model.predict(u0, actions, readout="mode")[:steps, THETA]
        expectation = model.predict(u0, actions, readout="expectation")[:steps, THETA]
        winners = model.winners(real.states[1 : steps + 1])
        quantized = model.codebook[winners, THETA]
        for name, guess in (
            ("mode", mode),
            ("expectation", expectation),
            ("persistence", np.full(steps, u0[THETA])),
            ("quantization", quantized),
        ):
            sq[name][:steps] += (theta - guess.astype(np.float64)) ** 2
        counts[:steps] += 1
    rmse = {k: np.sqrt(v / np.maximum(counts, 1)).tolist() for k, v in sq.items()}
    return PredictionErrorResult(rmse, counts.tolist())
