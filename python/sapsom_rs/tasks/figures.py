"""The figures of ``sapsom solve``: learning curves, the codebook, evaluated
traces, and an animated GIF of one evaluated episode, real beside imagined.

matplotlib (the ``plots`` extra) is imported here only; the GIF also needs
pillow (matplotlib's own dependency) and gymnasium's renderer (the
``render`` extra: pygame). Every figure is drawn from a
:class:`sapsom_rs.tasks.solve.Solved`; nothing here learns.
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

    from sapsom_rs.env import ReadoutName
    from sapsom_rs.tasks.registry import Task
    from sapsom_rs.tasks.solve import Solved

__all__ = ["STEMS", "save_all"]

#: The figure stems, in order (the GIF is ``episode.gif``).
STEMS = ("learning_curves", "codebook", "traces")

#: Evaluated episodes drawn in the traces.
TRACED = 5
#: Frames of the GIF at most.
MAX_FRAMES = 100


def _figure(rows: int, cols: int) -> tuple[Figure, Any]:
    from matplotlib.figure import Figure

    fig = Figure(
        figsize=(PANEL_SIZE[0] * cols, PANEL_SIZE[1] * rows), dpi=DPI, layout="constrained"
    )
    return fig, fig.subplots(rows, cols, squeeze=False)


def plot_dims(task: Task) -> tuple[int, int]:
    """The two components the codebook is drawn in: the goal's most precise
    (ties to the lower index), then the next."""
    order = np.argsort(-np.asarray(task.precision), kind="stable")
    first, second = int(order[0]), int(order[1] if len(order) > 1 else order[0])
    return first, second


def learning_curves(solved: Solved) -> Figure:
    """SapSom's model learning (quantization error, next-unit accuracy) per
    training episode, and Q-learning's return per episode, over environment steps."""
    fig, axes = _figure(1, 3)
    curve = solved.training_curve
    k = np.arange(1, len(curve) + 1)
    axes[0, 0].plot(k, [c["quantization_error"] for c in curve], color="tab:blue", lw=0.8)
    axes[0, 0].set(xlabel="training episode", ylabel="quantization error", yscale="log")
    axes[0, 0].set_title("SapSom: the map")
    accuracy = [c["next_unit_accuracy"] for c in curve]
    axes[0, 1].plot(k, accuracy, color="tab:red", lw=0.8)
    axes[0, 1].set(xlabel="training episode", ylabel="next-unit accuracy")
    axes[0, 1].set_title("SapSom: the transitions")
    q = solved.qtable
    axes[0, 2].plot(q.ends, q.returns, color="tab:green", lw=0.8, label="Q-learning episodes")
    ours = solved.sapsom.scores(solved.task)["mean_return"]
    axes[0, 2].axhline(ours, color="tab:blue", ls="--", label=f"SapSom evaluated ({ours:.1f})")
    axes[0, 2].set(xlabel="environment steps", ylabel="return")
    axes[0, 2].set_title("Q-learning on the reward")
    axes[0, 2].legend(fontsize=8)
    fig.suptitle(f"{solved.task.env_id}: learning")
    return fig


def codebook(solved: Solved) -> Figure:
    """The codebook in the task's two most important components, with its
    lattice, the explored states behind it, each unit coloured by the
    planner's action, and the goal."""
    fig, axes = _figure(1, 1)
    ax = axes[0, 0]
    i, j = plot_dims(solved.task)
    model = solved.agent.model
    explored = np.vstack([e.states for e in solved.agent.explored])[:, [i, j]]
    ax.scatter(explored[::7, 0], explored[::7, 1], s=1, color="0.8", label="explored states")
    w = model.codebook.reshape(model.rows, model.cols, -1)
    for r in range(model.rows):
        ax.plot(w[r, :, i], w[r, :, j], color="0.5", lw=0.5)
    for c in range(model.cols):
        ax.plot(w[:, c, i], w[:, c, j], color="0.5", lw=0.5)
    goal, planning = solved.agent.planned(solved.sapsom.goals[0]), solved.agent.planning
    flat = model.codebook
    if planning.is_continuous:
        # The model action nearest the planned continuous action at each codebook vector.
        continuous = model.continuous_planner(
            goal, **planning.continuous_settings(solved.agent.env)
        )
        policy = np.array([continuous.act_discrete(w) for w in flat])
    else:
        policy = model.planner(goal, planning.spec()).policy
    for a in range(model.n_actions):
        mine = policy == a
        ax.scatter(flat[mine, i], flat[mine, j], s=14, label=f"action {a}", zorder=3)
    target = goal.target
    ax.scatter([target[i]], [target[j]], marker="*", s=160, color="k", label="goal")
    names = solved.task.component_names()
    ax.set(xlabel=names[i], ylabel=names[j])
    ax.set_title(f"{solved.task.env_id}: codebook and policy")
    ax.legend(fontsize=8, loc="best")
    return fig


def traces(solved: Solved) -> Figure:
    """Every observation component over time in the first evaluated episodes,
    each episode's goal dashed in its colour where the goal has precision."""
    dim = solved.agent.model.dim
    names = solved.task.component_names()
    cols = min(dim, 3)
    rows = -(-dim // cols)
    fig, axes = _figure(rows, cols)
    for d in range(rows * cols):
        ax = axes[d // cols, d % cols]
        if d >= dim:
            ax.set_axis_off()
            continue
        for e, goal in zip(solved.sapsom.episodes[:TRACED], solved.sapsom.goals, strict=False):
            t = np.arange(len(e.states)) * solved.task.action_repeat
            (line,) = ax.plot(t, e.states[:, d], lw=0.8)
            if solved.task.precision[d] > 0:
                ax.axhline(goal.target[d], color=line.get_color(), ls="--", lw=0.8)
        ax.set(xlabel="environment step", ylabel=names[d])
    fig.suptitle(f"{solved.task.env_id}: {TRACED} evaluated episodes")
    return fig


def episode_gif(solved: Solved, path: Path) -> Path | None:
    """The first evaluated episode rendered by gymnasium, and beside it the
    same actions imagined by the model (the local linear readout from the
    first observation, open loop), drawn by setting the renderer's state from
    each predicted observation; at most :data:`MAX_FRAMES` frames (every
    k-th step of a longer episode). Where an imagined observation leaves the
    explored range (what the model has seen, plus a tenth of its span) the
    imagined side stops at its last frame inside it. None when the task
    cannot set its environment's state."""
    from PIL import Image

    task = solved.task
    if task.state_of is None:
        return None
    episode = solved.sapsom.episodes[0]
    model = solved.agent.model
    readout: ReadoutName = "local_linear" if model.learn_readouts else "mode"
    imagined = np.vstack(
        [episode.states[:1], model.predict(episode.states[0], episode.actions, readout=readout)]
    )
    explored = np.vstack([e.states for e in solved.agent.explored])
    margin = 0.1 * (explored.max(axis=0) - explored.min(axis=0))
    inside = np.all(
        (imagined >= explored.min(axis=0) - margin) & (imagined <= explored.max(axis=0) + margin),
        axis=1,
    )
    last_inside = np.maximum.accumulate(np.where(inside, np.arange(len(inside)), 0))
    stride = -(-len(episode.states) // MAX_FRAMES)
    env = task.environment(render=True)
    frames = []
    for t in range(0, len(episode.states), stride):
        real = _frame(env, task.state_of(episode.states[t]))
        dreamt = _frame(env, task.state_of(imagined[last_inside[t]]))
        image = Image.fromarray(np.hstack([real, dreamt]))
        frames.append(image.resize((image.width // 2, image.height // 2)))
    env.close()
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=40 * stride, loop=0)
    return path


def _frame(env: Any, state: npt.NDArray[np.float64]) -> npt.NDArray[np.uint8]:
    env.reset(0)
    env.state = state
    frame: npt.NDArray[np.uint8] = env.render()
    return frame


def save_all(
    solved: Solved, out: Path, *, log: Callable[[str], None] = lambda _: None
) -> list[Path]:
    """Writes the figures (PNG) and, where it can, ``episode.gif``."""
    written = []
    for stem, draw in zip(STEMS, (learning_curves, codebook, traces), strict=True):
        path = out / f"{stem}.png"
        draw(solved).savefig(path)
        written.append(path)
    try:
        gif = episode_gif(solved, out / "episode.gif")
    except ImportError as e:
        log(f"no episode.gif: {e}")
        gif = None
    if gif is not None:
        written.append(gif)
    return written
