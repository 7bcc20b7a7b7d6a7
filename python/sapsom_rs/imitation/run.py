"""``sapsom imitate``: learn a model without reward, then track a
demonstration shown once.

:func:`run` learns the model by the task's recipe (the exploration of
``sapsom solve``: no reward, no demonstrator's actions), or takes a saved
one, maps the demonstration's observations to the model's states by the
task's observation map, and compiles them into a :class:`sapsom_rs.Trajectory`
(every ``action_repeat``-th state: one target per decision) with the
precisions chosen (:data:`PRECISIONS`). The trajectory is tracked
(:meth:`sapsom_rs.SapSom.tracker`: time-varying LQR, or the search over the
moving window), after ``practice`` episodes of it learned from where
asked, from ``episodes`` resets, each for the demonstration's
length, and scored against it (:mod:`sapsom_rs.imitation.metrics`).
:func:`write_outputs` writes ``results.json``, ``episodes.npz`` and
``report.md``; :mod:`sapsom_rs.imitation.figures` draws the figure and the
GIF.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from sapsom_rs._core import Goal, SapSomError, Tracker, Trajectory
from sapsom_rs.agent import SapSomAgent
from sapsom_rs.environment import GymnasiumEnvironment
from sapsom_rs.imitation.demo import Demonstration, load
from sapsom_rs.imitation.loop import (
    ALIGNMENTS,
    Alignment,
    Guard,
    Imitation,
    Lead,
    imitate,
    practise,
)
from sapsom_rs.imitation.metrics import score
from sapsom_rs.loops import seeds_for
from sapsom_rs.paper.reproduce import write_results
from sapsom_rs.planning import Planning
from sapsom_rs.tasks.registry import Task, get
from sapsom_rs.tasks.solve import SolveConfig, train

__all__ = [
    "DEFAULTS",
    "LEADS",
    "PRECISIONS",
    "TASK_DEFAULTS",
    "ImitateConfig",
    "Imitated",
    "run",
    "summary",
    "write_outputs",
]

#: Where the trajectory's precisions come from (in the model's state units,
#: the same at every step): ``"spread"``, the inverse spread of each
#: component around the demonstration's smoothed path
#: (:meth:`sapsom_rs.Trajectory.from_demonstration`), scaled so that the
#: largest is 1: a component that moves smoothly is tracked closely, one
#: that jitters loosely; ``"task"``, the task's goal precision (what holding
#: its goal weighs). Numbers, one per state component, are taken as given.
PRECISIONS = ("spread", "task")


#: How the unscored lead-in of a demonstration (its steps before
#: ``score_from``) is made: ``"track"``, tracked like the rest; ``"goal"``, by
#: the task's own planner towards the first scored target (a swing-up from
#: wherever the reset put the pendulum, which a linearisation along the
#: demonstrated swing cannot follow), the tracker taking over there.
LEADS = ("track", "goal")

#: Points per unit of the lead-in's readout or point chain where the task's
#: planner plans on one, and the points a landing's value is read from on a
#: point chain: the swing-up towards one state is not scored, and a lighter
#: chain compiles within a new demonstration's budget. Pendulum's point chain
#: from 16 points a unit and 8 neighbours compiles in about 39 ms (the
#: recipe's 64 points and 16 neighbours: about 370 ms; 16 and 16: 98 ms, its
#: imitations 0.138 rad on the tuning seeds against 0.144 with 8 neighbours
#: and 0.150 with 4, 26 ms).
LEAD_CHAIN_SAMPLES = 16
LEAD_POINT_NEIGHBOURS = 8

#: The settings a run takes where it gives none.
DEFAULTS: dict[str, Any] = {
    "planner": "lqr",
    "precision": "spread",
    "babble": 0,
    "lead": "track",
    "guard": 0.0,
}

#: The settings of a task where they differ from :data:`DEFAULTS`, chosen on
#: seeds 100..109 only:
#:
#: - InvertedPendulum-v5: 6,000 steps of goal babbling toward the
#:   demonstration's states (:func:`babble_toward`): random exploration from
#:   a reset never takes the cart past +-0.17 m, and the model knows nothing
#:   of the far ends of a path;
#: - Pendulum-v1: the swing-up made by the task's own planner (``lead``),
#:   then the search over the moving window with the task's precision: three
#:   torques held two steps each cannot follow a hold between them by a
#:   linearisation. Its rollouts carry a tail of 5 steps (``tail``): a hold
#:   near the largest angle the torques can hold is scored by what they can
#:   do, not by the relaxation's quadratic cost-to-go. A guard of margin 60
#:   (``guard``; :class:`sapsom_rs.imitation.loop.Guard`) lets the task's
#:   planner for the upright goal take a decision over where the search's
#:   would cost it more than that: a hold that is being lost, which the
#:   search's horizon and tail are too short to see. The search's action
#:   cost is 0.02 (``action_cost``; the tracker's default 0.1): a hold at
#:   0.3 rad needs a torque of about 1.5 on average, which at 0.1 costs more
#:   than the angle it misses by leaning towards upright, so the holds sat
#:   about half-way; the guard and the tail catch the falls a cheaper torque
#:   risks.
TASK_DEFAULTS: dict[str, dict[str, Any]] = {
    "InvertedPendulum-v5": {"babble": 6000},
    "Pendulum-v1": {
        "lead": "goal",
        "planner": "mpc",
        "precision": "task",
        "tail": 5,
        "guard": 60.0,
        "action_cost": 0.02,
    },
}


@dataclass(frozen=True)
class ImitateConfig:
    """One ``sapsom imitate`` run (see the module)."""

    env_id: str
    demo: Path
    seed: int = 0
    episodes: int = 20
    model: Path | None = None
    #: The settings below None: the task's (:data:`TASK_DEFAULTS`), else :data:`DEFAULTS`.
    planner: Literal["lqr", "mpc"] | None = None
    alignment: Alignment = "time"
    window: int = 10
    precision: str | tuple[float, ...] | None = None
    horizon: int | None = None
    samples: int | None = None
    #: The search's tail (planner ``"mpc"``; :meth:`sapsom_rs.SapSom.tracker`).
    tail: int | None = None
    discount: float | None = None
    action_cost: float | None = None
    quick: bool = False
    #: Practice episodes of imitation learned from before the scored ones
    #: (:func:`sapsom_rs.imitation.loop.practise`; their steps count as training).
    practice: int = 0
    #: Environment steps of goal babbling toward the demonstration's states
    #: before imitating (:func:`babble_toward`; counted as training).
    babble: int | None = None
    #: One of :data:`LEADS`.
    lead: str | None = None
    #: The margin of a guard by the task's planner for its goal
    #: (:class:`sapsom_rs.imitation.loop.Guard`; discrete trackers); 0: none.
    guard: float | None = None

    def resolved(self) -> ImitateConfig:
        """The config with every unset setting filled in for its task."""
        chosen = {**DEFAULTS, **TASK_DEFAULTS.get(self.env_id, {})}
        unset = {k: v for k, v in chosen.items() if getattr(self, k) is None}
        if (self.planner or chosen["planner"]) != "mpc":
            # A task's tail and action cost are its search's.
            unset.pop("tail", None)
            unset.pop("action_cost", None)
        return replace(self, **unset)

    def __post_init__(self) -> None:
        if self.planner not in (None, "lqr", "mpc"):
            raise SapSomError(f"planner must be 'lqr' or 'mpc', got {self.planner!r}")
        if self.tail is not None and self.planner == "lqr":
            raise SapSomError("tail is the search's (planner 'mpc'), not time-varying LQR's")
        if self.episodes < 1:
            raise SapSomError(f"episodes must be >= 1, got {self.episodes}")
        if self.practice < 0 or (self.babble is not None and self.babble < 0):
            raise SapSomError(
                f"practice and babble must be >= 0, got {self.practice} and {self.babble}"
            )
        if self.alignment not in ALIGNMENTS:
            raise SapSomError(f"alignment must be one of {ALIGNMENTS}, got {self.alignment!r}")
        if self.guard is not None and not (np.isfinite(self.guard) and self.guard >= 0):
            raise SapSomError(f"guard must be a margin >= 0 (0: none), got {self.guard}")
        if self.lead is not None and self.lead not in LEADS:
            raise SapSomError(f"lead must be one of {LEADS}, got {self.lead!r}")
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
    task: Task,
    agent: SapSomAgent,
    demo: Demonstration,
    precision: str | tuple[float, ...] | None,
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


def babble_toward(task: Task, agent: SapSomAgent, trajectory: Trajectory, env_steps: int) -> int:
    """Goal babbling (:meth:`sapsom_rs.agent.SapSomAgent.babble`) for
    ``env_steps`` environment steps, each episode's goal a demonstrated state
    drawn at random with the task's goal precision: exploration directed to
    where the demonstration goes (no reward, no demonstrator's actions). It
    plans with the task's planning, or the LQR planner of discrete actions
    where the task plans continuous ones. Returns the steps taken."""
    targets = trajectory.targets
    precision = list(task.precision)

    def goal(rng: np.random.Generator) -> Goal:
        return Goal(targets[rng.integers(len(targets))], precision, imprint=False)

    planning = task.recipe.planning
    if planning.is_continuous:
        planning = Planning("lqr")
    before = agent.env_steps
    agent.babble(env_steps, goal, planning=planning)
    return agent.env_steps - before


def lead_in(task: Task, agent: SapSomAgent, trajectory: Trajectory, demo: Demonstration) -> Lead:
    """The task's own planner (its recipe's planning, continuous or not)
    towards the first scored target, with the task's goal precision, until
    ``score_from``; a readout or point chain from :data:`LEAD_CHAIN_SAMPLES`
    points per unit (a point chain's landings read from
    :data:`LEAD_POINT_NEIGHBOURS` points)."""
    target = trajectory.targets[demo.score_from // task.action_repeat]
    goal = agent.planned(Goal(target, list(task.precision), imprint=False, at_end=task.at_end))
    planning, model = task.recipe.planning, agent.model
    if planning.is_continuous:
        planner = model.continuous_planner(goal, **planning.continuous_settings(agent.env))
        box = isinstance(agent.env, GymnasiumEnvironment) and agent.env.action_values is not None
        return Lead(planner.act if box else planner.act_discrete, demo.score_from)
    if planning.chain in ("readout", "points"):
        planning = replace(planning, samples=LEAD_CHAIN_SAMPLES)
    if planning.chain == "points":
        planning = replace(planning, neighbours=LEAD_POINT_NEIGHBOURS)
    return Lead(model.planner(goal, planning.spec()).act, demo.score_from)


def guard_line(guard: dict[str, Any]) -> str:
    """The report's words on the guard, or nothing without one."""
    if not guard["margin"]:
        return ""
    return (
        f" Guarded by the task's planner for its goal (margin {guard['margin']:g}, compiled in "
        f"{guard['compile_ms']:.0f} ms): it took over {guard['overridden']} of "
        f"{guard['decisions']} decisions."
    )


def guard_of(task: Task, agent: SapSomAgent, margin: float) -> Guard:
    """The guard of ``margin`` by the task's own planner (its recipe's
    planning, which must decide among the model's actions) for its goal."""
    planning = task.recipe.planning
    if planning.is_continuous:
        raise SapSomError(
            f"a guard needs the task's planner to score the model's actions; {task.env_id}'s "
            "plans continuous ones"
        )
    return Guard(agent.model.planner(agent.planned(task.goal()), planning.spec()), margin)


def compile_tracker(
    task: Task, agent: SapSomAgent, trajectory: Trajectory, config: ImitateConfig
) -> Tracker:
    """The trajectory compiled on the agent's model: by time-varying LQR with
    continuous actions where the environment's action space is a ``Box``
    (the model's readout on ``(u, v)`` learns what any action does: a path
    needs the actions between the explored ones), else with the model's
    discrete actions (and always for the search); the tracker's own
    discount and action cost (:meth:`sapsom_rs.SapSom.tracker`'s defaults)
    unless the run gives them: a goal's action cost weighs its reward's
    torques, tracking weighs the path."""
    env = agent.env
    continuous = (
        config.planner == "lqr"
        and agent.model.action_values is not None
        and isinstance(env, GymnasiumEnvironment)
        and env.action_values is not None
    )
    settings: dict[str, Any] = {
        "planner": config.planner,
        "continuous": continuous,
        "discount": config.discount,
        "action_cost": config.action_cost,
        "horizon": config.horizon,
        "samples": config.samples,
    }
    if config.tail is not None:
        settings["tail"] = config.tail
    if continuous and isinstance(env, GymnasiumEnvironment) and env.action_bounds is not None:
        settings["bounds"] = env.action_bounds
    return agent.model.tracker(trajectory, **settings)


def run(config: ImitateConfig, *, progress: bool | None = None) -> tuple[dict[str, Any], Imitated]:
    """Learns (or loads), compiles, imitates and scores (see the module)."""
    config = config.resolved()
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
    trajectory = trajectory_of(task, agent, demo, config.precision)
    babbled = 0
    if config.babble and config.model is None:
        babbled = babble_toward(task, agent, trajectory, config.babble)
    practised = 0
    if config.practice:
        practised = practise(
            env,
            agent.model,
            lambda: compile_tracker(task, agent, trajectory, config),
            seeds_for(config.seed, "practice", config.practice),
            demo.steps,
            repeat=task.action_repeat,
            alignment=config.alignment,
            window=config.window,
        )
    trained = time.perf_counter()
    tracker = compile_tracker(task, agent, trajectory, config)
    lead = (
        lead_in(task, agent, trajectory, demo)
        if config.lead == "goal" and demo.score_from
        else None
    )
    compiled = time.perf_counter()
    guard = guard_of(task, agent, config.guard) if config.guard else None
    guarded = time.perf_counter()
    seeds = seeds_for(config.seed, "imitation", config.episodes)
    imitation = imitate(
        env,
        tracker,
        seeds,
        demo.steps,
        repeat=task.action_repeat,
        alignment=config.alignment,
        window=config.window,
        lead=lead,
        guard=guard,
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
            "env_steps": agent.env_steps + practised if config.model is None else None,
            "babble_env_steps": babbled,
            "practice_env_steps": practised,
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
            "tail": tracker.tail,
            "targets": len(trajectory),
            "precision": [float(p) for p in trajectory.precisions[0]],
        },
        "tracking": {**tracking, "alignment": config.alignment, "lead": config.lead},
        "guard": {
            "margin": config.guard or None,
            "overridden": imitation.overridden,
            "decisions": imitation.decisions,
            "compile_ms": (guarded - compiled) * 1e3,
        },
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
        f"{results['compile_ms']:.1f} ms, {results['decision_us']:.1f} us per decision."
        + guard_line(results["guard"]),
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
    dim), NaN after an early end; written to a temporary name and renamed),
    ``report.md`` and the model (``model.safetensors``); the paths written."""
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
    imitated.agent.save(out / "model.safetensors")
    written.append(out / "model.safetensors")
    return written
