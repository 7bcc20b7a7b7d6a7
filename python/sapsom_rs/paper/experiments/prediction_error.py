"""Prediction error (paper Table 1): RMSE of the predicted pole angle.

From ``starts`` random start states (environment resets) under random action
sequences of length ``horizon``, the real state after h steps is compared with
each predictor's, for h = 1 .. horizon:

- the paper's readouts, by mode and by expectation;
- the continuous readouts (``displacement``, ``local_linear`` and their
  density forms, see :meth:`sapsom_rs.SapSom.predict`);
- ``persistence``, the "state stays as it is" predictor (``u_h = u_0``);
- ``linear_baseline``, a least-squares linear model per action
  (:class:`sapsom_rs.linear_baseline.LinearDynamics`) fitted on the agent's
  own joint-training episodes, or, for an agent around a loaded model (which
  keeps none), on as many fresh random episodes of the same protocol;
- ``quantization``: the state against its winner's codebook vector, the
  floor of prediction by mode.

A sequence whose pole falls before ``horizon`` steps contributes only the
steps it made. Table 1 reports theta; ``rmse_state`` keeps every component's
RMSE at horizon 1 and at the last horizon.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, get_args

import numpy as np
import numpy.typing as npt

from sapsom_rs.agent import SapSomAgent
from sapsom_rs.env import ReadoutName, make_environment, random_episode, replay, seeds_for
from sapsom_rs.linear_baseline import LinearDynamics
from sapsom_rs.paper.experiments.common import THETA

#: The paper's Table 1 and the reference code's measured values (as this project measured it).
PAPER_RMSE = (0.0280, 0.0293, 0.0315, 0.0337, 0.0396, 0.0414, 0.0423)
REFERENCE_RMSE = (0.0284, 0.0338, 0.0368, 0.0407, 0.0444, 0.0468, 0.0463)

#: The model's readouts, in the order Table 1 shows them.
READOUTS: tuple[ReadoutName, ...] = get_args(ReadoutName)
#: Every predictor, readouts first.
PREDICTORS = (*READOUTS, "persistence", "linear_baseline", "quantization")
#: The predictors of results written before the continuous readouts existed.
PAPER_PREDICTORS = ("mode", "expectation", "persistence", "quantization")


@dataclass(frozen=True)
class PredictionErrorConfig:
    starts: int = 100
    horizon: int = 7
    #: Fresh random episodes the linear baseline is fitted on when the agent
    #: kept no joint-training episodes (a loaded model).
    baseline_episodes: int = 3000


@dataclass(frozen=True)
class PredictionErrorResult:
    #: RMSE of theta per horizon 1..H for each predictor.
    rmse_theta: dict[str, list[float]]
    #: Sequences still running at each horizon.
    counts: list[int]
    #: RMSE of every state component at horizon 1 and H: ``{predictor: {"1": [...], "H": [...]}}``.
    rmse_state: dict[str, dict[str, list[float]]]
    #: What the linear baseline was fitted on: "agent" or "fresh" episodes, and how many.
    baseline_data: dict[str, Any]

    def to_dict(self) -> dict[str, Any]:
        return {**self.rmse_theta, "counts": self.counts}

    @classmethod
    def from_dict(
        cls, d: dict[str, Any], rmse_state: dict[str, Any] | None = None
    ) -> PredictionErrorResult:
        """From ``results.json``'s ``rmse_theta`` (and ``rmse_state``); results
        written before the continuous readouts hold the paper's predictors only."""
        rmse = {k: list(d[k]) for k in PREDICTORS if k in d}
        state = dict((rmse_state or {}).get("rmse", {}))
        baseline = dict((rmse_state or {}).get("baseline_data", {}))
        return cls(rmse, list(d["counts"]), state, baseline)

    def state_dict(self) -> dict[str, Any]:
        """``results.json``'s ``rmse_state``."""
        return {"rmse": self.rmse_state, "baseline_data": self.baseline_data}


def linear_baseline(
    agent: SapSomAgent, config: PredictionErrorConfig, *, seed: int
) -> tuple[LinearDynamics, dict[str, Any]]:
    """The linear model on the agent's joint-training episodes, or on fresh
    random ones when it kept none; and what it was fitted on."""
    model = agent.model
    episodes = agent.explored
    source = "agent"
    if not episodes:
        source = "fresh"
        env = make_environment(agent.backend, agent.env_id, seed)
        rng = np.random.default_rng(seeds_for(seed, "linear-baseline-actions", 1)[0])
        seeds = seeds_for(seed, "linear-baseline", config.baseline_episodes)
        episodes = [random_episode(env, rng, seed=s) for s in seeds]
    fitted = LinearDynamics.fit(episodes, dim=model.dim, n_actions=model.n_actions)
    data = {
        "source": source,
        "episodes": len(episodes),
        "transitions": int(sum(e.steps for e in episodes)),
    }
    return fitted, data


def run(agent: SapSomAgent, config: PredictionErrorConfig, *, seed: int) -> PredictionErrorResult:
    env = make_environment(agent.backend, agent.env_id, seed)
    rng = np.random.default_rng(seeds_for(seed, "prediction-error-actions", 1)[0])
    model = agent.model
    baseline, baseline_data = linear_baseline(agent, config, seed=seed)
    h, d = config.horizon, model.dim
    sq = {k: np.zeros((h, d)) for k in PREDICTORS}
    counts = np.zeros(h, dtype=np.int64)
    for reset_seed in seeds_for(seed, "prediction-error", config.starts):
        env.reset(reset_seed)
        actions = rng.integers(model.n_actions, size=h).tolist()
        real = replay(env, env.state, actions)
        u0 = real.states[0]
        steps = real.steps
        truth = real.states[1 : steps + 1].astype(np.float64)
        guesses: dict[str, npt.NDArray[Any]] = {
            r: model.predict(u0, actions, readout=r)[:steps] for r in READOUTS
        }
        guesses["persistence"] = np.tile(u0, (steps, 1))
        guesses["linear_baseline"] = baseline.predict(u0, actions)[:steps]
        guesses["quantization"] = model.codebook[model.winners(real.states[1 : steps + 1])]
        for name, guess in guesses.items():
            sq[name][:steps] += (truth - guess.astype(np.float64)) ** 2
        counts[:steps] += 1
    rmse = {k: np.sqrt(v / np.maximum(counts, 1)[:, None]) for k, v in sq.items()}
    return PredictionErrorResult(
        {k: v[:, THETA].tolist() for k, v in rmse.items()},
        counts.tolist(),
        {k: {"1": v[0].tolist(), str(h): v[-1].tolist()} for k, v in rmse.items()},
        baseline_data,
    )
