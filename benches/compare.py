"""sapsom_rs against the alternatives, measured in one process and one run.

Compares, on the same inputs and in the same run (so ratios stay meaningful
on a noisy machine):

(a) a joint training step (SOM + transition update, 16 x 16) of ``train_episode``
    against the pure-numpy reference of SPEC section 1 (the test oracle,
    ``tests/numpy_reference.py``), float64 as written and with its arrays cast
    to float32, on the same pre-collected random episodes from the same
    initial codebook; dense (``support_threshold=0``) and sparse (default);
(b) the SOM-only online step: ``pretrain_episode`` (fixed sigma) against
    MiniSom's ``update`` + ``winner`` (optional) and the reference's
    ``pretrain_episode``;
(c) one greedy decision: ``act`` from Python and ``act_batch`` per state against
    the reference's ``act`` (horizons 1 and 6); a compiled value planner's
    ``act`` from Python, and compiling it;
(d) one CartPole step: ``sapsom_rs.CartPole`` against gymnasium's unwrapped and
    wrapped ``CartPole-v1``;
(e) the paper's full training schedule (1000 + 3000 episodes) with the agent on
    the native and the gymnasium backend, split into env-loop and core time;
(f) the paper's evaluation sweeps (balancing 100, controlled tilt 21 x 20,
    tilted balancing 17 x 20 episodes, 200-step cap), natively and on gymnasium.

Run (BLAS is pinned to one thread below; on machines that set them, unset
OPENBLAS_CORETYPE and OPENBLAS_L2_SIZE for this command only)::

    env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE \
        .venv/bin/python benches/compare.py --out /tmp/compare.md
    .venv/bin/python benches/compare.py --quick --out /tmp/x.md      # smoke run, < 30 s

Times are the median of several repeats (``time.perf_counter``, garbage
collection off while timing); ratios are "theirs / ours" (how many times
faster sapsom_rs is).
"""

from __future__ import annotations

import os

# Before numpy is imported: one BLAS thread (two threads made one rank-1 update
# 700x slower on a 2-core machine, SPEC section 4).
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import gc  # noqa: E402
import importlib.util  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable, Sequence  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402
import sapsom_rs  # noqa: E402
from sapsom_rs import CartPole, Goal, SapSom, exponential_schedule  # noqa: E402
from sapsom_rs.env import NativeEnvironment, random_episode  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
ROWS = COLS = 16
BALANCE = ((0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 1.0, 1.0))
PRECISION = (0.0, 0.0, 1.0, 1.0)

Episodes = list[tuple[np.ndarray, np.ndarray]]


# --------------------------------------------------------------------- setup


@dataclass(frozen=True)
class Budget:
    """How much work each section does (``--quick`` shrinks everything)."""

    pretrain_for_codebook: int = 1000
    joint_episodes: int = 60
    ours_repeats: int = 7
    reference_repeats: int = 3
    som_episodes: int = 60
    decision_states: int = 2000
    reference_states: int = 400
    reference_states_h6: int = 40
    cartpole_steps: int = 20_000
    schedule: tuple[int, int] = (1000, 3000)
    native_schedule_repeats: int = 3
    gym_schedule_repeats: int = 2
    balancing: int = 100
    tilt_goals: int = 21
    tilted_goals: int = 17
    runs: int = 20
    sweep_repeats: int = 5
    gym_sweep_repeats: int = 1


QUICK = Budget(
    pretrain_for_codebook=150,
    joint_episodes=8,
    ours_repeats=3,
    reference_repeats=1,
    som_episodes=8,
    decision_states=300,
    reference_states=60,
    reference_states_h6=5,
    cartpole_steps=3000,
    schedule=(60, 200),
    native_schedule_repeats=1,
    gym_schedule_repeats=1,
    balancing=10,
    tilt_goals=3,
    tilted_goals=3,
    runs=4,
    sweep_repeats=2,
    gym_sweep_repeats=1,
)


def load_reference() -> Any:
    """``tests/numpy_reference.py`` imported by path (the tests are no package)."""
    path = ROOT / "tests" / "numpy_reference.py"
    spec = importlib.util.spec_from_file_location("numpy_reference", path)
    if spec is None or spec.loader is None:
        raise SystemExit(f"cannot import the numpy reference from {path}")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def float32_reference(module: Any) -> type:
    """The oracle has no dtype parameter: this subclass casts its codebook,
    transition matrices and grid positions to float32 after construction, so
    the transition update (the bulk of the work) runs in float32; distances
    are still promoted to float64 by the oracle's ``np.asarray(u, float64)``."""

    class Reference32(module.ReferenceSapSom):  # type: ignore[misc,name-defined]
        def __init__(self, *args: Any, **kwargs: Any) -> None:
            super().__init__(*args, **kwargs)
            self.codebook = self.codebook.astype(np.float32)
            self.T = self.T.astype(np.float32)
            self.pos = self.pos.astype(np.float32)

    return Reference32


def random_episodes(count: int, seed: int) -> Episodes:
    """``count`` random-push episodes on the native CartPole (same dynamics as
    gymnasium's), as (states (T+1, 4) float32, actions (T,) int64)."""
    env, rng = NativeEnvironment(seed), np.random.default_rng(seed)
    episodes = [random_episode(env, rng) for _ in range(count)]
    return [(e.states, e.actions) for e in episodes]


def n_states(episodes: Episodes) -> int:
    return sum(len(s) for s, _ in episodes)


def timed(fn: Callable[[], Any]) -> float:
    """Seconds one call of ``fn`` takes, garbage collection off."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        start = time.perf_counter()
        fn()
        return time.perf_counter() - start
    finally:
        if enabled:
            gc.enable()


def median_time(
    fn: Callable[[], Any], repeats: int, setup: Callable[[], Any] | None = None
) -> float:
    """Median over ``repeats`` of one call of ``fn(setup())`` (setup untimed)."""
    times = []
    for _ in range(repeats):
        if setup is None:
            times.append(timed(fn))
        else:
            arg = setup()
            times.append(timed(lambda arg=arg: fn(arg)))
    return statistics.median(times)


def fmt_time(seconds: float) -> str:
    if seconds != seconds:  # NaN
        return "n/a"
    if seconds >= 1.0:
        return f"{seconds:.2f} s"
    if seconds >= 1e-3:
        return f"{seconds * 1e3:.2f} ms"
    if seconds >= 1e-6:
        return f"{seconds * 1e6:.2f} us"
    return f"{seconds * 1e9:.0f} ns"


@dataclass
class Row:
    section: str
    what: str
    ours: float
    theirs_name: str = ""
    theirs: float = float("nan")
    note: str = ""

    @property
    def ratio(self) -> str:
        if self.theirs != self.theirs or self.ours <= 0:
            return ""
        return f"{self.theirs / self.ours:.1f}x"


class Report:
    def __init__(self) -> None:
        self.rows: list[Row] = []
        self.notes: list[str] = []

    def add(self, row: Row) -> None:
        self.rows.append(row)
        line = f"  [{row.section}] {row.what}: {fmt_time(row.ours)}"
        if row.theirs_name:
            line += f" | {row.theirs_name}: {fmt_time(row.theirs)}"
            if row.ratio:
                line += f" | ratio {row.ratio}"
        if row.note:
            line += f" ({row.note})"
        print(line, flush=True)

    def note(self, text: str) -> None:
        self.notes.append(text)
        print(f"  note: {text}", flush=True)

    def markdown(self, header: list[str]) -> str:
        lines = [*header, ""]
        lines.append("| | sapsom_rs | time | compared with | time | ratio (theirs / ours) | note |")
        lines.append("|---|---|---|---|---|---|---|")
        for r in self.rows:
            theirs = fmt_time(r.theirs) if r.theirs_name else ""
            lines.append(
                f"| ({r.section}) | {r.what} | {fmt_time(r.ours)} | {r.theirs_name} | "
                f"{theirs} | {r.ratio} | {r.note} |"
            )
        if self.notes:
            lines.append("")
            lines.extend(f"- {n}" for n in self.notes)
        return "\n".join(lines) + "\n"


def pretrained_codebook(episodes: int) -> np.ndarray:
    """A codebook unfolded with the paper's pretraining schedule (1.1)."""
    model = SapSom(rows=ROWS, cols=COLS, seed=0)
    sigmas = exponential_schedule(8.0, 0.1, episodes)
    etas = exponential_schedule(0.3, 0.01, episodes)
    for k, (states, _) in enumerate(random_episodes(episodes, seed=1)):
        model.pretrain_episode(states, sigma=sigmas[k], eta=etas[k])
    return model.codebook


def support_sizes(model: SapSom, states: np.ndarray, threshold: float) -> float:
    """Mean number of units of p(s | u) at or above ``threshold`` times its peak
    (``threshold = 0``: every nonzero entry)."""
    sizes = []
    for u in states:
        p = model.recognition_density(u)
        sizes.append(
            np.count_nonzero(p > 0) if threshold == 0 else np.sum(p >= threshold * p.max())
        )
    return float(np.mean(sizes))


# ------------------------------------------------------------------ sections


def ours_model(codebook: np.ndarray, threshold: float) -> SapSom:
    model = SapSom(rows=ROWS, cols=COLS, seed=0, support_threshold=threshold)
    model.codebook = codebook
    return model


def train_all(model: Any, episodes: Episodes) -> None:
    """``train_episode`` on each episode (sapsom_rs or the reference alike)."""
    for states, actions in episodes:
        model.train_episode(states, actions)


def joint_step(report: Report, budget: Budget, ref: Any, codebook: np.ndarray) -> None:
    """(a) one joint SOM + transition step, per presented state."""
    episodes = random_episodes(budget.joint_episodes, seed=2)
    count = n_states(episodes)
    print(f"(a) joint training step, 16 x 16, {len(episodes)} episodes, {count} states", flush=True)

    # Both train_episode on the same episodes from the same codebook; every
    # round times each contender (ours several times), so a slow phase of a
    # noisy machine hits all of them alike.
    reference32 = float32_reference(ref)
    makers: dict[str, Callable[[], Any]] = {
        "dense": lambda: ours_model(codebook, 0.0),
        "sparse": lambda: ours_model(codebook, 1e-6),
        "ref64": lambda: ref.ReferenceSapSom(codebook, ROWS, COLS, 2),
        "ref32": lambda: reference32(codebook, ROWS, COLS, 2),
    }
    times: dict[str, list[float]] = {k: [] for k in makers}
    last: dict[str, Any] = {}
    rounds = budget.reference_repeats
    per_round = max(1, -(-budget.ours_repeats // rounds))
    for _ in range(rounds):
        for key, make in makers.items():
            for _ in range(per_round if key in ("dense", "sparse") else 1):
                model = make()
                times[key].append(timed(lambda m=model: train_all(m, episodes)))
                last[key] = model
    dense, sparse, ref64, ref32 = (statistics.median(times[k]) / count for k in makers)
    dense_model, sparse_model, ref64_model = last["dense"], last["sparse"], last["ref64"]
    for label, t, model in (
        ("train_episode, dense (support_threshold=0)", dense, dense_model),
        ("train_episode, sparse (default 1e-6)", sparse, sparse_model),
    ):
        report.add(Row("a", label + ", per state", t, "numpy reference float64", ref64))
        report.add(Row("a", label + ", per state", t, "numpy reference, arrays float32", ref32))
        dt = float(np.max(np.abs(model.transitions - ref64_model.T)))
        dw = float(np.max(np.abs(model.codebook - ref64_model.codebook)))
        report.note(
            f"(a) {label}: after the run, max |T - T_ref| = {dt:.2e}, "
            f"max |w - w_ref| = {dw:.2e} (same episodes, same initial codebook)"
        )
    report.note(
        "(a) the oracle has no dtype parameter: 'arrays float32' is the oracle with its codebook, "
        "transition matrices and grid positions cast to float32 after construction (its distances "
        "stay float64); medians of "
        f"{len(times['dense'])} (ours) and {len(times['ref64'])} (reference) timed runs over "
        f"{len(episodes)} episodes, interleaved"
    )
    sample = np.vstack([s for s, _ in episodes])[:: max(1, count // 300)]
    report.note(
        "(a) mean support of p_t on the measured states: "
        f"{support_sizes(sparse_model, sample, 1e-6):.0f} units at 1e-6 of the peak (sparse), "
        f"{support_sizes(sparse_model, sample, 0.0):.0f} nonzero "
        f"(dense, activations below 1e-30 are flushed) of {ROWS * COLS}"
    )


def som_step(report: Report, budget: Budget, ref: Any, codebook: np.ndarray) -> None:
    """(b) one SOM-only online step with a fixed width, per state."""
    episodes = random_episodes(budget.som_episodes, seed=3)
    states = np.vstack([s for s, _ in episodes])
    count = len(states)
    sigma, eta = 1.0, 0.05
    print(f"(b) SOM-only step, 16 x 16, sigma {sigma}, eta {eta}, {count} states", flush=True)

    def setup() -> SapSom:
        model = SapSom(rows=ROWS, cols=COLS, seed=0)
        model.codebook = codebook
        return model

    def run(model: SapSom) -> None:
        for s, _ in episodes:
            model.pretrain_episode(s, sigma=sigma, eta=eta)

    ours = median_time(run, budget.ours_repeats, setup) / count

    def ref_run(model: Any) -> None:
        for s, _ in episodes:
            model.pretrain_episode(s, sigma, eta)

    theirs = (
        median_time(
            ref_run, budget.reference_repeats, lambda: ref.ReferenceSapSom(codebook, ROWS, COLS, 2)
        )
        / count
    )
    report.add(
        Row(
            "b",
            "pretrain_episode (fixed sigma), per state",
            ours,
            "numpy reference float64",
            theirs,
        )
    )
    try:
        from minisom import MiniSom
    except ImportError:
        report.note("(b) MiniSom is not installed (pip install minisom==2.3.6): comparison skipped")
        return
    from importlib import metadata

    version = metadata.version("minisom")
    rows_states = [np.asarray(u, np.float64) for u in states]

    def mini_setup() -> Any:
        som = MiniSom(ROWS, COLS, 4, sigma=sigma, learning_rate=eta, random_seed=0)
        som._weights = codebook.reshape(ROWS, COLS, 4).astype(np.float64)
        return som

    def mini_run(som: Any) -> None:
        # t = 0: no decay, the fixed sigma and eta given (as pretrain_episode).
        for u in rows_states:
            som.update(u, som.winner(u), 0, 1)

    mini = median_time(mini_run, budget.reference_repeats, mini_setup) / count
    report.add(
        Row(
            "b",
            "pretrain_episode (fixed sigma), per state",
            ours,
            f"MiniSom {version} winner + update",
            mini,
        )
    )


def decision(report: Report, budget: Budget, ref: Any, model: SapSom) -> None:
    """(c) one greedy decision towards the balancing goal."""
    states = np.vstack([s for s, _ in random_episodes(budget.decision_states // 20 + 1, seed=4)])
    states = states[: budget.decision_states]
    rows_states = list(states)
    print(f"(c) one decision, balancing goal, {len(states)} states", flush=True)
    goal = Goal(*BALANCE)
    reference = ref.ReferenceSapSom(model.codebook, ROWS, COLS, 2)
    reference.T = model.transitions.astype(np.float64)
    target, precision = np.asarray(BALANCE[0]), np.asarray(BALANCE[1])
    repeats = budget.ours_repeats
    for horizon, ref_count in ((1, budget.reference_states), (6, budget.reference_states_h6)):
        model.act(rows_states[0], goal, horizon=horizon)  # compile the planner once

        def per_call(h: int = horizon) -> None:
            for u in rows_states:
                model.act(u, goal, horizon=h)

        def batch(h: int = horizon) -> None:
            model.act_batch(states, goal, horizon=h)

        act = median_time(per_call, repeats) / len(states)
        act_batch = median_time(batch, repeats) / len(states)
        ref_states = rows_states[:ref_count]

        def ref_call(h: int = horizon, ref_states: list[np.ndarray] = ref_states) -> None:
            for u in ref_states:
                reference.act(u, target, precision, True, h)

        theirs = median_time(ref_call, budget.reference_repeats) / len(ref_states)
        report.add(
            Row(
                "c",
                f"act from Python, horizon {horizon}, per call",
                act,
                "numpy reference act",
                theirs,
            )
        )
        report.add(
            Row(
                "c",
                f"act_batch, horizon {horizon}, per state",
                act_batch,
                "numpy reference act",
                theirs,
            )
        )
        ours_actions = model.act_batch(np.asarray(ref_states), goal, horizon=horizon)
        ref_actions = [reference.act(u, target, precision, True, horizon) for u in ref_states]
        agree = float(np.mean(ours_actions == np.asarray(ref_actions)))
        report.note(
            f"(c) horizon {horizon}: the reference chose the same action on {agree:.1%} "
            f"of {len(ref_states)} states"
        )
    planner = model.planner(goal, planner="value")
    other_goal = Goal([0.0, 0.0, 0.1, 0.0], [0.0, 0.0, 1.0, 1.0])

    def planner_calls() -> None:
        for u in rows_states:
            planner.act(u)

    report.add(
        Row(
            "c",
            "Planner.act (value planner, compiled) from Python, per call",
            median_time(planner_calls, repeats) / len(states),
        )
    )
    report.add(
        Row(
            "c",
            "compiling the value planner (discount 0.95, to convergence) from Python",
            # Two goals in turn: the model caches one planner, so each call compiles.
            median_time(
                lambda: (
                    model.planner(goal, planner="value"),
                    model.planner(other_goal, planner="value"),
                ),
                repeats,
            )
            / 2,
            note=f"{planner.iterations} sweeps",
        )
    )


def cartpole_step(report: Report, budget: Budget) -> None:
    """(d) one CartPole step (reset when the pole falls, included)."""
    import gymnasium
    from sapsom_rs.env import GymnasiumEnvironment

    rng = np.random.default_rng(5)
    actions = [int(a) for a in rng.integers(0, 2, budget.cartpole_steps)]
    count = len(actions)
    print(f"(d) CartPole step, {count} random steps", flush=True)

    def native() -> None:
        pole = CartPole(seed=0)
        pole.reset(0)
        for a in actions:
            if pole.step(a)[1]:
                pole.reset()

    def unwrapped() -> None:
        env = gymnasium.make("CartPole-v1").unwrapped
        env.reset(seed=0)
        for a in actions:
            if env.step(a)[2]:
                env.reset()

    def wrapped() -> None:
        env = gymnasium.make("CartPole-v1")
        env.reset(seed=0)
        for a in actions:
            _, _, terminated, truncated, _ = env.step(a)
            if terminated or truncated:
                env.reset()

    def agent_env() -> None:
        env = GymnasiumEnvironment("CartPole-v1")
        env.reset(0)
        for a in actions:
            if env.step(a)[1]:
                env.reset()

    repeats = budget.ours_repeats
    ours = median_time(native, repeats) / count
    report.add(
        Row(
            "d",
            "CartPole.step from Python",
            ours,
            "gymnasium CartPole-v1 .unwrapped.step",
            median_time(unwrapped, repeats) / count,
        )
    )
    report.add(
        Row(
            "d",
            "CartPole.step from Python",
            ours,
            'gymnasium.make("CartPole-v1").step (wrapped)',
            median_time(wrapped, repeats) / count,
        )
    )
    report.add(
        Row(
            "d",
            "CartPole.step from Python",
            ours,
            "sapsom_rs.env.GymnasiumEnvironment.step (the agent's loop)",
            median_time(agent_env, repeats) / count,
        )
    )


class TimedModel:
    """Forwards to a SapSom and adds up the time spent in its core calls: its
    learning, ``act``, and the decisions (``act``) of every planner it hands
    out (the control loops compile a planner once per episode and ask it)."""

    TIMED = ("pretrain_episode", "train_episode", "act")

    def __init__(self, model: SapSom) -> None:
        self.model = model
        self.core = 0.0
        self.calls = 0

    def timed(self, attr: Any) -> Any:
        def call(*args: Any, **kwargs: Any) -> Any:
            start = time.perf_counter()
            try:
                return attr(*args, **kwargs)
            finally:
                self.core += time.perf_counter() - start
                self.calls += 1

        return call

    def __getattr__(self, name: str) -> Any:
        attr = getattr(self.model, name)
        if name == "planner":
            return lambda *args, **kwargs: TimedPlanner(attr(*args, **kwargs), self)
        if name not in self.TIMED:
            return attr
        call = self.timed(attr)
        setattr(self, name, call)  # found directly from now on
        return call


class TimedPlanner:
    """A planner whose ``act`` calls add to its model's timer."""

    def __init__(self, planner: Any, timer: TimedModel) -> None:
        self.planner = planner
        self.act = timer.timed(planner.act)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.planner, name)


def schedule(report: Report, budget: Budget) -> SapSom:
    """(e) the paper's training schedule with the agent; returns the native model."""
    from sapsom_rs.agent import SapSomAgent

    pretrain, train = budget.schedule
    print(f"(e) training schedule {pretrain} + {train} episodes, agent", flush=True)
    results: dict[str, tuple[float, float, int]] = {}
    model: SapSom | None = None
    for backend, repeats in (
        ("native", budget.native_schedule_repeats),
        ("gymnasium", budget.gym_schedule_repeats),
    ):
        runs = []
        for _ in range(repeats):
            agent = SapSomAgent(seed=0, backend=backend, progress=False)  # type: ignore[arg-type]
            timer = TimedModel(agent.model)
            agent.model = timer  # type: ignore[assignment]
            wall = timed(lambda a=agent: a.pretrain(pretrain).learn(train))
            runs.append((wall, timer.core, timer.model.steps_trained))
            if backend == "native":
                model = timer.model
        runs.sort()
        results[backend] = runs[len(runs) // 2]
    native, gym = results["native"], results["gymnasium"]
    steps = native[2]
    report.add(
        Row(
            "e",
            f"schedule {pretrain}+{train} episodes, native backend ({steps} states)",
            native[0],
            "the same on the gymnasium backend",
            gym[0],
        )
    )
    report.add(
        Row(
            "e",
            "of which core (pretrain_episode/train_episode calls), native run",
            native[1],
            note=f"{native[1] / native[0]:.0%} of the run",
        )
    )
    report.add(
        Row(
            "e",
            "of which env loop (Python + native CartPole), native run",
            native[0] - native[1],
            note=f"{1 - native[1] / native[0]:.0%}",
        )
    )
    report.add(
        Row("e", "of which core, gymnasium run", gym[1], note=f"{gym[1] / gym[0]:.0%} of the run")
    )
    report.add(
        Row(
            "e",
            "of which env loop (Python + gymnasium), gymnasium run",
            gym[0] - gym[1],
            note=f"{1 - gym[1] / gym[0]:.0%}",
        )
    )
    report.add(Row("e", "core per state (gymnasium run)", gym[1] / gym[2], note=f"{gym[2]} states"))
    report.note(
        "(e) 'core' is the time inside the agent's pretrain_episode/train_episode calls "
        "(timed by a forwarding wrapper); 'env loop' is the rest: the random pushes, the env "
        "steps and the list-to-array conversion in Python"
    )
    assert model is not None
    return model


def sweeps(report: Report, budget: Budget, model: SapSom) -> None:
    """(f) the evaluation sweeps of the paper, natively and on gymnasium."""
    from sapsom_rs.agent import SapSomAgent
    from sapsom_rs.env import control_episodes, seeds_for
    from sapsom_rs.paper.experiments.common import goal_grid
    from sapsom_rs.paper.reproduce import ReproduceConfig, evaluate

    tilt = goal_grid(0, 5, 0.25)[: budget.tilt_goals]
    tilted = goal_grid(-0.2, 0.2, 0.025)[: budget.tilted_goals]
    plan: list[tuple[Goal, list[int]]] = [
        (Goal(*BALANCE), seeds_for(0, "balancing", budget.balancing))
    ]
    plan += [
        (Goal((0, 0, 0.2, v), PRECISION), seeds_for(0, "controlled-tilt", budget.runs))
        for v in tilt
    ]
    plan += [
        (Goal((0, 0, v, 0), PRECISION), seeds_for(0, "tilted-balancing", budget.runs))
        for v in tilted
    ]
    episodes = sum(len(s) for _, s in plan)
    print(f"(f) evaluation sweeps, {episodes} episodes, 200-step cap", flush=True)
    native_steps: list[int] = []

    def native() -> None:
        native_steps.clear()
        for goal, seeds in plan:
            native_steps.append(
                int(model.control_cartpole(goal, seeds, horizon=1, max_steps=200).steps.sum())
            )

    t_native = median_time(native, budget.sweep_repeats)
    timer = TimedModel(model)
    gym_steps: list[int] = []

    def gym() -> None:
        timer.core = 0.0
        gym_steps.clear()
        for goal, seeds in plan:
            runs = control_episodes(timer, goal, seeds, backend="gymnasium", max_steps=200)  # type: ignore[arg-type]
            gym_steps.append(sum(e.steps for e in runs))

    t_gym = median_time(gym, budget.gym_sweep_repeats)
    ns, gs = sum(native_steps), sum(gym_steps)
    report.add(
        Row(
            "f",
            f"sweeps, {episodes} episodes, control_cartpole ({ns} steps)",
            t_native,
            f"gymnasium backend ({gs} steps)",
            t_gym,
        )
    )
    report.add(
        Row(
            "f",
            "per control step, native",
            t_native / ns,
            "per step, gymnasium backend",
            t_gym / gs,
        )
    )
    report.add(
        Row(
            "f",
            "of which the decisions (planner.act), gymnasium backend",
            timer.core,
            note=f"{timer.core / t_gym:.0%} of the gymnasium run",
        )
    )
    config = ReproduceConfig() if budget.balancing == 100 else ReproduceConfig.quick_config()
    agent = SapSomAgent.from_model(model, backend="native", progress=False)
    tasks = ("balancing", "controlled_tilt", "tilted_balancing")
    t_eval = median_time(
        lambda: evaluate(agent, config, tasks=tasks, log=lambda _: None), budget.sweep_repeats
    )
    report.add(
        Row(
            "f",
            "reproduce.evaluate, native (imprinted + raw goal, fast tilt runs included)",
            t_eval,
            note="twice the sweeps above plus 2 x 5 fast-tilt episodes, with result assembly",
        )
    )
    report.note(
        "(f) the native and gymnasium CartPoles draw their reset states from different streams, so "
        "their episodes (and step counts) differ; compare per step. control_cartpole runs its "
        "episodes on all cores (2 here); everything else in this script is single-threaded"
    )


# ---------------------------------------------------------------------- main


def machine() -> list[str]:
    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    blas = "threadpoolctl not installed"
    try:
        from threadpoolctl import threadpool_info

        blas = "; ".join(
            f"{i.get('internal_api')} {i.get('version')} {i.get('architecture', '')} "
            f"threads={i.get('num_threads')}"
            for i in threadpool_info()
        )
    except ImportError:
        pass
    coretype = {v: os.environ.get(v, "unset") for v in ("OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE")}
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    return [
        f"- machine: {os.cpu_count()} CPUs, {cpu}, {platform.platform()}; "
        f"load average at start {load} (anything else running skews the times)",
        f"- Python {platform.python_version()}, numpy {np.__version__}, "
        f"sapsom_rs {sapsom_rs.__version__}",
        f"- BLAS: {blas}; OPENBLAS_NUM_THREADS=1; "
        + ", ".join(f"{k}={v}" for k, v in coretype.items()),
    ]


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="a fast smoke run (under 30 s)")
    parser.add_argument("--out", type=Path, default=None, help="write the markdown table here")
    parser.add_argument(
        "--only", default="abcdef", help="the sections to run, e.g. 'ad' (default: all)"
    )
    args = parser.parse_args(argv)
    budget = QUICK if args.quick else Budget()
    header = machine()
    print("\n".join(header), flush=True)
    ref = load_reference()
    report = Report()
    start = time.perf_counter()
    codebook = pretrained_codebook(budget.pretrain_for_codebook)
    if "a" in args.only:
        joint_step(report, budget, ref, codebook)
    if "b" in args.only:
        som_step(report, budget, ref, codebook)
    model: SapSom | None = None
    if any(s in args.only for s in "cef"):
        model = schedule(report, budget) if "e" in args.only else None
        if model is None:
            from sapsom_rs.agent import SapSomAgent

            model = (
                SapSomAgent(seed=0, backend="native", progress=False)
                .pretrain(budget.schedule[0])
                .learn(budget.schedule[1])
                .model
            )
    if "c" in args.only and model is not None:
        decision(report, budget, ref, model)
    if "d" in args.only:
        cartpole_step(report, budget)
    if "f" in args.only and model is not None:
        sweeps(report, budget, model)
    order = "abcdef"
    report.rows.sort(key=lambda r: order.index(r.section))
    elapsed = time.perf_counter() - start
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    quick = " --quick" if args.quick else ""
    title = f"## compare.py{quick} ({elapsed:.0f} s, load average at end {load})"
    text = report.markdown([title, "", *header])
    print()
    print(text)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text)
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
