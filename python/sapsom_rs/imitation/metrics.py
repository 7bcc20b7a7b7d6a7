"""How closely episodes follow a demonstration: time-aligned RMSE.

Each episode's observation at environment step ``t`` is compared with the
demonstration's at ``t``, for ``t`` from ``score_from`` to ``T`` while the
episode lasts (an episode that ended early holds NaN after its end). Beside
the RMSE of every observation component, each known environment has one
quantity in its own unit (:data:`QUANTITIES`): the cart's position in
metres, the pendulum's angle in radians (wrapped), the fingertip's position
in metres (Euclidean). Survival is the share of episodes that lasted the
whole demonstration.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from sapsom_rs._core import SapSomError

__all__ = ["QUANTITIES", "Quantity", "score"]

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Quantity:
    """A quantity of an observation and its error against the demonstration's
    (rows of errors, one column per coordinate: the RMSE is over their norm)."""

    name: str
    unit: str
    error: Callable[[Array, Array], Array]


def _component(i: int) -> Callable[[Array, Array], Array]:
    return lambda obs, demo: (obs[..., i] - demo[..., i])[..., None]


def _angle(obs: Array, demo: Array) -> Array:
    theta, reference = np.arctan2(obs[..., 1], obs[..., 0]), np.arctan2(demo[..., 1], demo[..., 0])
    wrapped: Array = np.angle(np.exp(1j * (theta - reference)))
    return wrapped[..., None]


def _fingertip(obs: Array, demo: Array) -> Array:
    # Reacher's observation: (cos q, sin q, target, q_dot, fingertip - target).
    return (obs[..., 8:10] + obs[..., 4:6]) - (demo[..., 8:10] + demo[..., 4:6])


#: The quantity each known environment is scored by.
QUANTITIES: dict[str, Quantity] = {
    "CartPole-v1": Quantity("cart position", "m", _component(0)),
    "InvertedPendulum-v5": Quantity("cart position", "m", _component(0)),
    "Pendulum-v1": Quantity("angle", "rad", _angle),
    "Reacher-v5": Quantity("fingertip", "m", _fingertip),
}


def score(
    env_id: str, demo: npt.ArrayLike, observations: npt.ArrayLike, score_from: int = 0
) -> dict[str, Any]:
    """``metric`` (the quantity's name, or ``"observation"`` for an
    environment without one), ``unit``, ``rmse`` (of the quantity, or of
    every component together), ``rmse_per_component``, ``survival``,
    ``episodes`` and ``scored_steps`` of ``observations`` (N, T + 1, dim,
    NaN after an episode's end) against ``demo`` (T + 1, dim) from step
    ``score_from`` on."""
    reference = np.asarray(demo, dtype=np.float64)
    runs = np.asarray(observations, dtype=np.float64)
    if reference.ndim != 2 or runs.ndim != 3 or runs.shape[1:] != reference.shape:
        raise SapSomError(
            f"observations must have shape (N, {reference.shape[0]}, {reference.shape[-1]}) "
            f"beside a demonstration of shape {reference.shape}, got {runs.shape}"
        )
    if not 0 <= score_from < len(reference):
        raise SapSomError(f"score_from must be in 0..={len(reference) - 1}, got {score_from}")
    window, target = runs[:, score_from:], reference[score_from:]
    alive = np.all(np.isfinite(window), axis=2)
    errors = window - target
    per_component = np.sqrt(np.nanmean(np.where(alive[..., None], errors**2, np.nan), axis=(0, 1)))
    quantity = QUANTITIES.get(env_id)
    if quantity is None:
        name, unit = "observation", ""
        squared = np.sum(errors**2, axis=2)
    else:
        name, unit = quantity.name, quantity.unit
        squared = np.sum(quantity.error(window, target) ** 2, axis=2)
    rmse = float(np.sqrt(np.mean(squared[alive]))) if alive.any() else float("nan")
    survival = float(np.mean(np.all(np.isfinite(runs), axis=(1, 2))))
    return {
        "metric": name,
        "unit": unit,
        "rmse": rmse,
        "rmse_per_component": [float(v) for v in per_component],
        "survival": survival,
        "episodes": len(runs),
        "scored_steps": int(alive.sum()),
    }
