"""Prediction where a global linear model fails: a swinging pendulum.

Near upright, CartPole's dynamics are almost linear, so a least-squares
linear model per action predicts them nearly perfectly (Table 1). This
experiment asks what the continuous readouts give where that is not so:
gymnasium's ``Pendulum-v1`` observed as ``(cos theta, sin theta,
theta_dot)``, the torque discretized to ``TORQUES``, driven by random
torques from random starts (``theta`` uniform on the circle, ``theta_dot``
in [-1, 1]: gymnasium's reset), so that episodes swing through the whole
circle. The next observation is a rotation of ``(cos, sin)`` by
``theta_dot' dt``: nonlinear in the observation, so the global linear
model's error grows with the horizon while a map of local linear models can
follow the circle.

Protocol (one seed fixes it): ``pretrain_episodes`` random episodes unfold
the map (the paper's schedule of width and rate), ``train_episodes`` more
train the map, ``T_a`` and the readouts jointly (all episodes
``episode_steps`` long); the recognition weights are the inverse variances
of the pretraining states (each component counts alike in the metric). The
linear baseline (:class:`~sapsom_rs.linear_baseline.LinearDynamics`) is
fitted on the same joint-training episodes. Then from ``starts`` fresh
random starts and random torque sequences of ``horizon`` steps, the RMSE of
the predicted angle (``atan2(sin, cos)``, the difference wrapped to
(-pi, pi]) and of ``theta_dot`` at each horizon, per predictor.

``python -m sapsom_rs.paper.experiments.pendulum_prediction --seeds 0-9`` runs the
study and prints the table; ``--quick`` shrinks every budget.
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from sapsom_rs import SapSom, exponential_schedule
from sapsom_rs.env import Episode, ReadoutName, seeds_for
from sapsom_rs.linear_baseline import LinearDynamics

#: The discretized torques (action a applies ``TORQUES[a]``).
TORQUES = (-2.0, 0.0, 2.0)
#: The predictors compared (readouts of the model, then the baselines).
READOUTS: tuple[ReadoutName, ...] = (
    "mode",
    "displacement",
    "local_linear",
    "local_linear_density",
)
PREDICTORS = (*READOUTS, "persistence", "linear_baseline")


@dataclass(frozen=True)
class PendulumConfig:
    rows: int = 16
    cols: int = 16
    pretrain_episodes: int = 100
    train_episodes: int = 300
    episode_steps: int = 200
    starts: int = 100
    horizon: int = 7

    @classmethod
    def quick(cls) -> PendulumConfig:
        return cls(rows=8, cols=8, pretrain_episodes=10, train_episodes=20, starts=20)


def _pendulum() -> Any:
    import gymnasium

    return gymnasium.make("Pendulum-v1").unwrapped


def _episode(env: Any, rng: np.random.Generator, seed: int, steps: int) -> Episode:
    obs, _ = env.reset(seed=seed)
    states = [np.asarray(obs, dtype=np.float32)]
    actions = rng.integers(len(TORQUES), size=steps)
    for a in actions:
        obs, *_ = env.step(np.array([TORQUES[a]], dtype=np.float32))
        states.append(np.asarray(obs, dtype=np.float32))
    return Episode(np.array(states), actions.astype(np.int64), False)


def _angle(obs: npt.NDArray[Any]) -> npt.NDArray[np.float64]:
    return np.arctan2(obs[..., 1].astype(np.float64), obs[..., 0].astype(np.float64))


def run(config: PendulumConfig, *, seed: int) -> dict[str, Any]:
    """One seed: train, fit the baseline, measure; the RMSE of the angle and
    of ``theta_dot`` per horizon for every predictor, and the wall time."""
    wall = time.perf_counter()
    env = _pendulum()
    rng = np.random.default_rng(seeds_for(seed, "pendulum-actions", 1)[0])
    resets = iter(seeds_for(seed, "pendulum", config.pretrain_episodes + config.train_episodes))
    pretrain = [
        _episode(env, rng, next(resets), config.episode_steps)
        for _ in range(config.pretrain_episodes)
    ]
    states = np.vstack([e.states for e in pretrain])
    weights = 1.0 / np.maximum(states.var(axis=0), 1e-12)
    model = SapSom(
        rows=config.rows,
        cols=config.cols,
        dim=3,
        n_actions=len(TORQUES),
        seed=seed,
        recognition_weights=weights,
    )
    sigmas = exponential_schedule(8.0, 0.1, config.pretrain_episodes)
    etas = exponential_schedule(0.3, 0.01, config.pretrain_episodes)
    for e, sigma, eta in zip(pretrain, sigmas, etas, strict=True):
        model.pretrain_episode(e.states, sigma=sigma, eta=eta)
    train = [
        _episode(env, rng, next(resets), config.episode_steps) for _ in range(config.train_episodes)
    ]
    for e in train:
        model.train_episode(e.states, e.actions)
    baseline = LinearDynamics.fit(train, dim=3, n_actions=len(TORQUES))

    h = config.horizon
    sq = {k: np.zeros((h, 2)) for k in PREDICTORS}
    for start in seeds_for(seed, "pendulum-evaluation", config.starts):
        real = _episode(env, rng, start, h)
        u0 = real.states[0]
        actions = real.actions.tolist()
        guesses: dict[str, npt.NDArray[Any]] = {
            r: model.predict(u0, actions, readout=r) for r in READOUTS
        }
        guesses["persistence"] = np.tile(u0, (h, 1))
        guesses["linear_baseline"] = baseline.predict(u0, actions)
        truth = real.states[1:]
        for name, guess in guesses.items():
            angle = np.angle(np.exp(1j * (_angle(guess) - _angle(truth))))
            velocity = guess[:, 2].astype(np.float64) - truth[:, 2]
            sq[name] += np.column_stack([angle, velocity]) ** 2
    rmse = {k: np.sqrt(v / config.starts) for k, v in sq.items()}
    return {
        "seed": seed,
        "config": asdict(config),
        "rmse_angle": {k: v[:, 0].tolist() for k, v in rmse.items()},
        "rmse_theta_dot": {k: v[:, 1].tolist() for k, v in rmse.items()},
        "transitions": int(sum(e.steps for e in train)),
        "seconds": time.perf_counter() - wall,
    }


def _seeds(text: str) -> list[int]:
    lo, _, hi = text.partition("-")
    return list(range(int(lo), int(hi or lo) + 1))


def main(argv: Sequence[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seeds", type=_seeds, default=_seeds("0-9"), help="e.g. 0-9 (default)")
    p.add_argument("--quick", action="store_true", help="tiny budgets")
    p.add_argument("--json", help="write every seed's result here")
    args = p.parse_args(argv)
    config = PendulumConfig.quick() if args.quick else PendulumConfig()
    results = [run(config, seed=s) for s in args.seeds]
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results, f, indent=1)
    h = config.horizon
    print(f"Pendulum-v1, torques {TORQUES}, seeds {args.seeds[0]}..{args.seeds[-1]}: ")
    print("mean (min..max over seeds) RMSE of the angle (rad) at horizons 1, 3, 7")
    for name in PREDICTORS:
        per_seed = np.array([r["rmse_angle"][name] for r in results])
        cells = [
            f"{per_seed[:, k].mean():.5f} ({per_seed[:, k].min():.5f}..{per_seed[:, k].max():.5f})"
            for k in (0, 2, h - 1)
        ]
        print(f"  {name:22s} " + "  ".join(cells))
    ratio = np.array(
        [
            r["rmse_angle"]["linear_baseline"][h - 1] / r["rmse_angle"]["local_linear"][h - 1]
            for r in results
        ]
    )
    print(
        f"linear baseline / local linear at horizon {h}: mean {ratio.mean():.1f}x, "
        f"min {ratio.min():.1f}x; {np.mean([r['seconds'] for r in results]):.1f} s per seed"
    )


if __name__ == "__main__":
    main()
