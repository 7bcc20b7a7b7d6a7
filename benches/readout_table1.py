"""Table 1 over many seeds: theta RMSE by horizon for every readout and baseline
(target: 0.0005 rad at every horizon), on the native backend with the paper's training budget.

For each seed: the paper's schedule (``sapsom_rs.paper.reproduce.train``) and the
prediction-error experiment exactly as ``sapsom reproduce`` runs it. Prints the
mean and the worst seed per predictor and horizon.

    python benches/readout_table1.py --seeds 0-9
"""

from __future__ import annotations

import argparse
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np
from control_seeds import seeds
from sapsom_rs.paper.experiments import prediction_error
from sapsom_rs.paper.reproduce import ReproduceConfig, train


def one_seed(seed: int) -> dict[str, list[float]]:
    config = ReproduceConfig(seed=seed, backend="native")
    agent, _ = train(config, progress=False)
    return prediction_error.run(agent, config.prediction_error, seed=seed).rmse_theta


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seeds", type=seeds, default=seeds("0-9"))
    p.add_argument("--workers", type=int, default=2)
    args = p.parse_args()
    wall = time.perf_counter()
    with ProcessPoolExecutor(args.workers) as pool:
        runs = list(pool.map(one_seed, args.seeds))
    print(f"theta RMSE (rad), seeds {args.seeds[0]}..{args.seeds[-1]}: mean / worst seed")
    print("| predictor | " + " | ".join(f"h={h}" for h in range(1, 8)) + " |")
    print("|---|" + "---|" * 7)
    for name in prediction_error.PREDICTORS:
        v = np.array([r[name] for r in runs])
        cells = [f"{m:.2e} / {w:.2e}" for m, w in zip(v.mean(0), v.max(0), strict=True)]
        print(f"| {name} | " + " | ".join(cells) + " |")
    print(f"\n{time.perf_counter() - wall:.0f} s wall")


if __name__ == "__main__":
    main()
