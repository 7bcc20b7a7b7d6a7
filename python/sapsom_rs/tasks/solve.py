"""``sapsom solve``: train a SapSom agent for a task, evaluate it, compare it.

:func:`run` trains an agent by the task's recipe (no reward: random or held
exploration, the map and the transition matrices), compiles the task's goal
once, and evaluates 100 episodes (by default) on the environment with its
time limit, scoring each by the task's success test and the environment's
own return (summed for comparison only). Beside it, on the same evaluation
resets: a random policy, and tabular Q-learning (:mod:`sapsom_rs.tasks.tabular`)
trained on the environment's reward for as many environment steps as the
agent explored. :func:`write_outputs` writes ``results.json``, ``report.md``
(with the reward-trained agents of rl-baselines3-zoo beside ours) and the
model; :mod:`sapsom_rs.tasks.figures` draws the figures and an animated GIF
of one evaluated episode, real beside imagined.

One seed fixes a run: the agent's training, the evaluation resets (derived
with :func:`sapsom_rs.env.seeds_for`), the random policy and Q-learning.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from sapsom_rs._core import ContinuousPlanner, EpisodeStats, Goal, Planner, SapSomError
from sapsom_rs.agent import SapSomAgent
from sapsom_rs.env import BACKENDS, Backend, Episode, rollout, seeds_for
from sapsom_rs.paper.reproduce import write_results
from sapsom_rs.recipes import Recipe, train_agent
from sapsom_rs.tasks.export import describe, export_policy
from sapsom_rs.tasks.registry import Task, get
from sapsom_rs.tasks.tabular import QTable, learn_q

__all__ = ["SolveConfig", "Solved", "evaluate", "run", "summary", "train", "write_outputs"]

#: A policy: observation -> model action (or, for a Box action space, the action itself).
Policy = Callable[[npt.NDArray[np.float32]], int | npt.NDArray[np.float64]]


@dataclass(frozen=True)
class SolveConfig:
    """One ``sapsom solve`` run: the task's environment id, the seed, the
    number of evaluation episodes (None: the task's
    :attr:`~sapsom_rs.tasks.Task.evaluation_episodes`), the exploration
    backend (``native`` is CartPole's Rust simulator; evaluation is on
    gymnasium either way) and whether to use the task's quick budgets."""

    env_id: str
    seed: int = 0
    episodes: int | None = None
    backend: Backend = "gymnasium"
    quick: bool = False

    def __post_init__(self) -> None:
        if self.episodes is not None and self.episodes < 1:
            raise SapSomError(f"episodes must be >= 1, got {self.episodes}")
        if self.backend not in BACKENDS:
            raise SapSomError(f"backend must be one of {BACKENDS}, got {self.backend!r}")


@dataclass
class Evaluated:
    """Evaluation episodes of one policy, the environment steps and the goal
    of each."""

    episodes: list[Episode]
    env_steps: list[int]
    goals: list[Goal]

    def scores(self, task: Task) -> dict[str, Any]:
        """``episodes``, ``success_rate``, ``mean_steps``, ``mean_return`` (and
        its standard deviation)."""
        returns = [
            float(np.sum(e.rewards)) if e.rewards is not None else 0.0 for e in self.episodes
        ]
        return {
            "episodes": len(self.episodes),
            "success_rate": float(np.mean([task.success(e) for e in self.episodes])),
            "mean_steps": float(np.mean(self.env_steps)),
            "mean_return": float(np.mean(returns)),
            "std_return": float(np.std(returns)),
        }


@dataclass
class Solved:
    """What a run leaves for the figures and the GIF (not written as JSON)."""

    task: Task
    agent: SapSomAgent
    sapsom: Evaluated
    random: Evaluated
    qtable: QTable
    training_curve: list[dict[str, float]] = field(default_factory=list)


def evaluate(task: Task, policy_for: Callable[[Goal], Policy], seeds: Sequence[int]) -> Evaluated:
    """One episode per reset seed on the task's environment with its time
    limit (``task.max_steps`` environment steps), by ``policy_for(goal)`` for
    the episode's goal: called once for a task of one goal, per episode for a
    task whose environment draws it (:attr:`Task.goal_of`)."""
    env = task.environment(max_steps=task.max_steps)
    episodes, steps, goals = [], [], []
    policy: Policy | None = None
    for s in seeds:
        first = env.reset(int(s))
        if task.goal_of is not None or policy is None:
            goal = task.goal(env.observation_given, first)
            policy = policy_for(goal)
        episodes.append(rollout(env, first, policy, task.max_steps))
        steps.append(env.steps)
        goals.append(goal)
    return Evaluated(episodes, steps, goals)


def _decision_time(
    decide_all: Callable[[npt.NDArray[np.float32]], Any], evaluated: Evaluated
) -> float:
    """Microseconds per decision over the states the evaluation visited, all
    decided by ``decide_all`` (no environment in the loop)."""
    states = np.vstack([e.states for e in evaluated.episodes])
    start = time.perf_counter()
    decide_all(states)
    return (time.perf_counter() - start) / len(states) * 1e6


def train(
    task: Task, recipe: Recipe, config: SolveConfig, progress: bool | None
) -> tuple[SapSomAgent, list[dict[str, float]]]:
    """An agent trained for ``task`` by ``recipe`` (no reward), with its
    practice episodes where the recipe has them, and its learning curve."""
    curve: list[dict[str, float]] = []

    def record(_: int, stats: EpisodeStats) -> None:
        curve.append(stats.as_dict())

    agent = train_agent(
        recipe,
        seed=config.seed,
        backend=config.backend,
        progress=progress,
        callback=record,
        env_id=task.env_id,
        actions=task.actions,
        action_repeat=task.action_repeat,
        observation=task.observation,
        **task.model_options(),
    )
    if recipe.practice_episodes:
        if task.goal_of is not None:
            raise SapSomError(f"{task.env_id} draws its goal each episode: it cannot practise one")
        seeds = seeds_for(config.seed, "practice", recipe.practice_episodes)
        agent.control(task.goal(), seeds, max_steps=recipe.practice_steps, learn=True)
    return agent, curve


def run(
    config: SolveConfig,
    *,
    task: Task | None = None,
    log: Callable[[str], None] = lambda _: None,
    progress: bool | None = None,
) -> tuple[dict[str, Any], Solved]:
    """Trains, evaluates and compares (see the module); ``task`` defaults to
    the one registered for ``config.env_id``."""
    task = task or get(config.env_id)
    recipe = task.quick_recipe() if config.quick else task.recipe
    started = time.perf_counter()
    agent, curve = train(task, recipe, config, progress)
    trained = time.perf_counter()
    log(f"trained on {agent.env_steps} environment steps in {trained - started:.1f} s")
    episodes = task.evaluation_episodes if config.episodes is None else config.episodes
    seeds = seeds_for(config.seed, "evaluation", episodes)
    model, planning = agent.model, agent.planning
    if planning.is_continuous:
        settings = planning.continuous_settings(agent.env)
        box = model.action_values is not None and task.actions is not None
        planners: list[ContinuousPlanner] = []

        def continuous(goal: Goal) -> Policy:
            planners.append(model.continuous_planner(agent.planned(goal), **settings))
            return planners[-1].act if box else planners[-1].act_discrete

        ours = evaluate(task, continuous, seeds)
        last = planners[-1]
        decision_us = _decision_time(lambda states: [last.act(u) for u in states], ours)
    elif planning.rest_pool is not None:
        holds: list[Policy] = []

        def held(goal: Goal) -> Policy:
            holds.append(agent.decider(goal))
            return holds[-1]

        ours = evaluate(task, held, seeds)
        last_hold = holds[-1]
        decision_us = _decision_time(lambda states: [last_hold(u) for u in states], ours)
    else:
        tables: list[Planner] = []

        def table(goal: Goal) -> Policy:
            tables.append(model.planner(agent.planned(goal), planning.spec()))
            return tables[-1].act

        ours = evaluate(task, table, seeds)
        decision_us = _decision_time(tables[-1].act_batch, ours)
    rng = np.random.default_rng([config.seed, 1])
    n_actions = model.n_actions

    def random_action(_: npt.NDArray[np.float32]) -> int:
        return int(rng.integers(n_actions))

    random = evaluate(task, lambda _: random_action, seeds)
    explored = np.vstack([e.states for e in agent.explored])
    qtable = learn_q(
        task.environment(max_steps=task.max_steps),
        agent.env_steps,
        low=explored.min(axis=0),
        high=explored.max(axis=0),
        seed=config.seed,
    )
    tabular = evaluate(task, lambda _: qtable.act, seeds)
    finished = time.perf_counter()
    results = {
        "env_id": task.env_id,
        "seed": config.seed,
        "quick": config.quick,
        "backend": config.backend,
        "task": {
            "description": task.description,
            "observation": list(task.component_names()),
            "target": list(task.target),
            # the environment draws the target each episode (Task.goal_of): `target` unused
            "target_per_episode": task.goal_of is not None,
            "precision": list(task.precision),
            "at_end": task.at_end,
            "max_steps": task.max_steps,
            "actions": None if task.actions is None else list(task.actions),
            "action_repeat": task.action_repeat,
            "recipe": recipe.to_dict(),
            "target_return": task.target_return,
            "target_success": task.target_success,
        },
        "training": {
            "env_steps": agent.env_steps,
            # environment episodes: pretraining's, joint learning's and practice's
            # (replays are not)
            "episodes": recipe.pretrain_episodes + len(agent.explored) + recipe.practice_episodes,
            "learning_passes": len(curve),
            "wall_s": trained - started,
            "scale": agent.scale if agent.scale != "auto" else None,
        },
        "evaluation": ours.scores(task),
        "baselines": {
            "random": random.scores(task),
            "q_learning": {
                **tabular.scores(task),
                "env_steps": agent.env_steps,
                "bins": qtable.bins,
            },
        },
        "references": [asdict(r) for r in task.references],
        "wall_s": finished - started,
        "decision_us": decision_us,
    }
    return results, Solved(task, agent, ours, random, qtable, curve)


def summary(results: dict[str, Any]) -> str:
    """A few lines for the terminal."""
    ev = results["evaluation"]
    lines = [
        f"{results['env_id']} seed {results['seed']}: success {ev['success_rate']:.2f}, "
        f"mean return {ev['mean_return']:.1f}, mean steps {ev['mean_steps']:.1f} "
        f"({ev['episodes']} episodes; {results['training']['env_steps']} environment steps "
        f"of learning, {results['wall_s']:.1f} s; {results['decision_us']:.1f} us per decision)"
    ]
    for name, b in results["baselines"].items():
        lines.append(
            f"  {name}: success {b['success_rate']:.2f}, mean return {b['mean_return']:.1f}"
        )
    return "\n".join(lines)


def report(results: dict[str, Any]) -> str:
    """``report.md``: the evaluation, the baselines and the zoo's figures."""
    task, ev, training = results["task"], results["evaluation"], results["training"]
    rows = [
        ("SapSom (no reward)", ev, training["env_steps"]),
        ("random policy", results["baselines"]["random"], 0),
        ("tabular Q-learning (reward)", results["baselines"]["q_learning"], training["env_steps"]),
    ]
    drawn = task.get("target_per_episode", False)
    goal = ", ".join(
        f"{name} {'drawn each episode' if drawn else f'{target:g}'} (precision {precision:g})"
        for name, target, precision in zip(
            task["observation"], task["target"], task["precision"], strict=True
        )
    )
    out = [
        f"# sapsom solve {results['env_id']} (seed {results['seed']})",
        "",
        f"Task: {task['description']}. Goal: {goal}; evaluation capped at "
        f"{task['max_steps']} environment steps"
        + (f"; actions {task['actions']}" if task["actions"] else "")
        + (f"; each action held {task['action_repeat']} steps" if task["action_repeat"] > 1 else "")
        + ".",
        "",
        f"Training: {training['env_steps']} environment steps, {training['episodes']} "
        f"episodes, {training['wall_s']:.1f} s; the whole run {results['wall_s']:.1f} s"
        + (" (quick budgets)" if results["quick"] else "")
        + f"; a decision takes {results['decision_us']:.1f} us (batched, on the states "
        "the evaluation visited).",
        "",
        "| agent | episodes | success | mean steps | mean return (std) | env steps of learning |",
        "|---|---|---|---|---|---|",
    ]
    for name, s, steps in rows:
        out.append(
            f"| {name} | {s['episodes']} | {s['success_rate']:.2f} | {s['mean_steps']:.1f} | "
            f"{s['mean_return']:.1f} ({s['std_return']:.1f}) | {steps} |"
        )
    for r in results["references"]:
        spread = f" (+- {r['std_return']:.1f})" if r["std_return"] is not None else ""
        out.append(
            f"| {r['agent']} ({r['source']}) | | | | {r['mean_return']:.1f}{spread} | "
            f"{r['env_steps']} |"
        )
    targets = []
    if task["target_return"] is not None:
        met = ev["mean_return"] >= task["target_return"]
        targets.append(f"mean return >= {task['target_return']:g}: {'met' if met else 'not met'}")
    if task["target_success"] is not None:
        met = ev["success_rate"] >= task["target_success"]
        targets.append(f"success >= {task['target_success']:g}: {'met' if met else 'not met'}")
    if targets:
        out += ["", "Targets: " + "; ".join(targets) + "."]
    if "policy" in results:
        out += ["", describe(results["policy"])]
    out += [
        "",
        "The SapSom agent never sees a reward: its return is summed only to compare it. "
        "The zoo's agents are trained on the reward (their figures are published, not run here).",
        "",
    ]
    return "\n".join(out)


def write_outputs(results: dict[str, Any], solved: Solved | None, out: Path) -> list[Path]:
    """Writes ``results.json`` (atomically), ``report.md`` and the trained
    model (``model.safetensors``) into ``out``; returns the paths written
    (:func:`sapsom_rs.tasks.figures.save_all` draws the figures)."""
    if solved is not None:
        results["policy"] = export_policy(solved.task, solved.agent, out)
    written = [write_results(results, out), out / "report.md"]
    written[1].write_text(report(results))
    if solved is not None:
        solved.agent.save(out / "model.safetensors")
        written.append(out / "model.safetensors")
    return written
