"""The model a user would otherwise pick: a global linear dynamics model per action.

For each action ``a``, ``u_{t+1} = A_a u_t + b_a`` fitted by least squares
(``numpy.linalg.lstsq`` on the rows ``[u_t, 1]``) to every transition of the
given episodes taken with that action. A prediction applies the fitted map
action after action. It is the baseline of Table 1 beside SapSom's readouts:
on CartPole near upright the dynamics are almost linear, so it is very hard
to beat; on a swinging pendulum they are not.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import numpy.typing as npt

from sapsom_rs import SapSomError
from sapsom_rs.env import Episode


class LinearDynamics:
    """Least-squares ``u' = A_a u + b_a`` per action, fitted once on episodes."""

    def __init__(self, coefficients: npt.NDArray[np.float64]) -> None:
        #: ``(n_actions, dim + 1, dim)``: rows ``0..dim`` are ``A_a^T``, the last ``b_a``.
        self.coefficients = coefficients

    @classmethod
    def fit(cls, episodes: Iterable[Episode], *, dim: int, n_actions: int) -> LinearDynamics:
        """Fits every action on its transitions in ``episodes``; fails if an
        action has none (there is nothing to fit it on)."""
        inputs: list[list[npt.NDArray[np.float64]]] = [[] for _ in range(n_actions)]
        outputs: list[list[npt.NDArray[np.float64]]] = [[] for _ in range(n_actions)]
        for episode in episodes:
            states = np.asarray(episode.states, dtype=np.float64)
            if states.ndim != 2 or states.shape[1] != dim:
                raise SapSomError(f"episode states must have shape (T + 1, {dim})")
            for a in range(n_actions):
                taken = np.flatnonzero(episode.actions == a)
                inputs[a].append(states[taken])
                outputs[a].append(states[taken + 1])
        coefficients = np.zeros((n_actions, dim + 1, dim))
        for a in range(n_actions):
            x = np.concatenate(inputs[a]) if inputs[a] else np.zeros((0, dim))
            if len(x) == 0:
                raise SapSomError(f"no transition with action {a} to fit the linear model on")
            design = np.hstack([x, np.ones((len(x), 1))])
            coefficients[a] = np.linalg.lstsq(design, np.concatenate(outputs[a]), rcond=None)[0]
        return cls(coefficients)

    def step(self, u: npt.ArrayLike, action: int) -> npt.NDArray[np.float64]:
        """``A_a u + b_a``."""
        c = self.coefficients[action]
        out: npt.NDArray[np.float64] = np.asarray(u, dtype=np.float64) @ c[:-1] + c[-1]
        return out

    def predict(self, u: npt.ArrayLike, actions: Iterable[int]) -> npt.NDArray[np.float64]:
        """The states after each action from ``u``, shape (len(actions), dim)."""
        current = np.asarray(u, dtype=np.float64)
        out = []
        for a in actions:
            current = self.step(current, int(a))
            out.append(current)
        return np.array(out).reshape(-1, self.coefficients.shape[2])
