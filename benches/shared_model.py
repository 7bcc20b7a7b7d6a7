"""Readers of one model in parallel against the same reads in series.

Two threads each run ``act_batch`` over 1,000,000 states on one shared 16 x 16
model (the value planner compiled first), then the same four calls run one
after the other on one thread; the best of five runs of each, in one process.

    .venv/bin/python benches/shared_model.py
"""

from __future__ import annotations

import threading
import time

import numpy as np
from sapsom_rs import Goal, SapSom
from sapsom_rs.env import make_environment, random_episode

CALLS_PER_THREAD = 2


def trained() -> SapSom:
    model = SapSom(rows=16, cols=16, seed=0)
    env, rng = make_environment("native", seed=0), np.random.default_rng(0)
    for _ in range(200):
        episode = random_episode(env, rng)
        model.train_episode(episode.states, episode.actions)
    return model


def main() -> None:
    model = trained()
    goal = Goal((0.0,) * 4, (0.0, 0.0, 1.0, 1.0))
    states = np.random.default_rng(1).normal(0.0, 0.05, (1_000_000, 4)).astype(np.float32)
    model.act_batch(states[:10], goal, planner="value")

    def read() -> None:
        for _ in range(CALLS_PER_THREAD):
            model.act_batch(states, goal, planner="value")

    def parallel() -> float:
        threads = [threading.Thread(target=read) for _ in range(2)]
        start = time.perf_counter()
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        return time.perf_counter() - start

    def series() -> float:
        start = time.perf_counter()
        read()
        read()
        return time.perf_counter() - start

    both = min(parallel() for _ in range(5))
    one = min(series() for _ in range(5))
    print("| 4 act_batch calls of 1,000,000 states on one model | seconds |")
    print("|---|---|")
    print(f"| one thread, in series | {one:.3f} |")
    print(f"| two threads, in parallel | {both:.3f} |")
    print(f"| speedup | {one / both:.2f}x |")


if __name__ == "__main__":
    main()
