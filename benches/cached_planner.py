"""Training cost with a planner in use, beside training without one.

A 16 x 16 model learns 100 random CartPole episodes, then, timed in one run:
50 more episodes with no planner compiled, 50 after a decision by the
paper's search planner, 50 after a decision by the value planner (the next-unit
table and the learned chain are then compiled). Prints microseconds per step.

    .venv/bin/python benches/cached_planner.py
"""

from __future__ import annotations

import time

import numpy as np
from sapsom_rs import Goal, SapSom
from sapsom_rs.env import make_environment, random_episode

EPISODES = 50


def episodes(n: int, seed: int) -> list[tuple[np.ndarray, np.ndarray]]:
    env, rng = make_environment("native", seed=seed), np.random.default_rng(seed)
    return [(e.states, e.actions) for e in (random_episode(env, rng) for _ in range(n))]


def per_step(model: SapSom, batch: list[tuple[np.ndarray, np.ndarray]]) -> float:
    start = time.perf_counter()
    steps = 0
    for states, actions in batch:
        model.train_episode(states, actions)
        steps += len(actions)
    return (time.perf_counter() - start) / steps * 1e6


def main() -> None:
    data = episodes(100 + 3 * EPISODES, seed=0)
    model = SapSom(rows=16, cols=16, seed=0)
    for states, actions in data[:100]:
        model.train_episode(states, actions)
    goal, state = Goal((0.0,) * 4, (0.0, 0.0, 1.0, 1.0)), np.zeros(4, np.float32)
    batches = [data[100 + k * EPISODES : 100 + (k + 1) * EPISODES] for k in range(3)]
    rows = [("no planner", per_step(model, batches[0]))]
    model.act(state, goal)
    rows.append(("the search planner in use", per_step(model, batches[1])))
    model.act(state, goal, planner="value")
    rows.append(("the value planner in use", per_step(model, batches[2])))
    print("| training | us per step | ratio |")
    print("|---|---|---|")
    for name, us in rows:
        print(f"| {name} | {us:.1f} | {us / rows[0][1]:.2f} |")


if __name__ == "__main__":
    main()
