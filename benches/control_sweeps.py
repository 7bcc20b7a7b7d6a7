"""The tuning sweeps behind the improved recipe (IMPROVED), on tuning seeds only.

Each sweep trains an agent per (setting, seed) with the paper's schedule on
the native CartPole and scores balancing at 500 and 2000 steps (100 episodes,
the value planner on raw goals unless the sweep varies it), in a process pool:

- ``metric``: x and x_dot recognition weights x discounts x goal precision on x, x_dot;
- ``size``: map sizes 16 .. 24 with the recipe's weights;
- ``online``: learning during control, with and without the map learning;
- ``curiosity``: the base recipe with a share of curious exploring actions;
- ``mirror``: the base recipe with and without CartPole's mirror symmetry;
- ``goal-metric``: the improved recipe with goal precisions in raw units or in
  the metric, scored on balancing, tilted balancing and controlled tilt.

The "base recipe" is the improved one as it stood when these sweeps chose its
last two ingredients: no mirror, goal precision in raw units.

    python benches/control_sweeps.py metric --seeds 100-109 --out metric.jsonl
    python benches/control_sweeps.py size --seeds 100-109 --out size.jsonl
    python benches/control_sweeps.py online --seeds 100-104 --out online.jsonl
    python benches/control_sweeps.py curiosity --seeds 100-109 --out curiosity.jsonl
    python benches/control_sweeps.py mirror --seeds 100-109 --out mirror.jsonl
    python benches/control_sweeps.py goal-metric --seeds 100-109 --out goal_metric.jsonl

Prints the mean and minimum over seeds per setting. Tune on these seeds, then
measure the chosen recipe once on others (``control_seeds.py``).
"""

from __future__ import annotations

import argparse
import itertools
import json
from collections import defaultdict
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from control_seeds import seeds
from sapsom_rs import ControlResult, Goal, SapSom
from sapsom_rs.agent import SapSomAgent
from sapsom_rs.env import CARTPOLE_MIRROR
from sapsom_rs.recipes import IMPROVED, train_agent

WEIGHTS = (1e-4, 1e-4, 100.0, 1.0)
EVAL_SEEDS = list(range(1000, 1100))
BASE = replace(IMPROVED, symmetry=None, goals_in_metric=False)


def scores(run: ControlResult, cap: int) -> dict[str, float]:
    steps = run.steps
    final_x = np.array([run.states[i, s, 0] for i, s in enumerate(steps)])
    return {
        "s500": float(np.mean(steps >= min(500, cap))),
        f"s{cap}": float(np.mean(steps >= cap)),
        "exits": int(np.sum((np.abs(final_x) > 2.4 - 1e-5) & run.terminated)),
    }


def trained(seed: int, size: int = 16, weights: tuple[float, ...] = WEIGHTS) -> SapSomAgent:
    agent = SapSomAgent(
        rows=size,
        cols=size,
        seed=seed,
        backend="native",
        progress=False,
        recognition_weights=list(weights),
    )
    return agent.pretrain(1000).learn(3000)


def metric_job(args: tuple[int, float, float]) -> list[dict[str, Any]]:
    seed, wx, wxd = args
    model = trained(seed, weights=(wx, wxd, 100.0, 1.0)).model
    out = []
    for discount, precision in itertools.product(
        (0.95, 0.98), ((0, 0), (0, 0.5), (0.1, 0.5), (0, 2))
    ):
        goal = Goal([0, 0, 0, 0], [*precision, 1, 1], imprint=False)
        run = model.control_cartpole(
            goal, EVAL_SEEDS, planner="value", discount=discount, max_steps=2000
        )
        setting = {"weights": [wx, wxd], "discount": discount, "precision": list(precision)}
        out.append({"seed": seed, "setting": setting, **scores(run, 2000)})
    return out


def size_job(args: tuple[int, int]) -> list[dict[str, Any]]:
    seed, size = args
    model = trained(seed, size=size).model
    goal = Goal([0, 0, 0, 0], [0, 0, 1, 1], imprint=False)
    run = model.control_cartpole(goal, EVAL_SEEDS, planner="value", max_steps=2000)
    return [{"seed": seed, "setting": {"size": size}, **scores(run, 2000)}]


def online_job(args: tuple[int]) -> list[dict[str, Any]]:
    (seed,) = args
    model = trained(seed).model
    goal = Goal([0, 0, 0, 0], [0, 0, 1, 1], imprint=False)
    out = []
    offline = model.control_cartpole(goal, EVAL_SEEDS, planner="value", max_steps=500)
    out.append({"seed": seed, "setting": {"learning": "off"}, **scores(offline, 500)})
    for learn_map in (True, False):
        learner = SapSom(
            seed=seed, recognition_weights=list(WEIGHTS), som_learning_rate=0.05 if learn_map else 0
        )
        learner.codebook, learner.transitions = model.codebook, model.transitions
        run = learner.control_cartpole_online(goal, EVAL_SEEDS, planner="value", max_steps=500)
        setting = {"learning": "map and transitions" if learn_map else "transitions only"}
        out.append({"seed": seed, "setting": setting, **scores(run, 500)})
    return out


def recipe_job(args: tuple[int, str, Any]) -> list[dict[str, Any]]:
    """The base recipe with one field changed."""
    seed, field, value = args
    agent = train_agent(replace(BASE, **{field: value}), seed=seed, backend="native")
    goal = Goal([0, 0, 0, 0], [0, 0, 1, 1], imprint=False)
    run = agent.model.control_cartpole(goal, EVAL_SEEDS, planner="value", max_steps=2000)
    setting = {field: value is not None if field == "symmetry" else value}
    return [{"seed": seed, "setting": setting, **scores(run, 2000), "env_steps": agent.env_steps}]


def goal_metric_job(args: tuple[int, bool]) -> list[dict[str, Any]]:
    seed, in_metric = args
    agent = train_agent(replace(IMPROVED, goals_in_metric=in_metric), seed=seed, backend="native")
    value = {"planning": IMPROVED.planning}
    balance = Goal([0, 0, 0, 0], [0, 0, 1, 1], imprint=False)
    episodes = agent.control(balance, EVAL_SEEDS, max_steps=2000, **value)
    row: dict[str, Any] = {
        "seed": seed,
        "setting": {"goals_in_metric": in_metric},
        "s500": float(np.mean([e.steps >= 500 for e in episodes])),
        "s2000": float(np.mean([e.steps >= 2000 for e in episodes])),
        "exits": 0,
    }
    for theta in (-0.15, 0.15):
        goal = Goal([0, 0, theta, 0], [0, 0, 1, 1], imprint=False)
        runs = agent.control(goal, list(range(2000, 2020)), max_steps=200, **value)
        tilts = [float(np.mean(e.states[50:101, 2])) for e in runs if e.steps >= 50]
        row[f"tilt{theta:+g}"] = float(np.mean(tilts)) if tilts else float("nan")
        row[f"tilt{theta:+g}_steps"] = float(np.mean([e.steps for e in runs]))
    for theta_dot in (0.25, 0.5, 1.0, 1.5, 2.0):
        goal = Goal([0, 0, 0.2, theta_dot], [0, 0, 1, 1], imprint=False)
        runs = agent.control(goal, list(range(3000, 3020)), max_steps=200, **value)
        row[f"final{theta_dot:g}"] = float(np.mean([e.states[-1, 3] for e in runs]))
    return [row]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "sweep", choices=("metric", "size", "online", "curiosity", "mirror", "goal-metric")
    )
    parser.add_argument("--seeds", type=seeds, default=seeds("100-109"))
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    jobs: list[Any]
    if args.sweep == "metric":
        grid = itertools.product((1e-4, 0.01, 0.1), (1e-4, 0.01, 0.1, 0.3, 1.0))
        jobs, run = [(s, wx, wxd) for wx, wxd in grid for s in args.seeds], metric_job
    elif args.sweep == "size":
        jobs, run = [(s, n) for n in (16, 18, 20, 22, 24) for s in args.seeds], size_job
    elif args.sweep == "online":
        jobs, run = [(s,) for s in args.seeds], online_job
    elif args.sweep == "curiosity":
        grid = (0.0, 0.25, 0.5, 1.0)
        jobs, run = [(s, "curiosity", c) for c in grid for s in args.seeds], recipe_job
    elif args.sweep == "mirror":
        mirrors = (None, CARTPOLE_MIRROR)
        jobs, run = [(s, "symmetry", m) for m in mirrors for s in args.seeds], recipe_job
    else:
        jobs, run = [(s, m) for m in (False, True) for s in args.seeds], goal_metric_job
    rows = []
    with ProcessPoolExecutor(args.workers) as pool, args.out.open("w") as out:
        for result in pool.map(run, jobs):
            for row in result:
                out.write(json.dumps(row) + "\n")
                rows.append(row)
    by_setting: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for row in rows:
        by_setting[json.dumps(row["setting"])].append(row)
    for setting, group in by_setting.items():
        cells = []
        for key in sorted({k for r in group for k in r if k not in ("seed", "setting", "exits")}):
            v = np.array([r[key] for r in group], dtype=float)
            cells.append(f"{key} {np.nanmean(v):.2f} (min {np.nanmin(v):.2f})")
        print(setting, f"{len(group)} seeds", *cells, "exits", sum(r["exits"] for r in group))


if __name__ == "__main__":
    main()
