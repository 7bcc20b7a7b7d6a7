"""Writes the seed corpus of the ``load`` fuzz target into fuzz/corpus/load/.

Small valid model files (so that libFuzzer's mutations reach every check of the
loader quickly), untrained and trained, of several shapes. Run from the
repository root with the extension installed:

    .venv/bin/python fuzz/make_corpus.py
"""

from pathlib import Path

import numpy as np
import sapsom_rs

OUT = Path(__file__).resolve().parent / "corpus" / "load"

SHAPES = [
    # rows, cols, dim, n_actions
    (1, 2, 1, 1),
    (2, 1, 1, 2),
    (2, 2, 2, 2),
    (2, 3, 4, 2),
    (3, 3, 2, 3),
    (4, 4, 4, 2),
]


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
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
    print(f"wrote {len(list(OUT.iterdir()))} files to {OUT}")


if __name__ == "__main__":
    main()
