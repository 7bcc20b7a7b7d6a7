"""What a value planner on a chain from the readouts costs: compiling it (the
synthesis, the value iteration and, with a local LQR, its region) and one
decision, by map size; and the same for an explorer on that chain
(``SapSom.explorer``: the synthesis and the value iteration of its novelty).

For each map size a model learns Pendulum-v1 by its task's recipe
(exploration only, no reward; the recipe's map size replaced), then the
swing-up goal (or the explorer) is compiled five times each way and the
median is printed;
decisions are timed over 10,000 states drawn from the explored ones, by
``act_batch`` (Rust's loop) and by ``act`` one at a time from Python.

    .venv/bin/python benches/readout_chain.py
    .venv/bin/python benches/readout_chain.py --sizes 16 32 --seed 3
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np
from sapsom_rs import Goal, PlannerSpec, SapSom
from sapsom_rs.recipes import train_agent
from sapsom_rs.tasks import registry

CHAIN = PlannerSpec("value", discount=0.99, chain="readout", hold=2)
HYBRID = PlannerSpec("value", discount=0.99, chain="readout", hold=2, local="lqr")


def compiled(model: SapSom, goal: Goal, spec: PlannerSpec) -> Any:
    """The goal compiled anew for ``spec`` (the kept planner is replaced by a
    search first, so the request is not a cache hit)."""
    model.planner(goal, "search")
    return model.planner(goal, spec)


WAYS: dict[str, Callable[[SapSom, Goal], Any]] = {
    "chain": lambda model, goal: compiled(model, goal, CHAIN),
    "chain + local lqr": lambda model, goal: compiled(model, goal, HYBRID),
    "explorer": lambda model, _: model.explorer(CHAIN),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[16, 24, 32])
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    task = registry.get("Pendulum-v1")
    print(
        "| map | way | points | compile (median of 5) | act_batch per decision | act from Python |"
    )
    print("|---|---|---|---|---|---|")
    for size in args.sizes:
        recipe = replace(task.recipe, rows=size, cols=size)
        agent = train_agent(
            recipe,
            seed=args.seed,
            env_id=task.env_id,
            actions=task.actions,
            action_repeat=task.action_repeat,
            progress=False,
        )
        model, goal = agent.model, agent.planned(task.goal())
        rng = np.random.default_rng(args.seed)
        codebook = model.codebook.reshape(model.n_units, -1)
        states = (
            codebook[rng.integers(model.n_units, size=10_000)]
            + rng.normal(0.0, 0.02, size=(10_000, codebook.shape[1]))
        ).astype(np.float32)
        points = 0
        for name, compile_way in WAYS.items():
            times = []
            for _ in range(5):
                start = time.perf_counter()
                planner = compile_way(model, goal)
                times.append(time.perf_counter() - start)
            start = time.perf_counter()
            planner.act_batch(states)
            batch = (time.perf_counter() - start) / len(states)
            start = time.perf_counter()
            for u in states[:2000]:
                planner.act(u)
            single = (time.perf_counter() - start) / 2000
            # The explorer steps the points of the same chain.
            chain = getattr(planner, "readout_chain", None)
            points = len(chain["point_units"]) if chain is not None else points
            print(
                f"| {size} x {size} | {name} | {points} | {statistics.median(times) * 1e3:.1f} ms "
                f"| {batch * 1e6:.2f} us | {single * 1e6:.2f} us |",
                flush=True,
            )


if __name__ == "__main__":
    main()
