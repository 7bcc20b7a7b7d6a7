"""What a value planner on a chain from the readouts costs: compiling it (the
synthesis, the value iteration and, with a local LQR, its region) and one
decision, by map size; the same for the point chain of 64 points a unit
(Pendulum's recipe), and for an explorer on the readout chain
(``SapSom.explorer``: the synthesis and the value iteration of its novelty).

For each map size a model learns Pendulum-v1 by its task's recipe
(exploration only, no reward; the recipe's map size replaced), then the
swing-up goal (or the explorer) is compiled five times each way and the
median is printed;
decisions are timed over 10,000 states drawn from the explored ones, by
``act_batch`` (Rust's loop) and by ``act`` one at a time from Python.

``--tasks ENV_ID ...`` times instead each task's own recipe (its model
learned as ``sapsom solve`` learns it): the recipe's chain, and the same
chain stepped by each action's own readout (without ``action_input``),
where the recipe reads the density form by the plain local linear one, and
a point chain of more neighbours with 16; with its value iteration's sweeps
and a decision over every explored state.

    .venv/bin/python benches/readout_chain.py
    .venv/bin/python benches/readout_chain.py --sizes 16 32 --seed 3
    .venv/bin/python benches/readout_chain.py --tasks MountainCar-v0 Acrobot-v1 --seed 100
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
from sapsom_rs.tasks.solve import SolveConfig, train

CHAIN = PlannerSpec("value", discount=0.99, chain="readout", hold=2)
HYBRID = PlannerSpec("value", discount=0.99, chain="readout", hold=2, local="lqr")
POINTS = PlannerSpec("value", discount=0.99, chain="points", samples=64)


def compiled(model: SapSom, goal: Goal, spec: PlannerSpec) -> Any:
    """The goal compiled anew for ``spec`` (the kept planner is replaced by a
    search first, so the request is not a cache hit)."""
    model.planner(goal, "search")
    return model.planner(goal, spec)


WAYS: dict[str, Callable[[SapSom, Goal], Any]] = {
    "chain": lambda model, goal: compiled(model, goal, CHAIN),
    "chain + local lqr": lambda model, goal: compiled(model, goal, HYBRID),
    "explorer": lambda model, _: model.explorer(CHAIN),
    "point chain, 64 points a unit": lambda model, goal: compiled(model, goal, POINTS),
}


def median_compile_ms(model: SapSom, goal: Goal, spec: PlannerSpec) -> float:
    """The median of five compiles of ``goal`` for ``spec``, in ms."""
    times = []
    for _ in range(5):
        start = time.perf_counter()
        compiled(model, goal, spec)
        times.append(time.perf_counter() - start)
    return statistics.median(times) * 1e3


def recipe_chains(env_ids: list[str], seed: int) -> None:
    """The ``--tasks`` table (see the module)."""
    print("| task | chain | compile (median of 5) | value iteration sweeps | decision |")
    print("|---|---|---|---|---|")
    for env_id in env_ids:
        task = registry.get(env_id)
        agent, _ = train(task, task.recipe, SolveConfig(env_id, seed=seed), False)
        model, goal, planning = agent.model, agent.planned(task.goal()), agent.planning
        states = np.concatenate([e.states for e in agent.explored]).astype(np.float32)
        variants = {"the recipe's": planning}
        if planning.action_input:
            variants["each action's own readout"] = replace(planning, action_input=None)
        if planning.readout == "local_linear_density":
            variants["not the density form"] = replace(planning, readout=None)
        if planning.chain == "points" and planning.neighbours not in (None, 16):
            variants["16 neighbours"] = replace(planning, neighbours=16)
        for name, variant in variants.items():
            ms = median_compile_ms(model, goal, variant.spec())
            planner = model.planner(goal, variant.spec())
            start = time.perf_counter()
            planner.act_batch(states)
            decision = (time.perf_counter() - start) / len(states)
            print(
                f"| {env_id} | {name} | {ms:.1f} ms | {planner.iterations} "
                f"| {decision * 1e6:.1f} us |",
                flush=True,
            )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[16, 24, 32])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--tasks", nargs="+", help="time these tasks' own recipes instead")
    args = parser.parse_args()
    if args.tasks:
        recipe_chains(args.tasks, args.seed)
        return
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
            on_points = getattr(planner, "point_chain", None)
            if chain is not None:
                points = len(chain["point_units"])
            elif on_points is not None:
                points = len(on_points["values"])
            print(
                f"| {size} x {size} | {name} | {points} | {statistics.median(times) * 1e3:.1f} ms "
                f"| {batch * 1e6:.2f} us | {single * 1e6:.2f} us |",
                flush=True,
            )


if __name__ == "__main__":
    main()
