"""The paper's figures, drawn from ``results.json`` alone.

:func:`figures` turns the results of :func:`sapsom_rs.paper.reproduce.run_all` (or
the dict loaded back from ``results.json``, the ``sapsom plot`` path) into one
matplotlib :class:`~matplotlib.figure.Figure` per panel group of the paper
(Fig 2, 3, 3a, Table 1, Fig 4, 5a, 5b and the training curves; Fig 5a and 5b
with a panel of the improved agent, and ``fig_beyond``, its long balancing
runs beside the faithful agent's, when the results have ``beyond``);
:func:`save_figures` writes them as PNGs. Nothing here touches a model or an
environment: every figure is drawn from the experiments' result dataclasses,
rebuilt with their ``from_dict``.

matplotlib is an optional dependency (``sapsom_rs[plots]``) and is imported
inside the functions only. The figures are built with the object-oriented
``Figure`` API (no pyplot, no global state, no GUI backend); PNGs are
rendered by Agg.

Conventions (the paper's): real traces dashed, predicted traces solid; blue
left push / real motion / balancing, red right push / predicted motion /
moderate tilt, green the fast tilt and the steps (right axis).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np
import numpy.typing as npt

from sapsom_rs.paper.experiments.balancing import BalancingResult
from sapsom_rs.paper.experiments.common import THETA, THETA_DOT, Trace
from sapsom_rs.paper.experiments.controlled_tilt import ControlledTiltConfig, ControlledTiltResult
from sapsom_rs.paper.experiments.intuitive_physics import IntuitivePhysicsResult
from sapsom_rs.paper.experiments.prediction_error import PredictionErrorResult
from sapsom_rs.paper.experiments.tilted_balancing import TiltedBalancingResult
from sapsom_rs.paper.experiments.virtual_episodes import VirtualEpisodesResult
from sapsom_rs.paper.report import ANCHORS

#: A sweep result drawn by :func:`_sweep_figure`.
_Sweep = TypeVar("_Sweep", ControlledTiltResult, TiltedBalancingResult)

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure
    from matplotlib.typing import LineStyleType

__all__ = ["DPI", "PANEL_SIZE", "STEMS", "figures", "save_figures"]

#: Resolution of every figure (dots per inch) and the size of one panel (inches);
#: a figure of ``r x c`` panels is ``c * width`` by ``r * height`` inches.
DPI = 110
PANEL_SIZE = (5.4, 3.9)
#: No figure is wider than this (inches); wider grids get narrower panels.
MAX_WIDTH = 12.0

#: The figure stems, in the paper's order (``fig3a_frames`` only with frames).
STEMS = (
    "training",
    "fig2_intuitive_physics",
    "fig2_intuitive_physics_local_linear",
    "fig3a_frames",
    "fig3_virtual_episodes",
    "fig3_virtual_episodes_local_linear",
    "table1_rmse",
    "fig4_traces",
    "fig5a_controlled_tilt",
    "fig5b_tilted_balancing",
    "fig_beyond",
)

X = 0
#: gymnasium's termination borders: |theta| > 12 degrees, |x| > 2.4 m.
THETA_BORDER = 12 * 2 * math.pi / 360
X_BORDER = 2.4

BLUE, RED, GREEN, GREY = "tab:blue", "tab:red", "tab:green", "0.55"
REAL: LineStyleType = "--"
PREDICTED: LineStyleType = "-"

#: How the figures name the continuous readout drawn beside the paper's.
LOCAL_LINEAR = "local linear readout (beyond the paper)"

THETA_LABEL = r"$\theta$ (rad)"
THETA_DOT_LABEL = r"$\dot\theta$ (rad/s)"
X_LABEL = r"$x$ (m)"
TIME_LABEL = "time (steps)"


@dataclass(frozen=True)
class _Results:
    """The experiment results, rebuilt from the results dict; None for an
    experiment that was not run (``sapsom evaluate --experiments ...``)."""

    training: dict[str, Any] | None
    intuitive_physics: IntuitivePhysicsResult | None
    virtual_episodes: VirtualEpisodesResult | None
    #: The same predicted by the local linear readout.
    intuitive_physics_local_linear: IntuitivePhysicsResult | None
    virtual_episodes_local_linear: VirtualEpisodesResult | None
    rmse: PredictionErrorResult | None
    balancing: BalancingResult | None
    tilt: ControlledTiltResult | None
    tilt_raw: ControlledTiltResult | None
    tilted: TiltedBalancingResult | None
    tilted_raw: TiltedBalancingResult | None
    #: The improved agent's sweeps and the long balancing runs of both agents.
    beyond_tilt: ControlledTiltResult | None
    beyond_tilted: TiltedBalancingResult | None
    faithful_long: BalancingResult | None
    beyond_long: BalancingResult | None

    @property
    def max_steps(self) -> int:
        """The evaluation step cap (the balancing run's, else the protocols' default)."""
        if self.balancing is not None:
            return self.balancing.max_steps
        return ControlledTiltConfig().max_steps


def _with_rows(results: dict[str, Any], key: str) -> dict[str, Any] | None:
    """``results[key + "_details"]`` with the rows (stored apart) put back."""
    if key not in results or f"{key}_details" not in results:
        return None
    return {**results[f"{key}_details"], "rows": results[key]}


def _load(results: dict[str, Any]) -> _Results:
    def tilt(key: str, source: dict[str, Any] = results) -> ControlledTiltResult | None:
        d = _with_rows(source, key)
        return None if d is None else ControlledTiltResult.from_dict(d)

    def tilted(key: str, source: dict[str, Any] = results) -> TiltedBalancingResult | None:
        d = _with_rows(source, key)
        return None if d is None else TiltedBalancingResult.from_dict(d)

    beyond = results.get("beyond", {})
    faithful_long = beyond.get("faithful", {}).get("balancing_long")
    beyond_long = beyond.get("balancing_long")

    def ip(key: str) -> IntuitivePhysicsResult | None:
        d = results.get(key)
        return None if d is None else IntuitivePhysicsResult.from_dict(d)

    def ve(key: str) -> VirtualEpisodesResult | None:
        d = results.get(key)
        return None if d is None else VirtualEpisodesResult.from_dict(d)

    rmse, balancing = results.get("rmse_theta"), results.get("balancing")
    return _Results(
        training=results.get("training"),
        intuitive_physics=ip("intuitive_physics"),
        virtual_episodes=ve("virtual_episodes"),
        intuitive_physics_local_linear=ip("intuitive_physics_local_linear"),
        virtual_episodes_local_linear=ve("virtual_episodes_local_linear"),
        rmse=None
        if rmse is None
        else PredictionErrorResult.from_dict(rmse, results.get("rmse_state")),
        balancing=None if balancing is None else BalancingResult.from_dict(balancing),
        tilt=tilt("controlled_tilt"),
        tilt_raw=tilt("controlled_tilt_raw_goal"),
        tilted=tilted("tilted_balancing"),
        tilted_raw=tilted("tilted_balancing_raw_goal"),
        beyond_tilt=tilt("controlled_tilt", beyond),
        beyond_tilted=tilted("tilted_balancing", beyond),
        faithful_long=None if faithful_long is None else BalancingResult.from_dict(faithful_long),
        beyond_long=None if beyond_long is None else BalancingResult.from_dict(beyond_long),
    )


def _figure(
    rows: int, cols: int, title: str, scale: float = 1.0, taller: float = 1.0
) -> tuple[Figure, list[Axes]]:
    """A figure of ``rows x cols`` panels (flattened, row-major), constrained layout;
    ``scale`` enlarges the panels, ``taller`` their height only (room for legends below)."""
    from matplotlib.figure import Figure

    width, height = PANEL_SIZE
    size = (min(cols * width * scale, MAX_WIDTH), rows * height * scale * taller)
    fig = Figure(figsize=size, dpi=DPI, layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False)
    fig.suptitle(title, fontsize="large")
    return fig, [ax for row in axes for ax in row]


def _style_legend(ax: Axes, **kwargs: Any) -> None:
    ax.legend(fontsize="small", framealpha=0.85, **kwargs)


def _proxy(color: str, linestyle: LineStyleType = "-", label: str = "", **kwargs: Any) -> Any:
    from matplotlib.lines import Line2D

    return Line2D([], [], color=color, linestyle=linestyle, label=label, **kwargs)


def _real_predicted_proxies() -> list[Any]:
    return [_proxy("black", REAL, "real (dashed)"), _proxy("black", PREDICTED, "predicted (solid)")]


def _steps(n: int) -> npt.NDArray[np.int64]:
    return np.arange(n, dtype=np.int64)


# -- training -------------------------------------------------------------------------------


def _running_mean(values: npt.NDArray[np.float64], window: int) -> npt.NDArray[np.float64]:
    """Centred running mean (``valid`` part), NaN entries treated as missing."""
    ok = ~np.isnan(values)
    kernel = np.ones(window)
    sums = np.convolve(np.where(ok, values, 0.0), kernel, mode="valid")
    counts = np.convolve(ok.astype(np.float64), kernel, mode="valid")
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)


def _curve(
    ax: Axes, episodes: npt.NDArray[np.int64], values: npt.NDArray[np.float64], color: str
) -> None:
    window = max(1, min(50, len(values) // 20))
    ax.plot(episodes, values, color=color, alpha=0.25, linewidth=0.6, label="per episode")
    if window > 1 and len(values) >= window:
        smooth = _running_mean(values, window)
        offset = (window - 1) // 2
        ax.plot(
            episodes[offset : offset + len(smooth)],
            smooth,
            color=color,
            linewidth=1.6,
            label=f"running mean ({window} episodes)",
        )


def _plain_log(ax: Axes) -> None:
    """Decimal tick labels (0.1, 1, 8) on a log y axis instead of powers of ten."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    ax.yaxis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.yaxis.set_minor_formatter(NullFormatter())


def _training(training: dict[str, Any]) -> Figure:
    curves = training["curves"]
    pretrain = int(training["episodes_pretrain"])
    train = int(training["episodes_train"])
    fig, (a, b, c) = _figure(
        1,
        3,
        f"Training: {pretrain} pretraining + {train} joint training episodes (random actions)",
    )
    qe = np.asarray(curves["quantization_error"], dtype=np.float64)
    sigma = np.asarray(curves["sigma"], dtype=np.float64)
    te = np.asarray(curves["transition_error"], dtype=np.float64)
    _curve(a, np.arange(1, len(qe) + 1), qe, BLUE)
    finite = qe[np.isfinite(qe)]
    if len(finite):
        # The first episodes of an untrained map are far off; keep the rest readable.
        a.set_ylim(0, 1.1 * float(np.percentile(finite, 99.5)))
    a.set_ylabel(r"quantization error $\|u - w_{s^*}\|$ (obs. units)")
    a.set_title("(a) quantization error per episode")
    b.plot(np.arange(1, len(sigma) + 1), sigma, color=RED, linewidth=1.2, label="mean $\\sigma$")
    b.set_yscale("log")
    _plain_log(b)
    b.set_ylabel(r"neighbourhood width $\sigma$ (lattice units)")
    b.set_title(r"(b) neighbourhood width $\sigma$")
    # transition_error holds the training episodes that had a transition, in order.
    _curve(c, pretrain + np.arange(1, len(te) + 1), te, GREEN)
    c.set_ylabel(r"transition error $\|p_{t+1} - T_a p_t\|$")
    c.set_title("(c) transition error (joint training only)")
    for ax in (a, b, c):
        ax.axvline(
            pretrain + 0.5, color="black", linestyle=":", linewidth=1, label="end of pretraining"
        )
        ax.set_xlabel("episode (pretraining, then joint training)")
        ax.set_xlim(0, pretrain + train + 1)
        ax.grid(alpha=0.3)
        _style_legend(ax, loc="upper right")
    return fig


# -- Fig 2 ----------------------------------------------------------------------------------


def _quiver(
    ax: Axes,
    states: npt.NDArray[np.float64],
    nxt: npt.NDArray[np.float64],
    color: str,
    label: str,
) -> None:
    d = nxt - states
    ax.quiver(
        states[:, THETA],
        states[:, THETA_DOT],
        d[:, THETA],
        d[:, THETA_DOT],
        color=color,
        angles="xy",
        scale_units="xy",
        scale=1.0,
        width=0.004,
        headwidth=3.5,
        headlength=4.0,
        alpha=0.8,
        label=label,
    )


def _phase_limits(ax: Axes, points: Sequence[npt.NDArray[np.float64]]) -> None:
    """Axis limits that hold every arrow's tail and tip (quiver does not autoscale)."""
    p = np.vstack([q[:, [THETA, THETA_DOT]] for q in points])
    p = p[np.all(np.isfinite(p), axis=1)]
    if len(p) == 0:
        return
    lo, hi = p.min(axis=0), p.max(axis=0)
    pad = 0.06 * np.maximum(hi - lo, 1e-3)
    ax.set_xlim(lo[0] - pad[0], hi[0] + pad[0])
    ax.set_ylim(lo[1] - pad[1], hi[1] + pad[1])


def _fig2(ip: IntuitivePhysicsResult, readout: str = "prediction by mode") -> Figure:
    episodes = len(np.unique(ip.episode)) if len(ip.episode) else 0
    fig, (a, b) = _figure(
        1,
        2,
        rf"Fig 2: one-step motion in the $\theta$ - $\dot\theta$ plane at the states of "
        f"{episodes} random episodes ({len(ip.actions)} steps), {readout}",
    )
    _quiver(a, ip.states, ip.real_next, BLUE, "real (environment)")
    _quiver(a, ip.states, ip.predicted_next, RED, "predicted (same state and action)")
    _phase_limits(a, [ip.states, ip.real_next, ip.predicted_next])
    a.set_title("(a) real vs predicted direction of motion")
    _quiver(b, ip.states, ip.predicted_left, BLUE, "predicted, virtual left push")
    _quiver(b, ip.states, ip.predicted_right, RED, "predicted, virtual right push")
    _phase_limits(b, [ip.states, ip.predicted_left, ip.predicted_right])
    b.set_title("(b) predicted motion under a virtual left / right push")
    for ax in (a, b):
        ax.axhline(0, color=GREY, linewidth=0.6)
        ax.axvline(0, color=GREY, linewidth=0.6)
        ax.set_xlabel(THETA_LABEL)
        ax.set_ylabel(THETA_DOT_LABEL)
        ax.grid(alpha=0.3)
        _style_legend(ax, loc="best")
    return fig


# -- Fig 3 ----------------------------------------------------------------------------------


def _trace(ax: Axes, tr: Trace, component: int, color: str) -> None:
    ax.plot(_steps(len(tr.real)), tr.real[:, component], color=color, linestyle=REAL)
    ax.plot(_steps(len(tr.predicted)), tr.predicted[:, component], color=color, linestyle=PREDICTED)


def _shade_actions(ax: Axes, actions: npt.NDArray[np.int64]) -> list[Any]:
    """Light background per step: blue for a left push, red for a right push."""
    from matplotlib.patches import Patch

    for t, action in enumerate(actions.tolist()):
        ax.axvspan(t, t + 1, color=BLUE if action == 0 else RED, alpha=0.07, linewidth=0)
    return [
        Patch(color=BLUE, alpha=0.2, label="step with a left push"),
        Patch(color=RED, alpha=0.2, label="step with a right push"),
    ]


def _fig3(ve: VirtualEpisodesResult, readout: str = "prediction by mode") -> Figure:
    pushes = len(ve.left.actions)
    fig, (b, c, d, e) = _figure(
        2,
        2,
        "Fig 3 (b-e): virtual episodes, real (dashed) vs predicted (solid) from the same start, "
        + readout,
    )
    for ax, component, label in ((b, X, X_LABEL), (c, THETA, THETA_LABEL)):
        _trace(ax, ve.left, component, BLUE)
        _trace(ax, ve.right, component, RED)
        ax.set_ylabel(label)
        handles = [
            _proxy(BLUE, label=f"{pushes} left pushes"),
            _proxy(RED, label=f"{pushes} right pushes"),
            *_real_predicted_proxies(),
        ]
        _style_legend(ax, handles=handles, loc="best")
    b.set_title(f"(b) $x$ under {pushes} left / {pushes} right pushes")
    c.set_title(rf"(c) $\theta$ under {pushes} left / {pushes} right pushes")
    colors = [f"C{k % 10}" for k in range(len(ve.random))]
    for tr, color in zip(ve.random, colors, strict=True):
        _trace(d, tr, THETA, color)
    d.set_ylabel(THETA_LABEL)
    d.set_title(rf"(d) $\theta$ for {len(ve.random)} random action sequences (colour = run)")
    _style_legend(d, handles=_real_predicted_proxies(), loc="best")
    shading = _shade_actions(e, ve.oscillation.actions)
    _trace(e, ve.oscillation, THETA, "black")
    e.set_ylabel(THETA_LABEL)
    e.set_title(
        rf"(e) $\theta$, {len(ve.oscillation.actions)}-step oscillation (3 L, then 6 R / 6 L)"
    )
    e.set_xlim(0, len(ve.oscillation.actions))
    _style_legend(e, handles=[*_real_predicted_proxies(), *shading], loc="best")
    for ax in (b, c, d, e):
        ax.set_xlabel(TIME_LABEL)
        ax.grid(alpha=0.3)
    return fig


def _crop_box(stack: npt.NDArray[np.uint8]) -> tuple[int, int, int, int]:
    """Rows and columns (top, bottom, left, right) around what is drawn in any
    frame, leaving out lines that span the whole width (the track)."""
    drawn = np.any(stack < 250, axis=-1)  # (N, H, W)
    height, width = drawn.shape[1:]
    full_rows = drawn.mean(axis=2).max(axis=0) > 0.9
    drawn = drawn[:, ~full_rows, :].any(axis=0)
    row_index = np.flatnonzero(~full_rows)
    rows, cols = np.flatnonzero(drawn.any(axis=1)), np.flatnonzero(drawn.any(axis=0))
    if len(rows) == 0 or len(cols) == 0:
        return 0, height, 0, width
    top, bottom = int(row_index[rows[0]]), int(row_index[rows[-1]]) + 1
    left, right = int(cols[0]), int(cols[-1]) + 1
    margin = max(8, (bottom - top) // 8)
    top, bottom = max(0, top - margin), min(height, bottom + margin)
    # At least a 4:3 box, centred on the drawing, so the cart has room around it.
    want = max(right - left + 2 * margin, (bottom - top) * 4 // 3)
    centre = (left + right) // 2
    left = max(0, min(centre - want // 2, width - want))
    return top, bottom, left, min(width, left + want)


def _downscale(image: npt.NDArray[np.uint8], factor: int) -> npt.NDArray[np.uint8]:
    """Block mean over ``factor x factor`` pixels (antialiased shrinking)."""
    if factor <= 1:
        return image
    h, w = (image.shape[0] // factor) * factor, (image.shape[1] // factor) * factor
    blocks = image[:h, :w].reshape(h // factor, factor, w // factor, factor, -1)
    return np.asarray(blocks.mean(axis=(1, 3)).round(), dtype=np.uint8)


def _fig3a(ve: VirtualEpisodesResult, frames: dict[str, npt.NDArray[np.uint8]]) -> Figure:
    from matplotlib.figure import Figure

    real, predicted = np.asarray(frames["real"]), np.asarray(frames["predicted"])
    n = max(len(real), len(predicted))
    top, bottom, left, right = _crop_box(np.concatenate([real, predicted]))
    factor = max(1, (bottom - top) // 160)
    width = 2 * PANEL_SIZE[0]
    fig = Figure(figsize=(width, 2.2 + 0.25), dpi=DPI, layout="constrained")
    axes = fig.subplots(2, n, squeeze=False)
    actions = ve.left.actions.tolist()
    fig.suptitle(
        f"Fig 3a: CartPole from one start under {len(actions)} left pushes: "
        "real (top) vs predicted (bottom)"
    )
    for row, (name, shots) in enumerate((("real", real), ("predicted", predicted))):
        for t in range(n):
            ax = axes[row][t]
            ax.set_xticks([])
            ax.set_yticks([])
            if t < len(shots):
                ax.imshow(_downscale(shots[t, top:bottom, left:right], factor))
            else:
                ax.set_facecolor("0.9")
                ax.text(0.5, 0.5, "fell", ha="center", va="center", transform=ax.transAxes)
            for spine in ax.spines.values():
                spine.set_color(GREY)
            if row == 0:
                push = "" if t == 0 else (" ←" if actions[t - 1] == 0 else " →")
                ax.set_title(f"t = {t}{push}", fontsize="small")
            if t == 0:
                ax.set_ylabel(name)
    return fig


# -- Table 1 --------------------------------------------------------------------------------


def _table1(result: PredictionErrorResult) -> Figure:
    rmse = result.rmse_theta
    horizons = np.arange(1, len(rmse["mode"]) + 1)
    fig, (ax,) = _figure(
        1,
        1,
        rf"Table 1: RMSE of the predicted $\theta$ vs prediction horizon "
        f"({result.counts[0]} starts)",
        scale=1.3,
    )
    paper = np.asarray(ANCHORS.rmse_paper)
    reference = np.asarray(ANCHORS.rmse_reference)
    ax.plot(np.arange(1, len(paper) + 1), paper, "k--", marker="s", label="paper (Table 1)")
    ax.plot(
        np.arange(1, len(reference) + 1),
        reference,
        linestyle="--",
        color=GREY,
        marker="D",
        label="reference code (measured)",
    )
    styles = (
        ("mode", dict(color=BLUE, marker="o", linewidth=2), "ours, by mode"),
        ("expectation", dict(color=RED, marker="^"), "ours, by expectation"),
        ("displacement", dict(color="tab:orange", marker="<"), "ours, displacement"),
        ("local_linear", dict(color="tab:cyan", marker="*", linewidth=2), "ours, local linear"),
        (
            "displacement_density",
            dict(color="tab:orange", marker="<", linestyle=":", alpha=0.7),
            "ours, displacement (density)",
        ),
        (
            "local_linear_density",
            dict(color="tab:cyan", marker="*", linestyle=":", alpha=0.7),
            "ours, local linear (density)",
        ),
        (
            "persistence",
            dict(color=GREEN, linestyle=":", marker="v"),
            r"persistence baseline ($\theta_h = \theta_0$)",
        ),
        (
            "linear_baseline",
            dict(color="k", linestyle=":", marker="+"),
            "linear model per action (least squares)",
        ),
        (
            "quantization",
            dict(color="tab:purple", linestyle="-.", marker="x"),
            r"quantization error of $\theta$ (floor of mode)",
        ),
    )
    for key, style, label in styles:
        if key in rmse:
            ax.plot(horizons, rmse[key], label=label, **style)
    ax.set_xlabel("prediction horizon (steps)")
    ax.set_ylabel(r"RMSE of $\theta$ (rad)")
    ax.set_xticks(horizons)
    ax.set_yscale("log")
    ax.grid(alpha=0.3)
    _style_legend(ax, loc="upper left")
    return fig


# -- Fig 4 ----------------------------------------------------------------------------------


def _traces(
    ax: Axes, traces: Sequence[npt.NDArray[np.float64]], component: int, color: str | None
) -> None:
    for k, states in enumerate(traces):
        ax.plot(
            _steps(len(states)),
            states[:, component],
            color=color if color is not None else f"C{k % 10}",
            linewidth=1.1,
            alpha=0.85,
        )


def _borders(ax: Axes, limit: float, label: str) -> Any:
    for sign in (-1, 1):
        ax.axhline(sign * limit, color=GREY, linestyle=":", linewidth=1)
    return _proxy(GREY, ":", label)


def _not_run(ax: Axes, what: str) -> None:
    ax.text(0.5, 0.5, f"{what}: not run", ha="center", va="center", transform=ax.transAxes)


def _fig4(
    balancing: BalancingResult | None,
    tilt: ControlledTiltResult | None,
    tilted: TiltedBalancingResult | None,
) -> Figure:
    fig, (a, b, c, d) = _figure(2, 2, "Fig 4: one-shot imitation, traces under four goals")
    handles = []
    if balancing is not None:
        handles.append(
            _proxy(BLUE, label=f"balancing, goal (0, 0, 0, 0) ({len(balancing.traces)} runs)")
        )
        for ax, component in ((a, X), (b, THETA)):
            _traces(ax, balancing.traces, component, BLUE)
    if tilt is not None:
        # The moderate goal of the traces is not in results.json: the config's (the paper's 0.5).
        moderate = ControlledTiltConfig().trace_goal
        fast_theta, fast_theta_dot = tilt.fast_goal_theta, tilt.fast.goal_theta_dot
        handles.append(
            _proxy(
                RED,
                label=rf"controlled tilt, $\theta^g$ = {tilt.theta_goal:g}, "
                rf"$\dot\theta^g$ = {moderate:g} ({len(tilt.traces_moderate)} runs)",
            )
        )
        handles.append(
            _proxy(
                GREEN,
                label=rf"fast tilt, $\theta^g$ = {fast_theta:g}, "
                rf"$\dot\theta^g$ = {fast_theta_dot:g} ({len(tilt.traces_fast)} runs)",
            )
        )
        for ax, component in ((a, X), (b, THETA)):
            _traces(ax, tilt.traces_moderate, component, RED)
            _traces(ax, tilt.traces_fast, component, GREEN)
    if not handles:
        for ax in (a, b):
            _not_run(ax, "balancing and controlled tilt")
    a.set_title("(a) cart position $x$")
    b.set_title(r"(b) pole angle $\theta$")
    a.set_ylabel(X_LABEL)
    b.set_ylabel(THETA_LABEL)
    if handles:
        _style_legend(a, handles=handles, loc="best")
    _style_legend(b, handles=[*handles, _borders(b, THETA_BORDER, "pole-fall border")], loc="best")
    c.set_ylabel(X_LABEL)
    d.set_ylabel(THETA_LABEL)
    _borders(d, THETA_BORDER, "")
    handles = [_borders(c, X_BORDER, "(c) cart border"), _proxy(GREY, ":", "(d) pole-fall border")]
    if tilted is None:
        c.set_title("(c) $x$, tilted balancing")
        d.set_title(r"(d) $\theta$, tilted balancing")
        for ax in (c, d):
            _not_run(ax, "tilted balancing")
    else:
        _traces(c, tilted.traces, X, None)
        _traces(d, tilted.traces, THETA, None)
        goal = tilted.trace_goal
        d.axhline(goal, color="black", linestyle="--", linewidth=1)
        runs = len(tilted.traces)
        c.set_title(rf"(c) $x$, tilted balancing, $\theta^g$ = {goal:g} rad ({runs} runs)")
        d.set_title(rf"(d) $\theta$, tilted balancing, $\theta^g$ = {goal:g} rad ({runs} runs)")
        handles = [
            _proxy("C0", label="one colour per run (same run in c and d)"),
            handles[0],
            _proxy("black", "--", rf"(d) goal $\theta^g$ = {goal:g} rad"),
            handles[1],
        ]
    # One legend for (c) and (d), in (c), where the traces leave room.
    _style_legend(c, handles=handles, loc="best")
    for ax in (a, b, c, d):
        ax.set_xlabel(TIME_LABEL)
        ax.grid(alpha=0.3)
    return fig


# -- Fig 5 ----------------------------------------------------------------------------------


def _runs(rows: Sequence[Any]) -> int:
    """Runs per goal of a sweep (rows have a ``steps`` list each)."""
    return len(rows[0].steps) if rows else 0


def _share_limits(axes: Sequence[Axes]) -> None:
    """The same x and y ranges on every panel, so imprinted and raw goal compare by eye."""
    xlows, xhighs = zip(*(ax.get_xlim() for ax in axes), strict=True)
    ylows, yhighs = zip(*(ax.get_ylim() for ax in axes), strict=True)
    for ax in axes:
        ax.set_xlim(min(xlows), max(xhighs))
        ax.set_ylim(min(ylows), max(yhighs))


def _steps_axis(ax: Axes, goals: Sequence[float], steps: Sequence[float], max_steps: int) -> Axes:
    twin = ax.twinx()
    twin.plot(goals, steps, color=GREEN, marker=".", linewidth=1.3, label="steps until done")
    twin.set_ylim(0, max_steps * 1.05)
    twin.set_ylabel("mean steps until done (steps)", color=GREEN)
    twin.tick_params(axis="y", colors=GREEN)
    return twin


def _bisector(ax: Axes, goals: Sequence[float]) -> None:
    lo, hi = min(goals), max(goals)
    ax.plot([lo, hi], [lo, hi], "k--", linewidth=1, label="bisector (goal reached)")


def _tilt_panel(ax: Axes, tilt: ControlledTiltResult, max_steps: int, paper: bool) -> Axes:
    rows = [row.to_dict() for row in tilt.rows]
    goals = [row["goal_theta_dot"] for row in rows]
    ax.errorbar(
        goals,
        [row["final_theta_dot_mean"] for row in rows],
        yerr=[row["final_theta_dot_std"] for row in rows],
        color=BLUE,
        marker="o",
        markersize=4,
        capsize=3,
        label=r"final $\dot\theta$, mean $\pm$ std",
    )
    _bisector(ax, goals)
    ax.plot(
        goals,
        [row["action_excess_mean"] for row in rows],
        color=RED,
        marker=".",
        label=r"action excess $(n_l - n_r) / (n_l + n_r)$",
    )
    if paper:
        goal, values = ANCHORS.tilt_paper_moderate_goal, ANCHORS.tilt_paper_moderate
        ax.plot(
            [goal], [float(np.mean(values))], "k*", markersize=10, label="paper (goal 0.5, 5 runs)"
        )
        ref_goals, ref_values = zip(*ANCHORS.tilt_reference_means, strict=True)
        ax.plot(
            ref_goals,
            ref_values,
            linestyle="none",
            marker="D",
            color=GREY,
            markeredgecolor="white",
            markersize=6,
            zorder=6,
            label="reference code (3-seed mean)",
        )
        low, high = ANCHORS.tilt_reference_plateau
        start = ANCHORS.tilt_reference_plateau_from
        if max(goals) > start:
            ax.fill_between(
                [start, max(goals)], low, high, color=GREY, alpha=0.3, label="reference plateau"
            )
    ax.set_xlabel(r"goal angular velocity $\dot\theta^g$ (rad/s)")
    ax.set_ylabel(r"final $\dot\theta$ (rad/s) / action excess (red, unitless)")
    ax.grid(alpha=0.3)
    return _steps_axis(ax, goals, [row["steps_mean"] for row in rows], max_steps)


def _fast_note(tilt: ControlledTiltResult) -> str:
    """The fast goal's outcome (far off the sweep's axes), for a panel title."""
    fast = tilt.fast.to_dict()
    return (
        rf"fast goal ($\theta^g$, $\dot\theta^g$) = ({tilt.fast_goal_theta:g}, "
        rf"{tilt.fast.goal_theta_dot:g}):" + "\n" + r"final $\dot\theta$ = "
        f"{fast['final_theta_dot_mean']:.2f} ± {fast['final_theta_dot_std']:.2f} rad/s"
    )


def _legend_below(fig: Figure, ax: Axes, twin: Axes) -> None:
    """One legend for both y axes of every panel (they share the styles), below the
    panels: inside, the twin axes would draw over it."""
    handles, labels = ax.get_legend_handles_labels()
    more, more_labels = twin.get_legend_handles_labels()
    fig.legend(
        handles + more,
        labels + more_labels,
        fontsize="small",
        loc="outside lower center",
        ncols=3,
        frameon=False,
    )


def _sweep_figure(
    title: str,
    taller: float,
    panels: list[tuple[_Sweep, bool, str]],
    draw: Callable[[Axes, _Sweep, bool, str], Axes],
) -> Figure:
    """One panel per sweep (imprinted goal, then the raw goal when there is
    one), the same axis limits on each, and one legend below them; `draw`
    fills a panel and returns its right-hand axis."""
    fig, axes = _figure(1, len(panels), title, taller=taller)
    twins = [draw(ax, *panel) for ax, panel in zip(axes, panels, strict=True)]
    _share_limits(axes)
    _legend_below(fig, axes[0], twins[0])
    return fig


def _fig5a(
    tilt: ControlledTiltResult,
    raw: ControlledTiltResult | None,
    improved: ControlledTiltResult | None,
    max_steps: int,
) -> Figure:
    panels: list[tuple[ControlledTiltResult, bool, str]] = [
        (tilt, True, "(a) imprinted goal (the paper's protocol)")
    ]
    if raw is not None:
        panels.append((raw, False, "(a') raw goal (no imprinting)"))
    if improved is not None:
        panels.append((improved, False, "(a'') the improved agent"))

    def draw(ax: Axes, result: ControlledTiltResult, paper: bool, title: str) -> Axes:
        twin = _tilt_panel(ax, result, max_steps, paper)
        ax.set_title(f"{title}\n{_fast_note(result)}", fontsize="medium")
        return twin

    return _sweep_figure(
        rf"Fig 5a: controlled tilt to $\theta^g$ = {tilt.theta_goal:g} rad, "
        rf"final $\dot\theta$ vs goal $\dot\theta^g$ ({_runs(tilt.rows)} runs per goal)",
        1.3,
        panels,
        draw,
    )


def _tilted_panel(ax: Axes, tilted: TiltedBalancingResult, max_steps: int, paper: bool) -> Axes:
    rows = [row.to_dict() for row in tilted.rows]
    goals = [row["goal_theta"] for row in rows]
    first, last = tilted.window
    ax.errorbar(
        goals,
        [row["mean_tilt_mean"] for row in rows],
        yerr=[row["mean_tilt_std"] for row in rows],
        color=BLUE,
        marker="o",
        markersize=4,
        capsize=3,
        label=rf"mean $\theta$ over steps {first}-{last}, mean $\pm$ std",
    )
    _bisector(ax, goals)
    if paper:
        goal, value = ANCHORS.tilted_paper
        ax.plot(
            [goal],
            [value],
            "k*",
            markersize=12,
            zorder=5,
            label=f"paper ({goal:g} gave about {value:g})",
        )
        goal, seed0, mean = ANCHORS.tilted_reference
        ax.plot(
            [goal],
            [mean],
            "D",
            color=GREY,
            markeredgecolor="white",
            markersize=6,
            zorder=6,
            label="reference (3-seed mean)",
        )
        ax.plot(
            [goal],
            [seed0],
            "D",
            color=GREY,
            markerfacecolor="white",
            markersize=6,
            zorder=6,
            label="reference (seed 0)",
        )
    ax.set_xlabel(r"goal tilt $\theta^g$ (rad)")
    ax.set_ylabel(r"achieved mean tilt $\theta$ (rad)")
    ax.grid(alpha=0.3)
    return _steps_axis(ax, goals, [row["steps_mean"] for row in rows], max_steps)


def _fig5b(
    tilted: TiltedBalancingResult,
    raw: TiltedBalancingResult | None,
    improved: TiltedBalancingResult | None,
    max_steps: int,
) -> Figure:
    panels: list[tuple[TiltedBalancingResult, bool, str]] = [
        (tilted, True, "(b) imprinted goal (the paper's protocol)")
    ]
    if raw is not None:
        panels.append((raw, False, "(b') raw goal (no imprinting)"))
    if improved is not None:
        panels.append((improved, False, "(b'') the improved agent"))

    def draw(ax: Axes, result: TiltedBalancingResult, paper: bool, title: str) -> Axes:
        twin = _tilted_panel(ax, result, max_steps, paper)
        ax.set_title(title)
        return twin

    return _sweep_figure(
        rf"Fig 5b: tilted balancing, achieved tilt vs goal tilt $\theta^g$ "
        f"({_runs(tilted.rows)} runs per goal)",
        1.25,
        panels,
        draw,
    )


# -- beyond the paper -----------------------------------------------------------------------


def _fig_beyond(faithful: BalancingResult, improved: BalancingResult) -> Figure:
    """Long balancing runs: cart position and pole angle, faithful vs improved."""
    cap = improved.max_steps
    fig, axes = _figure(
        2, 2, f"Beyond the paper: balancing for up to {cap} steps, faithful vs improved agent"
    )
    for row, (result, name) in enumerate(((faithful, "faithful"), (improved, "improved"))):
        x_ax, theta_ax = axes[2 * row], axes[2 * row + 1]
        _traces(x_ax, result.traces, X, None)
        _traces(theta_ax, result.traces, THETA, None)
        summary = (
            f"{name}: {result.success_rate:.0%} reach {result.max_steps}, "
            f"{result.cart_exits} of {result.episodes} left the track"
        )
        x_ax.set_title(f"$x$, {summary}", fontsize="medium")
        theta_ax.set_title(rf"$\theta$, {name} ({len(result.traces)} runs)", fontsize="medium")
        x_ax.set_ylabel(X_LABEL)
        theta_ax.set_ylabel(THETA_LABEL)
        _style_legend(x_ax, handles=[_borders(x_ax, X_BORDER, "cart border")], loc="best")
        _style_legend(
            theta_ax, handles=[_borders(theta_ax, THETA_BORDER, "pole-fall border")], loc="best"
        )
    for ax in axes:
        ax.set_xlabel(TIME_LABEL)
    _share_limits(axes[0::2])
    _share_limits(axes[1::2])
    return fig


# -- entry points ---------------------------------------------------------------------------


def _require_matplotlib() -> None:
    try:
        import matplotlib  # noqa: F401
    except ImportError as error:
        raise ImportError("the figures need matplotlib: pip install 'sapsom_rs[plots]'") from error


def figures(
    results: dict[str, Any], frames: dict[str, npt.NDArray[np.uint8]] | None = None
) -> dict[str, Figure]:
    """One figure per paper panel group, keyed by file stem (see :data:`STEMS`).

    ``results`` is what :func:`sapsom_rs.paper.reproduce.run_all` returns or what
    ``results.json`` holds; ``frames`` the rendered frames of the left-push
    trace (``extras["frames"]``), without which ``fig3a_frames`` is left out.
    A figure whose experiment is not in ``results`` (``sapsom evaluate
    --experiments ...``) is left out too; Fig 4 draws the traces there are.
    """
    _require_matplotlib()
    r = _load(results)
    out: dict[str, Figure] = {}
    if r.training is not None:
        out["training"] = _training(r.training)
    if r.intuitive_physics is not None:
        out["fig2_intuitive_physics"] = _fig2(r.intuitive_physics)
    if r.intuitive_physics_local_linear is not None:
        out["fig2_intuitive_physics_local_linear"] = _fig2(
            r.intuitive_physics_local_linear, LOCAL_LINEAR
        )
    if r.virtual_episodes is not None:
        if frames is not None:
            out["fig3a_frames"] = _fig3a(r.virtual_episodes, frames)
        out["fig3_virtual_episodes"] = _fig3(r.virtual_episodes)
    if r.virtual_episodes_local_linear is not None:
        out["fig3_virtual_episodes_local_linear"] = _fig3(
            r.virtual_episodes_local_linear, LOCAL_LINEAR
        )
    if r.rmse is not None:
        out["table1_rmse"] = _table1(r.rmse)
    if r.balancing is not None or r.tilt is not None or r.tilted is not None:
        out["fig4_traces"] = _fig4(r.balancing, r.tilt, r.tilted)
    if r.tilt is not None:
        out["fig5a_controlled_tilt"] = _fig5a(r.tilt, r.tilt_raw, r.beyond_tilt, r.max_steps)
    if r.tilted is not None:
        out["fig5b_tilted_balancing"] = _fig5b(r.tilted, r.tilted_raw, r.beyond_tilted, r.max_steps)
    if r.faithful_long is not None and r.beyond_long is not None:
        out["fig_beyond"] = _fig_beyond(r.faithful_long, r.beyond_long)
    return out


def save_figures(
    results: dict[str, Any],
    out_dir: Path,
    frames: dict[str, npt.NDArray[np.uint8]] | None = None,
) -> list[Path]:
    """Writes ``out_dir/<stem>.png`` for every figure of :func:`figures`; returns the paths."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for stem, fig in figures(results, frames).items():
        path = out_dir / f"{stem}.png"
        fig.savefig(path, dpi=DPI)
        # Not registered with pyplot, so nothing to close; clearing frees the artists now.
        fig.clear()
        paths.append(path)
    return paths
