"""How sapsom_rs scales with the map: 8 x 8, 16 x 16, 32 x 32, 64 x 64.

For each size a model is trained with a reduced schedule (the paper's shape,
fewer episodes, the neighbourhood start scaled with the map): pretraining for
``--pretrain`` episodes with a fixed sigma decaying from ``rows / 2`` to 0.1
and eta from 0.3 to 0.01, then ``--train`` episodes of joint learning, all on
random pushes on the native CartPole. Then, on fresh random episodes:

- the joint training step (SOM + transition update) per presented state, with
  the default sparse support (``support_threshold=1e-6``) and dense
  (``support_threshold=0``; fewer episodes at 64 x 64), each repeat on a copy
  of the trained model;
- the mean adaptive sigma and the mean support of p_t (units at or above 1e-6
  of the peak, and nonzero units: activations below 1e-30 are flushed);
- one decision towards the balancing goal (horizon 1): ``act`` from Python per
  call, ``act_batch`` per state, and the first ``act`` after training (which
  compiles the next-unit table and the planner);
- memory: the transition matrices (``n_actions * N * N * 4`` bytes), the
  codebook (``N * dim * 4``), the serialised model and the growth of the
  process's resident set when the model is created and trained.

Run::

    .venv/bin/python benches/scaling.py --out /tmp/scaling.md
    .venv/bin/python benches/scaling.py --quick          # 8 x 8 .. 32 x 32, tiny budgets
"""

from __future__ import annotations

import argparse
import gc
import os
import statistics
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import sapsom_rs
from sapsom_rs import Goal, SapSom, exponential_schedule
from sapsom_rs.env import NativeEnvironment, random_episode

Episodes = list[tuple[np.ndarray, np.ndarray]]
BALANCE = Goal((0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 1.0, 1.0))


def random_episodes(count: int, seed: int) -> Episodes:
    """Random-push episodes on the native CartPole: (states (T+1, 4), actions (T,))."""
    env, rng = NativeEnvironment(seed), np.random.default_rng(seed)
    episodes = [random_episode(env, rng) for _ in range(count)]
    return [(e.states, e.actions) for e in episodes]


def rss_bytes() -> int:
    """The process's resident set (VmRSS), in bytes; 0 where /proc is missing."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 0


def timed(fn: Callable[[], Any]) -> float:
    gc.disable()
    try:
        start = time.perf_counter()
        fn()
        return time.perf_counter() - start
    finally:
        gc.enable()


def fmt_time(seconds: float) -> str:
    if seconds != seconds:
        return "n/a"
    if seconds >= 1.0:
        return f"{seconds:.2f} s"
    if seconds >= 1e-3:
        return f"{seconds * 1e3:.2f} ms"
    if seconds >= 1e-6:
        return f"{seconds * 1e6:.2f} us"
    return f"{seconds * 1e9:.0f} ns"


def fmt_bytes(n: float) -> str:
    for unit, size in (("GiB", 1 << 30), ("MiB", 1 << 20), ("KiB", 1 << 10)):
        if abs(n) >= size:
            return f"{n / size:.1f} {unit}"
    return f"{n:.0f} B"


def train(rows: int, pretrain: int, learn: int) -> tuple[SapSom, float, int]:
    """A model trained with the reduced schedule; its training time and RSS growth."""
    gc.collect()
    before = rss_bytes()
    model = SapSom(rows=rows, cols=rows, seed=0)
    episodes = random_episodes(pretrain + learn, seed=10 + rows)
    sigmas = exponential_schedule(rows / 2, 0.1, pretrain)
    etas = exponential_schedule(0.3, 0.01, pretrain)
    start = time.perf_counter()
    for k, (states, _) in enumerate(episodes[:pretrain]):
        model.pretrain_episode(states, sigma=sigmas[k], eta=etas[k])
    for states, actions in episodes[pretrain:]:
        model.train_episode(states, actions)
    elapsed = time.perf_counter() - start
    del episodes
    gc.collect()
    return model, elapsed, rss_bytes() - before


def step_cost(blob: bytes, episodes: Episodes, repeats: int) -> tuple[float, float]:
    """Median seconds per presented state of ``train_episode`` on copies of
    the model in ``blob``; and the mean sigma the steps used."""
    count = sum(len(s) for s, _ in episodes)
    times, sigma = [], float("nan")
    for _ in range(repeats):
        model = SapSom.from_bytes(blob)
        stats: list[float] = []

        def run(model: SapSom = model, stats: list[float] = stats) -> None:
            for states, actions in episodes:
                stats.append(model.train_episode(states, actions).sigma)

        times.append(timed(run) / count)
        sigma = float(np.mean(stats))
        del model
    return statistics.median(times), sigma


def support(model: SapSom, states: np.ndarray) -> tuple[float, float]:
    """Mean units of p_t at or above 1e-6 of its peak, and mean nonzero units."""
    above, nonzero = [], []
    for u in states:
        p = model.recognition_density(u)
        above.append(int(np.sum(p >= 1e-6 * p.max())))
        nonzero.append(int(np.count_nonzero(p)))
    return float(np.mean(above)), float(np.mean(nonzero))


def decision_costs(blob: bytes, sample: np.ndarray, repeats: int) -> tuple[float, float, float]:
    """First ``act`` after training (compiles the planner), median ``act`` per
    call from Python and ``act_batch`` per state, balancing goal, horizon 1."""
    model = SapSom.from_bytes(blob)
    first = timed(lambda: model.act(sample[0], BALANCE, horizon=1))
    states = list(sample)
    per_call = statistics.median(
        timed(lambda: [model.act(u, BALANCE, horizon=1) for u in states]) for _ in range(repeats)
    ) / len(states)
    batch = np.tile(sample, (max(1, 3000 // len(sample)), 1))
    per_state = statistics.median(
        timed(lambda: model.act_batch(batch, BALANCE, horizon=1)) for _ in range(repeats)
    ) / len(batch)
    return first, per_call, per_state


def measure(rows: int, args: argparse.Namespace) -> dict[str, Any]:
    print(f"{rows} x {rows}: training {args.pretrain} + {args.train} episodes ...", flush=True)
    model, train_time, rss_trained = train(rows, args.pretrain, args.train)
    n = rows * rows
    blob = model.to_bytes()
    fresh = random_episodes(args.episodes, seed=1000 + rows)
    sparse, sigma = step_cost(blob, fresh, args.repeats)
    dense_episodes = fresh if rows < 64 else fresh[: args.dense_episodes_64]
    dense_model = SapSom(rows=rows, cols=rows, seed=0, support_threshold=0.0)
    dense_model.codebook = model.codebook
    dense_model.transitions = model.transitions
    dense_blob = dense_model.to_bytes()
    del dense_model
    dense, _ = step_cost(dense_blob, dense_episodes, args.repeats)
    del dense_blob
    gc.collect()
    sample = np.vstack([s for s, _ in fresh])
    sample = sample[:: max(1, len(sample) // 300)]
    above, nonzero = support(model, sample)

    first, per_call, per_state = decision_costs(blob, sample, args.repeats)
    gc.collect()
    before = rss_bytes()
    bare = SapSom(rows=rows, cols=rows, seed=0)
    rss_new = rss_bytes() - before
    del bare
    row = {
        "rows": rows,
        "n": n,
        "train_time": train_time,
        "train_states": model.steps_trained,
        "sigma": sigma,
        "support": above,
        "nonzero": nonzero,
        "sparse": sparse,
        "dense": dense,
        "dense_states": sum(len(s) for s, _ in dense_episodes),
        "act": per_call,
        "act_batch": per_state,
        "first_act": first,
        "t_bytes": model.n_actions * n * n * 4,
        "codebook_bytes": n * model.dim * 4,
        "model_bytes": len(blob),
        "rss_new": rss_new,
        "rss_trained": rss_trained,
    }
    print(
        f"  joint step sparse {fmt_time(sparse)}, dense {fmt_time(dense)}, "
        f"support {above:.0f} / nonzero {nonzero:.0f} of {n}, sigma {sigma:.2f}, "
        f"act {fmt_time(per_call)}, act_batch {fmt_time(per_state)}, "
        f"first act {fmt_time(first)}, T {fmt_bytes(row['t_bytes'])}",
        flush=True,
    )
    return row


def markdown(rows: list[dict[str, Any]], args: argparse.Namespace, elapsed: float) -> str:
    lines = [
        f"## scaling.py ({elapsed:.0f} s, load average at end "
        + ", ".join(f"{x:.2f}" for x in os.getloadavg())
        + ")",
        "",
        f"sapsom_rs {sapsom_rs.__version__}; reduced schedule: {args.pretrain} pretraining + "
        f"{args.train} training episodes (random pushes, native CartPole), pretraining sigma "
        f"rows/2 -> 0.1, eta 0.3 -> 0.01; costs measured on {args.episodes} fresh random episodes "
        f"(dense at 64 x 64: {args.dense_episodes_64}), median of {args.repeats} repeats.",
        "",
        "| map | N | mean sigma | support of p_t (>= 1e-6 peak) | nonzero p_t | joint step, "
        "sparse | joint step, dense | dense / sparse | sparse ns per (support x N) | "
        "act (Python) | act_batch per state | first act after training | T matrices | codebook "
        "| model bytes | RSS, new model | RSS, trained model |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        per_entry = r["sparse"] / (r["support"] * r["n"]) * 1e9
        lines.append(
            f"| {r['rows']} x {r['rows']} | {r['n']} | {r['sigma']:.2f} | {r['support']:.0f} | "
            f"{r['nonzero']:.0f} | {fmt_time(r['sparse'])} | {fmt_time(r['dense'])} | "
            f"{r['dense'] / r['sparse']:.1f} | {per_entry:.3f} | {fmt_time(r['act'])} | "
            f"{fmt_time(r['act_batch'])} | {fmt_time(r['first_act'])} | "
            f"{fmt_bytes(r['t_bytes'])} | {fmt_bytes(r['codebook_bytes'])} | "
            f"{fmt_bytes(r['model_bytes'])} | {fmt_bytes(r['rss_new'])} | "
            f"{fmt_bytes(r['rss_trained'])} |"
        )
    lines += [
        "",
        "Training time of the reduced schedule (core calls only, episodes pre-collected): "
        + ", ".join(
            f"{r['rows']} x {r['rows']}: {r['train_time']:.2f} s ({r['train_states']} states)"
            for r in rows
        ),
        "",
        "'sparse ns per (support x N)': the sparse step divided by the support of p_t times N "
        "(the transition update reads and writes one length-N column per unit of the support).",
        "RSS growth is the change of VmRSS around creating (or creating and training) one model.",
    ]
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sizes", default="8,16,32,64", help="map side lengths, comma separated")
    parser.add_argument("--pretrain", type=int, default=300, help="pretraining episodes")
    parser.add_argument("--train", type=int, default=300, help="joint training episodes")
    parser.add_argument("--episodes", type=int, default=20, help="episodes per cost measurement")
    parser.add_argument("--dense-episodes-64", type=int, default=3, help="dense episodes at 64")
    parser.add_argument("--repeats", type=int, default=3, help="repeats (median)")
    parser.add_argument("--quick", action="store_true", help="8..32, tiny budgets (a smoke run)")
    parser.add_argument("--out", type=Path, default=None, help="write the markdown table here")
    args = parser.parse_args(argv)
    if args.quick:
        if args.sizes == parser.get_default("sizes"):
            args.sizes = "8,16,32"
        args.pretrain, args.train, args.episodes, args.repeats = 30, 30, 5, 1
    start = time.perf_counter()
    rows = [measure(int(s), args) for s in args.sizes.split(",")]
    text = markdown(rows, args, time.perf_counter() - start)
    print()
    print(text)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text)
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
