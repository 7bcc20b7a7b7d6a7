"""The paper reproduction: train with the paper's schedule, run every
experiment, and write ``results.json``, ``report.md`` and the figures.

``results.json`` holds, besides the keys below, everything the figures are
drawn from, so ``sapsom plot`` can redraw them without rerunning:

- ``seed``, ``backend``, ``quick``, ``versions``, ``timings`` (seconds per phase);
- ``training``: ``episodes_pretrain``, ``episodes_train``, ``steps``,
  ``quantization_error``, ``topographic_error`` and per-episode curves;
- ``intuitive_physics``, ``virtual_episodes`` (Fig 2, 3), predicted by mode,
  and the same under ``..._local_linear``, predicted by the local linear
  readout (:data:`BEST_READOUT`);
- ``rmse_theta``: ``mode``, ``expectation``, ``displacement``,
  ``local_linear``, ``displacement_density``, ``local_linear_density``,
  ``persistence``, ``linear_baseline``, ``quantization`` (7 floats each) and
  ``counts`` (Table 1); ``rmse_state``: every component's RMSE at horizon 1
  and 7 per predictor (``rmse``) and what the linear baseline was fitted on
  (``baseline_data``);
- ``balancing``: ``episodes``, ``success_rate``, ``mean_steps``, ... (Fig 4a, b);
- ``controlled_tilt``: a list of rows (``goal_theta_dot``,
  ``final_theta_dot_mean``, ``final_theta_dot_std``, ``action_excess_mean``,
  ``steps_mean``); ``controlled_tilt_details``: the fast goal and traces
  (Fig 4, 5a); the same for the raw goal under ``..._raw_goal``;
- ``tilted_balancing``: a list of rows (``goal_theta``, ``mean_tilt_mean``,
  ``mean_tilt_std``, ``steps_mean``) and ``tilted_balancing_details`` (Fig 4c,
  d, 5b); the same for the raw goal;
- ``qlearning``: ``episodes``, ``last1000_success_rate``, ``last1000_mean_steps``;
- ``beyond``: the improved recipe beside the faithful agent, with its
  ablation (see :mod:`sapsom_rs.paper.beyond`).
"""

from __future__ import annotations

import importlib.util
import json
import math
import multiprocessing
import os
import platform
import time
from collections.abc import Callable, Iterator
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from sapsom_rs import __version__
from sapsom_rs._core import EpisodeStats, SapSomError
from sapsom_rs.agent import SapSomAgent
from sapsom_rs.baselines import QLearningConfig, run_qlearning
from sapsom_rs.env import Backend, ReadoutName, make_environment, random_episode, seeds_for
from sapsom_rs.paper import beyond
from sapsom_rs.paper.experiments import (
    balancing,
    controlled_tilt,
    intuitive_physics,
    prediction_error,
    tilted_balancing,
    virtual_episodes,
)
from sapsom_rs.recipes import MODEL_PREDICTIVE, PAPER, VALUE_PLANNER, train_agent


@dataclass(frozen=True)
class ReproduceConfig:
    """Budgets and protocols; the defaults are the paper's."""

    seed: int = 0
    backend: Backend = "gymnasium"
    quick: bool = False
    rows: int = 16
    cols: int = 16
    pretrain_episodes: int = 1000
    train_episodes: int = 3000
    #: States of fresh random episodes on which the trained map's quality is measured.
    quality_episodes: int = 100
    intuitive_physics: intuitive_physics.IntuitivePhysicsConfig = field(
        default_factory=intuitive_physics.IntuitivePhysicsConfig
    )
    virtual_episodes: virtual_episodes.VirtualEpisodesConfig = field(
        default_factory=virtual_episodes.VirtualEpisodesConfig
    )
    prediction_error: prediction_error.PredictionErrorConfig = field(
        default_factory=prediction_error.PredictionErrorConfig
    )
    balancing: balancing.BalancingConfig = field(default_factory=balancing.BalancingConfig)
    controlled_tilt: controlled_tilt.ControlledTiltConfig = field(
        default_factory=controlled_tilt.ControlledTiltConfig
    )
    tilted_balancing: tilted_balancing.TiltedBalancingConfig = field(
        default_factory=tilted_balancing.TiltedBalancingConfig
    )
    qlearning: QLearningConfig = field(default_factory=QLearningConfig)
    beyond: beyond.BeyondConfig = field(default_factory=beyond.BeyondConfig)

    @classmethod
    def quick_config(cls, seed: int = 0, backend: Backend = "gymnasium") -> ReproduceConfig:
        """Every budget shrunk, for tests and demos (a few seconds)."""
        return cls(
            seed=seed,
            backend=backend,
            quick=True,
            rows=8,
            cols=8,
            pretrain_episodes=40,
            train_episodes=120,
            quality_episodes=10,
            intuitive_physics=intuitive_physics.IntuitivePhysicsConfig(episodes=2),
            virtual_episodes=virtual_episodes.VirtualEpisodesConfig(random_sequences=2),
            prediction_error=prediction_error.PredictionErrorConfig(starts=20),
            balancing=balancing.BalancingConfig(episodes=10),
            controlled_tilt=controlled_tilt.ControlledTiltConfig(
                theta_dot_goals=(0.0, 0.5, 1.0, 2.0), runs=3, fast_runs=2, traces=2
            ),
            tilted_balancing=tilted_balancing.TiltedBalancingConfig(
                theta_goals=(-0.1, 0.0, 0.15), runs=3, traces=2
            ),
            qlearning=replace(QLearningConfig(), episodes=300, score_last=100),
            beyond=beyond.BeyondConfig(
                recipe=replace(MODEL_PREDICTIVE, rows=8, cols=8),
                value_planner=replace(VALUE_PLANNER, rows=8, cols=8).scaled(
                    pretrain_episodes=40, train_episodes=120
                ),
                balancing=balancing.BalancingConfig(episodes=10, max_steps=500),
                balancing_long=balancing.BalancingConfig(episodes=4, max_steps=2000),
                controlled_tilt=controlled_tilt.ControlledTiltConfig(
                    theta_dot_goals=(0.5, 1.0), runs=3, fast_runs=2, traces=2
                ),
                tilted_balancing=tilted_balancing.TiltedBalancingConfig(
                    theta_goals=(-0.15, 0.15), runs=3, traces=2
                ),
            ),
        )


def versions() -> dict[str, str]:
    """Versions of everything that shapes the numbers."""
    out = {"sapsom_rs": __version__, "python": platform.python_version()}
    for package in ("numpy", "gymnasium", "matplotlib"):
        try:
            out[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            out[package] = "not installed"
    out["platform"] = platform.platform()
    out["machine"] = platform.machine()
    return out


@contextmanager
def _timed(timings: dict[str, float], phase: str, log: Callable[[str], None]) -> Iterator[None]:
    log(f"{phase} ...")
    start = time.perf_counter()
    yield
    timings[phase] = time.perf_counter() - start
    log(f"{phase}: {timings[phase]:.2f} s")


def train(
    config: ReproduceConfig, progress: bool | None = None
) -> tuple[SapSomAgent, dict[str, Any]]:
    """The paper's schedule: pretraining, then joint learning, random actions."""
    recipe = replace(
        PAPER,
        rows=config.rows,
        cols=config.cols,
        pretrain_episodes=config.pretrain_episodes,
        train_episodes=config.train_episodes,
    )
    curves: dict[str, list[float]] = {"quantization_error": [], "sigma": [], "transition_error": []}

    def record(_: int, stats: EpisodeStats) -> None:
        curves["quantization_error"].append(stats.quantization_error)
        curves["sigma"].append(stats.sigma)
        if not math.isnan(stats.transition_error):
            curves["transition_error"].append(stats.transition_error)

    agent = train_agent(
        recipe, seed=config.seed, backend=config.backend, progress=progress, callback=record
    )
    env = make_environment(config.backend, agent.env_id, config.seed)
    rng = np.random.default_rng(seeds_for(config.seed, "quality-actions", 1)[0])
    seeds = seeds_for(config.seed, "quality", config.quality_episodes)
    held_out = np.vstack([random_episode(env, rng, seed=s).states for s in seeds])
    model = agent.model
    training = {
        "rows": model.rows,
        "cols": model.cols,
        "episodes_pretrain": model.episodes_pretrained,
        "episodes_train": model.episodes_trained,
        "steps": model.steps_trained,
        "transitions": model.transitions_trained,
        "quantization_error": model.quantization_error(held_out),
        "topographic_error": model.topographic_error(held_out),
        "quality_states": len(held_out),
        "sigma_mean": float(np.mean(curves["sigma"][config.pretrain_episodes :])),
        "untrained_columns": int(np.sum(model.next_units() < 0)),
        "curves": curves,
    }
    return agent, training


#: The readout of the Fig 2 and Fig 3 panels beside the paper's (the best of
#: Table 1: ``local_linear``; see README).
BEST_READOUT: ReadoutName = "local_linear"

#: The experiments :func:`evaluate` knows, in the order they run.
EXPERIMENTS = (
    "intuitive_physics",
    "virtual_episodes",
    "prediction_error",
    "balancing",
    "controlled_tilt",
    "tilted_balancing",
)


def evaluate(
    agent: SapSomAgent,
    config: ReproduceConfig,
    *,
    tasks: tuple[str, ...] = EXPERIMENTS,
    timings: dict[str, float] | None = None,
    log: Callable[[str], None] = print,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Runs the chosen experiments on a trained agent (learning is off);
    returns their results (``results.json`` keys) and the extras JSON does
    not hold (rendered frames)."""
    unknown = sorted(set(tasks) - set(EXPERIMENTS))
    if unknown:
        raise SapSomError(f"unknown experiments {unknown}; choose from {EXPERIMENTS}")
    timings = {} if timings is None else timings
    seed = config.seed
    results: dict[str, Any] = {}
    extras: dict[str, Any] = {}
    best = f"_{BEST_READOUT}"
    if "intuitive_physics" in tasks:
        with _timed(timings, "intuitive_physics", log):
            ip = intuitive_physics.run(agent, config.intuitive_physics, seed=seed)
            results["intuitive_physics"] = ip.to_dict()
            ip = intuitive_physics.run(
                agent, config.intuitive_physics, seed=seed, readout=BEST_READOUT
            )
            results["intuitive_physics" + best] = ip.to_dict()
    if "virtual_episodes" in tasks:
        with _timed(timings, "virtual_episodes", log):
            ve = virtual_episodes.run(agent, config.virtual_episodes, seed=seed)
            results["virtual_episodes"] = ve.to_dict()
            extras["frames"] = ve.frames
            no_frames = replace(config.virtual_episodes, render=False)
            ve = virtual_episodes.run(agent, no_frames, seed=seed, readout=BEST_READOUT)
            results["virtual_episodes" + best] = ve.to_dict()
    if "prediction_error" in tasks:
        with _timed(timings, "prediction_error", log):
            pe = prediction_error.run(agent, config.prediction_error, seed=seed)
            results["rmse_theta"] = pe.to_dict()
            results["rmse_state"] = pe.state_dict()
    if "balancing" in tasks:
        with _timed(timings, "balancing", log):
            results["balancing"] = balancing.run(agent, config.balancing, seed=seed).to_dict()
    for suffix, imprint in (("", True), ("_raw_goal", False)):
        if "controlled_tilt" in tasks:
            tilt_config = replace(config.controlled_tilt, imprint=imprint)
            with _timed(timings, "controlled_tilt" + suffix, log):
                tilt = controlled_tilt.run(agent, tilt_config, seed=seed).to_dict()
                results["controlled_tilt" + suffix] = tilt.pop("rows")
                results[f"controlled_tilt{suffix}_details"] = tilt
        if "tilted_balancing" in tasks:
            tilted_config = replace(config.tilted_balancing, imprint=imprint)
            with _timed(timings, "tilted_balancing" + suffix, log):
                tilted = tilted_balancing.run(agent, tilted_config, seed=seed).to_dict()
                results["tilted_balancing" + suffix] = tilted.pop("rows")
                results[f"tilted_balancing{suffix}_details"] = tilted
    return results, extras


def _qlearning(config: ReproduceConfig) -> dict[str, Any]:
    """The Q-learning baseline's result."""
    return run_qlearning(config.qlearning, seed=config.seed, backend=config.backend).to_dict()


def _beyond_part(config: ReproduceConfig, part: str) -> Any:
    """One part of the beyond section, silently (a worker's task)."""
    return beyond.run_part(
        part, config.beyond, seed=config.seed, backend=config.backend, progress=False, log=_quiet
    )


def _quiet(_: str) -> None:
    """A log that says nothing (picklable, unlike a lambda)."""


def _seconds(task: Callable[..., Any], *args: Any) -> tuple[Any, float]:
    """``task(*args)`` and the seconds it took (what a worker returns)."""
    start = time.perf_counter()
    result = task(*args)
    return result, time.perf_counter() - start


def run_all(
    config: ReproduceConfig,
    *,
    log: Callable[[str], None] = print,
    progress: bool | None = None,
    workers: int | None = None,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Trains with the paper's schedule and runs every experiment and the
    Q-learning baseline; returns ``results`` (as written to ``results.json``)
    and the extras JSON does not hold (``frames``, the trained ``model``).

    With ``workers`` > 1 (default: one per CPU) the parts that depend on the
    seed alone (the Q-learning baseline and each part of the beyond section,
    which train their own agents) run in that many worker processes while
    this one trains the paper's agent and runs its experiments; the results
    are those of ``workers=1``, which runs everything here, in order. Their
    ``timings`` are each part's own seconds (the beyond section's summed over
    its parts); ``total`` is the wall time."""
    if workers is None:
        workers = os.cpu_count() or 1
    if workers < 1:
        raise SapSomError(f"workers must be >= 1, got {workers}")
    timings: dict[str, float] = {}
    results: dict[str, Any] = {
        "seed": config.seed,
        "backend": config.backend,
        "quick": config.quick,
        "versions": versions(),
        "timings": timings,
    }
    wall = time.perf_counter()
    if workers == 1:
        agent, extras = _paper(config, results, timings, log, progress)
        with _timed(timings, "qlearning", log):
            results["qlearning"] = _qlearning(config)
        with _timed(timings, "beyond", log):
            results["beyond"] = beyond.run(
                agent,
                config.beyond,
                seed=config.seed,
                backend=config.backend,
                progress=progress,
                log=log,
            )
    else:
        agent, extras = _parallel(config, results, timings, log, progress, workers)
    timings["total"] = time.perf_counter() - wall
    extras["model"] = agent.model
    return results, extras


def _paper(
    config: ReproduceConfig,
    results: dict[str, Any],
    timings: dict[str, float],
    log: Callable[[str], None],
    progress: bool | None,
) -> tuple[SapSomAgent, dict[str, Any]]:
    """Trains the paper's agent and runs its experiments into ``results``."""
    with _timed(timings, "training", log):
        agent, results["training"] = train(config, progress)
    measured, extras = evaluate(agent, config, timings=timings, log=log)
    results.update(measured)
    return agent, extras


def _parallel(
    config: ReproduceConfig,
    results: dict[str, Any],
    timings: dict[str, float],
    log: Callable[[str], None],
    progress: bool | None,
    workers: int,
) -> tuple[SapSomAgent, dict[str, Any]]:
    """:func:`run_all`'s parts in ``workers`` processes beside this one's."""
    names = [f"beyond.{part}" for part in beyond.parts(config.beyond)]
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
        futures: dict[str, Future[tuple[Any, float]]] = {
            name: pool.submit(_seconds, _beyond_part, config, name.split(".", 1)[1])
            for name in names
        }
        futures["qlearning"] = pool.submit(_seconds, _qlearning, config)
        log(f"in {workers} worker processes: {', '.join(futures)} ...")
        agent, extras = _paper(config, results, timings, log, progress)
        done: dict[str, tuple[Any, float]] = {}
        for future in as_completed(futures.values()):
            name = next(n for n, f in futures.items() if f is future)
            done[name] = future.result()
            log(f"{name}: {done[name][1]:.2f} s")
    results["qlearning"], timings["qlearning"] = done["qlearning"]
    log("beyond: the faithful agent ...")
    start = time.perf_counter()
    parts = {name.split(".", 1)[1]: done[name][0] for name in names}
    results["beyond"] = beyond.assemble(parts, agent, config.beyond, seed=config.seed)
    timings["beyond"] = sum(done[name][1] for name in names) + time.perf_counter() - start
    return agent, extras


def write_results(results: dict[str, Any], out: Path) -> Path:
    """``out/results.json``, written atomically."""
    out.mkdir(parents=True, exist_ok=True)
    path = out / "results.json"
    temporary = out / ".results.json.tmp"
    temporary.write_text(json.dumps(results, indent=1, allow_nan=True) + "\n")
    temporary.replace(path)
    return path


def write_outputs(
    results: dict[str, Any],
    extras: dict[str, Any],
    out: Path,
    *,
    log: Callable[[str], None] = print,
) -> list[Path]:
    """Writes ``results.json``, the rendered frames (``frames.npz``), the
    trained model (``model.safetensors``), the figures and ``report.md`` into
    ``out``; returns the paths written."""
    written = [write_results(results, out)]
    frames = extras.get("frames")
    if frames is not None:
        np.savez_compressed(out / "frames.npz", **frames)
        written.append(out / "frames.npz")
    model = extras.get("model")
    if model is not None:
        model.save(out / "model.safetensors")
        written.append(out / "model.safetensors")
    return written + write_figures_and_report(results, frames, out, log=log)


def write_figures_and_report(
    results: dict[str, Any],
    frames: dict[str, Any] | None,
    out: Path,
    *,
    log: Callable[[str], None] = print,
) -> list[Path]:
    """One PNG per figure and ``report.md`` from ``results``. Figures need
    matplotlib (the ``plots`` extra); without it the report says so."""
    out.mkdir(parents=True, exist_ok=True)
    figure_files: list[Path] = []
    if importlib.util.find_spec("matplotlib") is None:
        log("matplotlib is not installed (pip install 'sapsom_rs[plots]'): no figures")
    else:
        from sapsom_rs.paper.plots import save_figures

        figure_files = save_figures(results, out, frames=frames)
    from sapsom_rs.paper.report import write_report

    return [*figure_files, write_report(results, out, figure_files)]


def load_results(path: Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """A ``results.json`` and, when saved beside it, its rendered frames."""
    try:
        results: dict[str, Any] = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise SapSomError(f"{path} is not a results.json ({e})") from e
    frames_path = path.with_name("frames.npz")
    extras: dict[str, Any] = {}
    if frames_path.exists():
        with np.load(frames_path) as f:
            extras["frames"] = {k: f[k] for k in f.files}
    return results, extras


def training_summary(training: dict[str, Any]) -> str:
    """One line on the trained map."""
    return (
        f"trained {training['episodes_pretrain']} + {training['episodes_train']} episodes "
        f"({training['steps']} states): quantization error {training['quantization_error']:.4f}, "
        f"topographic error {training['topographic_error']:.3f}"
    )


def summary(results: dict[str, Any]) -> str:
    """The headline numbers beside the paper's, as plain text (``report.md``
    has them all)."""
    from sapsom_rs.paper.report import ANCHORS

    a = ANCHORS

    lines = []
    if "training" in results:
        lines.append(training_summary(results["training"]))
    if "rmse_theta" in results:
        ours = " ".join(f"{v:.4f}" for v in results["rmse_theta"]["mode"])
        paper = " ".join(f"{v:.4f}" for v in a.rmse_paper)
        lines.append(f"theta RMSE, horizons 1..7, by mode: {ours} (paper {paper})")
    if "balancing" in results:
        b = results["balancing"]
        lines.append(
            f"balancing: {b['success_rate']:.0%} of {b['episodes']} reach {b['max_steps']} steps, "
            f"mean {b['mean_steps']:.1f} (paper {a.balancing_paper_success:.0%}, "
            f"{a.balancing_paper_steps:.0f})"
        )
    if "controlled_tilt" in results:
        pairs = ", ".join(
            f"{r['goal_theta_dot']:g}->{r['final_theta_dot_mean']:.2f}"
            for r in results["controlled_tilt"]
            if 0.25 <= r["goal_theta_dot"] <= 1.5
        )
        lines.append(f"controlled tilt, goal -> final theta_dot: {pairs}")
    if "tilted_balancing" in results:
        pairs = ", ".join(
            f"{r['goal_theta']:g}->{r['mean_tilt_mean']:.3f}"
            for r in results["tilted_balancing"]
            if r["goal_theta"] in (-0.15, 0.0, 0.15)
        )
        lines.append(f"tilted balancing, goal -> mean tilt: {pairs}")
    if "qlearning" in results:
        q = results["qlearning"]
        lines.append(
            f"Q-learning: {q['last1000_success_rate']:.0%} of the last episodes reach 200, "
            f"mean {q['last1000_mean_steps']:.1f} (paper {a.q_paper_success:.0%}, "
            f"{a.q_paper_steps:.0f})"
        )
    if "timings" in results and "total" in results["timings"]:
        lines.append(f"wall time {results['timings']['total']:.1f} s")
    return "\n".join(lines)
