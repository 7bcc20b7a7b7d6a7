"""What tracking a demonstration costs: compiling it into a tracker (the
trajectory and the backward recursion along it) and one decision, for each
shipped demonstration.

For each demonstration a model learns its task by ``sapsom imitate``'s
recipe (the task's exploration, and the babbling toward the demonstration
where the task has it); the demonstration is then compiled into its
trajectory and tracker ten times (the median is printed; the lead-in's
planner, where a task has one, is timed apart), and decisions are timed over
the demonstrated states at their own steps, from Python, one at a time.

    .venv/bin/python benches/tracking.py
    .venv/bin/python benches/tracking.py --seed 3 --demos cartpole_shuttle
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from sapsom_rs.imitation.demo import load
from sapsom_rs.imitation.run import (
    ImitateConfig,
    babble_toward,
    compile_tracker,
    lead_in,
    trajectory_of,
)
from sapsom_rs.tasks.registry import get
from sapsom_rs.tasks.solve import SolveConfig, train

DEMOS = Path(__file__).resolve().parents[1] / "examples" / "demos"


def median_ms(run: Callable[[], Any], repeats: int = 10) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    return statistics.median(times) * 1e3


def measure(name: str, seed: int) -> str:
    """One table row: the demonstration's tracker, its compile time, the
    lead-in planner's first compile and a decision's time."""
    demo = load(DEMOS / f"{name}.npz")
    assert demo.env_id is not None
    config = ImitateConfig(demo.env_id, DEMOS / f"{name}.npz", seed=seed).resolved()
    task = get(demo.env_id)
    agent = train(task, task.recipe, SolveConfig(task.env_id, seed=seed), False)[0]
    trajectory = trajectory_of(task, agent, demo, config.precision)
    if config.babble:
        babble_toward(task, agent, trajectory, config.babble)

    def compile_all() -> Any:
        path = trajectory_of(task, agent, demo, config.precision)
        return compile_tracker(task, agent, path, config)

    compile_ms = median_ms(compile_all)
    lead = "none"
    if config.lead == "goal" and demo.score_from:
        # The model keeps its last planner: only the first compile is a compile.
        lead = f"{median_ms(lambda: lead_in(task, agent, trajectory, demo), 1):.0f} ms"
    tracker = compile_all()
    start = time.perf_counter()
    for t, u in enumerate(trajectory.targets):
        tracker.act(u, t)
    decision_us = (time.perf_counter() - start) / len(trajectory) * 1e6
    kind = f"{tracker.name}, {'continuous' if tracker.continuous else 'discrete'}"
    return (
        f"| {name} | {kind} | {len(trajectory)} | {compile_ms:.2f} ms | {lead} "
        f"| {decision_us:.1f} us |"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seed", type=int, default=10)
    demos = sorted(p.stem for p in DEMOS.glob("*.npz"))
    parser.add_argument("--demos", nargs="+", default=demos)
    args = parser.parse_args()
    print("| demonstration | tracker | targets | compile (median of 10) | lead-in | decision |")
    print("|---|---|---|---|---|---|")
    for name in args.demos:
        print(measure(name, args.seed))


if __name__ == "__main__":
    main()
