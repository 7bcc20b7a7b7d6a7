"""Tabular Q-learning on CartPole: the paper's comparison baseline.

Stetter & Lang compare SapSom with "standard tabular Q-learning" (Sutton & Barto) on
CartPole with a 200-step cap: the state ``(x, x_dot, theta, theta_dot)`` is discretised into
``3 x 3 x 6 x 6 = 324`` bins (to be comparable with SapSom's ``16 x 16 = 256`` units), the
learning rate is ``alpha = 0.1`` and the policy is epsilon-greedy with
``epsilon = clip(1 - log10(n / 25), 0.1, 1)`` for episode number ``n >= 1``. Trained for
4000 episodes, the paper reports for the last 1000 episodes: **87 % reach the 200-step
limit, 186 steps on average** (SapSom: 61 % and 188 steps in its balancing test).

The paper does not give the bin edges, the discount or how the time-limit cut-off is
treated. This module fills those gaps as follows:

* Bins are an even grid over a clipped range per component: ``x`` in ``+-2.4``, ``x_dot``
  in ``+-0.5``, ``theta`` in ``+-12`` degrees and ``theta_dot`` in ``+-50`` degrees per
  second (both in radians). A component with ``k`` bins over ``+-L`` uses the ``k - 1``
  interior edges ``L * (2 j - k) / k``, ``j = 1 .. k - 1`` (those of
  ``linspace(-L, L, k + 1)``, computed exactly symmetric with an exact 0 in the middle);
  the bin index is ``np.digitize(value, interior_edges)`` (a value equal to an edge goes to
  the upper bin), so values outside the range fall into the outer bins. The four indices
  are combined in C order, ``x`` most significant:
  ``((i_x * 3 + i_x_dot) * 6 + i_theta) * 6 + i_theta_dot`` (0 .. 323).
* The discount is 1.0 (a parameter). The reward is CartPole's (+1 per step, also on the
  step that ends the episode).
* A pole fall or cart exit (``terminated``) is terminal: no bootstrap. The 200-step
  cut-off (``truncated``) is bootstrapped from the next state's value
  (``bootstrap_truncation=True``); with ``False`` it is treated as terminal too.
* Greedy ties go to the lowest action index (as ``np.argmax``); Q starts at zero.

A measurement of such a re-implementation (10 seeds): median 81 % of the last 1000
episodes reach 200 steps, mean 184 steps, but seeds split into learners (success rate
0.8-0.93) and non-learners (0.002-0.5); treating the cut-off as terminal drops the result to
about 27 % / 140 steps.

Reproducibility: one integer seed fixes the run to the bit. The environment is reset with
``env.reset(seed=seed)`` for the first episode and ``env.reset()`` afterwards; every random
decision comes from ``np.random.default_rng(seed)``: on each step one ``rng.random()`` draw
decides exploration (explore if it is below epsilon) and, when exploring, one
``rng.integers(2)`` draw picks the action.

Speed: the inner loop is plain Python on floats (``bisect`` on precomputed edge lists is
about 30 times cheaper than four ``np.digitize`` calls and gives the same bins; the Q-table
is a list of ``[q_left, q_right]`` lists during training). With the gymnasium backend most
of the time is spent inside gymnasium's ``env.step``; the native backend steps the Rust
CartPole (the same dynamics, its own reset stream).
"""

from __future__ import annotations

import argparse
import bisect
import functools
import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from sapsom_rs._core import SapSomError
from sapsom_rs.env import Backend, make_environment

__all__ = [
    "QLearningConfig",
    "QLearningResult",
    "bin_edges",
    "discretize",
    "epsilon",
    "run_qlearning",
]


@dataclass(frozen=True)
class QLearningConfig:
    """Settings of the tabular Q-learning baseline (defaults: the paper's, gaps filled as above).

    ``x_limit`` .. ``theta_dot_limit`` are the half-widths of the binned ranges (angles in
    radians); ``bins`` are the bin counts of ``(x, x_dot, theta, theta_dot)``.
    ``score_last`` is the number of final episodes that are scored (capped at ``episodes``).
    """

    episodes: int = 4000
    max_steps: int = 200
    alpha: float = 0.1
    discount: float = 1.0
    epsilon_min: float = 0.1
    epsilon_scale: float = 25.0
    bootstrap_truncation: bool = True
    score_last: int = 1000
    env_id: str = "CartPole-v1"
    x_limit: float = 2.4
    x_dot_limit: float = 0.5
    theta_limit: float = math.radians(12.0)
    theta_dot_limit: float = math.radians(50.0)
    bins: tuple[int, int, int, int] = (3, 3, 6, 6)

    def __post_init__(self) -> None:
        if self.episodes < 1:
            raise SapSomError(f"episodes must be >= 1, got {self.episodes}")
        if self.max_steps < 1:
            raise SapSomError(f"max_steps must be >= 1, got {self.max_steps}")
        if self.score_last < 1:
            raise SapSomError(f"score_last must be >= 1, got {self.score_last}")
        if not 0.0 < self.alpha <= 1.0:
            raise SapSomError(f"alpha must be in (0, 1], got {self.alpha}")
        if not 0.0 <= self.discount <= 1.0:
            raise SapSomError(f"discount must be in [0, 1], got {self.discount}")
        if not 0.0 <= self.epsilon_min <= 1.0:
            raise SapSomError(f"epsilon_min must be in [0, 1], got {self.epsilon_min}")
        if not self.epsilon_scale > 0.0:
            raise SapSomError(f"epsilon_scale must be > 0, got {self.epsilon_scale}")
        if len(self.bins) != 4 or any(k < 1 for k in self.bins):
            raise SapSomError(f"bins must be four counts >= 1, got {self.bins}")
        limits = (self.x_limit, self.x_dot_limit, self.theta_limit, self.theta_dot_limit)
        if not all(math.isfinite(v) and v > 0.0 for v in limits):
            raise SapSomError(f"bin limits must be finite and > 0, got {limits}")

    @property
    def n_states(self) -> int:
        """Number of discrete states (324 by default)."""
        return math.prod(self.bins)


@dataclass
class QLearningResult:
    """Outcome of one Q-learning run.

    ``steps[i]`` is the length of episode ``i + 1``. ``last_success_rate`` is the fraction of
    the last ``score_last`` episodes that reached ``max_steps``; ``last_mean_steps`` their
    mean length. ``q_table`` has shape ``(n_states, 2)`` = ``(324, 2)`` (float64), rows
    indexed by :func:`discretize`, columns by action (0 = push left, 1 = push right).
    """

    episodes: int
    steps: list[int]
    last_success_rate: float
    last_mean_steps: float
    seed: int
    score_last: int
    q_table: npt.NDArray[np.float64] = field(repr=False)

    def to_dict(self) -> dict[str, Any]:
        """The summary other tools read (keys are fixed; ``last1000`` names the default)."""
        return {
            "episodes": self.episodes,
            "last1000_success_rate": self.last_success_rate,
            "last1000_mean_steps": self.last_mean_steps,
            "seed": self.seed,
            "score_last": self.score_last,
        }


@functools.lru_cache(maxsize=32)
def bin_edges(config: QLearningConfig) -> tuple[tuple[float, ...], ...]:
    """Interior bin edges per component: ``L * (2 i - k) / k`` for ``i = 1 .. k - 1``.

    These are the interior points of ``linspace(-L, L, k + 1)``, computed so that they are
    exactly symmetric and the middle edge of an even ``k`` is exactly 0 (``np.linspace``
    gives ``-1.1e-16`` there for ``theta_dot``).
    """
    limits = (config.x_limit, config.x_dot_limit, config.theta_limit, config.theta_dot_limit)
    return tuple(
        tuple(lim * (2 * i - k) / k for i in range(1, k))
        for lim, k in zip(limits, config.bins, strict=True)
    )


def _discretize_values(
    a: float,
    b: float,
    c: float,
    d: float,
    edges: tuple[tuple[float, ...], ...],
    bins: Sequence[int],
) -> int:
    br = bisect.bisect_right
    i = br(edges[0], a) * bins[1] + br(edges[1], b)
    i = i * bins[2] + br(edges[2], c)
    return i * bins[3] + br(edges[3], d)


def discretize(observation: Sequence[float] | npt.ArrayLike, config: QLearningConfig) -> int:
    """Single state index (0 .. ``n_states - 1``) of a CartPole observation.

    Equal to ``np.ravel_multi_index([np.digitize(u_i, edges_i) for i], config.bins)`` with
    the interior edges of :func:`bin_edges`; out-of-range values go to the outer bins.
    NaN components go to the upper outer bin (as ``np.digitize``).
    """
    values = np.asarray(observation, dtype=np.float64).reshape(-1).tolist()
    if len(values) != 4:
        raise SapSomError(f"observation must have 4 components, got {len(values)}")
    a, b, c, d = values
    return _discretize_values(a, b, c, d, bin_edges(config), config.bins)


def epsilon(n: int, config: QLearningConfig = QLearningConfig()) -> float:
    """Exploration rate of episode ``n >= 1``: ``clip(1 - log10(n / scale), epsilon_min, 1)``."""
    if n < 1:
        raise SapSomError(f"episode numbers start at 1, got {n}")
    value = 1.0 - math.log10(n / config.epsilon_scale)
    return min(1.0, max(config.epsilon_min, value))


def run_qlearning(
    config: QLearningConfig = QLearningConfig(),
    *,
    seed: int = 0,
    backend: Backend = "gymnasium",
    callback: Callable[[int, int], None] | None = None,
) -> QLearningResult:
    """Train tabular Q-learning on CartPole, episodes capped at ``max_steps``.

    ``backend="gymnasium"`` steps ``gymnasium.make(env_id)`` (the same
    dynamics and resets as the ``max_episode_steps`` wrapper, which only
    adds the cap applied here); ``"native"`` the Rust CartPole. The reward is
    CartPole's +1 per step. ``callback(n, steps)`` is called after episode
    ``n`` (1-based) with its length. Update:
    ``Q[s, a] += alpha * (r + discount * max_a' Q[s', a'] - Q[s, a])``, the
    bootstrap term dropped when the pole fell (and, with
    ``bootstrap_truncation=False``, also when the episode was cut off).
    """
    edges = bin_edges(config)
    bins = config.bins
    alpha = config.alpha
    discount = config.discount
    bootstrap_truncation = config.bootstrap_truncation
    max_steps = config.max_steps
    q: list[list[float]] = [[0.0, 0.0] for _ in range(config.n_states)]
    rng = np.random.default_rng(seed)
    uniform = rng.random
    steps: list[int] = []

    env = make_environment(backend, config.env_id, seed)
    step = env.step
    for n in range(1, config.episodes + 1):
        eps = epsilon(n, config)
        obs = env.reset(seed) if n == 1 else env.reset()
        a0, b0, c0, d0 = obs.tolist()
        s = _discretize_values(a0, b0, c0, d0, edges, bins)
        t = 0
        while True:
            qs = q[s]
            if uniform() < eps:
                action = int(rng.integers(2))
            else:
                action = 1 if qs[1] > qs[0] else 0
            obs, terminated = step(action)
            t += 1
            truncated = t >= max_steps
            a0, b0, c0, d0 = obs.tolist()
            s_next = _discretize_values(a0, b0, c0, d0, edges, bins)
            target = 1.0
            if not terminated and (bootstrap_truncation or not truncated):
                qn = q[s_next]
                target += discount * max(qn[0], qn[1])
            qs[action] += alpha * (target - qs[action])
            if terminated or truncated:
                break
            s = s_next
        steps.append(t)
        if callback is not None:
            callback(n, t)

    score_last = min(config.score_last, config.episodes)
    last = steps[-score_last:]
    return QLearningResult(
        episodes=config.episodes,
        steps=steps,
        last_success_rate=sum(1 for t in last if t >= max_steps) / score_last,
        last_mean_steps=sum(last) / score_last,
        seed=seed,
        score_last=score_last,
        q_table=np.array(q, dtype=np.float64),
    )


def main(argv: Sequence[str] | None = None) -> None:
    """``python -m sapsom_rs.baselines --seeds 0 1 2``: one JSON line per seed."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0])
    parser.add_argument("--episodes", type=int, default=QLearningConfig.episodes)
    parser.add_argument("--no-bootstrap-truncation", action="store_true")
    parser.add_argument("--backend", choices=("gymnasium", "native"), default="gymnasium")
    args = parser.parse_args(argv)
    config = QLearningConfig(
        episodes=args.episodes, bootstrap_truncation=not args.no_bootstrap_truncation
    )
    for seed in args.seeds:
        start = time.perf_counter()
        result = run_qlearning(config, seed=seed, backend=args.backend)
        record = result.to_dict()
        record["wall_s"] = round(time.perf_counter() - start, 3)
        print(json.dumps(record))


if __name__ == "__main__":
    main()
