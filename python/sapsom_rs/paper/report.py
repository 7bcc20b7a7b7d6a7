"""``report.md``: the reproduction's results beside the paper's and the reference code's.

:func:`render_report` turns ``results`` (as :func:`sapsom_rs.paper.reproduce.run_all`
returns it, or as loaded from ``results.json``) into Markdown: what was run,
one table per experiment with the paper's number, the reference code's
measured value and ours side by side, the figures, the versions and the wall
time per phase. Every "ours" number is read from ``results``; the paper's
numbers and the reference code's measurements are the constants of
:data:`ANCHORS`: the paper's tables and figures, and the authors' reference code as
measured by this project (10 seeds where a spread is given).
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sapsom_rs.paper.experiments.prediction_error import PAPER_RMSE, REFERENCE_RMSE

__all__ = [
    "ANCHORS",
    "Anchors",
    "fmt",
    "fmt_percent",
    "fmt_pm",
    "fmt_value",
    "render_report",
    "write_report",
]


@dataclass(frozen=True)
class Anchors:
    """The paper's numbers and the reference code's measured values (the training steps
    of the reference schedule included)."""

    source: str = "the paper and the authors' reference code, as measured by this project"
    # Training schedule.
    map_size: str = "16 x 16"
    pretrain_episodes: int = 1000
    train_episodes: int = 3000
    reference_training_steps: int = 90_000
    # Protocol sizes.
    intuitive_physics_episodes: int = 5
    virtual_random_sequences: int = 5
    rmse_starts: int = 100
    balancing_episodes: int = 100
    max_steps: int = 200
    tilt_goals: int = 21
    tilt_runs: int = 20
    tilted_goals: int = 17
    tilted_runs: int = 20
    qlearning_episodes: int = 4000
    qlearning_scored: int = 1000
    # Table 1.
    rmse_paper: tuple[float, ...] = PAPER_RMSE
    rmse_reference: tuple[float, ...] = REFERENCE_RMSE
    reference_persistence_h1: float = 0.0006
    reference_persistence_wins: str = "up to horizon 5 or 6"
    reference_quantization_theta: float = 0.025
    # Balancing.
    balancing_paper_success: float = 0.61
    balancing_paper_steps: float = 188.0
    balancing_reference_success: tuple[float, ...] = (0.81, 0.69, 0.96)
    balancing_reference_steps: tuple[float, ...] = (191.0, 178.0, 200.0)
    # Controlled tilt.
    tilt_paper_statement: str = (
        "tracks the goal closely for 0.25 .. 1.5 rad/s, falls short for higher goals; "
        "the goal 0 is slightly exceeded"
    )
    tilt_paper_moderate_goal: float = 0.5
    tilt_paper_moderate: tuple[float, ...] = (0.57, 0.35, 0.40, 0.32, 0.33)
    tilt_reference_means: tuple[tuple[float, float], ...] = (
        (0.25, 0.35),
        (0.5, 0.51),
        (1.0, 0.82),
        (1.5, 1.05),
        (2.0, 1.38),
        (2.5, 1.58),
    )
    tilt_reference_plateau: tuple[float, float] = (1.9, 2.0)
    tilt_reference_plateau_from: float = 2.75
    fast_goal: tuple[float, float] = (-0.2, -5.0)
    fast_paper: tuple[float, ...] = (-2.57, -2.53, -2.46, -2.41, -2.58)
    fast_paper_statement: str = "about -2.5 rad/s; all but one action of the five runs pushed right"
    # Tilted balancing.
    tilted_paper: tuple[float, float] = (0.15, 0.08)
    tilted_paper_statement: str = (
        "a clear positive trend, but |achieved| < |goal| (goal 0.15 gave about 0.08); "
        "more than 100 steps survived on average for every goal"
    )
    #: Goal, seed 0, 3-seed mean.
    tilted_reference: tuple[float, float, float] = (0.15, 0.016, 0.084)
    tilted_reference_statement: str = (
        "a staircase, not a line; tilts are held on one side only, which side depends on the seed"
    )
    imprint_note: str = (
        "imprinting replaces the goal by its winner's codebook vector: for the goal "
        "(0, 0, 0.15, 0) the imprinted target's theta was 0.049, and the controlled-tilt "
        "target's theta_dot stops growing at the map's edge (about 1.9-2.05)"
    )
    # Q-learning.
    q_paper_success: float = 0.87
    q_paper_steps: float = 186.0
    q_reference_success: float = 0.81
    q_reference_steps: float = 184.0
    q_reference_note: str = (
        "median of 10 seeds; seeds split into learners (success 0.8-0.93) and non-learners "
        "(0.002-0.5); treating the 200-step cut-off as terminal drops it to about 27 % / 140"
    )

    def tilt_reference(self, goal: float) -> str:
        """The reference code's 3-seed mean final theta_dot for ``goal``, or ''."""
        for g, value in self.tilt_reference_means:
            if math.isclose(g, goal, abs_tol=1e-9):
                return fmt_value(value)
        if goal > self.tilt_reference_plateau_from:
            low, high = self.tilt_reference_plateau
            return f"plateau {fmt_value(low)}-{fmt_value(high)}"
        return ""

    def tilt_paper(self, goal: float) -> str:
        """The paper's reading of Fig 5a at ``goal``."""
        if math.isclose(goal, self.tilt_paper_moderate_goal, abs_tol=1e-9):
            values = " ".join(f"{v:.2f}" for v in self.tilt_paper_moderate)
            return f"{values} (mean {fmt(float(np.mean(self.tilt_paper_moderate)))})"
        if math.isclose(goal, 0.0, abs_tol=1e-9):
            return "slightly above 0"
        if 0.25 - 1e-9 <= goal <= 1.5 + 1e-9:
            return "close to the goal"
        if goal > 1.5:
            return "below the goal"
        return ""


#: The one place for the paper's and the reference code's numbers.
ANCHORS = Anchors()


# -- formatting -----------------------------------------------------------------------------


def _missing(x: Any) -> bool:
    return x is None or (isinstance(x, float) and math.isnan(x))


def fmt(x: float | int | None, digits: int = 3) -> str:
    """``digits`` significant digits (trailing zeros kept: 0.0280); integers as they are;
    large numbers with thousands separators; 'n/a' for None / NaN."""
    if _missing(x):
        return "n/a"
    assert x is not None
    if isinstance(x, (int, np.integer)) and not isinstance(x, bool):
        return f"{int(x):,}"
    value = float(x)
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    if abs(value) >= 10**digits:
        return f"{value:,.0f}"
    return f"{value:#.{digits}g}".rstrip(".")


def fmt_value(x: float) -> str:
    """A constant or a goal as it is written (0.08, 0.25, -5): ``format(x, "g")``."""
    return f"{x:g}"


def fmt_percent(x: float | None) -> str:
    """A fraction as a percentage with up to 3 significant digits: 0.716 -> '71.6 %'."""
    if _missing(x):
        return "n/a"
    assert x is not None
    return f"{100.0 * float(x):.3g} %"


def fmt_pm(mean: float | None, std: float | None) -> str:
    """'mean ± std' with 3 significant digits each."""
    if _missing(mean):
        return "n/a"
    return f"{fmt(mean)} ± {fmt(std)}"


def _table(header: Sequence[str], rows: Iterable[Sequence[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return [*lines, ""]


# -- sections -------------------------------------------------------------------------------

#: Figure stem -> caption (alt text); the section that embeds each is fixed below.
CAPTIONS = {
    "training": "Training curves: quantization error, sigma and transition error per episode",
    "fig2_intuitive_physics": "Fig 2: real vs predicted one-step motion, left vs right push",
    "fig2_intuitive_physics_local_linear": "Fig 2 by the local linear readout (beyond the paper)",
    "fig3a_frames": "Fig 3a: rendered frames, real (top) vs predicted (bottom)",
    "fig3_virtual_episodes": "Fig 3b-e: virtual episodes, real dashed vs predicted solid",
    "fig3_virtual_episodes_local_linear": "Fig 3b-e by the local linear readout (beyond the paper)",
    "table1_rmse": "Table 1: RMSE of theta vs horizon",
    "fig4_traces": "Fig 4: traces of balancing, controlled tilt and tilted balancing",
    "fig5a_controlled_tilt": "Fig 5a: controlled tilt, final theta_dot vs goal",
    "fig5b_tilted_balancing": "Fig 5b: tilted balancing, achieved vs goal tilt",
    "fig_beyond": "Beyond the paper: faithful vs improved agent",
}


class _Figures:
    """Markdown image links by stem, for the figures that were written."""

    def __init__(self, files: Sequence[Path]) -> None:
        self._links = {Path(f).stem: self._link(Path(f)) for f in files}
        self._used: set[str] = set()

    @staticmethod
    def _link(path: Path) -> str:
        return (path.name if path.is_absolute() else path.as_posix()).replace(" ", "%20")

    def embed(self, stem: str) -> list[str]:
        if stem not in self._links:
            return []
        self._used.add(stem)
        return [f"![{CAPTIONS.get(stem, stem)}]({self._links[stem]})", ""]

    def unused(self) -> list[str]:
        return sorted(set(self._links) - self._used)


def _header(results: dict[str, Any]) -> list[str]:
    lines = [
        "# SapSom on CartPole: reproduction report",
        "",
        "Reproduction of Stetter & Lang, *Learning intuitive physics and one-shot imitation "
        "using state-action-prediction self-organizing maps*, on gymnasium's CartPole. "
        "Every table puts the paper's number and the reference code's measured value "
        f"(both from {ANCHORS.source}) beside ours; every 'ours' number is read from "
        "`results.json`.",
        "",
    ]
    if results.get("quick"):
        lines += [
            "> **QUICK RUN: budgets were shrunk** (a smaller map, fewer training episodes, "
            "fewer runs, goals and Q-learning episodes; see *What was run*). "
            "**The numbers below are not comparable with the paper's or the reference "
            "code's**; they only show that the pipeline works.",
            "",
        ]
    return lines


def _what_was_run(results: dict[str, Any]) -> list[str]:
    a = ANCHORS
    if "quick" not in results:
        budget = "not recorded"
    elif results["quick"]:
        budget = "quick (budgets shrunk)"
    else:
        budget = "full (the paper's budgets)"
    lines = [
        "## What was run",
        "",
        f"Seed **{results.get('seed', 'n/a')}**, backend **{results.get('backend', 'n/a')}**, "
        f"budget **{budget}**. Training used random actions throughout: pretraining of the "
        "SOM with a decaying fixed neighbourhood, then joint SOM and transition learning with "
        "the adaptive neighbourhood; learning is off for every experiment after it.",
        "",
    ]
    if "model" in results:
        lines += [f"The experiments ran on the saved model `{results['model']}`.", ""]
    not_run = "not run"
    t = results.get("training")
    map_size = f"{t['rows']} x {t['cols']}" if t and "rows" in t else "not in results"
    rows: list[tuple[str, str, str]] = [("map", a.map_size, map_size)]
    if t is None:
        rows.append(("training", "1,000 + 3,000 episodes", "not in results"))
    else:
        rows += [
            ("pretraining episodes", fmt(a.pretrain_episodes), fmt(t["episodes_pretrain"])),
            ("joint training episodes", fmt(a.train_episodes), fmt(t["episodes_train"])),
            (
                "states presented in training",
                f"about {fmt(a.reference_training_steps)} (reference schedule)",
                fmt(t["steps"]),
            ),
            ("transitions learned", "", fmt(t["transitions"])),
        ]
    ip = results.get("intuitive_physics")
    ve = results.get("virtual_episodes")
    rmse = results.get("rmse_theta")
    b = results.get("balancing")
    tilt, tilted = results.get("controlled_tilt"), results.get("tilted_balancing")
    q = results.get("qlearning")

    def sweep(rs: list[dict[str, Any]] | None) -> str:
        return not_run if rs is None else f"{len(rs)} x {len(rs[0]['steps']) if rs else 0}"

    rows += [
        (
            "intuitive physics: random episodes",
            fmt(a.intuitive_physics_episodes),
            not_run if ip is None else fmt(len(set(ip["episode"]))),
        ),
        (
            "virtual episodes: random sequences",
            fmt(a.virtual_random_sequences),
            not_run if ve is None else fmt(len(ve["random"])),
        ),
        (
            "Table 1: random starts",
            fmt(a.rmse_starts),
            not_run if rmse is None else fmt(rmse["counts"][0]),
        ),
        (
            "balancing: episodes",
            fmt(a.balancing_episodes),
            not_run if b is None else fmt(b["episodes"]),
        ),
        ("controlled tilt: goals x runs", f"{a.tilt_goals} x {a.tilt_runs}", sweep(tilt)),
        ("tilted balancing: goals x runs", f"{a.tilted_goals} x {a.tilted_runs}", sweep(tilted)),
        (
            "Q-learning: episodes (scored last)",
            f"{fmt(a.qlearning_episodes)} ({fmt(a.qlearning_scored)})",
            not_run if q is None else f"{fmt(q['episodes'])} ({fmt(q['score_last'])})",
        ),
    ]
    if b is not None:
        rows.append(("evaluation step cap", fmt(a.max_steps), fmt(b["max_steps"])))
    return lines + _table(("protocol", "paper", "ours"), rows)


def _training(results: dict[str, Any], figs: _Figures) -> list[str]:
    t = results["training"]
    rows = [
        ("quantization error (mean distance to the winner)", fmt(t["quantization_error"])),
        ("topographic error (best and second-best not neighbours)", fmt(t["topographic_error"])),
        ("mean sigma in joint training (floor 1)", fmt(t["sigma_mean"])),
        ("untrained transition columns", fmt(t["untrained_columns"])),
    ]
    lines = [
        f"Map quality on {fmt(t['quality_states'])} states of fresh random episodes. "
        "Neither the paper nor the reference code reports these measures; they are given to "
        "judge the map.",
        "",
    ]
    lines += _table(
        ("measure", "paper", "reference", "ours"),
        [(name, "not reported", "not reported", ours) for name, ours in rows],
    )
    return lines + figs.embed("training")


def _intuitive_physics(results: dict[str, Any], figs: _Figures) -> list[str]:
    ip = results["intuitive_physics"]
    best = results.get("intuitive_physics_local_linear")
    measures = [
        (
            "steps where predicted and real change of theta_dot have the same sign",
            "qualitative agreement",
            "theta_dot_sign_agreement",
            fmt_percent,
        ),
        (
            "states where a virtual left push gives a higher theta_dot than a right push",
            "generally (Fig 2b)",
            "left_push_raises_theta_dot",
            fmt_percent,
        ),
        ("RMSE of the one-step change of theta (rad)", "not reported", "delta_theta_rmse", fmt),
        (
            "RMSE of the one-step change of theta_dot (rad/s)",
            "not reported",
            "delta_theta_dot_rmse",
            fmt,
        ),
    ]
    rows = [
        (name, paper, show(ip[key]), *([] if best is None else [show(best[key])]))
        for name, paper, key, show in measures
    ]
    lines = [
        f"Real vs predicted one-step motion at the {fmt(ip['steps'])} states of the random "
        "episodes: prediction by mode (the paper's)"
        + ("" if best is None else ", and by the local linear readout (beyond the paper)")
        + ".",
        "",
    ]
    header = ("measure", "paper", "ours", *([] if best is None else ["ours, local linear"]))
    return (
        lines
        + _table(header, rows)
        + figs.embed("fig2_intuitive_physics")
        + figs.embed("fig2_intuitive_physics_local_linear")
    )


def _virtual_episodes(results: dict[str, Any], figs: _Figures) -> list[str]:
    ve = results["virtual_episodes"]
    rows = []
    for name, t in _traces(ve):
        theta_real, theta_hat = _last_theta(t)
        real = np.asarray(t["real"])
        rows.append(
            (
                name,
                fmt(len(t["actions"])),
                fmt(len(real) - 1),
                fmt(theta_real),
                fmt(theta_hat),
                fmt(abs(theta_hat - theta_real)),
            )
        )
    lines = [
        "The model plays each action sequence in imagination from the real start state (no "
        "intermediate sync). The paper's result is qualitative (\"major features of motion are "
        'correctly captured"). Below: theta at the last step both the real and the imagined '
        "episode reached (the real one stops when the pole falls).",
        "",
    ]
    lines += _table(
        (
            "sequence",
            "actions",
            "real steps",
            "real theta (rad)",
            "predicted theta (rad)",
            "abs. error (rad)",
        ),
        rows,
    )
    best = results.get("virtual_episodes_local_linear")
    if best is not None:
        lines += [
            "The same sequences imagined by the local linear readout (beyond the paper): "
            "predicted theta at the same step, "
            + ", ".join(
                f"{name} {fmt(hat)} (error {fmt(abs(hat - real))})"
                for name, (real, hat) in ((n, _last_theta(t)) for n, t in _traces(best))
            )
            + ".",
            "",
        ]
    embedded = figs.embed("fig3a_frames")
    if not embedded:
        reason = ve.get("render_skipped") or "the rendered frames were not given"
        lines += [f"Fig 3a (rendered frames) left out: {reason}.", ""]
    return (
        lines
        + embedded
        + figs.embed("fig3_virtual_episodes")
        + figs.embed("fig3_virtual_episodes_local_linear")
    )


def _traces(ve: dict[str, Any]) -> list[tuple[str, dict[str, Any]]]:
    """The named traces of a virtual-episodes result, in the table's order."""
    traces = [("8 left pushes", ve["left"]), ("8 right pushes", ve["right"])]
    traces += [(f"random sequence {k + 1}", t) for k, t in enumerate(ve["random"])]
    return [*traces, ("oscillation", ve["oscillation"])]


def _last_theta(t: dict[str, Any]) -> tuple[float, float]:
    """Real and predicted theta at the last step both episodes reached."""
    real, predicted = np.asarray(t["real"]), np.asarray(t["predicted"])
    last = min(len(real), len(predicted)) - 1
    return float(real[last, 2]), float(predicted[last, 2])


#: Table 1's columns beyond the anchors: (results key, header), in order.
_RMSE_COLUMNS = (
    ("mode", "by mode"),
    ("expectation", "by expectation"),
    ("displacement", "displacement"),
    ("local_linear", "local linear"),
    ("displacement_density", "displacement, density"),
    ("local_linear_density", "local linear, density"),
    ("persistence", "persistence"),
    ("linear_baseline", "linear baseline"),
    ("quantization", "quantization floor"),
)


def _rmse(results: dict[str, Any], figs: _Figures) -> list[str]:
    r = results["rmse_theta"]
    a = ANCHORS
    horizons = len(r["mode"])
    columns = [(key, header) for key, header in _RMSE_COLUMNS if key in r]
    rows = []
    for h in range(horizons):
        rows.append(
            (
                str(h + 1),
                fmt(a.rmse_paper[h]) if h < len(a.rmse_paper) else "",
                fmt(a.rmse_reference[h]) if h < len(a.rmse_reference) else "",
                *(fmt(r[key][h]) for key, _ in columns),
                fmt(r["counts"][h]),
            )
        )
    beaten = [h + 1 for h in range(horizons) if r["persistence"][h] < r["mode"][h]]
    if beaten:
        persistence = f"beats prediction by mode at horizons {', '.join(map(str, beaten))}"
    else:
        persistence = "never beats prediction by mode"
    lines = [
        f"RMSE of the predicted theta (rad) over {fmt(r['counts'][0])} random starts under "
        "random actions. *By mode* and *by expectation* are the paper's readouts; "
        "*displacement* and *local linear* are the continuous readouts learned in the same "
        "pass (a unit's mean motion, and its local linear map), read at the winner or "
        "averaged under the recognition *density*. *Persistence* predicts that the state "
        "stays as it is; the *linear baseline* is a least-squares linear model per action "
        "fitted on the same experience; the *quantization* error of theta (real theta "
        "against its winner's codebook theta) is the floor of prediction by mode. "
        "*Sequences* counts those still running at that horizon.",
        "",
    ]
    lines += _table(
        ("horizon", "paper", "reference", *(h for _, h in columns), "sequences"),
        rows,
    )
    lines += [
        "Reference code: persistence has an RMSE of "
        f"{fmt_value(a.reference_persistence_h1)} rad at horizon 1 and beats the SOM "
        f"{a.reference_persistence_wins}; the quantization of theta costs about "
        f"{fmt_value(a.reference_quantization_theta)} rad. "
        f"Ours: persistence {persistence}.",
        "",
    ]
    lines += _rmse_state(results.get("rmse_state"), columns)
    return lines + figs.embed("table1_rmse")


def _rmse_state(state: dict[str, Any] | None, columns: list[tuple[str, str]]) -> list[str]:
    """Every component's RMSE at the first and last horizon, per predictor."""
    if not state or not state.get("rmse"):
        return []
    rmse = state["rmse"]
    names = ("x", "x_dot", "theta", "theta_dot")
    rows = []
    for key, header in columns:
        for horizon, values in rmse.get(key, {}).items():
            rows.append((header, horizon, *(fmt(v) for v in values)))
    data = state.get("baseline_data", {})
    source = {"agent": "the agent's own joint-training episodes", "fresh": "fresh random episodes"}
    lines = [
        "Every state component's RMSE at the first and the last horizon. The linear baseline "
        f"was fitted on {fmt(data.get('transitions', 0))} transitions "
        f"({fmt(data.get('episodes', 0))} episodes: "
        f"{source.get(data.get('source', ''), 'episodes')}).",
        "",
    ]
    return lines + _table(("predictor", "horizon", *names), rows)


def _balancing(results: dict[str, Any], figs: _Figures) -> list[str]:
    b = results["balancing"]
    a = ANCHORS
    ref_success = " / ".join(fmt_percent(v) for v in a.balancing_reference_success)
    ref_steps = " / ".join(fmt(v) for v in a.balancing_reference_steps)
    rows = [
        (
            f"episodes reaching {fmt(b['max_steps'])} steps",
            fmt_percent(a.balancing_paper_success),
            ref_success,
            fmt_percent(b["success_rate"]),
        ),
        ("mean steps", fmt(a.balancing_paper_steps), ref_steps, fmt(b["mean_steps"])),
        ("episodes", fmt(a.balancing_episodes), "100 per seed", fmt(b["episodes"])),
    ]
    lines = [
        "Goal (0, 0, 0, 0), precision (0, 0, 1, 1), greedy one-step planning, "
        f"{fmt(b['max_steps'])}-step cap.",
        "",
    ]
    return (
        lines
        + _table(("measure", "paper", "reference (3 seeds)", "ours"), rows)
        + figs.embed("fig4_traces")
    )


def _by_goal(rows: Sequence[dict[str, Any]], key: str) -> dict[float, dict[str, Any]]:
    return {round(float(r[key]), 9): r for r in rows}


def _tilt_cells(row: dict[str, Any] | None) -> tuple[str, str, str]:
    """Final theta_dot, action excess and steps of one controlled-tilt row
    (blank where the sweep has no such goal)."""
    if row is None:
        return ("", "", "")
    final = fmt_pm(row["final_theta_dot_mean"], row["final_theta_dot_std"])
    return (final, fmt(row["action_excess_mean"]), fmt(row["steps_mean"]))


def _tilted_cells(row: dict[str, Any] | None) -> tuple[str, str, str]:
    """Mean tilt, steps and runs reaching the window of one tilted-balancing
    row (blank where the sweep has no such goal)."""
    if row is None:
        return ("", "", "")
    tilt = fmt_pm(row["mean_tilt_mean"], row["mean_tilt_std"])
    return (tilt, fmt(row["steps_mean"]), fmt(row["runs_reaching_window"]))


def _controlled_tilt(results: dict[str, Any], figs: _Figures) -> list[str]:
    a = ANCHORS
    rows = results["controlled_tilt"]
    raw = _by_goal(results.get("controlled_tilt_raw_goal", []), "goal_theta_dot")
    details = results["controlled_tilt_details"]
    table = []
    for r in rows:
        goal = float(r["goal_theta_dot"])
        q = raw.get(round(goal, 9))
        table.append(
            (
                fmt_value(goal),
                a.tilt_paper(goal),
                a.tilt_reference(goal),
                *_tilt_cells(r),
                *_tilt_cells(q),
            )
        )
    runs = len(rows[0]["steps"]) if rows else 0
    lines = [
        f"Goal (0, 0, {fmt_value(details['theta_goal'])}, theta_dot_g), precision (0, 0, 1, 1), "
        f"{runs} runs per goal: theta_dot right after the episode ended (the pole reaching "
        "the border), the action excess (n_left - n_right) / (n_left + n_right) and the "
        "steps until done. *Imprinted*: the paper's protocol (the target is the goal's winner's "
        "codebook vector); *raw goal*: planning for the goal itself.",
        "",
        f"The paper: {a.tilt_paper_statement}. The reference code (3-seed means, imprinted): "
        f"a plateau at {fmt_value(a.tilt_reference_plateau[0])}-"
        f"{fmt_value(a.tilt_reference_plateau[1])} for every goal above "
        f"{fmt_value(a.tilt_reference_plateau_from)}. Why: {a.imprint_note}.",
        "",
    ]
    lines += _table(
        (
            "goal theta_dot (rad/s)",
            "paper",
            "reference",
            "ours imprinted: final theta_dot",
            "action excess",
            "steps",
            "ours raw goal: final theta_dot",
            "action excess",
            "steps",
        ),
        table,
    )
    fast_rows = [("imprinted", details["fast"])]
    if "controlled_tilt_raw_goal_details" in results:
        fast_rows.append(("raw goal", results["controlled_tilt_raw_goal_details"]["fast"]))
    fast_table = []
    paper_fast = " ".join(fmt_value(v) for v in a.fast_paper)
    for name, f in fast_rows:
        fast_table.append(
            (
                name,
                f"{paper_fast}: {a.fast_paper_statement}",
                fmt_pm(f["final_theta_dot_mean"], f["final_theta_dot_std"]),
                fmt(f["action_excess_mean"]),
                fmt(f["steps_mean"]),
                fmt(len(f["steps"])),
            )
        )
    fast = details["fast"]
    lines += [
        f"The fast tilt to the left, goal (theta_g, theta_dot_g) = "
        f"({fmt_value(fast['goal_theta'])}, {fmt_value(fast['goal_theta_dot'])}) "
        "(an action excess of -1 "
        "means every push went right):",
        "",
    ]
    lines += _table(
        ("goal", "paper", "ours: final theta_dot", "action excess", "steps", "runs"), fast_table
    )
    return lines + figs.embed("fig5a_controlled_tilt")


def _slope(goals: Sequence[float], achieved: Sequence[float]) -> float:
    g, v = np.asarray(goals, dtype=np.float64), np.asarray(achieved, dtype=np.float64)
    ok = ~np.isnan(v)
    if ok.sum() < 2 or np.ptp(g[ok]) == 0:
        return float("nan")
    return float(np.polyfit(g[ok], v[ok], 1)[0])


def _tilted_balancing(results: dict[str, Any], figs: _Figures) -> list[str]:
    a = ANCHORS
    rows = results["tilted_balancing"]
    raw_rows = results.get("tilted_balancing_raw_goal", [])
    raw = _by_goal(raw_rows, "goal_theta")
    details = results["tilted_balancing_details"]
    first, last = details["window"]
    paper_goal, paper_value = a.tilted_paper
    ref_goal, ref_seed0, ref_mean = a.tilted_reference
    table = []
    for r in rows:
        goal = float(r["goal_theta"])
        q = raw.get(round(goal, 9))
        paper = f"about {fmt_value(paper_value)}" if math.isclose(goal, paper_goal) else ""
        reference = (
            f"{fmt_value(ref_seed0)} (seed 0) / {fmt_value(ref_mean)} (3-seed mean)"
            if math.isclose(goal, ref_goal)
            else ""
        )
        table.append(
            (
                fmt_value(goal),
                paper,
                reference,
                *_tilted_cells(r),
                *_tilted_cells(q),
            )
        )
    runs = len(rows[0]["steps"]) if rows else 0
    summary = []
    for name, rs in (("imprinted", rows), ("raw goal", raw_rows)):
        if not rs:
            continue
        slope = _slope([r["goal_theta"] for r in rs], [r["mean_tilt_mean"] for r in rs])
        steps = [float(r["steps_mean"]) for r in rs]
        summary.append(
            (
                name,
                fmt(slope),
                fmt(float(np.mean(steps))),
                fmt(min(steps)),
            )
        )
    lines = [
        f"Goal (0, 0, theta_g, 0), precision (0, 0, 1, 1), {runs} runs per goal: the mean "
        f"theta over steps {first}-{last} (from {first} to the end for shorter runs; runs "
        f"ending before step {first} have none) and the steps survived.",
        "",
        f"The paper: {a.tilted_paper_statement}. The reference code: "
        f"{a.tilted_reference_statement}.",
        "",
    ]
    lines += _table(
        (
            "goal theta (rad)",
            "paper",
            "reference",
            "ours imprinted: mean tilt (rad)",
            "steps",
            "runs in window",
            "ours raw goal: mean tilt (rad)",
            "steps",
            "runs in window",
        ),
        table,
    )
    lines += [
        "Trend over all goals (slope of a least-squares line through the mean tilts against "
        "the goals: 1 would be perfect, the paper's 0.15 -> 0.08 is about 0.5):",
        "",
    ]
    lines += _table(("goal", "slope", "mean steps over goals", "fewest mean steps"), summary)
    return lines + figs.embed("fig5b_tilted_balancing")


def _qlearning(results: dict[str, Any]) -> list[str]:
    a = ANCHORS
    q = results["qlearning"]
    b = results.get("balancing")
    last = fmt(q["score_last"])
    rows = [
        (
            f"Q-learning: last {last} episodes reaching {fmt(a.max_steps)} steps",
            fmt_percent(a.q_paper_success),
            fmt_percent(a.q_reference_success),
            fmt_percent(q["last1000_success_rate"]),
        ),
        (
            f"Q-learning: mean steps of the last {last} episodes",
            fmt(a.q_paper_steps),
            fmt(a.q_reference_steps),
            fmt(q["last1000_mean_steps"]),
        ),
        ("Q-learning: training episodes", fmt(a.qlearning_episodes), "4,000", fmt(q["episodes"])),
    ]
    if b is not None:
        rows.append(
            (
                "SapSom balancing (for comparison): success / mean steps",
                f"{fmt_percent(a.balancing_paper_success)} / {fmt(a.balancing_paper_steps)}",
                "",
                f"{fmt_percent(b['success_rate'])} / {fmt(b['mean_steps'])}",
            )
        )
    lines = [
        "3 x 3 x 6 x 6 bins of (x, x_dot, theta, theta_dot), alpha = 0.1, "
        "epsilon = clip(1 - log10(n / 25), 0.1, 1), discount 1, the 200-step cut-off "
        f"bootstrapped; seed {q['seed']}. Reference: a re-implementation, {a.q_reference_note}.",
        "",
    ]
    return lines + _table(("measure", "paper", "reference (median of 10 seeds)", "ours"), rows)


def _planning_text(planning: dict[str, Any]) -> str:
    planner = str(planning["planner"])
    if planning.get("discount") is not None:
        planner += f" (discount {fmt_value(planning['discount'])})"
    if planning.get("horizon") is not None:
        planner += f", horizon {planning['horizon']}"
    if planning.get("readout") not in (None, "mode"):
        planner += f" on the {planning['readout']} readout"
    return planner


def _recipe_text(config: dict[str, Any]) -> str:
    planner = _planning_text(config["planning"])
    if config.get("reach_planning"):
        planner += f"; goals the episode ends at: {_planning_text(config['reach_planning'])}"
    balance = config.get("balance_precision")
    if balance is not None and tuple(balance) != (0.0, 0.0, 1.0, 1.0):
        planner += "; balance goal precision " + ", ".join(fmt_value(p) for p in balance)
    weights = config.get("recognition_weights")
    metric = (
        "Euclidean" if weights is None else "weights " + ", ".join(fmt_value(w) for w in weights)
    )
    babbling = config.get("babbling")
    explore = "random pushes" + (
        f", then {fmt(babbling['env_steps'])} steps of goal babbling" if babbling else ""
    )
    if config.get("curiosity"):
        explore += f" ({fmt_percent(config['curiosity'])} of them curious)"
    if config.get("symmetry"):
        explore += ", each also learned mirrored (the environment's symmetry)"
    return (
        f"{config['rows']} x {config['cols']} map; recognition metric: {metric} on "
        f"(x, x_dot, theta, theta_dot); exploration: {config['pretrain_episodes']} + "
        f"{config['train_episodes']} episodes of {explore}; planner: {planner}; goals "
        f"{'imprinted' if config['imprint'] else 'raw (not imprinted)'}"
        f"{', precision read in the metric' if config.get('goals_in_metric') else ''}; "
        "learning during "
        f"control {'on' if config['learn_during_control'] else 'off'}"
    )


#: How close a controlled tilt's final theta_dot must come to its goal to
#: count as tracking it.
TILT_TOLERANCE = 0.1


def _beyond_agents(b: dict[str, Any]) -> list[dict[str, Any]]:
    """The agents measured on every protocol, improved last: the value-planner
    agent (where measured) and the improved one."""
    return [b["value_planner"], b] if "value_planner" in b else [b]


def _agent_names(b: dict[str, Any]) -> tuple[str, ...]:
    return ("value planner", "improved") if "value_planner" in b else ("improved",)


def _beyond_balancing_rows(b: dict[str, Any]) -> list[tuple[str, ...]]:
    a = ANCHORS
    faithful = b["faithful"]
    agents = _beyond_agents(b)
    rows: list[tuple[str, ...]] = []
    for key in ("balancing", "balancing_long"):
        f, ours = faithful[key], b[key]
        cap = fmt(ours["max_steps"])
        paper = (
            f"{fmt_percent(a.balancing_paper_success)} at {fmt(a.max_steps)}"
            if key == "balancing"
            else ""
        )
        rows += [
            (
                f"balancing: reach {cap} steps",
                paper,
                fmt_percent(f["success_rate"]),
                *(fmt_percent(x[key]["success_rate"]) for x in agents),
            ),
            (
                f"balancing {cap}: mean steps",
                "",
                fmt(f["mean_steps"]),
                *(fmt(x[key]["mean_steps"]) for x in agents),
            ),
            (
                f"balancing {cap}: cart left the track",
                "",
                fmt(f["cart_exits"]),
                *(fmt(x[key]["cart_exits"]) for x in agents),
            ),
        ]
    return rows


def _beyond_tilt_rows(results: dict[str, Any]) -> list[tuple[str, ...]]:
    b = results["beyond"]
    imprinted = _by_goal(results.get("controlled_tilt", []), "goal_theta_dot")
    raw = _by_goal(results.get("controlled_tilt_raw_goal", []), "goal_theta_dot")
    others = [_by_goal(x["controlled_tilt"], "goal_theta_dot") for x in _beyond_agents(b)[:-1]]
    rows: list[tuple[str, ...]] = []
    for r in b["controlled_tilt"]:
        goal = float(r["goal_theta_dot"])
        if not 0.25 <= goal <= 2.0:
            continue
        key = round(goal, 9)
        cells = [
            fmt(row["final_theta_dot_mean"]) if row else ""
            for row in (imprinted.get(key), raw.get(key), *(o.get(key) for o in others), r)
        ]
        error = abs(float(r["final_theta_dot_mean"]) - goal)
        rows.append(
            (
                f"controlled tilt, goal {fmt_value(goal)}: final theta_dot",
                *cells,
                "yes" if error <= TILT_TOLERANCE else "no",
            )
        )
    return rows


def _beyond_tilted_rows(results: dict[str, Any]) -> list[tuple[str, ...]]:
    b = results["beyond"]
    rows: list[tuple[str, ...]] = []
    sweeps = (
        results.get("tilted_balancing", []),
        results.get("tilted_balancing_raw_goal", []),
        *(x["tilted_balancing"] for x in _beyond_agents(b)),
    )
    for goal in (-0.15, -0.075, 0.075, 0.15):
        cells = []
        for rs in sweeps:
            row = _by_goal(rs, "goal_theta").get(round(goal, 9))
            cells.append(
                ""
                if row is None
                else f"{fmt(row['mean_tilt_mean'])} ({fmt(row['steps_mean'])} steps)"
            )
        rows.append((f"tilted balancing, goal {fmt_value(goal)}: mean tilt", *cells))
    slopes = [
        fmt(_slope([r["goal_theta"] for r in rs], [r["mean_tilt_mean"] for r in rs])) if rs else ""
        for rs in sweeps
    ]
    rows.append(("tilted balancing: slope of achieved vs goal", *slopes))
    return rows


def _beyond(results: dict[str, Any], figs: _Figures) -> list[str]:
    b = results["beyond"]
    training = b["training"]
    faithful_steps = results.get("training", {}).get("steps")
    names = _agent_names(b)
    long_cap = fmt(b["balancing_long"]["max_steps"])
    lines = [
        "The same seed and backend, an agent trained by this project's improved recipe, "
        "on the paper's control experiments and beyond them (gymnasium's CartPole-v1 cap "
        f"of 500 steps, and {long_cap} steps where the cart must stay on the track). "
        "*Faithful* is the paper's agent above; *improved* is:",
        "",
        f"{_recipe_text(b['config'])}. It learned from {fmt(training['env_steps'])} "
        f"environment steps in {fmt(training['episodes'])} episodes"
        + (f" (the faithful agent: {fmt(faithful_steps)} states)." if faithful_steps else "."),
        "",
    ]
    if "value_planner" in b:
        value = b["value_planner"]
        lines += [
            f"*Value planner* is the recipe it replaces: {_recipe_text(value['config'])}; "
            f"it learned from {fmt(value['training']['env_steps'])} environment steps.",
            "",
        ]
    lines += _table(("measure", "paper", "faithful", *names), _beyond_balancing_rows(b))
    lines += _table(
        (
            "measure",
            "faithful imprinted",
            "faithful raw goal",
            *names,
            f"within {fmt_value(TILT_TOLERANCE)}",
        ),
        _beyond_tilt_rows(results),
    )
    lines += _table(
        ("measure", "faithful imprinted", "faithful raw goal", *names),
        _beyond_tilted_rows(results),
    )
    if b["ablation"]:
        cap = fmt(b["balancing"]["max_steps"])
        rows = [
            (
                "improved (the recipe)",
                fmt_percent(b["balancing"]["success_rate"]),
                fmt(b["balancing"]["mean_steps"]),
                fmt(b["balancing"]["cart_exits"]),
                fmt(training["env_steps"]),
            )
        ]
        rows += [
            (
                r["name"],
                fmt_percent(r["balancing_success_rate"]),
                fmt(r["balancing_mean_steps"]),
                fmt(r["cart_exits"]),
                fmt(r["env_steps"]),
            )
            for r in b["ablation"]
        ]
        lines += [
            f"Ablation: the recipe with one ingredient taken out (or put in) at a time, each "
            f"trained anew on the same seed, balancing at {cap} steps:",
            "",
        ]
        lines += _table(
            (
                "variant",
                f"reach {cap} steps",
                "mean steps",
                "cart left the track",
                "environment steps",
            ),
            rows,
        )
    return lines + figs.embed("fig_beyond")


def _versions(results: dict[str, Any]) -> list[str]:
    versions = results.get("versions", {})
    rows = [(k, str(v)) for k, v in versions.items()]
    return ["## Versions", "", *_table(("component", "version"), rows)]


def _timings(results: dict[str, Any]) -> list[str]:
    timings = dict(results.get("timings", {}))
    if not timings:
        return ["## Wall time", "", "Not recorded.", ""]
    total = timings.pop("total", None)
    if total is None:
        total = sum(timings.values())
    rows = [
        (phase, fmt(float(seconds)), f"{100 * seconds / total:.1f} %" if total else "")
        for phase, seconds in timings.items()
    ]
    rows.append(("**total**", f"**{fmt(float(total))}**", "100 %"))
    lines = ["## Wall time", "", *_table(("phase", "seconds", "share"), rows)]
    if total and sum(timings.values()) > 1.05 * total:
        lines += [
            "The phases overlap: the Q-learning baseline and the beyond section ran in worker "
            "processes beside the paper's training and experiments (`--workers`), so their "
            "seconds (each part's own, the beyond section's summed over its parts) add up to "
            "more than the wall time.",
            "",
        ]
    return lines


def render_report(results: dict[str, Any], figure_files: list[Path]) -> str:
    """The Markdown report. ``figure_files`` are linked as given when relative,
    by file name when absolute (the report sits beside them)."""
    figs = _Figures(figure_files)
    lines = _header(results)
    lines += _what_was_run(results)
    for key, heading, section in (
        ("training", "## Training", _training),
        ("intuitive_physics", "## Intuitive physics (Fig 2)", _intuitive_physics),
        ("virtual_episodes", "## Virtual episodes (Fig 3)", _virtual_episodes),
        ("rmse_theta", "## Prediction error (Table 1)", _rmse),
        ("balancing", "## Balancing (Fig 4a, b)", _balancing),
        ("controlled_tilt", "## Controlled tilt (Fig 4, 5a)", _controlled_tilt),
        ("tilted_balancing", "## Tilted balancing (Fig 4c, d, 5b)", _tilted_balancing),
        ("qlearning", "## Tabular Q-learning baseline", lambda r, _: _qlearning(r)),
        ("beyond", "## Beyond the paper: the improved agent", _beyond),
    ):
        lines += [heading, ""]
        if key in results:
            lines += section(results, figs)
        else:
            # `sapsom evaluate --experiments ...` runs a subset.
            lines += ["Not run (not in the results).", ""]
    others = figs.unused()
    if others:
        lines += ["## Other figures", ""]
        for stem in others:
            lines += figs.embed(stem)
    lines += _versions(results)
    lines += _timings(results)
    return "\n".join(lines).rstrip() + "\n"


def write_report(results: dict[str, Any], out_dir: Path, figure_files: list[Path]) -> Path:
    """Writes ``out_dir/report.md`` with the figures linked relative to ``out_dir``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    relative = [Path(os.path.relpath(Path(f).resolve(), out_dir.resolve())) for f in figure_files]
    path = out_dir / "report.md"
    path.write_text(render_report(results, relative), encoding="utf-8")
    return path
