"""The figures of ``sapsom imitate``: each observation component over time,
the demonstration beside the imitations, and a GIF of the demonstration
beside one imitation.

matplotlib (the ``plots`` extra) is imported here only; the GIF also needs
pillow and gymnasium's renderers (the ``render`` extra for classic control,
MuJoCo for its tasks). A frame is drawn by setting the renderer's state from
an observation (:data:`STATE_SETTERS`); an environment without a setter has
no GIF.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from sapsom_rs.paper.plots import DPI, PANEL_SIZE

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from sapsom_rs.imitation.run import Imitated

__all__ = ["STATE_SETTERS", "components", "imitation_gif", "save_all"]

#: Frames of the GIF at most.
MAX_FRAMES = 100
#: Imitations drawn in the figure.
DRAWN = 5

Array = npt.NDArray[np.float64]


def _classic(unwrapped: Any, obs: Array) -> None:
    unwrapped.state = np.array(obs, dtype=np.float64)


def _pendulum(unwrapped: Any, obs: Array) -> None:
    unwrapped.state = np.array([np.arctan2(obs[1], obs[0]), obs[2]], dtype=np.float64)


def _inverted_pendulum(unwrapped: Any, obs: Array) -> None:
    unwrapped.set_state(np.asarray(obs[:2]), np.asarray(obs[2:]))


def _reacher(unwrapped: Any, obs: Array) -> None:
    qpos = np.array([np.arctan2(obs[2], obs[0]), np.arctan2(obs[3], obs[1]), obs[4], obs[5]])
    unwrapped.set_state(qpos, np.array([obs[6], obs[7], 0.0, 0.0]))


#: How the renderer's state is set from an observation, per environment.
STATE_SETTERS: dict[str, Callable[[Any, Array], None]] = {
    "CartPole-v1": _classic,
    "Pendulum-v1": _pendulum,
    "InvertedPendulum-v5": _inverted_pendulum,
    "Reacher-v5": _reacher,
}


def component_names(imitated: Imitated) -> list[str]:
    """The names of the environment's observation components (the task's,
    where the model sees the observation itself)."""
    task, dim = imitated.task, imitated.demo.dim
    if task.observation is None and len(task.observation_names) == dim:
        return list(task.observation_names)
    return [f"obs[{i}]" for i in range(dim)]


def components(imitated: Imitated) -> Figure:
    """One panel per observation component over environment steps: the
    demonstration (black) and the first :data:`DRAWN` imitations."""
    from matplotlib.figure import Figure

    demo, runs = imitated.demo.observations, imitated.imitation.observations
    dim = demo.shape[1]
    cols = min(dim, 4)
    rows = -(-dim // cols)
    fig = Figure(
        figsize=(PANEL_SIZE[0] * cols, PANEL_SIZE[1] * rows), dpi=DPI, layout="constrained"
    )
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    steps = np.arange(len(demo))
    for i, (ax, name) in enumerate(zip(axes, component_names(imitated), strict=False)):
        for n, run in enumerate(runs[:DRAWN]):
            ax.plot(steps, run[:, i], lw=0.9, alpha=0.7, label="imitation" if n == 0 else None)
        ax.plot(steps, demo[:, i], color="black", lw=1.8, label="demonstration")
        if imitated.demo.score_from:
            ax.axvline(imitated.demo.score_from, color="grey", ls=":", lw=1)
        ax.set_title(name)
        ax.set_xlabel("environment step")
    for ax in axes[dim:]:
        ax.set_visible(False)
    axes[0].legend(fontsize="small")
    fig.suptitle(
        f"{imitated.task.env_id}: the demonstration and {min(len(runs), DRAWN)} imitations"
    )
    return fig


def imitation_gif(imitated: Imitated, path: Path) -> Path | None:
    """The demonstration (left) beside the first imitation (right), each
    frame drawn from its observation; at most :data:`MAX_FRAMES` frames (every
    k-th step); an imitation that ended early stays at its last frame. None
    where the environment has no state setter."""
    import gymnasium
    from PIL import Image

    setter = STATE_SETTERS.get(imitated.task.env_id)
    if setter is None:
        return None
    demo, run = imitated.demo.observations, imitated.imitation.observations[0]
    alive = np.all(np.isfinite(run), axis=1)
    last = np.maximum.accumulate(np.where(alive, np.arange(len(run)), 0))
    env = gymnasium.make(imitated.task.env_id, render_mode="rgb_array")
    env.reset(seed=0)
    unwrapped = env.unwrapped

    def frame(obs: Array) -> npt.NDArray[np.uint8]:
        setter(unwrapped, obs)
        return np.asarray(env.render(), dtype=np.uint8)

    stride = -(-len(demo) // MAX_FRAMES)
    frames = []
    for t in range(0, len(demo), stride):
        image = Image.fromarray(np.hstack([frame(demo[t]), frame(run[last[t]])]))
        frames.append(image.resize((image.width // 2, image.height // 2)))
    env.close()
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=40 * stride, loop=0)
    return path


def save_all(
    imitated: Imitated, out: Path, *, log: Callable[[str], None] = lambda _: None
) -> list[Path]:
    """Writes ``components.png`` and, where it can, ``imitation.gif``."""
    path = out / "components.png"
    components(imitated).savefig(path)
    written = [path]
    try:
        gif = imitation_gif(imitated, out / "imitation.gif")
    except ImportError as e:
        log(f"no imitation.gif: {e}")
        return written
    if gif is None:
        log(f"no imitation.gif: {imitated.task.env_id} has no state setter")
        return written
    return [*written, gif]
