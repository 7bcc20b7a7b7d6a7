"""Control with continuous readouts beside the unit-walk planners, over many seeds
(what they do to balancing, controlled tilt and tilted
balancing"), on the native backend.

For each seed, the faithful agent (the paper's schedule) and the improved one
(:data:`sapsom_rs.recipes.IMPROVED`) are trained once; each is then scored with
its own planner and with rollout planners on the local linear readout: balancing
at 500 steps (100 episodes), controlled tilt (goals 0.5 / 1 / 1.5 / 2, 20 runs)
and tilted balancing (goals -0.15 / 0 / +0.15, 20 runs). Goals are given as each
agent gives them (imprinted for the faithful agent, raw for the improved one).
Seeds run in a process pool; prints a Markdown table and writes the raw rows.

    python benches/readout_control.py --seeds 0-9 --out readout_control.json
"""

from __future__ import annotations

import argparse
import json
import time
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np
from control_seeds import seeds
from sapsom_rs.env import Planning
from sapsom_rs.paper.experiments import balancing, controlled_tilt, tilted_balancing
from sapsom_rs.recipes import IMPROVED, PAPER, train_agent

TILT_GOALS = (0.5, 1.0, 1.5, 2.0)
TILTED_GOALS = (-0.15, 0.0, 0.15)
#: (agent, variant name, planning or None for the agent's own).
VARIANTS: tuple[tuple[str, str, Planning | None], ...] = (
    ("faithful", "mode, search 1 (paper)", None),
    ("faithful", "local linear, search 1", Planning("search", 1, None, "local_linear")),
    ("faithful", "local linear, search 3", Planning("search", 3, None, "local_linear")),
    ("faithful", "local linear, path 6", Planning("path", 6, None, "local_linear")),
    ("improved", "mode, value (improved)", None),
    ("improved", "local linear, search 3", Planning("search", 3, None, "local_linear")),
    ("improved", "local linear, path 6", Planning("path", 6, None, "local_linear")),
    ("improved", "local linear, path 10", Planning("path", 10, 0.95, "local_linear")),
)


def one_seed(seed: int) -> list[dict[str, Any]]:
    agents = {
        "faithful": train_agent(PAPER, seed=seed, backend="native", progress=False),
        "improved": train_agent(IMPROVED, seed=seed, backend="native", progress=False),
    }
    imprint = {"faithful": PAPER.imprint, "improved": IMPROVED.imprint}
    rows = []
    for who, name, planning in VARIANTS:
        agent = agents[who]
        own = agent.planning
        agent.planning = planning or own
        start = time.perf_counter()
        b = balancing.run(
            agent, balancing.BalancingConfig(max_steps=500, imprint=imprint[who]), seed=seed
        )
        tilt = controlled_tilt.run(
            agent,
            controlled_tilt.ControlledTiltConfig(
                theta_dot_goals=TILT_GOALS, imprint=imprint[who], fast_runs=1, traces=0
            ),
            seed=seed,
        )
        tilted = tilted_balancing.run(
            agent,
            tilted_balancing.TiltedBalancingConfig(
                theta_goals=TILTED_GOALS, imprint=imprint[who], traces=0
            ),
            seed=seed,
        )
        agent.planning = own
        tilted_rows = tilted.to_dict()["rows"]
        rows.append(
            {
                "seed": seed,
                "agent": who,
                "variant": name,
                "balancing_500": b.to_dict()["success_rate"],
                "tilt": [r["final_theta_dot_mean"] for r in tilt.to_dict()["rows"]],
                "tilted": [r["mean_tilt_mean"] for r in tilted_rows],
                "tilted_steps": float(np.mean([r["steps_mean"] for r in tilted_rows])),
                "seconds": time.perf_counter() - start,
            }
        )
    return rows


def table(rows: list[dict[str, Any]]) -> str:
    lines = [
        "| agent | planner | balancing 500: mean (min..max) | tilt goals within 0.15 "
        "(of 4, mean) | tilted -0.15 / 0 / +0.15 (mean) | tilted steps | s per seed |",
        "|" + "---|" * 7,
    ]
    for who, name, _ in VARIANTS:
        mine = [r for r in rows if r["agent"] == who and r["variant"] == name]
        b = np.array([r["balancing_500"] for r in mine])
        within = np.mean(
            [
                sum(abs(v - g) <= 0.15 for v, g in zip(r["tilt"], TILT_GOALS, strict=True))
                for r in mine
            ]
        )
        tilted = np.nanmean(np.array([r["tilted"] for r in mine], dtype=float), axis=0)
        lines.append(
            f"| {who} | {name} | {b.mean():.2f} ({b.min():.2f}..{b.max():.2f}) | {within:.1f} "
            f"| {' / '.join(f'{t:+.3f}' for t in tilted)} "
            f"| {np.mean([r['tilted_steps'] for r in mine]):.0f} "
            f"| {np.mean([r['seconds'] for r in mine]):.1f} |"
        )
    return "\n".join(lines)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seeds", type=seeds, default=seeds("0-9"))
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--out", help="write the raw rows here (JSON)")
    args = p.parse_args()
    wall = time.perf_counter()
    with ProcessPoolExecutor(args.workers) as pool:
        rows = [r for seed_rows in pool.map(one_seed, args.seeds) for r in seed_rows]
    if args.out:
        with open(args.out, "w") as f:
            json.dump(rows, f, indent=1)
    print(table(rows))
    print(f"\nseeds {args.seeds[0]}..{args.seeds[-1]}, {time.perf_counter() - wall:.0f} s wall")


if __name__ == "__main__":
    main()
