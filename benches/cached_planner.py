"""Training cost with a planner in use, beside training without one and
beside a numpy step of the same maths.

A 16 x 16 model learns 100 random CartPole episodes, then, timed in one run:
50 more episodes with no planner compiled, 50 after a decision by the
paper's search planner, 50 after a decision by the value planner (the next-unit
table and the learned chain are then compiled), and the pure-numpy reference
(the test oracle, ``tests/numpy_reference.py``, float64) on the last 50 from the
same codebook: once the paper's step alone (SOM and ``T_a``), once with the
continuous readouts' statistics as well (``readouts=True``), which is what the
model's default step (``learn_readouts=True``) computes. Last, a model that
learns no continuous readouts (``learn_readouts=False``, the paper's step) on
the first 50. Prints microseconds per step and the two ratios of a numpy step
to sapsom_rs's step of the same maths. BLAS is pinned to one thread (two
threads make numpy's rank-1 update far slower here).

    .venv/bin/python benches/cached_planner.py
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import time  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402
from compare import load_reference  # noqa: E402  (benches/, beside this file)
from sapsom_rs import Goal, SapSom  # noqa: E402
from sapsom_rs.env import make_environment, random_episode  # noqa: E402

EPISODES = 50


def episodes(n: int, seed: int) -> list[tuple[np.ndarray, np.ndarray]]:
    env, rng = make_environment("native", seed=seed), np.random.default_rng(seed)
    return [(e.states, e.actions) for e in (random_episode(env, rng) for _ in range(n))]


def per_step(model: Any, batch: list[tuple[np.ndarray, np.ndarray]]) -> float:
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
    codebook = model.codebook
    model.act(state, goal, planner="value")
    rows.append(("the value planner in use", per_step(model, batches[2])))
    reference = load_reference().ReferenceSapSom
    rows.append(("numpy, the paper's step", per_step(reference(codebook, 16, 16, 2), batches[2])))
    oracle = reference(codebook, 16, 16, 2, readouts=True)
    rows.append(("numpy, the paper's step and the readouts", per_step(oracle, batches[2])))
    bare = SapSom(rows=16, cols=16, seed=0, learn_readouts=False)
    for states, actions in data[:100]:
        bare.train_episode(states, actions)
    rows.append(("no planner, no continuous readouts", per_step(bare, batches[0])))
    print("| training | us per step | ratio to the first row |")
    print("|---|---|---|")
    for name, us in rows:
        print(f"| {name} | {us:.1f} | {us / rows[0][1]:.2f} |")
    default, search, value, paper_numpy, default_numpy, paper = (us for _, us in rows)
    print(
        f"\nnumpy's step over sapsom_rs's, the same maths: {default_numpy / default:.1f}x "
        f"with the readouts (the default; {default_numpy / search:.1f}x and "
        f"{default_numpy / value:.1f}x with the search and value planners in use), "
        f"{paper_numpy / paper:.1f}x without them (the paper's step)"
    )


if __name__ == "__main__":
    main()
