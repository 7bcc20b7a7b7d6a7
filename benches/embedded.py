"""The embedded targets, measured: exported decisions against the planners',
the C closed loop on CartPole, InvertedPendulum-v5 from its artifact, the
artifacts' sizes and the time of one decision from C and from the no_std
build. Run from the repository root after ``make install`` and ``make
c-example``:

    cargo build --release -p sapsom_infer --example check_decisions
    .venv/bin/python benches/embedded.py [--seeds 10 11 ...] [--states 10000]

For each seed, as ``sapsom solve CartPole-v1 --seed S --backend native
--out DIR`` does (CartPole's model-predictive recipe), the agent is trained
and ``DIR/policy.bin`` (kind ``lqr``) written; the C program
``target/c/cartpole`` balances gymnasium's CartPole, written in C, with it for
20 episodes of 10,000 steps. The LQR planner and the recipe's one-step
lookahead on the same model are exported and decide ``--states`` states drawn
from the box |x| <= 1, |x_dot| <= 1, |theta| <= 0.2, |theta_dot| <= 1.5
around the goal; each decision is compared with ``Planner.act``'s through
``sapsom_rs.Policy`` (the no_std crate's code in the extension), the no_std
build of ``sapsom_infer`` alone (``check_decisions``) and the C ABI
(``target/c/decide``). Then ``sapsom solve InvertedPendulum-v5 --seed S``:
its ``policy.bin`` (kind ``continuous_lqr``) against ``ContinuousPlanner.act``
on states from the box |x| <= 0.5, |theta| <= 0.2, |x_dot| <= 1,
|theta_dot| <= 1 (to 1e-6 relative), and 20 episodes of the environment
decided from it by ``sapsom_rs.Policy``.
"""

from __future__ import annotations

import argparse
import subprocess
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
from sapsom_rs import Policy
from sapsom_rs.env import seeds_for
from sapsom_rs.recipes import MODEL_PREDICTIVE
from sapsom_rs.tasks import solve
from sapsom_rs.tasks.registry import TASKS

ROOT = Path(__file__).resolve().parent.parent
C = ROOT / "target" / "c"
NO_STD = ROOT / "target" / "release" / "examples" / "check_decisions"
#: Half-widths of the boxes around each task's goal the decisions are compared on.
CARTPOLE_BOX = np.array([1.0, 1.0, 0.2, 1.5])
PENDULUM_BOX = np.array([0.5, 0.2, 1.0, 1.0])
#: Relative tolerance of a continuous decision.
RELATIVE = 1e-6
#: Closed-loop budgets: CartPole's episodes and steps in C, InvertedPendulum's episodes.
EPISODES, STEPS, PENDULUM_EPISODES = 20, 10_000, 20


def checked(binary: Path, policy: Path, states: Path, expected: Path, repeats: int) -> tuple:
    """(decisions that do not match, ns per decision) of ``binary`` (``decide``
    or ``check_decisions``, the same arguments and output)."""
    done = subprocess.run(
        [str(binary), str(policy), str(states), str(expected), str(repeats)],
        capture_output=True, text=True,
    )  # fmt: skip
    if done.returncode not in (0, 1):
        raise RuntimeError(f"{binary.name} failed: {done.stderr}")
    counts = done.stdout.split("decisions ")[1].split(",")
    n, matching = int(counts[0]), int(counts[1].split("matching ")[1].split()[0])
    ns = float(done.stdout.split("ns per decision ")[1].split()[0])
    return n - matching, ns


def box_states(seed: int, n: int, box: np.ndarray) -> np.ndarray:
    rng = np.random.default_rng([seed, 27])
    return (rng.uniform(-1.0, 1.0, (n, len(box))) * box).astype("<f4")


def trained(env_id: str, seed: int, out: Path) -> solve.Solved:
    """``sapsom solve ENV_ID --seed SEED --out OUT`` without the figures and
    with one evaluation episode (which the artifact does not depend on)."""
    backend = "native" if env_id == "CartPole-v1" else "gymnasium"
    config = solve.SolveConfig(env_id, seed=seed, episodes=1, backend=backend)
    results, solved = solve.run(config)
    solve.write_outputs(results, solved, out)
    return solved


def cartpole(seed: int, n: int, tmp: Path) -> dict[str, object]:
    out = tmp / f"cartpole-{seed}"
    solved = trained("CartPole-v1", seed, out)
    agent = solved.agent
    goal = agent.planned(solved.task.goal())
    states = box_states(seed, n, CARTPOLE_BOX)
    states.tofile(tmp / "states.f32")
    row: dict[str, object] = {}
    for kind, planning in [("lqr", agent.planning), ("lookahead", MODEL_PREDICTIVE.reach_planning)]:
        planner = agent.model.planner(goal, planning.spec())
        path = tmp / f"{kind}.bin"
        planner.save_policy(path)
        policy = Policy.load(path)
        assert policy.kind == kind, policy.kind
        expected = np.array([planner.act(u) for u in states], dtype=np.uint8)
        expected.tofile(tmp / "expected.u8")
        reader = np.array([policy.decide(u) for u in states])
        no_std = checked(NO_STD, path, tmp / "states.f32", tmp / "expected.u8", 20)
        capi = checked(C / "decide", path, tmp / "states.f32", tmp / "expected.u8", 20)
        row[kind] = {
            "mismatches": (int((reader != expected).sum()), no_std[0], capi[0]),
            "ns": (no_std[1], capi[1]),
            "action 1": float(expected.mean()),
            "bytes": path.stat().st_size,
        }
    row["solve kind"] = Policy.load(out / "policy.bin").kind
    row["solve bytes"] = (out / "policy.bin").stat().st_size
    done = subprocess.run(
        [str(C / "cartpole"), str(out / "policy.bin"), str(EPISODES), str(STEPS), str(seed)],
        capture_output=True, text=True,
    )  # fmt: skip
    row["balanced"] = int(done.stdout.split("balanced ")[1].split()[0])
    return row


def pendulum(seed: int, n: int, tmp: Path) -> dict[str, object]:
    out = tmp / f"pendulum-{seed}"
    solved = trained("InvertedPendulum-v5", seed, out)
    agent = solved.agent
    settings = agent.planning.continuous_settings(agent.env)
    planner = agent.model.continuous_planner(agent.planned(solved.task.goal()), **settings)
    path = out / "policy.bin"
    policy = Policy.load(path)
    assert policy.kind == "continuous_lqr", policy.kind
    env = gym.make("InvertedPendulum-v5")
    bound = float(env.action_space.high[0])
    states = box_states(seed, n, PENDULUM_BOX)
    states.tofile(tmp / "states.f32")
    theirs = np.array([planner.act(u) for u in states], dtype=np.float64)
    theirs.astype("<f4").tofile(tmp / "expected.f32")
    ours = np.array([policy.decide(u) for u in states], dtype=np.float64)
    relative = np.abs(ours - theirs) / np.maximum(np.abs(theirs), 1e-300)
    no_std = checked(NO_STD, path, tmp / "states.f32", tmp / "expected.f32", 20)
    capi = checked(C / "decide", path, tmp / "states.f32", tmp / "expected.f32", 20)
    returns = []
    for reset in seeds_for(seed, "embedded", PENDULUM_EPISODES):
        obs, _ = env.reset(seed=int(reset))
        total, over = 0.0, False
        while not over:
            obs, reward, terminated, truncated, _ = env.step(policy.decide(obs))
            total += float(reward)
            over = terminated or truncated
        returns.append(total)
    return {
        "mismatches": (int((relative > RELATIVE).sum()), no_std[0], capi[0]),
        "max relative": float(relative.max()),
        "clamped": float(np.mean(np.abs(theirs) >= bound)),
        "ns": (no_std[1], capi[1]),
        "bytes": path.stat().st_size,
        "returns": (float(np.mean(returns)), float(np.min(returns))),
    }


def formula(kind: str, n: int, d: int, k: int, weights: bool) -> int:
    """Bytes of an artifact by the documented formula (sections aligned to
    their element's size, the end to 4 bytes for ``table``, 8 otherwise)."""

    def up(x: int, to: int) -> int:
        return -(-x // to) * to

    local = 64 + 4 * n * d + 4 * d * weights
    if kind == "table":
        return up(local + n, 4)
    if kind == "lqr":
        cells = k * n * (d * d + 2 * d)
        return up(local + 4 * cells + k * n, 8) + 8 * (d + (d + 1) ** 2 + k * (d * d + d))
    if kind == "lookahead":
        return up(local + 4 * k * n * (d * d + 2 * d) + 8 * d, 8)
    if kind == "interpolated":
        return up(local + 1, 8) + 8 * k * n
    return 64 + 8 * d + 8 * k * (d + 4)  # continuous_lqr: M = k action components


def size_table(tmp: Path) -> None:
    """The artifact ``sapsom solve ENV_ID --quick`` writes for every shipped
    task (its shape and kind are those of the full recipe), beside the formula."""
    print("| task | kind | N, D, K (or M) | bytes | formula |")
    print("|---|---|---|---|---|")
    for env_id in sorted(TASKS):
        out = tmp / f"sizes-{env_id}"
        config = solve.SolveConfig(env_id, episodes=1, quick=True)
        results, solved = solve.run(config)
        solve.write_outputs(results, solved, out)
        written = results["policy"]
        if written["file"] is None:
            print(f"| {env_id} | none: {written['reason']} | | | |")
            continue
        policy = Policy.load(out / written["file"])
        n, d, k = policy.n_units, policy.dim, policy.n_actions
        weights = policy.kind != "continuous_lqr" and solved.agent.model.recognition_weights
        expected = formula(policy.kind, n, d, k, weights is not None)
        print(f"| {env_id} | {policy.kind} | {n}, {d}, {k} | {written['bytes']} | {expected} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=list(range(10, 20)))
    parser.add_argument("--states", type=int, default=10_000)
    parser.add_argument("--sizes-only", action="store_true", help="only the sizes table")
    args = parser.parse_args()
    if args.sizes_only:
        with tempfile.TemporaryDirectory() as name:
            size_table(Path(name))
        return
    for binary in [NO_STD, C / "decide", C / "cartpole"]:
        if not binary.exists():
            parser.error(f"{binary} is missing: build it first (see the module's docstring)")
    print(f"{args.states} states per seed; mismatches as reader / no_std / C ABI")
    print(
        "| seed | lqr mismatches | lookahead mismatches | action 1 (lqr, lookahead) "
        f"| C CartPole balanced {STEPS} steps | continuous_lqr mismatches "
        "| max relative | clamped | InvertedPendulum mean (min) return |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    rows = []
    with tempfile.TemporaryDirectory() as name:
        tmp = Path(name)
        for seed in args.seeds:
            started = time.perf_counter()
            c, p = cartpole(seed, args.states, tmp), pendulum(seed, args.states, tmp)
            rows.append((c, p))
            lqr, look = c["lqr"], c["lookahead"]
            print(
                f"| {seed} | {'/'.join(map(str, lqr['mismatches']))} "
                f"| {'/'.join(map(str, look['mismatches']))} "
                f"| {lqr['action 1']:.2f}, {look['action 1']:.2f} "
                f"| {c['balanced']} of {EPISODES} ({c['solve kind']}) "
                f"| {'/'.join(map(str, p['mismatches']))} | {p['max relative']:.1e} "
                f"| {p['clamped']:.2f} | {p['returns'][0]:.1f} ({p['returns'][1]:.1f}) |",
                flush=True,
            )
            print(f"<!-- seed {seed}: {time.perf_counter() - started:.0f} s -->", flush=True)
    print()
    print("| kind | bytes | ns per decision, no_std build (median over seeds) | C ABI |")
    print("|---|---|---|---|")
    kinds = [
        ("lqr", [c["lqr"] for c, _ in rows]),
        ("lookahead", [c["lookahead"] for c, _ in rows]),
        ("continuous_lqr", [p for _, p in rows]),
    ]
    for kind, measured in kinds:
        sizes = sorted({int(m["bytes"]) for m in measured})
        no_std, capi = (np.median([m["ns"][i] for m in measured]) for i in (0, 1))
        print(f"| {kind} | {', '.join(map(str, sizes))} | {no_std:.1f} | {capi:.1f} |")
    print()
    with tempfile.TemporaryDirectory() as name:
        size_table(Path(name))


if __name__ == "__main__":
    main()
