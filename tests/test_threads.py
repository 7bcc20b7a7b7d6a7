"""Threads and the GIL.

- Long calls release the GIL: a pure-Python thread keeps making progress while
  the call runs (measured as the longest pause between its steps, which would
  be the whole call if the GIL were held).
- One model shared by several threads: concurrent reads give exactly the
  sequential results; a write waits for the calls inside the model to finish
  (and they for it), the GIL released while it waits: no call is refused,
  none waits forever, and the model afterwards is bit-identical to the calls
  replayed in the order they got through.
- Several models in several threads run concurrently.

No assertion depends on how fast this machine is; the speedup of two models in
two threads is printed, not asserted.
"""

from __future__ import annotations

import itertools
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from sapsom_rs import MAX_HORIZON, CartPole, Goal, SapSom

BALANCE = Goal([0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 1.0])
LEAN = Goal([0.0, 0.0, 0.05, 0.0], [0.0, 0.0, 1.0, 0.0], imprint=False)


def _cartpole_episodes(n: int, seed: int) -> list[tuple[Any, Any]]:
    pole, rng = CartPole(seed=seed), np.random.default_rng(seed)
    episodes = []
    for k in range(n):
        states, actions = [pole.reset(1000 * seed + k)], []
        for _ in range(200):
            action = int(rng.integers(0, 2))
            obs, fell = pole.step(action)
            states.append(obs)
            actions.append(action)
            if fell:
                break
        episodes.append((np.asarray(states, np.float32), np.asarray(actions, np.int64)))
    return episodes


def _trained_bytes() -> bytes:
    model = SapSom(rows=16, cols=16, seed=3)
    for states, actions in _cartpole_episodes(60, seed=1):
        model.train_episode(states, actions)
    return model.to_bytes()


TRAINED = _trained_bytes()
RNG = np.random.default_rng(0)
PROBES = RNG.normal(0.0, 0.05, size=(400, 4)).astype(np.float32)


def snapshot(model: SapSom) -> tuple[Any, ...]:
    return (
        model.codebook.tobytes(),
        model.transitions.tobytes(),
        model.episodes_trained,
        model.steps_trained,
        model.transitions_trained,
    )


def long_episode(n: int, seed: int) -> tuple[Any, Any]:
    rng = np.random.default_rng(seed)
    return (
        rng.normal(0.0, 0.1, size=(n + 1, 4)).astype(np.float32),
        rng.integers(0, 2, size=n),
    )


def run_threads(targets: list[Callable[[], None]]) -> None:
    threads = [threading.Thread(target=t) for t in targets]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=120)
        assert not t.is_alive(), "a thread hung"


# -- concurrent reads ------------------------------------------------------------------

READS: dict[str, Callable[[SapSom], object]] = {
    "act_batch h1": lambda m: m.act_batch(PROBES, BALANCE).tobytes(),
    "act_batch h3": lambda m: m.act_batch(PROBES, BALANCE, horizon=3).tobytes(),
    "act_batch lean h2": lambda m: m.act_batch(PROBES, LEAN, horizon=2).tobytes(),
    "act": lambda m: [m.act(u, LEAN, horizon=4) for u in PROBES[:20]],
    "plan": lambda m: m.plan(PROBES[0], BALANCE, horizon=7).actions.tobytes(),
    "predict": lambda m: m.predict(PROBES[1], [0, 1, 1, 0, 1]).tobytes(),
    "predict expectation": lambda m: m.predict(
        PROBES[2], [1, 0, 1], readout="expectation"
    ).tobytes(),
    "predict_units": lambda m: [x.tobytes() for x in m.predict_units(PROBES[3], [1, 1, 0])],
    "winners": lambda m: m.winners(PROBES).tobytes(),
    "winner": lambda m: m.winner(PROBES[4]),
    "recognition_density": lambda m: m.recognition_density(PROBES[5]).tobytes(),
    "quantization_error": lambda m: m.quantization_error(PROBES),
    "topographic_error": lambda m: m.topographic_error(PROBES),
    "next_units": lambda m: m.next_units().tobytes(),
    "distance_map": lambda m: m.distance_map().tobytes(),
    "control_cartpole": lambda m: m.control_cartpole(
        BALANCE, np.arange(16), max_steps=60
    ).states.tobytes(),
    "codebook": lambda m: m.codebook.tobytes(),
    "to_bytes": lambda m: m.to_bytes(),
}


def test_concurrent_reads_of_one_model_equal_the_sequential_results() -> None:
    model = SapSom.from_bytes(TRAINED)
    expected = {name: read(model) for name, read in READS.items()}
    names = list(READS)
    problems: list[str] = []
    barrier = threading.Barrier(4)

    def reader(k: int) -> None:
        barrier.wait()
        order = names[k:] + names[:k]  # each thread mixes goals and calls differently
        for _ in range(6):
            for name in order:
                try:
                    if READS[name](model) != expected[name]:
                        problems.append(f"thread {k}: {name} differs")
                except BaseException as error:
                    problems.append(f"thread {k}: {name}: {type(error).__name__}: {error}")

    run_threads([lambda k=k: reader(k) for k in range(4)])
    assert not problems, "\n".join(problems[:20])
    assert snapshot(model) == snapshot(SapSom.from_bytes(TRAINED)), "reading changed the model"


# -- writers among readers ----------------------------------------------------------


def test_training_while_other_threads_read_waits_never_a_race() -> None:
    """A writer trains episodes while three readers query the same model. No call is
    refused or fails (a call waits for the model, the GIL released); afterwards the model
    equals the episodes trained in order (bit for bit), and every read was a valid
    answer."""
    model = SapSom.from_bytes(TRAINED)
    episodes = [long_episode(3000, seed) for seed in range(12)]
    reads = {"ok": 0}
    problems: list[str] = []
    done = threading.Event()
    big = np.repeat(PROBES, 50, axis=0)

    def writer() -> None:
        try:
            for states, actions in episodes:
                model.train_episode(states, actions)
        except BaseException as error:
            problems.append(f"writer: {error!r}")
        finally:
            done.set()

    def reader(k: int) -> None:
        calls = [
            lambda: model.act_batch(big, BALANCE, horizon=2),
            lambda: model.winners(big),
            lambda: np.asarray([model.quantization_error(big)]),
            lambda: np.asarray([model.act(PROBES[k], BALANCE)]),
        ]
        while not done.is_set():
            for call in calls:
                try:
                    out = call()
                except BaseException as error:
                    problems.append(f"reader {k}: {type(error).__name__}: {error}")
                    continue
                reads["ok"] += 1
                if out.dtype.kind == "i" and not (out.min() >= 0 and out.max() < 256):
                    problems.append(f"reader {k}: answer out of range: {out}")
                if out.dtype.kind == "f" and not np.all(np.isfinite(out)):
                    problems.append(f"reader {k}: non-finite answer")

    run_threads([writer, *[lambda k=k: reader(k) for k in range(3)]])
    print(f"\nreaders: {reads['ok']} answers while the writer trained")
    assert not problems, "\n".join(problems[:20])
    assert reads["ok"] > 0
    replay = SapSom.from_bytes(TRAINED)
    for states, actions in episodes:
        replay.train_episode(states, actions)
    assert snapshot(model) == snapshot(replay)


def test_two_writers_on_one_model_take_turns() -> None:
    """Two threads train the same episode ten times each on one model: every call gets
    through, one after the other; the result is the episode trained twenty times."""
    model = SapSom.from_bytes(TRAINED)
    states, actions = long_episode(3000, seed=99)
    problems: list[str] = []
    barrier = threading.Barrier(2)

    def writer() -> None:
        barrier.wait()
        for _ in range(10):
            try:
                model.train_episode(states, actions)
            except BaseException as error:
                problems.append(repr(error))

    run_threads([writer, writer])
    assert not problems, problems
    replay = SapSom.from_bytes(TRAINED)
    for _ in range(20):
        replay.train_episode(states, actions)
    assert snapshot(model) == snapshot(replay)


def _read_during_a_write(delay: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A long read (the winners of 2,000,000 states, a few tenths of a second) on one
    thread while the main thread, ``delay`` s after the read began, reverses the codebook:
    the read's winners, and the probes' winners before and after the write."""
    model = SapSom.from_bytes(TRAINED)
    codebook = model.codebook
    before = model.winners(PROBES)
    big = np.repeat(PROBES, 5000, axis=0)
    started = threading.Event()
    result: list[np.ndarray] = []

    def long_read() -> None:
        started.set()
        result.append(model.winners(big))  # reads the model's map throughout

    reader = threading.Thread(target=long_read)
    reader.start()
    started.wait()
    time.sleep(delay)  # the read is inside Rust, holding the model
    model.codebook = codebook[::-1]  # waits for the read
    reader.join()
    return result[0], np.repeat(before, 5000), np.repeat(model.winners(PROBES), 5000)


def test_a_write_during_a_long_read_waits_for_it() -> None:
    """While one thread runs a long read of the model (the GIL released), a write from the
    main thread waits until the read is done, then goes through: the read sees one map
    throughout, never a mix. The write reverses the codebook, so every probe's winner after
    it differs; which came first is read off the result, not off clocks. (Decisions are made
    by a planner, a copy: ``act_batch`` holds the model only while it compiles one.)"""
    for attempt in range(5):
        winners, old, new = _read_during_a_write(0.05 * (attempt + 1))
        assert np.all(old != new)
        assert np.array_equal(winners, old) or np.array_equal(winners, new), (
            "the write went through during the read"
        )
        if np.array_equal(winners, old):
            return  # the read began first and the write waited for it
    pytest.fail("the read never began before the write")


def test_four_threads_training_and_acting_on_one_model() -> None:
    """Four threads each train their own episodes on one model and act between them: no
    error, no deadlock, and every episode is counted."""
    model = SapSom.from_bytes(TRAINED)
    start = model.episodes_trained
    problems: list[str] = []
    barrier = threading.Barrier(4)

    def work(k: int) -> None:
        barrier.wait()
        try:
            for states, actions in _cartpole_episodes(15, seed=10 + k):
                model.train_episode(states, actions)
                action = model.act(states[0], BALANCE, planner="value")
                assert action in (0, 1)
                model.act_batch(PROBES, BALANCE)
        except BaseException as error:
            problems.append(f"thread {k}: {type(error).__name__}: {error}")

    run_threads([lambda k=k: work(k) for k in range(4)])
    assert not problems, "\n".join(problems)
    assert model.episodes_trained == start + 4 * 15


def test_shared_goals_and_cartpoles_across_threads() -> None:
    distances = [BALANCE.distance(u) for u in PROBES]
    pole = CartPole(seed=1)
    problems: list[str] = []

    def work() -> None:
        for _ in range(20):
            if [BALANCE.distance(u) for u in PROBES] != distances:
                problems.append("Goal.distance differs")
            try:
                pole.step(1)
                pole.state = [0.0, 0.0, 0.0, 0.0]
            except BaseException as error:
                problems.append(f"{type(error).__name__}: {error}")

    run_threads([work] * 4)
    assert not problems, problems[:10]


# -- the GIL ------------------------------------------------------------------------


@contextmanager
def spinner() -> Iterator[list[float]]:
    """A pure-Python thread that records the time of each of its steps."""
    stamps: list[float] = []
    stop = threading.Event()

    def spin() -> None:
        clock, append = time.perf_counter, stamps.append
        while not stop.is_set():
            append(clock())
            for _ in range(50):
                pass

    interval = sys.getswitchinterval()
    sys.setswitchinterval(0.001)
    thread = threading.Thread(target=spin)
    thread.start()
    while len(stamps) < 10:
        time.sleep(0.001)
    try:
        yield stamps
    finally:
        stop.set()
        thread.join()
        sys.setswitchinterval(interval)


def pauses(stamps: list[float], start: float, end: float) -> list[float]:
    """The gaps between a spinner's steps during [start, end]."""
    inside = [start, *[t for t in stamps if start < t < end], end]
    return [b - a for a, b in itertools.pairwise(inside)]


#: A gap shorter than this is the spinner running (or the OS switching threads).
RUNNING = 0.02


def _bytes_64() -> bytes:
    return SapSom(rows=64, cols=64, seed=1).to_bytes()


def _load(path: Path) -> Callable[[], object]:
    path.write_bytes(_bytes_64())
    return lambda: SapSom.load(path)


def _trained() -> SapSom:
    return SapSom.from_bytes(TRAINED)


def _many(n: int) -> Any:
    return np.random.default_rng(1).normal(0, 0.1, (n, 4)).astype(np.float32)


def long_calls(tmp: Path) -> dict[str, Callable[[], Callable[[], object]]]:
    """Each entry builds its inputs and returns the long call (a tenth of a second or more)."""
    big_file = tmp / "big.safetensors"
    return {
        "train_episode": lambda: partial(_trained().train_episode, *long_episode(36000, 1)),
        "pretrain_episode": lambda: partial(
            _trained().pretrain_episode, _many(240_000), sigma=1.0, eta=0.01
        ),
        "winners": lambda: partial(_trained().winners, _many(1_200_000)),
        "quantization_error": lambda: partial(_trained().quantization_error, _many(1_200_000)),
        "topographic_error": lambda: partial(_trained().topographic_error, _many(400_000)),
        "act_batch": lambda: partial(_trained().act_batch, _many(1_200_000), BALANCE),
        "predict(expectation)": lambda: partial(
            _trained().predict, PROBES[0], np.zeros(30000, np.int64), readout="expectation"
        ),
        "predict(mode), 6e6 actions": lambda: partial(
            _trained().predict, PROBES[0], np.zeros(6 * 10**6, np.int64)
        ),
        "predict_units, 1e7 actions": lambda: partial(
            _trained().predict_units, PROBES[0], np.zeros(10**7, np.int64)
        ),
        "control_cartpole": lambda: partial(
            _trained().control_cartpole, BALANCE, np.arange(10000), max_steps=500
        ),
        "act(horizon=MAX_HORIZON), 64 actions": lambda: partial(
            SapSom(rows=32, cols=32, n_actions=64).act, PROBES[0], BALANCE, horizon=MAX_HORIZON
        ),
        "plan(horizon=MAX_HORIZON), 64 actions": lambda: partial(
            SapSom(rows=32, cols=32, n_actions=64).plan, PROBES[0], BALANCE, horizon=MAX_HORIZON
        ),
        "Goal.from_demonstration": lambda: partial(Goal.from_demonstration, _many(6 * 10**6)),
        "to_bytes (64x64)": lambda: SapSom(rows=64, cols=64).to_bytes,
        "from_bytes (64x64)": lambda: partial(SapSom.from_bytes, _bytes_64()),
        "save (64x64)": lambda: partial(SapSom(rows=64, cols=64).save, big_file),
        "load (64x64)": lambda: _load(big_file),
        "transitions getter (64x64)": lambda: partial(
            getattr, SapSom(rows=64, cols=64), "transitions"
        ),
    }


LONG_CALL_NAMES = list(long_calls(Path("unused")))  # the names only: nothing is built


@pytest.mark.parametrize("name", LONG_CALL_NAMES)
def test_long_calls_release_the_gil(name: str, tmp_path: Path) -> None:
    call = long_calls(tmp_path)[name]()
    with spinner() as stamps:
        start = time.perf_counter()
        call()
        end = time.perf_counter()
    took = end - start
    # Each workload is sized to be long; a call this short would test nothing.
    assert took >= 0.08, f"{name} took only {took * 1000:.0f} ms: enlarge its workload"
    gaps = pauses(stamps, start, end)
    running = sum(g for g in gaps if g < RUNNING)
    print(
        f"\n{name}: {took * 1000:.0f} ms; a Python thread ran for {running * 1000:.0f} ms of it "
        f"(longest pause {max(gaps) * 1000:.0f} ms)"
    )
    # Holding the GIL throughout leaves one pause as long as the call and no running time;
    # converting the input under the GIL and computing without it leaves the computing part.
    assert running > 0.25 * took, (
        f"a Python thread ran for only {running * 1000:.0f} ms of a {took * 1000:.0f} ms call "
        f"(longest pause {max(gaps) * 1000:.0f} ms): the call holds the GIL"
    )


def test_models_in_separate_threads_run_concurrently() -> None:
    """While one thread trains a long episode on model A, another thread completes many
    calls on model B (impossible if either call held the GIL). Both models end up exactly
    as if trained alone."""
    a, b = SapSom.from_bytes(TRAINED), SapSom.from_bytes(TRAINED)
    long_states, long_actions = long_episode(15000, seed=5)
    short = long_episode(50, seed=6)
    window: dict[str, float] = {}
    b_done: list[float] = []
    a_finished = threading.Event()

    def train_a() -> None:
        window["start"] = time.perf_counter()
        a.train_episode(long_states, long_actions)
        window["end"] = time.perf_counter()
        a_finished.set()

    def train_b() -> None:
        while not a_finished.is_set():
            b.train_episode(*short)
            b_done.append(time.perf_counter())

    run_threads([train_a, train_b])
    during = [t for t in b_done if window["start"] < t < window["end"]]
    print(
        f"\nmodel A: one call of {(window['end'] - window['start']) * 1000:.0f} ms; "
        f"model B completed {len(during)} calls meanwhile"
    )
    assert len(during) >= 3
    alone_a, alone_b = SapSom.from_bytes(TRAINED), SapSom.from_bytes(TRAINED)
    alone_a.train_episode(long_states, long_actions)
    for _ in b_done:
        alone_b.train_episode(*short)
    assert snapshot(a) == snapshot(alone_a)
    assert snapshot(b) == snapshot(alone_b)


def test_report_speedup_of_two_models_in_two_threads() -> None:
    """Informational (printed, not asserted: this machine may be busy)."""
    episode = long_episode(8000, seed=7)
    models = [SapSom.from_bytes(TRAINED) for _ in range(4)]
    start = time.perf_counter()
    models[0].train_episode(*episode)
    models[1].train_episode(*episode)
    sequential = time.perf_counter() - start
    start = time.perf_counter()
    run_threads(
        [lambda: models[2].train_episode(*episode), lambda: models[3].train_episode(*episode)]
    )
    parallel = time.perf_counter() - start
    print(
        f"\ntwo train_episode calls: {sequential * 1000:.0f} ms one after the other, "
        f"{parallel * 1000:.0f} ms in two threads (speedup {sequential / parallel:.2f}x)"
    )
    assert snapshot(models[2]) == snapshot(models[0]) == snapshot(models[3])
