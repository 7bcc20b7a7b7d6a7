"""Small pieces the experiments share: traces, summaries, JSON conversion."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

#: CartPole observation components, in order.
STATE_NAMES = ("x", "x_dot", "theta", "theta_dot")
X, THETA, THETA_DOT = 0, 2, 3


def array_to_json(a: npt.ArrayLike) -> Any:
    """A numpy array as nested lists of Python floats (NaN stays NaN)."""
    return np.asarray(a, dtype=np.float64).tolist()


@dataclass(frozen=True)
class Trace:
    """A real and a predicted episode from the same start under the same actions.

    ``real`` (T_real + 1, 4) stops where the pole fell (T_real <= T);
    ``predicted`` (T + 1, 4) starts with the true start state.
    """

    actions: npt.NDArray[np.int64]
    real: npt.NDArray[np.float64]
    predicted: npt.NDArray[np.float64]

    def to_dict(self) -> dict[str, Any]:
        return {
            "actions": self.actions.tolist(),
            "real": array_to_json(self.real),
            "predicted": array_to_json(self.predicted),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Trace:
        return cls(
            np.asarray(d["actions"], dtype=np.int64),
            np.asarray(d["real"], dtype=np.float64).reshape(-1, 4),
            np.asarray(d["predicted"], dtype=np.float64).reshape(-1, 4),
        )


def mean_std(values: npt.ArrayLike) -> tuple[float, float]:
    """Mean and (population) standard deviation, NaN entries left out; NaN
    for an empty or all-NaN input."""
    v = np.asarray(values, dtype=np.float64)
    v = v[~np.isnan(v)]
    if v.size == 0:
        return float("nan"), float("nan")
    return float(v.mean()), float(v.std())


def goal_grid(start: float, stop: float, step: float) -> list[float]:
    """``start, start + step, ..., stop`` without float drift (rounded to 1e-9)."""
    n = round((stop - start) / step)
    return [round(start + k * step, 9) for k in range(n + 1)]
