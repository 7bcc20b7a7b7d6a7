"""``sapsom imitate``: learn a model without reward, then track a
demonstration shown once.

:func:`run` learns the model by the task's recipe (the exploration of
``sapsom solve``: no reward, no demonstrator's actions), or takes a saved
one, maps the demonstration's observations to the model's states by the
task's observation map, and compiles them into a :class:`sapsom_rs.Trajectory`
(every ``action_repeat``-th state: one target per decision) with the
precisions chosen (:data:`PRECISIONS`). The trajectory is tracked
(:meth:`sapsom_rs.SapSom.tracker`: time-varying LQR, or the search over the
moving window) from ``episodes`` resets, each for the demonstration's
length, and scored against it (:mod:`sapsom_rs.imitation.metrics`).
:func:`write_outputs` writes ``results.json``, ``episodes.npz`` and
``report.md``; :mod:`sapsom_rs.imitation.figures` draws the figure and the
GIF.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from sapsom_rs._core import SapSomError, Tracker, Trajectory
from sapsom_rs.agent import SapSomAgent
from sapsom_rs.environment import GymnasiumEnvironment
from sapsom_rs.imitation.demo import Demonstration, load
from sapsom_rs.imitation.loop import ALIGNMENTS, Alignment, Imitation, imitate
from sapsom_rs.imitation.metrics import score
from sapsom_rs.loops import seeds_for
from sapsom_rs.paper.reproduce import write_results
from sapsom_rs.tasks.registry import Task, get
from sapsom_rs.tasks.solve import SolveConfig, train

__all__ = ["PRECISIONS", "ImitateConfig", "Imitated", "run", "summary", "write_outputs"]

#: Where the trajectory's precisions come from (in the model's state units,
#: the same at every step): ``"spread"``, the inverse spread of each
#: component around the demonstration's smoothed path
#: (:meth:`sapsom_rs.Trajectory.from_demonstration`), scaled so that the
#: largest is 1: a component that moves smoothly is tracked closely, one
#: that jitters loosely; ``"task"``, the task's goal precision (what holding
#: its goal weighs). Numbers, one per state component, are taken as given.
PRECISIONS = ("spread", "task")


@dataclass(frozen=True)
class ImitateConfig:
    """One ``sapsom imitate`` run (see the module)."""

    env_id: str
    demo: Path
    seed: int = 0
    episodes: int = 20
    model: Path | None = None
    planner: Literal["lqr", "mpc"] = "lqr"
    alignment: Alignment = "time"
    window: int = 10
    precision: str | tuple[float, ...] = "spread"
    horizon: int | None = None
    samples: int | None = None
    discount: float | None = None
    action_cost: float | None = None
    quick: bool = False

    def __post_init__(self) -> None:
        if self.episodes < 1:
            raise SapSomError(f"episodes must be >= 1, got {self.episodes}")
        if self.alignment not in ALIGNMENTS:
            raise SapSomError(f"alignment must be one of {ALIGNMENTS}, got {self.alignment!r}")
        if isinstance(self.precision, str) and self.precision not in PRECISIONS:
            raise SapSomError(
                f"precision must be one of {PRECISIONS} or numbers, got {self.precision!r}"
            )


@dataclass
class Imitated:
    """What a run leaves for the figures (not written as JSON)."""

    task: Task
    demo: Demonstration
    agent: SapSomAgent
    imitation: Imitation
    trajectory: Trajectory


def model_states(task: Task, observations: npt.NDArray[np.float64]) -> npt.NDArray[np.float32]:
    """The model's state of each observation, by the task's observation map
    (each with the state of the one before, as an episode maps them)."""
    if task.observation is None:
        return observations.astype(np.float32)
    states: list[npt.NDArray[np.float32]] = []
    for obs in observations.astype(np.float32):
        previous = states[-1] if states else None
        states.append(np.asarray(task.observation(obs, previous), dtype=np.float32))
    return np.asarray(states)


def trajectory_of(
    task: Task, agent: SapSomAgent, demo: Demonstration, precision: str | tuple[float, ...]
) -> Trajectory:
    """The demonstration's trajectory goal for the agent's model: one target
    per decision (every ``action_repeat``-th mapped state) with the
    precisions ``precision`` names (:data:`PRECISIONS`), in the state's own
    units: the tracker's costs are on the readout's linearisation, not in the
    recognition metric."""
    states = model_states(task, demo.observations)[:: task.action_repeat]
    if len(states) < 2:
        raise SapSomError(
            f"the demonstration's {demo.steps} steps are fewer than one decision "
            f"({task.action_repeat} steps)"
        )
    if precision == "task":
        pi = np.asarray(task.precision, dtype=np.float64)
    elif precision == "spread":
        spread = Trajectory.from_demonstration(states, max_precision=1e6).precisions[0]
        pi = spread / spread.max()
    else:
        pi = np.asarray(precision, dtype=np.float64)
        if pi.shape != (states.shape[1],):
            raise SapSomError(
                f"precision needs {states.shape[1]} numbers (the model's state), got {len(pi)}"
            )
    return Trajectory(states, pi)


def _agent(task: Task, config: ImitateConfig, progress: bool | None) -> SapSomAgent:
    if config.model is None:
        recipe = task.quick_recipe() if config.quick else task.recipe
        solve = SolveConfig(task.env_id, seed=config.seed, quick=config.quick)
        return train(task, recipe, solve, progress)[0]
    return SapSomAgent.load(
        config.model,
        env_id=task.env_id,
        progress=progress,
        actions=task.actions,
        action_repeat=task.action_repeat,
        observation=task.observation,
    )


def compile_tracker(
    task: Task, agent: SapSomAgent, trajectory: Trajectory, config: ImitateConfig
) -> Tracker:
    """The trajectory compiled on the agent's model: continuous actions where
    the task's recipe plans them on a ``Box`` action space, with the recipe's
    discount and action cost unless the run gives its own."""
    planning, env = task.recipe.planning, agent.env
    continuous = (
        planning.is_continuous
        and isinstance(env, GymnasiumEnvironment)
        and env.action_values is not None
    )
    settings: dict[str, Any] = {
        "planner": config.planner,
        "continuous": continuous,
        "discount": config.discount or planning.discount,
        "action_cost": config.action_cost or planning.action_cost,
        "horizon": config.horizon,
        "samples": config.samples,
    }
    if continuous and isinstance(env, GymnasiumEnvironment) and env.action_bounds is not None:
        settings["bounds"] = env.action_bounds
    return agent.model.tracker(trajectory, **settings)


def run(config: ImitateConfig, *, progress: bool | None = None) -> tuple[dict[str, Any], Imitated]:
    """Learns (or loads), compiles, imitates and scores (see the module)."""
    task = get(config.env_id)
    demo = load(config.demo)
    env = GymnasiumEnvironment(
        task.env_id,
        actions=task.actions,
        max_steps=demo.episode_steps,
        observation=task.observation,
    )
    demo.check_for(task.env_id, env.observation_given.size)
    started = time.perf_counter()
    agent = _agent(task, config, progress)
    trained = time.perf_counter()
    trajectory = trajectory_of(task, agent, demo, config.precision)
    tracker = compile_tracker(task, agent, trajectory, config)
    compiled = time.perf_counter()
    seeds = seeds_for(config.seed, "imitation", config.episodes)
    imitation = imitate(
        env,
        tracker,
        seeds,
        demo.steps,
        repeat=task.action_repeat,
        alignment=config.alignment,
        window=config.window,
    )
    finished = time.perf_counter()
    env.close()
    tracking = score(task.env_id, demo.observations, imitation.observations, demo.score_from)
    results = {
        "env_id": task.env_id,
        "seed": config.seed,
        "demo": {
            "path": str(config.demo),
            "steps": demo.steps,
            "score_from": demo.score_from,
            "description": demo.description,
        },
        "config": {k: str(v) if isinstance(v, Path) else v for k, v in asdict(config).items()},
        "training": {
            "env_steps": agent.env_steps if config.model is None else None,
            "model": str(config.model) if config.model is not None else None,
            "wall_s": trained - started,
        },
        "tracker": {
            "planner": tracker.name,
            "continuous": tracker.continuous,
            "discount": tracker.discount,
            "action_cost": tracker.action_cost,
            "horizon": tracker.horizon,
            "samples": tracker.samples,
            "targets": len(trajectory),
            "precision": [float(p) for p in trajectory.precisions[0]],
        },
        "tracking": {**tracking, "alignment": config.alignment},
        "reset_seeds": seeds,
        "compile_ms": (compiled - trained) * 1e3,
        "decision_us": imitation.decision_s / max(imitation.decisions, 1) * 1e6,
        "wall_s": finished - started,
    }
    return results, Imitated(task, demo, agent, imitation, trajectory)


def summary(results: dict[str, Any]) -> str:
    """One line: the score, the survival, the steps learned from and the time."""
    tracking, steps = results["tracking"], results["training"]["env_steps"]
    learned = f"from {steps:,} environment steps" if steps is not None else "on a saved model"
    return (
        f"{results['env_id']}: {tracking['metric']} RMSE {tracking['rmse']:.4f} "
        f"{tracking['unit']}, survival {tracking['survival']:.2f} over "
        f"{tracking['episodes']} episodes, {learned}, {results['wall_s']:.1f} s"
    )


def report(results: dict[str, Any]) -> str:
    """``report.md``: the demonstration, the model, the tracker and the scores."""
    tracking, tracker, training = results["tracking"], results["tracker"], results["training"]
    demo = results["demo"]
    steps = training["env_steps"]
    lines = [
        f"# Imitation of {results['env_id']}, seed {results['seed']}",
        "",
        f"Demonstration: `{demo['path']}`, {demo['steps']} steps"
        + (f" ({demo['description']})" if demo["description"] else "")
        + f"; scored from step {demo['score_from']}.",
        "",
        "Model: "
        + (
            f"learned by the task's recipe from {steps:,} environment steps (no reward, "
            "no demonstrator's actions)"
            if steps is not None
            else f"loaded from `{training['model']}`"
        )
        + f", {training['wall_s']:.1f} s.",
        "",
        f"Tracker: {tracker['planner']} ({'continuous' if tracker['continuous'] else 'discrete'}"
        f" actions), discount {tracker['discount']}, action cost {tracker['action_cost']}, "
        f"{tracker['targets']} targets, alignment {tracking['alignment']}; compiled in "
        f"{results['compile_ms']:.1f} ms, {results['decision_us']:.1f} us per decision.",
        "",
        "| metric | value |",
        "|---|---|",
        f"| {tracking['metric']} RMSE ({tracking['unit'] or 'observation units'}) "
        f"| {tracking['rmse']:.4f} |",
        f"| survival (episodes lasting the demonstration) | {tracking['survival']:.2f} |",
        f"| episodes | {tracking['episodes']} |",
        "",
        "RMSE per observation component: "
        + ", ".join(f"{v:.4f}" for v in tracking["rmse_per_component"])
        + ".",
        "",
    ]
    return "\n".join(lines)


def write_outputs(results: dict[str, Any], imitated: Imitated, out: Path) -> list[Path]:
    """``results.json`` (atomically), ``episodes.npz`` (observations (N, T + 1,
    dim), NaN after an early end; written to a temporary name and renamed)
    and ``report.md``; the paths written."""
    written = [write_results(results, out)]
    episodes = out / "episodes.npz"
    temporary = out / ".episodes.tmp.npz"
    np.savez_compressed(
        temporary,
        observations=imitated.imitation.observations,
        reset_seeds=np.asarray(results["reset_seeds"], dtype=np.int64),
    )
    temporary.replace(episodes)
    written.append(episodes)
    written.append(out / "report.md")
    written[-1].write_text(report(results))
    return written
