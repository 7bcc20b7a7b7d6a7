"""Faithful and improved control over many seeds: the per-seed table behind the
beyond-the-paper targets (BENCHMARKS.md section 3), on the native backend.

For each seed: the paper's schedule and experiments (the faithful agent) and
:func:`sapsom_rs.paper.beyond.run` (the improved recipe, its ablation), exactly as
``sapsom reproduce --backend native --seed S`` runs them; seeds run in a process
pool. Writes a Markdown table and the raw rows as JSON.

    python benches/control_seeds.py --seeds 0-9 --out control_seeds.md
"""

from __future__ import annotations

import argparse
import json
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
from sapsom_rs.paper import beyond
from sapsom_rs.paper.experiments import balancing
from sapsom_rs.paper.reproduce import ReproduceConfig, train

TILT_GOALS = (0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.0)


def seeds(text: str) -> list[int]:
    out: list[int] = []
    for part in text.split(","):
        first, _, last = part.partition("-")
        out += list(range(int(first), int(last or first) + 1))
    return out


def slope(rows: list[dict[str, Any]]) -> float:
    goals = np.array([r["goal_theta"] for r in rows])
    tilts = np.array([r["mean_tilt_mean"] for r in rows])
    ok = ~np.isnan(tilts)
    return float(np.polyfit(goals[ok], tilts[ok], 1)[0]) if ok.sum() >= 2 else float("nan")


def one_seed(seed: int) -> dict[str, Any]:
    start = time.perf_counter()
    config = ReproduceConfig(seed=seed, backend="native")
    agent, _ = train(config, progress=False)
    paper = balancing.run(agent, config.balancing, seed=seed).to_dict()
    b = beyond.run(agent, config.beyond, seed=seed, backend="native", log=lambda _: None)
    tilt = {r["goal_theta_dot"]: r["final_theta_dot_mean"] for r in b["controlled_tilt"]}
    tilted = {r["goal_theta"]: r for r in b["tilted_balancing"]}
    return {
        "seed": seed,
        "paper_balancing_200": paper["success_rate"],
        "faithful_500": b["faithful"]["balancing"]["success_rate"],
        "faithful_2000": b["faithful"]["balancing_long"]["success_rate"],
        "improved_500": b["balancing"]["success_rate"],
        "improved_500_exits": b["balancing"]["cart_exits"],
        "improved_2000": b["balancing_long"]["success_rate"],
        "improved_2000_exits": b["balancing_long"]["cart_exits"],
        "env_steps": b["training"]["env_steps"],
        "tilt": [tilt[g] for g in TILT_GOALS],
        "tilted_minus": tilted[-0.15]["mean_tilt_mean"],
        "tilted_plus": tilted[0.15]["mean_tilt_mean"],
        "tilted_steps": float(np.mean([r["steps_mean"] for r in b["tilted_balancing"]])),
        "tilted_slope": slope(b["tilted_balancing"]),
        "ablation": {r["name"]: r["balancing_success_rate"] for r in b["ablation"]},
        "seconds": time.perf_counter() - start,
    }


def table(rows: list[dict[str, Any]]) -> str:
    head = (
        "| seed | paper, reach 200 | faithful 500 | faithful 2000 | improved 500 (cart exits) "
        "| improved 2000 (cart exits) | tilt goals within 0.15 | tilted -0.15 / +0.15 "
        "| tilted slope | env steps |"
    )
    lines = [head, "|" + "---|" * 10]
    for r in rows:
        within = sum(abs(v - g) <= 0.15 for v, g in zip(r["tilt"], TILT_GOALS, strict=True))
        lines.append(
            f"| {r['seed']} | {r['paper_balancing_200']:.2f} | {r['faithful_500']:.2f} "
            f"| {r['faithful_2000']:.2f} | {r['improved_500']:.2f} ({r['improved_500_exits']}) "
            f"| {r['improved_2000']:.2f} ({r['improved_2000_exits']}) "
            f"| {within} of {len(TILT_GOALS)} | {r['tilted_minus']:.3f} / {r['tilted_plus']:.3f} "
            f"| {r['tilted_slope']:.2f} | {r['env_steps']} |"
        )

    def stat(key: str) -> str:
        v = np.array([r[key] for r in rows], dtype=float)
        return f"{v.mean():.2f} (min {v.min():.2f})"

    lines.append(
        f"| **mean** | {stat('paper_balancing_200')} | {stat('faithful_500')} "
        f"| {stat('faithful_2000')} | {stat('improved_500')} | {stat('improved_2000')} | "
        f"| | {np.mean([r['tilted_slope'] for r in rows]):.2f} | |"
    )
    tilt = np.array([r["tilt"] for r in rows])
    lines += [
        "",
        "Controlled tilt, improved agent, final theta_dot (mean over seeds; min..max):",
        "",
        "| goal | " + " | ".join(f"{g:g}" for g in TILT_GOALS) + " |",
        "|" + "---|" * (len(TILT_GOALS) + 1),
        "| final theta_dot | "
        + " | ".join(
            f"{m:.2f} ({lo:.2f}..{hi:.2f})"
            for m, lo, hi in zip(tilt.mean(0), tilt.min(0), tilt.max(0), strict=True)
        )
        + " |",
        "",
        "Ablation, balancing at 500 steps (mean over seeds; min..max):",
        "",
        "| variant | success |",
        "|---|---|",
        f"| improved (the recipe) | {stat('improved_500')} |",
    ]
    for name in rows[0]["ablation"]:
        v = np.array([r["ablation"][name] for r in rows])
        lines.append(f"| {name} | {v.mean():.2f} ({v.min():.2f}..{v.max():.2f}) |")
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=seeds, default=seeds("0-9"))
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", type=Path, default=Path("control_seeds.md"))
    args = parser.parse_args()
    start = time.perf_counter()
    with ProcessPoolExecutor(args.workers) as pool:
        rows = list(pool.map(one_seed, args.seeds))
    wall = time.perf_counter() - start
    text = table(rows) + f"\nSeeds {args.seeds}, {wall:.0f} s wall on {args.workers} workers.\n"
    args.out.write_text(text)
    args.out.with_suffix(".json").write_text(json.dumps(rows, indent=1))
    print(text)


if __name__ == "__main__":
    main()
