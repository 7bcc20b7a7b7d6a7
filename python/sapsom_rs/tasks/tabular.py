"""Tabular Q-learning on any task: the reward-trained baseline of ``sapsom solve``.

The paper's CartPole baseline (:mod:`sapsom_rs.baselines`) fixes its bins by
hand; this one bins any ``Box`` observation space evenly, ``bins`` per
component over a range the caller gives (``sapsom solve`` gives the range of
the states the SapSom agent explored, so both see the same part of the
space). The index of observation ``u`` is ``sum_i b_i(u_i) * bins^(D-1-i)``
with ``b_i`` the bin of component ``i`` (values outside the range go to the
outer bins). Learning is Watkins' Q-learning on the environment's reward,

    Q(s, a) <- Q(s, a) + alpha (r + gamma max_a' Q(s', a') - Q(s, a))

with no bootstrap after a termination (a truncation by the time limit is
bootstrapped), epsilon-greedy exploration decaying linearly from 1 to
``epsilon_min`` over the first ``explore_share`` of the steps, greedy ties
to the lowest action, and exactly ``env_steps`` environment steps (an action
held for ``action_repeat`` steps counts each). One seed fixes the run.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from sapsom_rs._core import SapSomError
from sapsom_rs.env import GymnasiumEnvironment

__all__ = ["QLearningSettings", "QTable", "learn_q"]


@dataclass(frozen=True)
class QLearningSettings:
    """Settings of the generic tabular baseline (see the module)."""

    bins: int = 8
    alpha: float = 0.1
    gamma: float = 0.99
    epsilon_min: float = 0.05
    explore_share: float = 0.5

    def __post_init__(self) -> None:
        if self.bins < 1 or not 0 < self.alpha <= 1 or not 0 <= self.gamma <= 1:
            raise SapSomError(f"bad Q-learning settings: {self}")
        if not 0 <= self.epsilon_min <= 1 or not 0 < self.explore_share <= 1:
            raise SapSomError(f"bad Q-learning settings: {self}")


@dataclass
class QTable:
    """A learned table: ``q`` (bins^D, A) over the even grid ``low .. high``."""

    q: npt.NDArray[np.float64]
    low: npt.NDArray[np.float64]
    high: npt.NDArray[np.float64]
    bins: int
    #: The return of every training episode, and the step count at its end.
    returns: list[float]
    ends: list[int]

    def index(self, obs: npt.ArrayLike) -> int:
        """The table row of observation ``obs``."""
        u = np.asarray(obs, dtype=np.float64)
        span = np.where(self.high > self.low, self.high - self.low, 1.0)
        b = np.clip(((u - self.low) / span * self.bins).astype(np.int64), 0, self.bins - 1)
        return int(np.ravel_multi_index(tuple(b), (self.bins,) * len(b)))

    def act(self, obs: npt.ArrayLike) -> int:
        """The greedy action (ties to the lowest)."""
        return int(np.argmax(self.q[self.index(obs)]))


def learn_q(
    env: GymnasiumEnvironment,
    env_steps: int,
    *,
    low: npt.ArrayLike,
    high: npt.ArrayLike,
    seed: int,
    settings: QLearningSettings = QLearningSettings(),
) -> QTable:
    """Q-learning for ``env_steps`` environment steps on ``env`` (which must
    have its time limit: episodes end by termination or truncation). The
    first reset is seeded with ``seed``, later ones continue its stream."""
    low_ = np.asarray(low, dtype=np.float64)
    high_ = np.asarray(high, dtype=np.float64)
    if low_.shape != (env.dim,) or high_.shape != (env.dim,) or np.any(high_ < low_):
        raise SapSomError(f"low and high must be {env.dim} values with low <= high")
    if env_steps < 1:
        raise SapSomError(f"env_steps must be >= 1, got {env_steps}")
    if settings.bins**env.dim > 50_000_000:
        raise SapSomError(f"{settings.bins}^{env.dim} bins do not fit a table")
    table = QTable(
        np.zeros((settings.bins**env.dim, env.n_actions)), low_, high_, settings.bins, [], []
    )
    rng = np.random.default_rng(seed)
    decay = max(1.0, settings.explore_share * env_steps)
    spent, episode = 0, 0
    while spent < env_steps:
        s = table.index(env.reset(seed if episode == 0 else None))
        total, done, before = 0.0, False, 0
        while not done and spent < env_steps:
            eps = max(settings.epsilon_min, 1.0 - spent / decay)
            row = table.q[s]
            a = int(rng.integers(env.n_actions)) if rng.random() < eps else int(np.argmax(row))
            obs, terminated = env.step(a)
            spent += env.steps - before
            before = env.steps
            s2 = table.index(obs)
            bootstrap = 0.0 if terminated else settings.gamma * float(np.max(table.q[s2]))
            row[a] += settings.alpha * (env.reward + bootstrap - row[a])
            total += env.reward
            s = s2
            done = terminated or env.truncated
        table.returns.append(total)
        table.ends.append(spent)
        episode += 1
    return table
