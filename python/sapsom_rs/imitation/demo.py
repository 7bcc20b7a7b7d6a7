"""A demonstration shown once: the ``.npz`` file ``sapsom imitate`` reads.

The file holds ``observations``, shape (T + 1, observation dim), in the
environment's own observation space, from a reset on. Optional keys:
``env_id`` (checked against the task), ``score_from`` (the first step
tracking is scored from, for example after a swing-up; default 0),
``max_episode_steps`` (the time limit the demonstration ran under; default
T), ``description``, and ``actions``/``reset_seed``, which record how the
demonstration was made (imitation never reads the actions).
"""

from __future__ import annotations

import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from sapsom_rs._core import SapSomError

__all__ = ["Demonstration", "DemonstrationError", "load"]


class DemonstrationError(SapSomError):
    """A demonstration file's contents are not a valid demonstration."""


@dataclass(frozen=True)
class Demonstration:
    """The observations of one demonstration and what the file says of them."""

    observations: npt.NDArray[np.float64]
    env_id: str | None = None
    score_from: int = 0
    max_episode_steps: int | None = None
    description: str = ""

    @property
    def steps(self) -> int:
        """``T``: the environment steps the demonstration lasts."""
        return len(self.observations) - 1

    @property
    def dim(self) -> int:
        return int(self.observations.shape[1])

    def __post_init__(self) -> None:
        obs = self.observations
        if obs.ndim != 2 or obs.shape[0] < 2 or obs.shape[1] < 1:
            raise DemonstrationError(
                f"observations must have shape (T + 1, dim) with T >= 1, got {obs.shape}"
            )
        if not np.all(np.isfinite(obs)):
            row = int(np.argmax(~np.all(np.isfinite(obs), axis=1)))
            raise DemonstrationError(f"observations must be finite; row {row} is not")
        if not 0 <= self.score_from < len(obs):
            raise DemonstrationError(
                f"score_from must be in 0..={len(obs) - 1} (the demonstration's steps), "
                f"got {self.score_from}"
            )
        if self.max_episode_steps is not None and self.max_episode_steps < self.steps:
            raise DemonstrationError(
                f"max_episode_steps ({self.max_episode_steps}) is shorter than the "
                f"demonstration ({self.steps} steps)"
            )

    def check_for(self, env_id: str, observation_dim: int) -> None:
        """Refuses a demonstration of another environment, or of another
        observation dimension."""
        if self.env_id is not None and self.env_id != env_id:
            raise DemonstrationError(f"the demonstration is of {self.env_id}, not {env_id}")
        if self.dim != observation_dim:
            raise DemonstrationError(
                f"{env_id} observes {observation_dim} numbers, the demonstration {self.dim}"
            )

    @property
    def episode_steps(self) -> int:
        """The time limit of an imitation episode: the demonstration's own, or T."""
        return self.max_episode_steps or self.steps


def _scalar(data: np.lib.npyio.NpzFile, key: str) -> object | None:
    if key not in data.files:
        return None
    value = data[key]
    if value.ndim != 0:
        raise DemonstrationError(f"{key} must be a single value, got shape {value.shape}")
    item: object = value.item()
    return item


def load(path: str | Path) -> Demonstration:
    """The demonstration in ``path``: :class:`OSError` where the file cannot
    be read as an ``.npz`` archive, :class:`DemonstrationError` (a
    ``ValueError``) where its contents are wrong."""
    path = Path(path)
    try:
        data = np.load(path, allow_pickle=False)
    except (zipfile.BadZipFile, EOFError) as e:
        raise OSError(f"{path} is not an .npz archive ({e})") from e
    except ValueError as e:
        raise OSError(f"{path} is not an .npz archive ({e})") from e
    if not isinstance(data, np.lib.npyio.NpzFile):
        raise OSError(f"{path} is a single .npy array, not an .npz archive with 'observations'")
    with data:
        if "observations" not in data.files:
            raise DemonstrationError(
                f"{path} has no 'observations' array (it has {', '.join(data.files) or 'none'})"
            )
        try:
            raw = data["observations"]
        except ValueError as e:
            raise DemonstrationError(f"observations must be a plain numeric array ({e})") from e
        if not np.issubdtype(raw.dtype, np.number) or np.issubdtype(raw.dtype, np.complexfloating):
            raise DemonstrationError(f"observations must be real numbers, got {raw.dtype}")
        env_id, score_from = _scalar(data, "env_id"), _scalar(data, "score_from")
        limit, description = _scalar(data, "max_episode_steps"), _scalar(data, "description")
    for name, value, kind in (
        ("env_id", env_id, str),
        ("score_from", score_from, int),
        ("max_episode_steps", limit, int),
        ("description", description, str),
    ):
        if value is not None and not isinstance(value, kind):
            raise DemonstrationError(f"{name} must be a {kind.__name__}, got {value!r}")
    return Demonstration(
        np.asarray(raw, dtype=np.float64),
        env_id=env_id if isinstance(env_id, str) else None,
        score_from=score_from if isinstance(score_from, int) else 0,
        max_episode_steps=limit if isinstance(limit, int) else None,
        description=description if isinstance(description, str) else "",
    )
