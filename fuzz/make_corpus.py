"""Writes the seed corpora of the fuzz targets: small valid model files for
``load`` into fuzz/corpus/load/, and small valid policy artifacts of every
kind (``table`` with and without recognition weights, ``lqr``, ``lookahead``
and ``continuous_lqr``) for ``policy`` and ``capi_load`` into
fuzz/corpus/policy/ (so that libFuzzer's mutations reach every check quickly),
of several shapes. Run from the repository root with the extension installed:

    .venv/bin/python fuzz/make_corpus.py
"""

from pathlib import Path

import numpy as np
import sapsom_rs

OUT = Path(__file__).resolve().parent / "corpus" / "load"
POLICIES = OUT.parent / "policy"

SHAPES = [
    # rows, cols, dim, n_actions
    (1, 2, 1, 1),
    (2, 1, 1, 2),
    (2, 2, 2, 2),
    (2, 3, 4, 2),
    (3, 3, 2, 3),
    (4, 4, 4, 2),
]


def write_policy(model: sapsom_rs.SapSom, name: str) -> None:
    goal = sapsom_rs.Goal(np.zeros(model.dim), np.ones(model.dim), imprint=False)
    model.planner(goal).save_policy(POLICIES / f"{name}.sapsom-policy")


def write_local_linear_policies(rng: np.random.Generator) -> None:
    """``lqr`` and ``lookahead`` artifacts of small maps trained on a linear
    system, and a ``continuous_lqr`` one of a map with action values."""
    for rows, cols, dim in [(1, 2, 1), (2, 2, 2), (3, 2, 3)]:
        model = sapsom_rs.SapSom(rows=rows, cols=cols, dim=dim, n_actions=2, seed=rows)
        for _ in range(30):
            x = rng.uniform(-1.0, 1.0, size=dim)
            model.begin_episode(x.astype(np.float32))
            for _ in range(6):
                a = int(rng.integers(2))
                x = 0.9 * x + (0.1 if a else -0.1)
                model.observe(a, x.astype(np.float32))
            model.end_episode()
        goal = sapsom_rs.Goal(np.zeros(dim), np.ones(dim), imprint=False)
        name = f"{rows}x{cols}_d{dim}"
        model.planner(goal, planner="lqr", readout="local_linear").save_policy(
            POLICIES / f"lqr_{name}.sapsom-policy"
        )
        model.planner(goal, planner="search", readout="local_linear").save_policy(
            POLICIES / f"lookahead_{name}.sapsom-policy"
        )
    model = sapsom_rs.SapSom(rows=2, cols=2, dim=2, n_actions=3, action_values=[-1.0, 0.0, 1.0])
    for _ in range(60):
        x = rng.uniform(-1.0, 1.0, size=2)
        model.begin_episode(x.astype(np.float32))
        for _ in range(6):
            a = int(rng.integers(3))
            x = 0.9 * x + 0.1 * (a - 1)
            model.observe(a, x.astype(np.float32), action_input=[a - 1.0])
        model.end_episode()
    goal = sapsom_rs.Goal(np.zeros(2), np.ones(2))
    model.continuous_planner(goal).save_policy(POLICIES / "continuous_lqr_2x2_d2_m1.sapsom-policy")


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    POLICIES.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(0)
    for rows, cols, dim, n_actions in SHAPES:
        model = sapsom_rs.SapSom(rows=rows, cols=cols, dim=dim, n_actions=n_actions, seed=rows)
        (OUT / f"fresh_{rows}x{cols}_d{dim}_k{n_actions}.safetensors").write_bytes(model.to_bytes())
        states = rng.normal(0.0, 0.1, size=(9, dim)).astype(np.float32)
        actions = rng.integers(0, n_actions, size=8)
        model.pretrain_episode(states, sigma=1.0, eta=0.3)
        model.train_episode(states, actions)
        (OUT / f"trained_{rows}x{cols}_d{dim}_k{n_actions}.safetensors").write_bytes(
            model.to_bytes()
        )
        write_policy(model, f"trained_{rows}x{cols}_d{dim}_k{n_actions}")
        weights = rng.uniform(0.5, 2.0, size=dim)
        weighted = sapsom_rs.SapSom(
            rows=rows, cols=cols, dim=dim, n_actions=n_actions, recognition_weights=weights
        )
        weighted.train_episode(states, actions)
        write_policy(weighted, f"weighted_{rows}x{cols}_d{dim}_k{n_actions}")
    write_local_linear_policies(rng)
    for folder in (OUT, POLICIES):
        print(f"wrote {len(list(folder.iterdir()))} files to {folder}")


if __name__ == "__main__":
    main()
