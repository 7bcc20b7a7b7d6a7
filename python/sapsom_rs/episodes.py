"""The record of an episode, and the mirror symmetry an agent learns each
episode under."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from sapsom_rs._core import SapSomError


@dataclass(frozen=True)
class Episode:
    """One episode: ``states`` (T + 1, D) float32 observations, ``actions`` (T,)
    (indices of the model's actions), and, where the loop recorded them, the
    environment's ``rewards`` (T,) (summed over an action's repeats; used to
    score, never to learn) and the continuous ``inputs`` (T, M) taken (then
    ``actions`` holds the discrete action nearest each)."""

    states: npt.NDArray[np.float32]
    actions: npt.NDArray[np.int64]
    terminated: bool
    rewards: npt.NDArray[np.float64] | None = None
    inputs: npt.NDArray[np.float64] | None = None

    @property
    def steps(self) -> int:
        return len(self.actions)


@dataclass(frozen=True)
class Symmetry:
    """A reflection the dynamics are invariant under: if ``u_0, a_0, u_1, ...``
    can happen, so can ``signs * u_0, actions[a_0], signs * u_1, ...``.
    An agent given one learns each exploration episode and its mirror image
    (no extra environment steps)."""

    signs: tuple[float, ...]
    actions: tuple[int, ...]

    def check(self, dim: int, n_actions: int) -> None:
        """Fails unless the symmetry fits a model of ``dim`` and ``n_actions``."""
        if len(self.signs) != dim or sorted(self.actions) != list(range(n_actions)):
            raise SapSomError(
                f"a symmetry needs {dim} signs and a permutation of the {n_actions} actions, "
                f"got signs={self.signs}, actions={self.actions}"
            )

    def mirror(self, episode: Episode) -> Episode:
        """The mirror image of ``episode``."""
        signs = np.asarray(self.signs, dtype=np.float32)
        actions = np.asarray(self.actions, dtype=np.int64)[episode.actions]
        return Episode(episode.states * signs, actions, episode.terminated, episode.rewards)


#: CartPole's mirror symmetry: every state component changes sign, left and
#: right pushes swap (the dynamics and both termination borders are symmetric).
CARTPOLE_MIRROR = Symmetry((-1.0, -1.0, -1.0, -1.0), (1, 0))
