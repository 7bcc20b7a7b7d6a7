"""Decisions on the continuous model from Python, beside the value planner's.

Trains the model-predictive recipe (and, for the value planner, the recipe it
replaces) on one seed of the native CartPole, then times, in one run:
compiling each planner for the balance goal, one ``Planner.act`` and
``Planner.act_batch`` over 10,000 states (per state). Prints a Markdown table.

    .venv/bin/python benches/model_control.py --seed 0
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from functools import partial
from typing import Any

import numpy as np
from sapsom_rs import Goal, SapSom
from sapsom_rs.recipes import MODEL_PREDICTIVE, VALUE_PLANNER, Recipe, train_agent


def best_of(fn: Callable[[], object], repeats: int, number: int) -> float:
    """Seconds per call: the best of ``repeats`` timings of ``number`` calls."""
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(number):
            fn()
        best = min(best, (time.perf_counter() - start) / number)
    return best


def compile_both(model: SapSom, goals: list[Goal], settings: dict[str, Any]) -> None:
    """Compiles the two goals (the model keeps the last: each one compiles)."""
    for goal in goals:
        model.planner(goal, **settings)


def rows(recipe: Recipe, seed: int, states: np.ndarray) -> list[tuple[str, float, float, float]]:
    agent = train_agent(recipe, seed=seed, backend="native", progress=False)
    # Distinct goals (the cart's target 1 um apart), so that every request compiles.
    goals = [
        agent.planned(Goal((k * 1e-6, 0.0, 0.0, 0.0), recipe.balance_precision, imprint=False))
        for k in range(2)
    ]
    goal = goals[0]
    plannings = [recipe.planning.as_dict()]
    if recipe.model_based:
        plannings.append({"planner": "mpc"})
    out = []
    model = agent.model
    for settings in plannings:
        compile_s = best_of(partial(compile_both, model, goals, settings), 5, 3) / 2
        planner = model.planner(goal, **settings)
        act_s = best_of(partial(planner.act, states[0]), 5, 200)
        batch = states if settings["planner"] != "mpc" else states[:200]
        batch_s = best_of(partial(planner.act_batch, batch), 3, 1) / len(batch)
        out.append((f"{recipe.name}: {settings['planner']}", compile_s, act_s, batch_s))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    states = (rng.uniform(-0.05, 0.05, size=(10_000, 4))).astype(np.float32)
    print("| planner | compile (ms) | one act (us) | act_batch per state (us) |")
    print("|---|---|---|---|")
    for recipe in (MODEL_PREDICTIVE, VALUE_PLANNER):
        for name, compile_s, act_s, batch_s in rows(recipe, args.seed, states):
            print(f"| {name} | {compile_s * 1e3:.3f} | {act_s * 1e6:.2f} | {batch_s * 1e6:.3f} |")


if __name__ == "__main__":
    main()
