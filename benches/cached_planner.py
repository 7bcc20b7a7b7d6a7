"""Training cost with a planner in use, beside training without one and
beside a numpy step of the same maths.

Two 16 x 16 models learn 100 random CartPole episodes: the default one
(``learn_readouts=True``: the SOM, ``T_a`` and the continuous readouts'
statistics) and the paper's (``learn_readouts=False``: the SOM and ``T_a``).
Then each learns 50 more episodes three ways from copies of that state (the
model file): with no planner compiled, after a decision by the paper's search
planner, and after one by the value planner (the next-unit table and the
learned chain are then compiled, and learning marks what it changes). A
pure-numpy reference (the test oracle, ``tests/numpy_reference.py``,
float64) of the same maths learns the same 50 episodes from the same
codebook: ``readouts=True`` beside the default model, the paper's step beside
the paper's.

A model's 50 episodes take about 7 ms, short enough for one time slice of
another job to double them, against about a second for numpy's. So each of
the three ways runs on five copies, in turn, one round of the three before
each fifth of the reference's run, and the median of its copies is its
figure: every ratio printed compares runs interleaved within a few seconds.

Prints microseconds per training step, the cost of each planner against no
planner, and numpy's step over sapsom_rs's. BLAS is pinned to one thread
(two threads make numpy's rank-1 update far slower here).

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

PRETRAIN, EPISODES, COPIES = 100, 50, 5
#: The planner each way compiles before it learns (None: none).
WAYS: tuple[tuple[str, dict[str, str] | None], ...] = (
    ("no planner", None),
    ("search planner in use", {}),
    ("value planner in use", {"planner": "value"}),
)


def episodes(n: int, seed: int) -> list[tuple[np.ndarray, np.ndarray]]:
    env, rng = make_environment("native", seed=seed), np.random.default_rng(seed)
    return [(e.states, e.actions) for e in (random_episode(env, rng) for _ in range(n))]


def seconds(learner: Any, batch: list[tuple[np.ndarray, np.ndarray]]) -> float:
    """The wall time of ``learner`` learning ``batch``."""
    start = time.perf_counter()
    for states, actions in batch:
        learner.train_episode(states, actions)
    return time.perf_counter() - start


def side_by_side(
    model: SapSom, reference: Any, batch: list[tuple[np.ndarray, np.ndarray]]
) -> tuple[dict[str, float], float]:
    """Microseconds per step of each of :data:`WAYS` (the median over
    :data:`COPIES` copies of ``model``) and of ``reference`` on ``batch``,
    a round of the ways before each fifth of the reference's run."""
    goal, state = Goal((0.0,) * 4, (0.0, 0.0, 1.0, 1.0)), np.zeros(4, np.float32)
    ours: dict[str, list[float]] = {way: [] for way, _ in WAYS}
    theirs = 0.0
    part = -(-len(batch) // COPIES)
    for r in range(COPIES):
        for way, planner in WAYS:
            copy = SapSom.from_bytes(model.to_bytes())
            if planner is not None:
                copy.act(state, goal, **planner)
            ours[way].append(seconds(copy, batch))
        theirs += seconds(reference, batch[r * part : (r + 1) * part])
    steps = sum(len(actions) for _, actions in batch) / 1e6
    return {way: float(np.median(t)) / steps for way, t in ours.items()}, theirs / steps


def main() -> None:
    data = episodes(PRETRAIN + EPISODES, seed=0)
    reference = load_reference().ReferenceSapSom
    header = ["model"]
    for k, (way, _) in enumerate(WAYS):
        header += [f"{way}, us a step"] + ([f"{way} / none"] if k else [])
    header += ["numpy, the same maths, us a step"] + [f"numpy / {way}" for way, _ in WAYS]
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header))
    for name, readouts in (
        ("default (readouts learning)", True),
        ("the paper's (no readouts)", False),
    ):
        model = SapSom(rows=16, cols=16, seed=0, learn_readouts=readouts)
        for states, actions in data[:PRETRAIN]:
            model.train_episode(states, actions)
        oracle = reference(model.codebook, 16, 16, 2, readouts=readouts)
        ours, theirs = side_by_side(model, oracle, data[PRETRAIN:])
        none = ours[WAYS[0][0]]
        cells = [name]
        for k, us in enumerate(ours.values()):
            cells += [f"{us:.1f}"] + ([f"{us / none:.2f}x"] if k else [])
        cells += [f"{theirs:.1f}"] + [f"**{theirs / us:.1f}x**" for us in ours.values()]
        print("| " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
