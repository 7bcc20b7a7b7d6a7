"""Does ``gymnasium.vector`` speed up exploration? Random-action steps per
second on a classic-control task: the agent's own loop (one environment,
:func:`sapsom_rs.env.random_episode`) against gymnasium's ``SyncVectorEnv``
and ``AsyncVectorEnv`` (sub-environments seeded ``seed + i``), measured in
one run.

    python benches/vector_exploration.py [--env MountainCar-v0] [--steps 100000]
"""

from __future__ import annotations

import argparse
import time

import gymnasium
import numpy as np
from sapsom_rs.env import GymnasiumEnvironment, random_episode


def own_loop(env_id: str, steps: int) -> float:
    env = GymnasiumEnvironment(env_id)
    rng = np.random.default_rng(0)
    n = env.n_actions
    start, done = time.perf_counter(), 0
    while done < steps:
        done += random_episode(env, rng, n_actions=n, max_steps=200, seed=done or 0).steps
    return done / (time.perf_counter() - start)


def vector(env_id: str, steps: int, count: int, asynchronous: bool) -> float:
    make = gymnasium.vector.AsyncVectorEnv if asynchronous else gymnasium.vector.SyncVectorEnv
    envs = make([lambda: gymnasium.make(env_id, max_episode_steps=200)] * count)
    envs.reset(seed=list(range(count)))
    rng = np.random.default_rng(0)
    n = int(envs.single_action_space.n)
    start = time.perf_counter()
    for _ in range(steps // count):
        envs.step(rng.integers(n, size=count))
    rate = (steps // count) * count / (time.perf_counter() - start)
    envs.close()
    return rate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="MountainCar-v0")
    parser.add_argument("--steps", type=int, default=100_000)
    args = parser.parse_args()
    rows = [("own loop, 1 environment", own_loop(args.env, args.steps))]
    for count in (2, 8):
        rows.append((f"SyncVectorEnv x {count}", vector(args.env, args.steps, count, False)))
        rows.append((f"AsyncVectorEnv x {count}", vector(args.env, args.steps, count, True)))
    base = rows[0][1]
    print(f"{args.env}, {args.steps} random steps")
    for name, rate in rows:
        print(f"{name:28s} {rate:10.0f} steps/s  {rate / base:5.2f}x")


if __name__ == "__main__":
    main()
