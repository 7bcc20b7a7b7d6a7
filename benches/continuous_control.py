"""Continuous actions on the readout that takes the action as an input, beside
the discrete planners, on seeds given on the command line.

- CartPole (native): the model-predictive recipe with action values (the force
  of each push, -10 and +10 N), balancing 10,000 steps from five reset seeds per
  training seed, controlled by the recipe's discrete LQR, by continuous LQR and
  by iLQR (each pushing the action nearest the planned force);
- Pendulum-v1 (gymnasium): the task's recipe (torques -2, 0, 2), scored by
  gymnasium's return over five evaluation episodes, by the task's value
  planner, continuous LQR and iLQR (the torque itself).

Prints one Markdown table per environment (mean and range over the seeds) and
the microseconds per decision of each continuous planner.

    .venv/bin/python benches/continuous_control.py --seeds 11-15
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from sapsom_rs import Goal
from sapsom_rs.env import Planning, seeds_for
from sapsom_rs.recipes import MODEL_PREDICTIVE, train_agent
from sapsom_rs.studies.grid import parse_seeds
from sapsom_rs.tasks import get
from sapsom_rs.tasks.solve import evaluate

CARTPOLE_PLANNINGS = {
    "discrete LQR (the recipe's)": Planning("lqr"),
    "continuous LQR": Planning("lqr", continuous=True),
    "iLQR, horizon 10": Planning("ilqr", horizon=10),
}
PENDULUM_PLANNINGS = {
    "continuous LQR": Planning("lqr", continuous=True),
    "iLQR, horizon 30": Planning("ilqr", horizon=30),
}


def timed(episodes: Callable[[], list[Any]]) -> tuple[list[Any], float]:
    """The episodes and the seconds per decision they took."""
    start = time.perf_counter()
    out = episodes()
    steps = sum(len(e.actions) for e in out)
    return out, (time.perf_counter() - start) / max(steps, 1)


def cartpole(seed: int, steps: int) -> dict[str, tuple[float, float, float]]:
    """Per planning: the share of episodes that balance ``steps`` steps, the
    largest |x| reached, and microseconds per decision (Python loop included)."""
    agent = train_agent(
        MODEL_PREDICTIVE, seed=seed, backend="native", progress=False, action_values=[-10, 10]
    )
    # The agent reads the precision in its recognition metric, as the balancing experiment's.
    goal = Goal((0, 0, 0, 0), MODEL_PREDICTIVE.balance_precision, imprint=False)
    starts = seeds_for(seed, "continuous-balance", 5)
    out = {}
    for name, planning in CARTPOLE_PLANNINGS.items():
        episodes, per_step = timed(
            lambda planning=planning: agent.control(
                goal, starts, planning=planning, max_steps=steps
            )
        )
        held = np.mean([e.steps == steps and not e.terminated for e in episodes])
        drift = max(float(np.abs(e.states[:, 0]).max()) for e in episodes)
        out[name] = (float(held), drift, per_step * 1e6)
    return out


def pendulum(seed: int) -> dict[str, tuple[float, float]]:
    """Per planner: the mean return over five evaluation episodes and
    microseconds per decision (environment included)."""
    task = get("Pendulum-v1")
    agent = train_agent(task.recipe, seed=seed, progress=False, env_id=task.env_id,
                        actions=list(task.actions), action_repeat=task.action_repeat)  # fmt: skip
    goal = agent.planned(task.goal())
    seeds = seeds_for(seed, "evaluation", 5)
    planner = agent.model.planner(goal, **agent.planning.as_dict())
    policies: dict[str, Callable[[np.ndarray], Any]] = {"value planner (the task's)": planner.act}
    for name, planning in PENDULUM_PLANNINGS.items():
        continuous = agent.model.continuous_planner(goal, **planning.continuous_settings())
        policies[name] = continuous.act
    out = {}
    for name, policy in policies.items():
        evaluated, per_step = timed(
            lambda policy=policy: evaluate(task, lambda _: policy, seeds).episodes
        )
        returns = [float(e.rewards.sum()) for e in evaluated]
        out[name] = (float(np.mean(returns)), per_step * 1e6)
    return out


def table(title: str, header: list[str], rows: dict[str, list[tuple[float, ...]]]) -> str:
    lines = [f"**{title}**", "", "| planner | " + " | ".join(header) + " |"]
    lines.append("|" + "---|" * (len(header) + 1))
    for name, values in rows.items():
        cells = []
        for column in zip(*values, strict=True):
            column_array = np.asarray(column)
            cells.append(
                f"{column_array.mean():.3g} ({column_array.min():.3g} .. {column_array.max():.3g})"
            )
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", default="11-15", help="training seeds, e.g. 11-15 or 3,7")
    parser.add_argument("--steps", type=int, default=10_000, help="CartPole balancing steps")
    args = parser.parse_args()
    seeds = parse_seeds(args.seeds)
    carts: dict[str, list[tuple[float, ...]]] = {name: [] for name in CARTPOLE_PLANNINGS}
    pends: dict[str, list[tuple[float, ...]]] = {}
    for seed in seeds:
        for name, row in cartpole(seed, args.steps).items():
            carts[name].append(row)
        for name, row in pendulum(seed).items():
            pends.setdefault(name, []).append(row)
        print(f"seed {seed} done", flush=True)
    print()
    print(
        table(
            f"CartPole, balancing {args.steps} steps, seeds {args.seeds} (5 episodes each)",
            ["share held", "largest abs(x) (m)", "us per decision"],
            carts,
        )
    )
    print()
    print(
        table(
            f"Pendulum-v1, seeds {args.seeds} (5 episodes each)",
            ["mean return", "us per decision"],
            pends,
        )
    )


if __name__ == "__main__":
    main()
