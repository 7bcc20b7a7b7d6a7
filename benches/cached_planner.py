"""Training cost with a planner in use, beside training without one and
beside a numpy step of the same maths.

Two 16 x 16 models learn 100 random CartPole episodes: the default one
(``learn_readouts=True``: the SOM, ``T_a`` and the continuous readouts'
statistics) and the paper's (``learn_readouts=False``: the SOM and ``T_a``).
Two pure-numpy references (the test oracle, ``tests/numpy_reference.py``,
float64) start from their codebooks and compute the same maths:
``readouts=True`` beside the default model, the paper's step beside the
paper's. Then three phases of 50 more episodes each: no planner compiled,
then after a decision by the paper's search planner, then after one by the
value planner (the next-unit table and the learned chain are then compiled
and kept current by learning).

In each phase a model's 50 episodes take about 7 ms, short enough for one
time slice of another job to double them, against about a second for
numpy's: so each model learns the phase's episodes from five copies of its
state (the model file; the planner compiled again on each copy), one copy
before each fifth of the reference's run of the same episodes, and the
median of the copies is its figure; the next phase goes on from the last
copy.

Prints microseconds per training step and, per phase, the cost against the
same model with no planner and numpy's step over sapsom_rs's. BLAS is pinned
to one thread (two threads make numpy's rank-1 update far slower here).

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
PHASES: tuple[tuple[str, dict[str, str] | None], ...] = (
    ("no planner", None),
    ("the search planner in use", {}),
    ("the value planner in use", {"planner": "value"}),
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
    model: SapSom,
    reference: Any,
    batch: list[tuple[np.ndarray, np.ndarray]],
    planner: dict[str, str] | None,
) -> tuple[float, float, SapSom]:
    """Microseconds per step of ``model`` (the median over :data:`COPIES`
    copies, each with ``planner`` compiled first) and of ``reference`` on
    ``batch``, the copies' runs spread between the reference's parts; and
    the last copy."""
    goal, state = Goal((0.0,) * 4, (0.0, 0.0, 1.0, 1.0)), np.zeros(4, np.float32)
    ours, theirs = [], 0.0
    part = -(-len(batch) // COPIES)
    for r in range(COPIES):
        copy = SapSom.from_bytes(model.to_bytes())
        if planner is not None:
            copy.act(state, goal, **planner)
        ours.append(seconds(copy, batch))
        theirs += seconds(reference, batch[r * part : (r + 1) * part])
    steps = sum(len(actions) for _, actions in batch) / 1e6
    return float(np.median(ours)) / steps, theirs / steps, copy


def main() -> None:
    data = episodes(PRETRAIN + len(PHASES) * EPISODES, seed=0)
    models = {
        "default": SapSom(rows=16, cols=16, seed=0),
        "paper": SapSom(rows=16, cols=16, seed=0, learn_readouts=False),
    }
    for model in models.values():
        for states, actions in data[:PRETRAIN]:
            model.train_episode(states, actions)
    reference = load_reference().ReferenceSapSom
    references = {
        "default": reference(models["default"].codebook, 16, 16, 2, readouts=True),
        "paper": reference(models["paper"].codebook, 16, 16, 2),
    }
    print(
        "| phase | default model, us a step | vs no planner | numpy, the same maths | "
        "numpy / sapsom_rs | paper's model (no readouts), us a step | vs no planner | "
        "numpy, the paper's step | numpy / sapsom_rs |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    first: dict[str, float] = {}
    for k, (phase, planner) in enumerate(PHASES):
        batch = data[PRETRAIN + k * EPISODES : PRETRAIN + (k + 1) * EPISODES]
        cells = []
        for name in models:
            ours, theirs, models[name] = side_by_side(
                models[name], references[name], batch, planner
            )
            first.setdefault(name, ours)
            cells += [f"{ours:.1f}", f"{ours / first[name]:.2f}x", f"{theirs:.1f}"]
            cells.append(f"**{theirs / ours:.1f}x**")
        print(f"| {phase} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
