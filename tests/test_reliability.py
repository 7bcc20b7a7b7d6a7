"""Reliability of the Python API: bad input, broken files, saves, determinism.

Every public entry point is handed every class of bad input listed below.
The only acceptable answers are a valid result or a ``SapSomError`` (a
``ValueError``) whose message names the offending argument or value; for model
files a ``ModelFileError`` (an ``OSError``), ``FileNotFoundError`` or
``IsADirectoryError``. Never a ``PanicException``, a crash, a hang or a huge
allocation. Property-based tests (hypothesis, derandomized so that the number
of inputs is the same on every run) feed arbitrary shapes, dtypes and values.

The number of bad inputs tried is counted in ``TRIED`` and printed by the last
test of the module (``test_zz_report_how_many_bad_inputs_were_tried``).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import random
import re
import resource
import signal
import subprocess
import sys
import textwrap
import time
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import sapsom_rs
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from sapsom_rs import (
    MAX_HORIZON,
    CartPole,
    Goal,
    ModelFileError,
    SapSom,
    SapSomError,
    exponential_schedule,
)

NAN, INF = math.nan, math.inf

#: How many bad (or arbitrary) inputs each part of this module tried.
TRIED: dict[str, int] = {
    "explicit bad inputs": 0,
    "weird objects x entry points": 0,
    "hypothesis inputs": 0,
    "broken model files": 0,
}

#: Generous bound for "refused quickly" (the checks take microseconds).
QUICK_SECONDS = 2.0

# -- fixtures and helpers ------------------------------------------------------------


def _episode(pole: CartPole, rng: np.random.Generator, seed: int) -> tuple[Any, Any]:
    states = [pole.reset(seed)]
    actions: list[int] = []
    for _ in range(60):
        action = int(rng.integers(0, 2))
        obs, fell = pole.step(action)
        actions.append(action)
        states.append(obs)
        if fell:
            break
    return np.asarray(states, dtype=np.float32), np.asarray(actions, dtype=np.int64)


def _train(model: SapSom, episodes: int, seed: int = 0) -> SapSom:
    pole, rng = CartPole(seed=seed), np.random.default_rng(seed)
    for k in range(episodes):
        model.train_episode(*_episode(pole, rng, 1000 * seed + k))
    return model


#: A small trained model, as bytes: every test loads its own copy.
TRAINED = _train(SapSom(rows=4, cols=4, seed=1), episodes=8).to_bytes()
#: The same model without the continuous readouts: the codebook and the
#: transitions are its only tensors, the layout the broken-file cases edit.
#: (``tests/file.rs`` breaks the readout tensors.)
WITHOUT_READOUTS = _train(
    SapSom(rows=4, cols=4, seed=1, learn_readouts=False), episodes=8
).to_bytes()
BALANCE = Goal([0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 1.0])


@dataclass
class Ctx:
    """What a bad-input case acts on: a trained 4x4 model (dim 4, 2 actions)."""

    model: SapSom
    goal: Goal
    pole: CartPole
    streamed: bool = False


def make_ctx() -> Ctx:
    return Ctx(SapSom.from_bytes(TRAINED), BALANCE, CartPole(seed=0))


@pytest.fixture
def ctx() -> Ctx:
    return make_ctx()


def snapshot(model: SapSom) -> tuple[object, ...]:
    """Everything a model learned, for before/after comparisons."""
    return (
        model.codebook.tobytes(),
        model.transitions.tobytes(),
        model.episodes_pretrained,
        model.episodes_trained,
        model.steps_trained,
        model.transitions_trained,
        model.episode_open,
    )


def streamed(call: Callable[[SapSom], object]) -> Callable[[Ctx], object]:
    """``call`` inside an open streamed episode (closed again afterwards)."""

    def run(c: Ctx) -> object:
        c.model.begin_episode([0.0, 0.0, 0.0, 0.0])
        c.streamed = True
        opened = snapshot(c.model)
        try:
            return call(c.model)
        except SapSomError:
            assert snapshot(c.model) == opened, "a refused call changed the open episode"
            raise
        finally:
            if c.model.episode_open:
                c.model.end_episode()

    return run


def run_python(code: str, *args: str, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    """Runs ``code`` in a fresh interpreter of this virtualenv."""
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code), *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )


def is_panic(error: BaseException) -> bool:
    return type(error).__name__ == "PanicException"


# -- the bad-input classes, per entry point --------------------------------------------

Case = Any  # a pytest.param(call, pattern, id=...)


def single_state_cases(entry: str, call: Callable[[Ctx, object], object], name: str) -> list[Case]:
    """The bad-input classes of an argument that takes one state of dim 4."""
    bad = [
        ("3-vector", [0.0, 0.0, 0.0], r"1-d array of 4 numbers, got shape \(3,\)"),
        ("5-vector", [0.0] * 5, r"got shape \(5,\)"),
        ("2-d state", [[0.0, 0.0, 0.0, 0.0]], r"1-d array of 4 numbers, got shape \(1, 4\)"),
        ("0-d", 0.5, r"got shape \(\)"),
        ("empty", [], r"got shape \(0,\)"),
        ("None", None, r"got shape \(\)"),
        ("NaN", [0.0, NAN, 0.0, 0.0], r"must be finite, but entry 1 is NaN"),
        ("inf", [0.0, 0.0, INF, 0.0], r"must be finite, but entry 2 is inf"),
        ("-inf", [-INF, 0.0, 0.0, 0.0], r"must be finite, but entry 0 is -inf"),
        ("beyond float32", [0.0, 0.0, 0.0, 1e39], r"entry 3 = \d+ is beyond the float32 range"),
        ("strings", ["a", "b", "c", "d"], r"must be an array of real numbers"),
        ("ragged", [[0.0, 0.0], [0.0]], r"must be an array of real numbers"),
        ("objects", np.array([object()] * 4, dtype=object), r"must be an array of real numbers"),
    ]
    return [
        pytest.param(
            (lambda c, v=value: call(c, v)),
            rf"(?<![\w]){name}(?![\w]).*{pattern}",
            id=f"{entry}: {label}",
        )
        for label, value, pattern in bad
    ]


def batch_cases(entry: str, call: Callable[[Ctx, object], object], name: str) -> list[Case]:
    """The bad-input classes of an argument that takes rows of states of dim 4."""
    rows = np.zeros((3, 4))
    with_nan, with_inf, with_huge = rows.copy(), rows.copy(), rows.copy()
    with_nan[2, 1], with_inf[0, 3], with_huge[1, 0] = NAN, INF, -1e39
    bad = [
        ("1-d", [0.0, 0.0, 0.0, 0.0], r"2-d array of shape \(n >= 1, 4\), got shape \(4,\)"),
        ("wrong dim", np.zeros((3, 3)), r"got shape \(3, 3\)"),
        ("3-d", np.zeros((2, 2, 4)), r"got shape \(2, 2, 4\)"),
        ("empty", np.zeros((0, 4)), r"got shape \(0, 4\)"),
        ("empty list", [], r"got shape \(0,\)"),
        ("None", None, r"got shape \(\)"),
        ("NaN", with_nan, r"must be finite, but entry 9 is NaN"),
        ("inf", with_inf, r"must be finite, but entry 3 is inf"),
        ("beyond float32", with_huge, r"entry 4 = -\d+ is beyond the float32 range"),
        ("strings", [["a"] * 4] * 3, r"must be an array of real numbers"),
        ("ragged", [[0.0] * 4, [0.0] * 3], r"must be an array of real numbers"),
    ]
    return [
        pytest.param(
            (lambda c, v=value: call(c, v)),
            rf"(?<![\w]){name}(?![\w]).*{pattern}",
            id=f"{entry}: {label}",
        )
        for label, value, pattern in bad
    ]


def actions_cases(entry: str, call: Callable[[Ctx, object], object]) -> list[Case]:
    """The bad-input classes of an ``actions`` argument (the model has 2 actions)."""
    bad = [
        ("out of range", [0, 2], r"actions must be in 0\.\.2, got 2"),
        (
            "out of range, numpy",
            np.array([1, 7], dtype=np.uint8),
            r"actions must be in 0\.\.2, got 7",
        ),
        ("negative", [0, -1], r"actions must be >= 0, but entry 1 is -1"),
        ("fractional", [0.0, 0.5], r"actions must be integers, got dtype float64"),
        ("integral floats", [0.0, 1.0], r"actions must be integers, got dtype float64"),
        (
            "float32",
            np.array([0, 1], dtype=np.float32),
            r"actions must be integers, got dtype float32",
        ),
        ("strings", ["0", "1"], r"actions must be integers, got dtype <U1"),
        ("2-d", [[0], [1]], r"actions must be a 1-d array of integers, got shape \(2, 1\)"),
        ("0-d", 1, r"actions must be a 1-d array of integers, got shape \(\)"),
        ("None", None, r"actions must be a 1-d array of integers, got shape \(\)"),
        ("objects", np.array([0, object()], dtype=object), r"actions must be integers"),
        ("complex", np.array([0, 1j]), r"actions must be integers, got dtype complex128"),
    ]
    return [
        pytest.param((lambda c, v=value: call(c, v)), pattern, id=f"{entry}: actions {label}")
        for label, value, pattern in bad
    ]


def action_scalar_cases(entry: str, call: Callable[[Ctx, object], object], top: str) -> list[Case]:
    """The bad-input classes of one ``action`` (an integer)."""
    bad = [
        ("out of range", 2, rf"{top}, got 2"),
        ("negative", -1, r"action must be >= 0, got -1"),
        ("fractional", 0.5, r"action must be an integer, got 0\.5"),
        ("integral float", 1.0, r"action must be an integer, got 1\.0"),
        ("string", "1", r"action must be an integer"),
        ("None", None, r"action must be an integer, got None"),
        ("array", np.array([1, 0]), r"action must be an integer"),
    ]
    return [
        pytest.param((lambda c, v=value: call(c, v)), pattern, id=f"{entry}: action {label}")
        for label, value, pattern in bad
    ]


def horizon_cases(entry: str, call: Callable[[Ctx, object], object]) -> list[Case]:
    limit = rf"horizon must be in 1\.\.={MAX_HORIZON}"
    bad = [
        ("zero", 0, rf"{limit}, got 0"),
        ("above the limit", MAX_HORIZON + 1, rf"{limit}, got {MAX_HORIZON + 1}"),
        ("exploding search", 10**9, rf"{limit}, got 1000000000"),
        ("negative", -1, r"horizon"),
        ("beyond 64 bits", 2**64, r"horizon"),
    ]
    return [
        pytest.param((lambda c, v=value: call(c, v)), pattern, id=f"{entry}: horizon {label}")
        for label, value, pattern in bad
    ]


def _param(value: dict[str, Any]) -> Callable[[Ctx], object]:
    return lambda c: SapSom(**({"rows": 4, "cols": 4} | value))


HYPERPARAMETER_CASES = [
    pytest.param(
        _param(kw), pattern, id=f"SapSom({', '.join(f'{k}={v!r}' for k, v in kw.items())})"
    )
    for kw, pattern in [
        ({"rows": 0}, r"at least one row and one column, got rows=0 cols=4"),
        ({"cols": 0}, r"at least one row and one column, got rows=4 cols=0"),
        ({"rows": -1}, r"rows"),
        ({"cols": -3}, r"cols"),
        ({"rows": 2**64}, r"rows"),
        ({"dim": 0}, r"dim must be in 1\.\.=4096, got 0"),
        ({"dim": 4097}, r"dim must be in 1\.\.=4096, got 4097"),
        ({"dim": 10**12}, r"dim must be in 1\.\.=4096, got 1000000000000"),
        ({"dim": -1}, r"dim"),
        ({"n_actions": 0}, r"n_actions must be in 1\.\.=256, got 0"),
        ({"n_actions": 257}, r"n_actions must be in 1\.\.=256, got 257"),
        ({"n_actions": -2}, r"n_actions"),
        ({"seed": -1}, r"seed"),
        ({"seed": 2**64}, r"seed"),
        ({"sigma0": 0.0}, r"sigma0 must be finite and > 0, got 0"),
        ({"sigma0": -1.0}, r"sigma0 must be finite and > 0, got -1"),
        ({"sigma0": NAN}, r"sigma0 must be finite and > 0, got NaN"),
        ({"sigma0": INF}, r"sigma0 must be finite and > 0, got inf"),
        ({"sigma_min": 0.0}, r"sigma_min must be finite and > 0, got 0"),
        ({"sigma_min": -0.5}, r"sigma_min must be finite and > 0, got -0\.5"),
        ({"sigma_min": NAN}, r"sigma_min must be finite and > 0, got NaN"),
        ({"sigma_min": INF}, r"sigma_min must be finite and > 0, got inf"),
        ({"som_learning_rate": -0.01}, r"som_learning_rate must be in \[0, 1\], got -0\.01"),
        ({"som_learning_rate": 1.01}, r"som_learning_rate must be in \[0, 1\], got 1\.01"),
        ({"som_learning_rate": NAN}, r"som_learning_rate must be in \[0, 1\], got NaN"),
        ({"som_learning_rate": INF}, r"som_learning_rate must be in \[0, 1\], got inf"),
        ({"transition_learning_rate": -0.01}, r"transition_learning_rate .*got -0\.01"),
        ({"transition_learning_rate": 1.5}, r"transition_learning_rate .*got 1\.5"),
        ({"transition_learning_rate": NAN}, r"transition_learning_rate .*got NaN"),
        ({"support_threshold": -0.1}, r"support_threshold must be in \[0, 1\), got -0\.1"),
        ({"support_threshold": 1.0}, r"support_threshold must be in \[0, 1\), got 1"),
        ({"support_threshold": NAN}, r"support_threshold must be in \[0, 1\), got NaN"),
    ]
] + [
    pytest.param((lambda c, kw=kw: SapSom(**kw)), pattern, id=f"SapSom({kw}) too large or empty")
    for kw, pattern in [
        ({"rows": 1, "cols": 1}, r"at least 2 units \(rows \* cols\), got rows=1 cols=1"),
        ({"rows": 100_000, "cols": 100_000}, r"100000x100000 map .*limit of 4 GiB"),
        ({"rows": 182, "cols": 182, "n_actions": 1}, r"182x182 map with 1 actions .*limit"),
        ({"rows": 64, "cols": 64, "n_actions": 256}, r"64x64 map with 256 actions .*limit"),
    ]
]

PRETRAIN_CASES = [
    pytest.param(
        (lambda c, kw=kw: c.model.pretrain_episode(np.zeros((3, 4)), **kw)),
        pattern,
        id=f"pretrain_episode({kw})",
    )
    for kw, pattern in [
        ({"sigma": 0.0, "eta": 0.1}, r"sigma must be finite and > 0, got 0"),
        ({"sigma": -1.0, "eta": 0.1}, r"sigma must be finite and > 0, got -1"),
        ({"sigma": NAN, "eta": 0.1}, r"sigma must be finite and > 0, got NaN"),
        ({"sigma": INF, "eta": 0.1}, r"sigma must be finite and > 0, got inf"),
        ({"sigma": 1.0, "eta": -0.1}, r"eta must be in \[0, 1\], got -0\.1"),
        ({"sigma": 1.0, "eta": 1.5}, r"eta must be in \[0, 1\], got 1\.5"),
        ({"sigma": 1.0, "eta": NAN}, r"eta must be in \[0, 1\], got NaN"),
    ]
]

EPISODE_CASES = [
    pytest.param(
        (lambda c, n=n, k=k: c.model.train_episode(np.zeros((n, 4)), [0] * k)),
        pattern,
        id=f"train_episode: {n} states, {k} actions",
    )
    for n, k, pattern in [
        (3, 1, r"an episode of 1 actions needs 2 states, got 3"),
        (2, 3, r"an episode of 3 actions needs 4 states, got 2"),
        (1, 1, r"an episode of 1 actions needs 2 states, got 1"),
        (0, 0, r"states must be a 2-d array of shape \(n >= 1, 4\), got shape \(0, 4\)"),
    ]
]

STREAMING_ORDER_CASES = [
    pytest.param(
        lambda c: c.model.observe(0, [0.0] * 4),
        r"no episode is open; call begin_episode first",
        id="observe without begin_episode",
    ),
    pytest.param(
        lambda c: c.model.end_episode(),
        r"no episode is open; call begin_episode first",
        id="end_episode without begin_episode",
    ),
    pytest.param(
        streamed(lambda m: m.begin_episode([0.0] * 4)),
        r"cannot begin an episode while a streamed episode is open; call end_episode first",
        id="begin_episode twice",
    ),
    pytest.param(
        streamed(lambda m: m.train_episode(np.zeros((2, 4)), [0])),
        r"cannot train an episode while a streamed episode is open",
        id="train_episode while streaming",
    ),
    pytest.param(
        streamed(lambda m: m.pretrain_episode(np.zeros((2, 4)), sigma=1.0, eta=0.1)),
        r"cannot pretrain while a streamed episode is open",
        id="pretrain_episode while streaming",
    ),
    pytest.param(
        streamed(lambda m: setattr(m, "codebook", np.zeros((16, 4)))),
        r"cannot replace the codebook while a streamed episode is open",
        id="codebook setter while streaming",
    ),
    pytest.param(
        streamed(lambda m: setattr(m, "transitions", np.full((2, 16, 16), 1 / 16))),
        r"cannot replace the transitions while a streamed episode is open",
        id="transitions setter while streaming",
    ),
]

GOAL_CASES = [
    pytest.param(lambda c, t=t, p=p: Goal(t, p), pattern, id=f"Goal: {label}")
    for label, t, p, pattern in [
        ("lengths disagree", [0.0] * 4, [1.0] * 3, r"target and precision .* got 4 and 3"),
        ("empty", [], [], r"target and precision must be non-empty .* got 0 and 0"),
        ("2-d", [[0.0] * 4], [[1.0] * 4], r"target and precision must be 1-d, got shapes \(1, 4\)"),
        ("0-d", 0.0, 1.0, r"target and precision must be 1-d, got shapes \(\) and \(\)"),
        (
            "NaN target",
            [0.0, NAN, 0.0, 0.0],
            [1.0] * 4,
            r"target must be finite, but entry 1 is NaN",
        ),
        ("inf target", [0.0, 0.0, -INF, 0.0], [1.0] * 4, r"target must be finite.*entry 2 is -inf"),
        ("NaN precision", [0.0] * 4, [1.0, 1.0, 1.0, NAN], r"precision must be finite.*entry 3"),
        ("inf precision", [0.0] * 4, [INF, 1.0, 1.0, 1.0], r"precision must be finite.*entry 0"),
        (
            "negative precision",
            [0.0] * 4,
            [0.0, 0.0, -1.0, 1.0],
            r"precision must be >= 0.*2 is -1",
        ),
        ("huge target", [1e39, 0.0, 0.0, 0.0], [1.0] * 4, r"target entry 0 = \d+ is beyond"),
        ("string target", ["a"] * 4, [1.0] * 4, r"target must be an array of real numbers"),
        ("string precision", [0.0] * 4, "abcd", r"precision must be an array of real numbers"),
    ]
]

DEMONSTRATION_CASES = [
    pytest.param(
        lambda c, s=s, kw=kw: Goal.from_demonstration(s, **kw),
        pattern,
        id=f"Goal.from_demonstration: {label}",
    )
    for label, s, kw, pattern in [
        (
            "1-d",
            [0.0, 0.0, 0.0],
            {},
            r"demonstration must be a 2-d array \(T, dim\), got shape \(3,\)",
        ),
        ("3-d", np.zeros((2, 2, 2)), {}, r"demonstration must be a 2-d array.*\(2, 2, 2\)"),
        ("no states", np.zeros((0, 4)), {}, r"demonstration must be a non-empty array"),
        ("no dims", np.zeros((3, 0)), {}, r"demonstration must be a non-empty array"),
        ("NaN", [[0.0, 0.0], [0.0, NAN]], {}, r"demonstration must be finite, but entry 3 is NaN"),
        ("inf", [[INF, 0.0]], {}, r"demonstration must be finite, but entry 0 is inf"),
        ("huge", [[0.0, 1e39]], {}, r"states entry 1 = \d+ is beyond the float32 range"),
        ("strings", [["a", "b"]], {}, r"states must be an array of real numbers"),
        (
            "max_precision 0",
            [[0.0]],
            {"max_precision": 0.0},
            r"max_precision must be finite.*got 0",
        ),
        ("max_precision < 0", [[0.0]], {"max_precision": -1.0}, r"max_precision .*got -1"),
        ("max_precision NaN", [[0.0]], {"max_precision": NAN}, r"max_precision .*got NaN"),
        ("max_precision inf", [[0.0]], {"max_precision": INF}, r"max_precision .*got inf"),
        (
            "min_precision < 0",
            [[0.0]],
            {"min_precision": -0.1},
            r"min_precision must be in .*-0\.1",
        ),
        ("min_precision > max", [[0.0]], {"min_precision": 2.0}, r"min_precision .*= 1\], got 2"),
        ("min_precision NaN", [[0.0]], {"min_precision": NAN}, r"min_precision .*got NaN"),
    ]
]

CARTPOLE_CASES = [
    *action_scalar_cases(
        "CartPole.step", lambda c, a: c.pole.step(a), r"a CartPole action must be 0 or 1"
    ),
    *[
        pytest.param(
            lambda c, v=v: setattr(c.pole, "state", v), pattern, id=f"CartPole.state = {label}"
        )
        for label, v, pattern in [
            ("3-vector", [0.0] * 3, r"state must be a 1-d array of 4 numbers, got shape \(3,\)"),
            ("5-vector", [0.0] * 5, r"state must be a 1-d array of 4 numbers, got shape \(5,\)"),
            ("2-d state", [[0.0] * 4], r"state must be a 1-d array of 4 numbers.*\(1, 4\)"),
            ("2x2", [[0.0] * 2] * 2, r"state must be a 1-d array of 4 numbers.*\(2, 2\)"),
            ("empty", [], r"state must be a 1-d array of 4 numbers, got shape \(0,\)"),
            ("None", None, r"state must be .*got shape \(\)"),
            ("NaN", [0.0, NAN, 0.0, 0.0], r"CartPole state must be finite, but entry 1 is NaN"),
            ("inf", [0.0, 0.0, 0.0, -INF], r"CartPole state must be finite.*entry 3 is -inf"),
            ("strings", ["a"] * 4, r"state must be an array of real numbers"),
        ]
    ],
    pytest.param(lambda c: CartPole(seed=-1), r"seed", id="CartPole(seed=-1)"),
    pytest.param(lambda c: c.pole.reset(-1), r"seed", id="CartPole.reset(seed=-1)"),
]

SCHEDULE_CASES = [
    pytest.param(lambda c, a=a: exponential_schedule(*a), pattern, id=f"exponential_schedule{a}")
    for a, pattern in [
        ((0.0, 1.0, 10), r"finite start and end > 0, got 0 and 1"),
        ((-8.0, 0.1, 10), r"finite start and end > 0, got -8 and 0\.1"),
        ((8.0, 0.0, 10), r"finite start and end > 0, got 8 and 0"),
        ((NAN, 0.1, 10), r"finite start and end > 0, got NaN and 0\.1"),
        ((8.0, INF, 10), r"finite start and end > 0, got 8 and inf"),
        ((8.0, 0.1, 0), r"episodes (>= 1|in 1\.\.=\d+), got 0"),
        ((8.0, 0.1, -1), r"episodes"),
    ]
]


SETTER_CASES = [
    pytest.param(
        lambda c, attr=attr, v=v: setattr(c.model, attr, v), pattern, id=f"{attr} = {label}"
    )
    for attr, label, v, pattern in [
        (
            "codebook",
            "(3, 4)",
            np.zeros((3, 4)),
            r"codebook must have shape \(16, 4\), got \(3, 4\)",
        ),
        (
            "codebook",
            "(16, 3)",
            np.zeros((16, 3)),
            r"codebook must have shape \(16, 4\), got \(16, 3\)",
        ),
        ("codebook", "(64,)", np.zeros(64), r"codebook must have shape \(16, 4\), got \(64,\)"),
        (
            "codebook",
            "(16, 4, 1)",
            np.zeros((16, 4, 1)),
            r"codebook must have shape .*\(16, 4, 1\)",
        ),
        ("codebook", "None", None, r"codebook must .*\(\)"),
        ("codebook", "NaN", np.where(np.eye(16, 4) > 0, NAN, 0.0), r"codebook must be finite.*NaN"),
        ("codebook", "inf", np.full((16, 4), INF), r"codebook must be finite.*(0|\[0, 0\]) is inf"),
        ("codebook", "huge", np.full((16, 4), 1e39), r"codebook entry 0 = \d+ is beyond"),
        ("codebook", "strings", [["x"] * 4] * 16, r"codebook must be an array of real numbers"),
        ("transitions", "(2, 16)", np.zeros((2, 16)), r"transitions must have shape \(2, 16, 16\)"),
        ("transitions", "(2, 16, 15)", np.zeros((2, 16, 15)), r"got \(2, 16, 15\)"),
        ("transitions", "(3, 16, 16)", np.zeros((3, 16, 16)), r"got \(3, 16, 16\)"),
        (
            "transitions",
            "NaN",
            np.full((2, 16, 16), NAN),
            r"transitions must be finite.*0\]? is NaN",
        ),
        ("transitions", "inf", np.full((2, 16, 16), INF), r"transitions must be finite.*inf"),
        ("transitions", "huge", np.full((2, 16, 16), -1e39), r"transitions entry 0 = -\d+ is"),
        ("transitions", "strings", "abc", r"transitions must be an array of real numbers"),
    ]
]


def _control(c: Ctx, **kw: Any) -> object:
    args = {"goal": c.goal, "seeds": [0, 1], "max_steps": 20} | kw
    return c.model.control_cartpole(args.pop("goal"), args.pop("seeds"), **args)


CONTROL_CASES = [
    pytest.param(lambda c, kw=kw: _control(c, **kw), pattern, id=f"control_cartpole({label})")
    for label, kw, pattern in [
        (
            "goal of dim 3",
            {"goal": Goal([0.0] * 3, [1.0] * 3)},
            r"goal has dimension 3, the model 4",
        ),
        ("negative seed", {"seeds": [3, -1]}, r"seeds must be >= 0, but entry 1 is -1"),
        ("float seeds", {"seeds": [0.5]}, r"seeds must be integers, got dtype float64"),
        ("2-d seeds", {"seeds": [[1, 2]]}, r"seeds must be a 1-d array of integers.*\(1, 2\)"),
        ("string seeds", {"seeds": ["1"]}, r"seeds must be integers"),
        ("None seeds", {"seeds": None}, r"seeds must be a 1-d array of integers, got shape \(\)"),
        ("max_steps 0", {"max_steps": 0}, r"max_steps must be >= 1"),
        ("max_steps huge", {"max_steps": 10**12}, r"max_steps .* at most 16777216"),
        ("max_steps negative", {"max_steps": -1}, r"max_steps"),
        ("horizon 0", {"horizon": 0}, rf"horizon must be in 1\.\.={MAX_HORIZON}, got 0"),
        (
            "horizon too big",
            {"horizon": 5000},
            rf"horizon must be in 1\.\.={MAX_HORIZON}, got 5000",
        ),
        ("horizon negative", {"horizon": -1}, r"horizon"),
        ("initial (2, 3)", {"initial_states": np.zeros((2, 3))}, r"initial_states must .*\(2, 4\)"),
        ("initial 1 row", {"initial_states": np.zeros((1, 4))}, r"initial_states .*got \(1, 4\)"),
        ("initial 1-d", {"initial_states": np.zeros(4)}, r"initial_states .*got \(4,\)"),
        ("initial NaN", {"initial_states": [[0.0] * 4, [0, NAN, 0, 0]]}, r"initial_states .*row 1"),
        ("initial inf", {"initial_states": [[INF, 0, 0, 0], [0.0] * 4]}, r"initial_states .*row 0"),
        (
            "initial strings",
            {"initial_states": [["a"] * 4] * 2},
            r"initial_states must be an array",
        ),
    ]
] + [
    pytest.param(
        lambda c, kw=kw: SapSom(rows=2, cols=2, **kw).control_cartpole(
            Goal([0.0] * kw.get("dim", 4), [1.0] * kw.get("dim", 4)), [0]
        ),
        r"CartPole control needs dim = 4 and n_actions = 2",
        id=f"control_cartpole on a model with {kw}",
    )
    for kw in [{"dim": 3}, {"n_actions": 3}]
]

READOUT_CASES = [
    pytest.param(
        lambda c, r=r: c.model.predict([0.0] * 4, [0], readout=r),
        rf'readout must be one of "mode", "expectation", .*"local_linear_density", got "{r}"',
        id=f"predict(readout={r!r})",
    )
    for r in ["modes", "", "MODE", "expectations"]
]

GOAL_3, GOAL_5 = Goal([0.0] * 3, [1.0] * 3), Goal([0.0] * 5, [1.0] * 5)
GOAL_DIM_CASES = [
    pytest.param(call, rf"the goal has dimension {dim}, the model 4", id=label)
    for label, dim, call in [
        ("act: goal of dim 3", 3, lambda c: c.model.act([0.0] * 4, GOAL_3)),
        ("plan: goal of dim 5", 5, lambda c: c.model.plan([0.0] * 4, GOAL_5)),
        ("act_batch: goal of dim 3", 3, lambda c: c.model.act_batch(np.zeros((2, 4)), GOAL_3)),
        ("plan(horizon=9): goal of dim 5", 5, lambda c: c.model.plan([0.0] * 4, GOAL_5, horizon=9)),
    ]
]
BAD_INPUT_CASES: list[Case] = [
    *HYPERPARAMETER_CASES,
    # learning
    *batch_cases(
        "pretrain_episode", lambda c, s: c.model.pretrain_episode(s, sigma=1, eta=0.1), "states"
    ),
    *PRETRAIN_CASES,
    *batch_cases("train_episode", lambda c, s: c.model.train_episode(s, [0, 1]), "states"),
    *actions_cases("train_episode", lambda c, a: c.model.train_episode(np.zeros((3, 4)), a)),
    *EPISODE_CASES,
    *single_state_cases("begin_episode", lambda c, s: c.model.begin_episode(s), "state"),
    *single_state_cases(
        "observe", lambda c, s: streamed(lambda m: m.observe(0, s))(c), "next_state"
    ),
    *action_scalar_cases(
        "observe",
        lambda c, a: streamed(lambda m: m.observe(a, [0.0] * 4))(c),
        r"actions must be in 0\.\.2",
    ),
    *STREAMING_ORDER_CASES,
    # inspection
    *single_state_cases("winner", lambda c, s: c.model.winner(s), "state"),
    *batch_cases("winners", lambda c, s: c.model.winners(s), "states"),
    *single_state_cases(
        "recognition_density", lambda c, s: c.model.recognition_density(s), "state"
    ),
    *batch_cases("quantization_error", lambda c, s: c.model.quantization_error(s), "states"),
    *batch_cases("topographic_error", lambda c, s: c.model.topographic_error(s), "states"),
    # prediction
    *single_state_cases("predict", lambda c, s: c.model.predict(s, [0, 1]), "state"),
    *actions_cases("predict", lambda c, a: c.model.predict([0.0] * 4, a)),
    *actions_cases(
        "predict(expectation)",
        lambda c, a: c.model.predict([0.0] * 4, a, readout="expectation"),
    ),
    *READOUT_CASES,
    *single_state_cases("predict_units", lambda c, s: c.model.predict_units(s, [0, 1]), "state"),
    *actions_cases("predict_units", lambda c, a: c.model.predict_units([0.0] * 4, a)),
    # planning
    *single_state_cases("act", lambda c, s: c.model.act(s, c.goal), "state"),
    *horizon_cases("act", lambda c, h: c.model.act([0.0] * 4, c.goal, horizon=h)),
    *batch_cases("act_batch", lambda c, s: c.model.act_batch(s, c.goal), "states"),
    *horizon_cases(
        "act_batch", lambda c, h: c.model.act_batch(np.zeros((2, 4)), c.goal, horizon=h)
    ),
    *single_state_cases("plan", lambda c, s: c.model.plan(s, c.goal), "state"),
    *horizon_cases("plan", lambda c, h: c.model.plan([0.0] * 4, c.goal, horizon=h)),
    *GOAL_DIM_CASES,
    *CONTROL_CASES,
    # state setters
    *SETTER_CASES,
    # goals
    *GOAL_CASES,
    *DEMONSTRATION_CASES,
    *single_state_cases("Goal.distance", lambda c, s: c.goal.distance(s), "state"),
    # CartPole and schedules
    *CARTPOLE_CASES,
    *SCHEDULE_CASES,
]


@pytest.mark.parametrize(("call", "pattern"), BAD_INPUT_CASES)
def test_bad_input_is_refused_with_a_message_naming_it(
    ctx: Ctx, call: Callable[[Ctx], object], pattern: str
) -> None:
    TRIED["explicit bad inputs"] += 1
    before = snapshot(ctx.model)
    pole_before = ctx.pole.state.tobytes()
    start = time.perf_counter()
    with pytest.raises(SapSomError, match=pattern):
        call(ctx)
    assert time.perf_counter() - start < QUICK_SECONDS
    # A refused call changed nothing (calls inside a streamed episode check that themselves).
    if not ctx.streamed:
        assert snapshot(ctx.model) == before
    assert ctx.pole.state.tobytes() == pole_before


def test_sapsom_error_is_a_value_error_and_model_file_error_an_os_error() -> None:
    assert issubclass(SapSomError, ValueError)
    assert issubclass(ModelFileError, OSError)
    assert not issubclass(SapSomError, OSError)
    assert sapsom_rs.SapSomError is SapSomError


# -- scalar arguments of the wrong type --------------------------------------------------

WRONG_TYPE_CASES = [
    pytest.param(call, name, id=label)
    for label, name, call in [
        ("SapSom(rows=2.5)", "rows", lambda c: SapSom(rows=2.5)),
        ("SapSom(cols='4')", "cols", lambda c: SapSom(cols="4")),
        ("SapSom(dim=None)", "dim", lambda c: SapSom(dim=None)),
        ("SapSom(sigma0='x')", "sigma0", lambda c: SapSom(sigma0="x")),
        (
            "SapSom(som_learning_rate=None)",
            "som_learning_rate",
            lambda c: SapSom(som_learning_rate=None),
        ),
        ("act(horizon=1.5)", "horizon", lambda c: c.model.act([0.0] * 4, c.goal, horizon=1.5)),
        ("act(goal=None)", "goal", lambda c: c.model.act([0.0] * 4, None)),
        ("plan(goal=tuple)", "goal", lambda c: c.model.plan([0.0] * 4, ([0.0] * 4, [1.0] * 4))),
        (
            "control_cartpole(max_steps=2.5)",
            "max_steps",
            lambda c: c.model.control_cartpole(c.goal, [0], max_steps=2.5),
        ),
        (
            "pretrain_episode(eta='0.1')",
            "eta",
            lambda c: c.model.pretrain_episode(np.zeros((2, 4)), sigma=1.0, eta="0.1"),
        ),
        (
            "predict(readout=None)",
            "readout",
            lambda c: c.model.predict([0.0] * 4, [0], readout=None),
        ),
        (
            "exponential_schedule(episodes=2.5)",
            "episodes",
            lambda c: exponential_schedule(1.0, 0.1, 2.5),
        ),
        ("CartPole(seed=1.5)", "seed", lambda c: CartPole(seed=1.5)),
    ]
]


@pytest.mark.parametrize(("call", "name"), WRONG_TYPE_CASES)
def test_scalar_argument_of_the_wrong_type_is_named(
    ctx: Ctx, call: Callable[[Ctx], object], name: str
) -> None:
    """A ``TypeError`` is fine for a value of the wrong type, but it must say which argument."""
    TRIED["explicit bad inputs"] += 1
    with pytest.raises((TypeError, SapSomError), match=rf"\b{name}\b"):
        call(ctx)


# -- messages that show the value the user passed ------------------------------------------


def _nan_at(shape: tuple[int, ...], where: tuple[int, ...]) -> Any:
    values = np.full(shape, 1.0 / shape[-1])
    values[where] = NAN
    return values


MISLEADING_CASES = [
    pytest.param(call, must, must_not, id=label)
    for label, call, must, must_not in [
        (
            "action 2**63 reported as a negative number",
            lambda c: c.model.train_episode(np.zeros((2, 4)), [2**63]),
            r"actions",
            r"-9223372036854775808",
        ),
        (
            "uint64 action 2**64-1 reported as -1",
            lambda c: c.model.train_episode(np.zeros((2, 4)), np.array([2**64 - 1], np.uint64)),
            r"actions",
            r"-1\b",
        ),
        (
            "observe(2**70): an integer reported as not an integer",
            lambda c: streamed(lambda m: m.observe(2**70, [0.0] * 4))(c),
            r"action",
            r"must be an integer",
        ),
        (
            "codebook NaN at [1, 0] reported as entry 1 (column-major) instead of 4",
            lambda c: setattr(c.model, "codebook", np.where(np.eye(16, 4, k=-1) > 0, NAN, 0.0)),
            r"codebook must be finite, but entry (4|\(1, 0\)|\[1, 0\]) is NaN",
            r"entry 1 is",
        ),
        (
            "transitions NaN at [1, 2, 3] reported as entry 50 instead of 291",
            lambda c: setattr(c.model, "transitions", _nan_at((2, 16, 16), (1, 2, 3))),
            r"transitions must be finite, but entry (291|\(1, 2, 3\)|\[1, 2, 3\]) is NaN",
            r"entry 50 is",
        ),
        (
            "SapSom(rows=2**32, cols=2**32) reported as fewer than 2 units",
            lambda c: SapSom(rows=2**32, cols=2**32),
            r"rows",
            r"at least 2 units",
        ),
    ]
]


@pytest.mark.parametrize(("call", "must", "must_not"), MISLEADING_CASES)
def test_messages_show_the_value_that_was_passed(
    ctx: Ctx, call: Callable[[Ctx], object], must: str, must_not: str
) -> None:
    TRIED["explicit bad inputs"] += 1
    with pytest.raises(SapSomError, match=must) as caught:
        call(ctx)
    assert not re.search(must_not, str(caught.value)), f"misleading: {caught.value}"


def _trained_with(**params: float) -> SapSom:
    model = SapSom(rows=4, cols=4, **params)
    model.train_episode(ROWS, ACTS)
    return model


EXTREME_WIDTHS = {
    "pretrain_episode(sigma=1e300)": lambda m: m.pretrain_episode(ROWS, sigma=1e300, eta=0.5),
    "pretrain_episode(sigma=1e-100)": lambda m: m.pretrain_episode(ROWS, sigma=1e-100, eta=0.5),
    "pretrain_episode(sigma=1e-160)": lambda m: m.pretrain_episode(ROWS, sigma=1e-160, eta=0.5),
    "pretrain_episode(sigma=1e-300)": lambda m: m.pretrain_episode(ROWS, sigma=1e-300, eta=0.5),
    "pretrain_episode(sigma=5e-324)": lambda m: m.pretrain_episode(ROWS, sigma=5e-324, eta=0.5),
    "SapSom(sigma0=1e300)": lambda m: _trained_with(sigma0=1e300),
    "SapSom(sigma0=sigma_min=1e-300)": lambda m: _trained_with(sigma0=1e-300, sigma_min=1e-300),
    "SapSom(sigma_min=1e300)": lambda m: _trained_with(sigma_min=1e300),
}


@pytest.mark.parametrize("call", EXTREME_WIDTHS.values(), ids=EXTREME_WIDTHS.keys())
def test_extreme_widths_are_refused_or_keep_the_model_finite(
    call: Callable[[SapSom], object],
) -> None:
    """A finite positive width is either refused (naming the value as given, not as
    rounded) or gives a model whose codebook, transitions and densities stay finite."""
    TRIED["explicit bad inputs"] += 1
    model = SapSom.from_bytes(TRAINED)
    try:
        out = call(model)
    except SapSomError as error:
        message = str(error)
    else:
        message = None
        model = out if isinstance(out, SapSom) else model
    if message is not None:
        assert re.search(r"sigma", message), message
        assert not re.search(r"got (inf|0)\b", message), f"misleading: {message}"
        return
    assert np.all(np.isfinite(model.codebook)), "the codebook became NaN"
    assert np.all(np.isfinite(model.transitions)), "the transitions became NaN"
    assert np.all(np.isfinite(model.recognition_density(U)))


@pytest.mark.parametrize(
    "call",
    [
        pytest.param(lambda m: m.winner(np.array([1j, 0, 0, 0])), id="winner"),
        pytest.param(lambda m: m.winners(np.zeros((2, 4), dtype=complex)), id="winners"),
        pytest.param(
            lambda m: m.train_episode(np.zeros((2, 4), dtype=np.complex64), [0]), id="train"
        ),
        pytest.param(lambda m: Goal(np.zeros(4) + 1j, np.ones(4)), id="Goal"),
    ],
)
def test_complex_values_are_refused_not_truncated(call: Callable[[SapSom], object]) -> None:
    """Complex numbers are not real: refuse them (numpy's ComplexWarning is not a refusal)."""
    TRIED["explicit bad inputs"] += 1
    model = SapSom.from_bytes(TRAINED)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", np.exceptions.ComplexWarning)
        with pytest.raises(SapSomError, match=r"real|complex"):
            call(model)


# -- refusing huge sizes before allocating ---------------------------------------------------

HUGE_CALLS = {
    "SapSom(rows=100000, cols=100000)": "SapSom(rows=100_000, cols=100_000)",
    "SapSom(rows=2**31, cols=2**31)": "SapSom(rows=2**31, cols=2**31)",
    "SapSom(dim=10**12)": "SapSom(rows=2, cols=2, dim=10**12)",
    "control_cartpole(max_steps=10**12)": (
        "SapSom(rows=2, cols=2).control_cartpole(Goal([0.0] * 4, [1.0] * 4), [0], max_steps=10**12)"
    ),
    "act(horizon=10**15)": "SapSom(rows=2, cols=2).act([0.0] * 4, Goal([0.0] * 4, [1.0] * 4), "
    "horizon=10**15)",
    "exponential_schedule(8, 0.1, 10**12)": "exponential_schedule(8.0, 0.1, 10**12)",
}


@pytest.mark.parametrize("code", HUGE_CALLS.values(), ids=HUGE_CALLS.keys())
def test_sizes_too_large_to_allocate_are_refused_before_allocating(code: str) -> None:
    """Run in a fresh process: a crash (abort on a failed allocation) must not kill pytest;
    the process's peak memory must not grow by more than 64 MiB."""
    TRIED["explicit bad inputs"] += 1
    result = run_python(
        f"""
        import resource, time
        import numpy as np
        from sapsom_rs import Goal, SapSom, SapSomError, exponential_schedule
        before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        start = time.perf_counter()
        try:
            {code}
            outcome = "accepted"
        except SapSomError as e:
            outcome = "SapSomError: " + str(e)
        took = time.perf_counter() - start
        grown = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before
        print(outcome)
        print(took, grown)
        """,
        timeout=60,
    )
    assert result.returncode == 0, f"the process died: {result.stderr[-2000:]}"
    outcome, numbers = result.stdout.strip().splitlines()
    took, grown_kib = float(numbers.split()[0]), int(numbers.split()[1])
    assert outcome.startswith("SapSomError: "), outcome
    assert re.search(r"\d", outcome), f"the message names no size or limit: {outcome}"
    assert took < QUICK_SECONDS
    assert grown_kib < 64 * 1024, f"peak memory grew by {grown_kib} KiB"


def test_largest_horizon_is_accepted_and_fast(ctx: Ctx) -> None:
    start = time.perf_counter()
    plan = ctx.model.plan([0.0] * 4, ctx.goal, horizon=MAX_HORIZON)
    assert len(plan.actions) == MAX_HORIZON
    assert ctx.model.act([0.0] * 4, ctx.goal, horizon=MAX_HORIZON) == plan.actions[0]
    assert time.perf_counter() - start < QUICK_SECONDS


# -- a refused call leaves the model as it was -----------------------------------------------


def _states_with(last: float, n: int = 6) -> Any:
    states = np.random.default_rng(3).normal(0.0, 0.1, size=(n, 4))
    states[-1, -1] = last
    return states


FAILED_MIDWAY = [
    pytest.param(
        lambda m: m.train_episode(_states_with(NAN), [0, 1, 0, 1, 0]), id="train: NaN last state"
    ),
    pytest.param(
        lambda m: m.train_episode(_states_with(1e39), [0, 1, 0, 1, 0]),
        id="train: huge last state",
    ),
    pytest.param(
        lambda m: m.train_episode(_states_with(0.0), [0, 1, 0, 1, 2]), id="train: bad last action"
    ),
    pytest.param(
        lambda m: m.train_episode(_states_with(0.0), [0, 1, 0, 1]), id="train: one action short"
    ),
    pytest.param(
        lambda m: m.pretrain_episode(_states_with(INF), sigma=1.0, eta=0.5),
        id="pretrain: inf last state",
    ),
    pytest.param(
        lambda m: m.pretrain_episode(_states_with(0.0), sigma=1.0, eta=1.5),
        id="pretrain: bad eta",
    ),
    pytest.param(
        lambda m: setattr(m, "codebook", _states_with(NAN, n=16)), id="codebook: NaN last"
    ),
    pytest.param(
        lambda m: setattr(
            m,
            "transitions",
            np.concatenate([np.full((2, 16, 15), 0.5), np.full((2, 16, 1), NAN)], 2),
        ),
        id="transitions: NaN last",
    ),
]


@pytest.mark.parametrize("call", FAILED_MIDWAY)
def test_model_that_failed_validation_is_unchanged(call: Callable[[SapSom], object]) -> None:
    TRIED["explicit bad inputs"] += 1
    model = SapSom.from_bytes(TRAINED)
    before = snapshot(model)
    with pytest.raises(SapSomError):
        call(model)
    assert snapshot(model) == before
    # ... and still works.
    model.train_episode(_states_with(0.0), [0, 1, 0, 1, 0])
    assert model.episodes_trained == before[3] + 1


def test_failed_observe_leaves_the_streamed_episode_open_and_unchanged() -> None:
    model = SapSom.from_bytes(TRAINED)
    model.begin_episode([0.01, 0.0, 0.0, 0.0])
    before = snapshot(model)
    for action, state in [(0, [0.0, NAN, 0.0, 0.0]), (2, [0.0] * 4), (-1, [0.0] * 4), (0, [0.0])]:
        TRIED["explicit bad inputs"] += 1
        with pytest.raises(SapSomError):
            model.observe(action, state)
        assert snapshot(model) == before
    model.observe(1, [0.0, 0.01, 0.0, 0.0])
    stats = model.end_episode()
    assert (stats.states, stats.transitions) == (2, 1)


# -- what users naturally pass is accepted ----------------------------------------------------

U = np.array([0.01, -0.2, 0.03, 0.25], dtype=np.float32)
ROWS = np.random.default_rng(5).normal(0.0, 0.1, size=(7, 4)).astype(np.float32)
ACTS = np.array([0, 1, 1, 0, 1, 0], dtype=np.int64)


def state_forms(u: Any) -> Iterator[tuple[str, object]]:
    """The same state as every form a user might hand over."""
    yield "list", u.tolist()
    yield "tuple", tuple(u.tolist())
    yield "list of numpy scalars", list(u)
    yield "float64", u.astype(np.float64)
    yield "big-endian float32", u.astype(">f4")
    yield "big-endian float64", u.astype(">f8")
    yield "non-contiguous", np.repeat(u, 2)[::2]
    yield "reversed strides", np.ascontiguousarray(u[::-1])[::-1]
    yield "read-only", np.frombuffer(u.tobytes(), dtype=np.float32)
    yield "broadcast", np.broadcast_to(u, (3, 4))[1]
    yield "column of a Fortran array", np.asfortranarray(np.stack([u, u], axis=1))[:, 0]


def rows_forms(rows: Any) -> Iterator[tuple[str, object]]:
    yield "list of lists", rows.tolist()
    yield "list of arrays", list(rows)
    yield "float64", rows.astype(np.float64)
    yield "Fortran order", np.asfortranarray(rows)
    yield "non-contiguous", np.repeat(rows, 2, axis=1)[:, ::2]
    yield "every other row", np.repeat(rows, 2, axis=0)[::2]
    yield "reversed strides", np.ascontiguousarray(rows[::-1])[::-1]
    yield "big-endian", rows.astype(">f8")
    yield "transposed", np.ascontiguousarray(rows.T).T


def actions_forms(actions: Any) -> Iterator[tuple[str, object]]:
    yield "list", actions.tolist()
    yield "tuple", tuple(actions.tolist())
    yield "list of numpy integers", list(actions)
    yield "list of bools", [bool(a) for a in actions]
    for dtype in [np.int8, np.int16, np.int32, np.uint8, np.uint16, np.uint32, np.uint64, ">i8"]:
        yield f"{np.dtype(dtype)}", actions.astype(dtype)
    yield "bool", actions.astype(bool)
    yield "non-contiguous", np.repeat(actions, 3)[::3]


STATE_QUERIES: dict[str, Callable[[SapSom, object], object]] = {
    "winner": lambda m, u: m.winner(u),
    "recognition_density": lambda m, u: m.recognition_density(u).tobytes(),
    "predict": lambda m, u: m.predict(u, ACTS).tobytes(),
    "predict(expectation)": lambda m, u: m.predict(u, ACTS, readout="expectation").tobytes(),
    "predict_units": lambda m, u: [x.tobytes() for x in m.predict_units(u, ACTS)],
    "act": lambda m, u: m.act(u, BALANCE, horizon=2),
    "plan": lambda m, u: m.plan(u, BALANCE, horizon=3).actions.tobytes(),
    "Goal.distance": lambda m, u: BALANCE.distance(u),
    "Goal": lambda m, u: Goal(u, np.abs(U)).target.tobytes(),
}


def _trained_on(model: SapSom, states: object) -> object:
    stats = model.train_episode(states, ACTS).as_dict()
    return snapshot(model), repr(stats)


def _pretrained_on(model: SapSom, states: object) -> object:
    stats = model.pretrain_episode(states, sigma=1.0, eta=0.2).as_dict()
    return snapshot(model), repr(stats)


ROWS_QUERIES: dict[str, Callable[[SapSom, object], object]] = {
    "winners": lambda m, s: m.winners(s).tobytes(),
    "quantization_error": lambda m, s: m.quantization_error(s),
    "topographic_error": lambda m, s: m.topographic_error(s),
    "act_batch": lambda m, s: m.act_batch(s, BALANCE).tobytes(),
    "from_demonstration": lambda m, s: Goal.from_demonstration(s).precision.tobytes(),
    "train_episode": _trained_on,
    "pretrain_episode": _pretrained_on,
}


@pytest.mark.parametrize("query", STATE_QUERIES.values(), ids=STATE_QUERIES.keys())
def test_every_natural_form_of_a_state_gives_the_same_answer(
    query: Callable[[SapSom, object], object],
) -> None:
    expected = query(SapSom.from_bytes(TRAINED), U)
    for form, value in state_forms(U):
        assert query(SapSom.from_bytes(TRAINED), value) == expected, form


@pytest.mark.parametrize("query", ROWS_QUERIES.values(), ids=ROWS_QUERIES.keys())
def test_every_natural_form_of_states_gives_the_same_answer(
    query: Callable[[SapSom, object], object],
) -> None:
    expected = query(SapSom.from_bytes(TRAINED), ROWS)
    for form, value in rows_forms(ROWS):
        assert query(SapSom.from_bytes(TRAINED), value) == expected, form


def test_every_natural_form_of_actions_gives_the_same_answer() -> None:
    def everything(model: SapSom, actions: object) -> object:
        return (
            model.predict(U, actions).tobytes(),
            [x.tobytes() for x in model.predict_units(U, actions)],
            repr(model.train_episode(ROWS, actions).as_dict()),
            snapshot(model),
        )

    expected = everything(SapSom.from_bytes(TRAINED), ACTS)
    for form, value in actions_forms(ACTS):
        assert everything(SapSom.from_bytes(TRAINED), value) == expected, form


def test_numpy_scalars_and_paths_are_accepted(tmp_path: Path) -> None:
    model = SapSom(
        rows=np.int32(4),
        cols=np.uint8(4),
        dim=np.int64(4),
        n_actions=np.int16(2),
        seed=np.uint64(1),
        sigma0=np.float32(1.5),
        sigma_min=np.float64(1.0),
        som_learning_rate=np.float16(0.25),
        transition_learning_rate=0.05,
        support_threshold=np.float32(0.0),
    )
    assert (model.rows, model.cols, model.seed, model.sigma0) == (4, 4, 1, 1.5)
    assert model.som_learning_rate == 0.25
    model.begin_episode(U)
    for action in [np.int8(1), np.uint64(0), True, np.int64(1)]:
        model.observe(action, U)
    model.end_episode()
    assert model.act(U, BALANCE, horizon=np.int64(2)) in (0, 1)
    pole = CartPole(seed=np.uint32(3))
    pole.step(np.int64(1))
    pole.state = [np.float32(0.0), 0, np.int8(0), np.float64(0.01)]
    assert list(exponential_schedule(np.float32(8), np.float64(0.1), np.int16(3))) == pytest.approx(
        [8.0, 8.0 * (0.1 / 8.0) ** (1 / 3), 8.0 * (0.1 / 8.0) ** (2 / 3)]
    )
    for path in [tmp_path / "a.safetensors", str(tmp_path / "b.safetensors")]:
        model.save(path)
        assert SapSom.load(path).codebook.tobytes() == model.codebook.tobytes()


def test_edge_values_are_accepted() -> None:
    SapSom(rows=1, cols=2)
    SapSom(rows=2, cols=1, dim=1, n_actions=1)
    SapSom(rows=1, cols=2, dim=4096, n_actions=256, seed=2**64 - 1, learn_readouts=False)
    with pytest.raises(SapSomError, match="set learn_readouts to false"):
        SapSom(rows=1, cols=2, dim=4096, n_actions=256)
    SapSom(som_learning_rate=0.0, transition_learning_rate=1.0, support_threshold=0.0)
    SapSom(som_learning_rate=1.0, transition_learning_rate=0.0, sigma0=1e-30, sigma_min=1e30)
    model = SapSom.from_bytes(TRAINED)
    model.pretrain_episode(np.zeros((1, 4)), sigma=1e-3, eta=0.0)
    model.pretrain_episode(np.zeros((1, 4)), sigma=1e3, eta=1.0)
    assert model.train_episode(np.zeros((1, 4)), []).transitions == 0  # a one-state episode
    assert model.predict(U, []).shape == (0, 4)
    assert model.predict_units(U, [])[0].shape == (0,)
    assert len(model.control_cartpole(BALANCE, [])) == 0
    largest = np.finfo(np.float32).max
    assert model.winner([largest, -largest, 0.0, 0.0]) in range(16)
    assert Goal.from_demonstration([[0.0, 1.0]]).precision.tolist() == [1.0, 1.0]


# -- arbitrary objects: no panic, no escaping exception type ------------------------------


def _zoo() -> list[tuple[str, object]]:
    return [
        ("None", None),
        ("True", True),
        ("0", 0),
        ("-1", -1),
        ("2**70", 2**70),
        ("0.5", 0.5),
        ("nan", NAN),
        ("inf", INF),
        ("'abcd'", "abcd"),
        ("b'abcd'", b"abcd"),
        ("''", ""),
        ("[]", []),
        ("[[]]", [[]]),
        ("[[], []]", [[], []]),
        ("()", ()),
        ("{}", {}),
        ("{'a': 1}", {"a": 1}),
        ("set()", set()),
        ("object()", object()),
        ("[None] * 4", [None] * 4),
        ("['a'] * 4", ["a"] * 4),
        ("ragged", [[0, 0], [0]]),
        ("deep ragged", [[[0.0] * 4], [0.0] * 4]),
        ("complex list", [1j, 0, 0, 0]),
        ("0-d object array", np.array(object())),
        ("(0,)", np.zeros(0)),
        ("(0, 4)", np.zeros((0, 4))),
        ("(4, 0)", np.zeros((4, 0))),
        ("(1, 1, 1, 1, 1)", np.zeros((1, 1, 1, 1, 1))),
        ("(4,) NaN", np.full(4, NAN)),
        ("(3, 4) inf", np.full((3, 4), INF)),
        ("(4,) float32 max", np.full(4, np.finfo(np.float32).max)),
        ("arange(4)", np.arange(4)),
        ("uint64 max", np.full(4, 2**64 - 1, dtype=np.uint64)),
        ("int64 min", np.full(4, -(2**63), dtype=np.int64)),
        ("unicode array", np.array(["1", "2", "3", "4"])),
        ("bytes array", np.array([b"a"] * 4)),
        ("datetime array", np.array(["2020-01-01"] * 4, dtype="M8[D]")),
        ("timedelta array", np.arange(4).astype("m8[s]")),
        ("structured array", np.zeros(4, dtype=[("a", "f4")])),
        ("masked array", np.ma.masked_all(4)),
        ("memoryview", memoryview(b"abcd")),
        ("range(4)", range(4)),
        ("generator", (x for x in [0.0, 0.0, 0.0, 0.0])),
        ("(2, 16, 16) float16", np.full((2, 16, 16), 1 / 16, dtype=np.float16)),
        ("(16, 4) bool", np.ones((16, 4), dtype=bool)),
    ]


def _begin_and_end(c: Ctx, state: object) -> object:
    c.model.begin_episode(state)
    return c.model.end_episode()


def _streaming_observe(c: Ctx, action: object, state: object) -> object:
    return streamed(lambda m: m.observe(action, state))(c)


ENTRY_POINTS: dict[str, Callable[[Ctx, object], object]] = {
    "winner": lambda c, x: c.model.winner(x),
    "winners": lambda c, x: c.model.winners(x),
    "recognition_density": lambda c, x: c.model.recognition_density(x),
    "quantization_error": lambda c, x: c.model.quantization_error(x),
    "topographic_error": lambda c, x: c.model.topographic_error(x),
    "pretrain_episode": lambda c, x: c.model.pretrain_episode(x, sigma=1.0, eta=0.1),
    "train_episode(states)": lambda c, x: c.model.train_episode(x, [0]),
    "train_episode(actions)": lambda c, x: c.model.train_episode(np.zeros((3, 4)), x),
    "begin_episode": lambda c, x: _begin_and_end(c, x),
    "observe(action)": lambda c, x: _streaming_observe(c, x, [0.0] * 4),
    "observe(next_state)": lambda c, x: _streaming_observe(c, 0, x),
    "predict(state)": lambda c, x: c.model.predict(x, [0]),
    "predict(actions)": lambda c, x: c.model.predict([0.0] * 4, x),
    "predict(actions, expectation)": lambda c, x: c.model.predict(
        [0.0] * 4, x, readout="expectation"
    ),
    "predict_units(state)": lambda c, x: c.model.predict_units(x, [0]),
    "predict_units(actions)": lambda c, x: c.model.predict_units([0.0] * 4, x),
    "act": lambda c, x: c.model.act(x, c.goal),
    "act_batch": lambda c, x: c.model.act_batch(x, c.goal),
    "plan": lambda c, x: c.model.plan(x, c.goal),
    "control_cartpole(seeds)": lambda c, x: c.model.control_cartpole(c.goal, x, max_steps=5),
    "control_cartpole(initial_states)": lambda c, x: c.model.control_cartpole(
        c.goal, [0, 1, 2], max_steps=5, initial_states=x
    ),
    "codebook=": lambda c, x: setattr(c.model, "codebook", x),
    "transitions=": lambda c, x: setattr(c.model, "transitions", x),
    "Goal(target)": lambda c, x: Goal(x, [1.0] * 4),
    "Goal(precision)": lambda c, x: Goal([0.0] * 4, x),
    "Goal.from_demonstration": lambda c, x: Goal.from_demonstration(x),
    "Goal.distance": lambda c, x: c.goal.distance(x),
    "CartPole.step": lambda c, x: c.pole.step(x),
    "CartPole.state=": lambda c, x: setattr(c.pole, "state", x),
}


@pytest.mark.parametrize("entry", ENTRY_POINTS.values(), ids=ENTRY_POINTS.keys())
def test_no_object_makes_an_entry_point_panic(entry: Callable[[Ctx, object], object]) -> None:
    """Every entry point answers any object with a result or a SapSomError, nothing else."""
    escaped = []
    for label, value in _zoo():
        TRIED["weird objects x entry points"] += 1
        c = make_ctx()
        try:
            entry(c, value)
        except SapSomError:
            pass
        except BaseException as error:  # a PanicException derives from BaseException
            if isinstance(error, KeyboardInterrupt):
                raise
            escaped.append(f"{label}: {type(error).__name__}: {error}")
    assert not escaped, "\n".join(escaped)


# -- property-based: arbitrary shapes, dtypes and values -----------------------------------

PROPERTY = settings(
    max_examples=60,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)

DTYPES = [
    np.float16,
    np.float32,
    np.float64,
    np.int8,
    np.int16,
    np.int32,
    np.int64,
    np.uint8,
    np.uint16,
    np.uint32,
    np.uint64,
    np.bool_,
    np.complex64,
    np.complex128,
]


def _arrays(shapes: st.SearchStrategy[tuple[int, ...]]) -> st.SearchStrategy[Any]:
    return st.sampled_from(DTYPES).flatmap(lambda dtype: hnp.arrays(dtype, shapes))


def _forms(arrays: st.SearchStrategy[Any]) -> st.SearchStrategy[object]:
    """An array as itself, as nested lists, as an object array, or non-contiguous."""
    return st.one_of(
        arrays,
        arrays.map(lambda a: a.tolist()),
        arrays.map(lambda a: a.astype(object)),
        arrays.map(lambda a: np.repeat(a, 2, axis=-1)[..., ::2] if a.ndim else a),
    )


ANY_SHAPE = hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=5)
ODD = st.sampled_from([None, "abcd", b"abcd", {"a": 1}, 3.5, [[1, 2], [3]], [None] * 4, ["x"] * 4])
#: One state of the model's dim, or anything else.
STATE = st.one_of(_forms(_arrays(st.just((4,)))), _forms(_arrays(ANY_SHAPE)), ODD)
#: Rows of states of the model's dim, or anything else.
ROW_SHAPES = st.tuples(st.integers(0, 6), st.just(4))
STATES = st.one_of(_forms(_arrays(ROW_SHAPES)), _forms(_arrays(ANY_SHAPE)), ODD)
INT_DTYPES = [np.int8, np.int16, np.int32, np.int64, np.uint8, np.uint16, np.uint32, np.uint64]
ACTIONS = st.one_of(
    st.sampled_from(INT_DTYPES).flatmap(
        lambda dtype: hnp.arrays(dtype, st.tuples(st.integers(0, 6)), elements=st.integers(0, 2))
    ),
    st.lists(st.integers(-3, 3), max_size=6),
    _forms(_arrays(ANY_SHAPE)),
    ODD,
)
SCALAR = st.one_of(
    st.integers(-(2**70), 2**70),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([None, "1", True, np.int64(1), np.float32(0.5), np.uint64(2**64 - 1)]),
)


class Refused:
    """What ``allowed`` returns for a call refused with an allowed error."""

    def __repr__(self) -> str:
        return "REFUSED"


REFUSED: Any = Refused()


def allowed(call: Callable[[], object], *errors: type[BaseException]) -> Any:
    """``call()``, or REFUSED when it raised one of ``errors`` (default SapSomError)."""
    TRIED["hypothesis inputs"] += 1
    try:
        return call()
    except BaseException as error:
        if isinstance(error, KeyboardInterrupt):
            raise
        if is_panic(error):
            raise AssertionError(f"PanicException: {error}") from error
        if isinstance(error, errors or (SapSomError,)):
            return REFUSED
        raise AssertionError(f"{type(error).__name__} escaped: {error!r}") from error


@st.composite
def episodes(draw: st.DrawFn) -> tuple[object, object]:
    """States and actions of matching lengths, of any dtypes and values."""
    n = draw(st.integers(1, 6))
    states = draw(_forms(_arrays(st.just((n, 4)))))
    actions = draw(
        st.sampled_from(INT_DTYPES).flatmap(
            lambda dtype: hnp.arrays(dtype, (n - 1,), elements=st.integers(0, 2))
        )
    )
    return states, draw(st.sampled_from([actions, actions.tolist()]))


@PROPERTY
@given(u=STATE)
def test_property_any_single_state(u: object) -> None:
    c = make_ctx()
    before = snapshot(c.model)
    w = allowed(lambda: c.model.winner(u))
    assert w is REFUSED or w in range(16)
    density = allowed(lambda: c.model.recognition_density(u))
    if density is not REFUSED:
        assert density.shape == (16,)
        assert np.all(np.isfinite(density))
    for readout in ["mode", "expectation"]:
        out = allowed(lambda r=readout: c.model.predict(u, [0, 1], readout=r))
        assert out is REFUSED or out.shape == (2, 4)
    allowed(lambda: c.model.predict_units(u, [1, 0, 1]))
    a = allowed(lambda: c.model.act(u, c.goal, horizon=2))
    assert a is REFUSED or a in (0, 1)
    allowed(lambda: c.model.plan(u, c.goal, horizon=3))
    d = allowed(lambda: c.goal.distance(u))
    assert d is REFUSED or not d < 0.0
    allowed(lambda: Goal(u, [1.0, 0.0, 1.0, 0.0]))
    allowed(lambda: Goal([0.0] * 4, u))
    assert snapshot(c.model) == before, "a query learned"
    if allowed(lambda: c.model.begin_episode(u)) is REFUSED:
        assert snapshot(c.model) == before, "a refused begin_episode changed the model"
    else:
        c.model.end_episode()
    c.model.begin_episode([0.0] * 4)
    opened = snapshot(c.model)
    if allowed(lambda: c.model.observe(0, u)) is REFUSED:
        assert snapshot(c.model) == opened, "a refused observe changed the model"
    c.model.end_episode()


@PROPERTY
@given(states=STATES)
def test_property_any_batch_of_states(states: object) -> None:
    c = make_ctx()
    before = snapshot(c.model)
    w = allowed(lambda: c.model.winners(states))
    assert w is REFUSED or set(w.tolist()) <= set(range(16))
    allowed(lambda: c.model.quantization_error(states))
    allowed(lambda: c.model.topographic_error(states))
    allowed(lambda: c.model.act_batch(states, c.goal))
    allowed(lambda: Goal.from_demonstration(states))
    assert snapshot(c.model) == before
    if allowed(lambda: c.model.pretrain_episode(states, sigma=1.0, eta=0.5)) is REFUSED:
        assert snapshot(c.model) == before, "a refused pretrain_episode changed the model"
    c = make_ctx()
    if allowed(lambda: setattr(c.model, "codebook", states)) is REFUSED:
        assert snapshot(c.model) == before


@PROPERTY
@given(episode=st.one_of(episodes(), st.tuples(STATES, ACTIONS)), learn=st.booleans())
def test_property_any_episode(episode: tuple[object, object], learn: bool) -> None:
    states, actions = episode
    c = make_ctx()
    before = snapshot(c.model)
    stats = allowed(lambda: c.model.train_episode(states, actions, learn_transitions=learn))
    if stats is REFUSED:
        assert snapshot(c.model) == before, "a refused train_episode changed the model"
    else:
        assert c.model.episodes_trained == before[3] + 1
        assert np.all(np.isfinite(c.model.codebook))
        assert np.all(np.isfinite(c.model.transitions))


@PROPERTY
@given(actions=ACTIONS)
def test_property_any_actions(actions: object) -> None:
    c = make_ctx()
    for readout in ["mode", "expectation"]:
        allowed(lambda r=readout: c.model.predict(U, actions, readout=r))
    allowed(lambda: c.model.predict_units(U, actions))
    allowed(lambda: c.model.control_cartpole(c.goal, actions, max_steps=3))


@PROPERTY
@given(action=SCALAR, state=STATE)
def test_property_any_streamed_step(action: object, state: object) -> None:
    c = make_ctx()
    c.model.begin_episode(U)
    opened = snapshot(c.model)
    if allowed(lambda: c.model.observe(action, state)) is REFUSED:
        assert snapshot(c.model) == opened
    assert c.model.end_episode().states in (1, 2)
    allowed(lambda: c.pole.step(action))
    allowed(lambda: setattr(c.pole, "state", state))


@PROPERTY
@given(seeds=ACTIONS, initial=STATES, max_steps=st.integers(0, 30), horizon=st.integers(0, 4))
def test_property_any_control_call(
    seeds: object, initial: object, max_steps: int, horizon: int
) -> None:
    c = make_ctx()
    for initial_states in [None, initial]:
        run = allowed(
            lambda s=initial_states: c.model.control_cartpole(
                c.goal, seeds, horizon=horizon, max_steps=max_steps, initial_states=s
            )
        )
        if run is not REFUSED:
            assert run.states.shape == (len(run), max_steps + 1, 4)


@PROPERTY
@given(transitions=_forms(_arrays(st.sampled_from([(2, 16, 16), (2, 16), (16, 16), (2, 4, 4)]))))
def test_property_any_transitions(transitions: object) -> None:
    c = make_ctx()
    before = snapshot(c.model)
    if allowed(lambda: setattr(c.model, "transitions", transitions)) is REFUSED:
        assert snapshot(c.model) == before
    else:
        allowed(lambda: c.model.act(U, c.goal))
        allowed(lambda: c.model.predict(U, [0, 1], readout="expectation"))
        allowed(lambda: c.model.train_episode(ROWS, ACTS))


#: Sizes a user may pass (negative ones are refused by their own tests above).
SIZES = st.one_of(st.integers(0, 40), st.sampled_from([2**31, 2**32, 2**63 - 1, 2**64 - 1, 10**6]))
RATES = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.floats(-0.1, 1.1))


@PROPERTY
@given(
    rows=SIZES,
    cols=SIZES,
    dim=SIZES,
    n_actions=SIZES,
    sigma0=st.none() | RATES,
    sigma_min=RATES,
    eta=RATES,
    gamma=RATES,
    threshold=RATES,
)
def test_property_any_hyperparameters(
    rows: int,
    cols: int,
    dim: int,
    n_actions: int,
    sigma0: float | None,
    sigma_min: float,
    eta: float,
    gamma: float,
    threshold: float,
) -> None:
    """A model or SapSomError; sizes within the limits but costly to allocate are skipped."""
    units = rows * cols
    cheap = units**2 * max(n_actions, 1) * 4 <= 4 << 20 and units * dim <= 1 << 20
    refused = units**2 * max(n_actions, 1) * 4 > 4 << 30 or dim > 4096 or n_actions > 256
    assume(cheap or refused)
    model = allowed(
        lambda: SapSom(
            rows=rows,
            cols=cols,
            dim=dim,
            n_actions=n_actions,
            sigma0=sigma0,
            sigma_min=sigma_min,
            som_learning_rate=eta,
            transition_learning_rate=gamma,
            support_threshold=threshold,
        )
    )
    if model is not REFUSED:
        assert model.n_units == units
        assert model.codebook.shape == (units, dim)
        if n_actions >= 2:
            states = np.random.default_rng(0).normal(0.0, 0.1, size=(4, dim))
            model.train_episode(states, [0, 1, 1])
            assert np.all(np.isfinite(model.codebook)), "accepted parameters made NaN"
            assert np.all(np.isfinite(model.transitions)), "accepted parameters made NaN"


@PROPERTY
@given(
    start=st.floats(allow_nan=True, allow_infinity=True),
    end=st.floats(allow_nan=True, allow_infinity=True),
    episodes=st.integers(0, 10**4),
    sigma=st.floats(allow_nan=True, allow_infinity=True),
    eta=st.floats(allow_nan=True, allow_infinity=True),
    precisions=st.tuples(st.floats(), st.floats()),
)
def test_property_any_scalars(
    start: float,
    end: float,
    episodes: int,
    sigma: float,
    eta: float,
    precisions: tuple[float, float],
) -> None:
    values = allowed(lambda: exponential_schedule(start, end, episodes))
    if values is not REFUSED:
        assert values.shape == (episodes,)
    c = make_ctx()
    before = snapshot(c.model)
    if allowed(lambda: c.model.pretrain_episode(ROWS, sigma=sigma, eta=eta)) is REFUSED:
        assert snapshot(c.model) == before
    else:
        assert np.all(np.isfinite(c.model.codebook)), f"sigma={sigma!r} eta={eta!r} made NaN"
    high, low = precisions
    allowed(lambda: Goal.from_demonstration(ROWS, max_precision=high, min_precision=low))


# -- broken model files ----------------------------------------------------------------


def split_file(blob: bytes) -> tuple[dict[str, Any], bytes]:
    """A safetensors file as (header JSON, data)."""
    n = int.from_bytes(blob[:8], "little")
    return json.loads(blob[8 : 8 + n]), blob[8 + n :]


def join_file(header: object, data: bytes) -> bytes:
    text = json.dumps(header).encode() if not isinstance(header, bytes) else header
    return len(text).to_bytes(8, "little") + text + data


def refuse_bytes(blob: bytes, pattern: str | None = None) -> ModelFileError:
    TRIED["broken model files"] += 1
    start = time.perf_counter()
    with pytest.raises(ModelFileError, match=pattern) as caught:
        SapSom.from_bytes(blob)
    assert time.perf_counter() - start < QUICK_SECONDS
    return caught.value


def load_or_refuse(blob: bytes) -> SapSom | None:
    """A valid model, or None after a ModelFileError; nothing else."""
    TRIED["broken model files"] += 1
    try:
        return SapSom.from_bytes(blob)
    except ModelFileError:
        return None


def edited(fn: Callable[[dict[str, Any], bytes], tuple[object, bytes]]) -> Callable[[], bytes]:
    """The file edited by ``fn``, without its checksum (as files written before
    it existed are), so that the check the edit aims at is the one that fails."""

    def make() -> bytes:
        header, data = split_file(WITHOUT_READOUTS)
        del header["__metadata__"]["checksum"]
        return join_file(*fn(header, data))

    return make


def meta(**changes: str | None) -> Callable[[], bytes]:
    def change(header: dict[str, Any], data: bytes) -> tuple[object, bytes]:
        for key, value in changes.items():
            if value is None:
                del header["__metadata__"][key]
            else:
                header["__metadata__"][key] = value
        return header, data

    return edited(change)


def tensor(name: str, **changes: object) -> Callable[[], bytes]:
    def change(header: dict[str, Any], data: bytes) -> tuple[object, bytes]:
        header[name].update(changes)
        return header, data

    return edited(change)


def poke(index: int, value: float, dtype: str = "<f4") -> Callable[[], bytes]:
    """Writes ``value`` into float ``index`` of the data section."""

    def change(header: dict[str, Any], data: bytes) -> tuple[object, bytes]:
        values = np.frombuffer(data, dtype=dtype).copy()
        values[index] = value
        return header, values.tobytes()

    return edited(change)


def as_dtype(name: str, dtype: str, code: str) -> Callable[[], bytes]:
    """Tensor ``name`` re-encoded as ``dtype`` with consistent offsets."""

    def change(header: dict[str, Any], data: bytes) -> tuple[object, bytes]:
        parts = {}
        for key in ["codebook", "transitions"]:
            lo, hi = header[key]["data_offsets"]
            parts[key] = data[lo:hi]
        values = np.frombuffer(parts[name], dtype="<f4")
        parts[name] = values.astype(code).tobytes()
        header[name]["dtype"] = dtype
        offset = 0
        for key in ["codebook", "transitions"]:
            header[key]["data_offsets"] = [offset, offset + len(parts[key])]
            offset += len(parts[key])
        return header, parts["codebook"] + parts["transitions"]

    return edited(change)


def raw(fn: Callable[[bytes], bytes]) -> Callable[[], bytes]:
    return lambda: fn(WITHOUT_READOUTS)


def _header_length(blob: bytes) -> int:
    return int.from_bytes(blob[:8], "little")


METADATA_KEYS = [
    "format",
    "format_version",
    "rows",
    "cols",
    "dim",
    "n_actions",
    "seed",
    "sigma0",
    "sigma_min",
    "som_learning_rate",
    "transition_learning_rate",
    "support_threshold",
    "episodes_pretrained",
    "episodes_trained",
    "steps_trained",
    "transitions_trained",
]

BROKEN_FILES = {
    # the first eight bytes
    "empty": (lambda: b"", r"not a safetensors file"),
    "7 bytes": (lambda: b"\x01" * 7, r"not a safetensors file"),
    "header length 2**62": (raw(lambda b: (2**62).to_bytes(8, "little") + b[8:]), r"safetensors"),
    "header length 2**64-1": (raw(lambda b: b"\xff" * 8 + b[8:]), r"safetensors"),
    "header length 0": (raw(lambda b: bytes(8) + b[8:]), r"safetensors"),
    "header length past the end": (
        raw(lambda b: len(b).to_bytes(8, "little") + b[8:]),
        r"safetensors",
    ),
    "header length one short": (
        raw(lambda b: (_header_length(b) - 1).to_bytes(8, "little") + b[8:]),
        r"safetensors",
    ),
    # the header
    "header not JSON": (lambda: join_file(b"{{{{", b""), r"safetensors"),
    "header not UTF-8": (lambda: join_file(b'{"\xff": 1}', b""), r"safetensors"),
    "header a JSON list": (lambda: join_file(b"[]", b""), r"safetensors"),
    "header JSON null": (lambda: join_file(b"null", b""), r"safetensors"),
    "header with no tensors": (lambda: join_file({}, b""), r"no metadata"),
    "no metadata": (
        edited(lambda h, d: ({k: v for k, v in h.items() if k[0] != "_"}, d)),
        r"no metadata",
    ),
    "metadata value not a string": (
        edited(lambda h, d: ({**h, "__metadata__": {**h["__metadata__"], "rows": 4}}, d)),
        r"safetensors",
    ),
    "format is another": (meta(format="gguf"), r'metadata "format" is not "sapsom_rs"'),
    "format_version 6": (
        meta(format_version="6"),
        r"format version 6, but this library reads versions 1 to 5",
    ),
    "format_version 0": (meta(format_version="0"), r"format version 0"),
    "action_inputs in a version-3 file": (
        meta(action_inputs="1"),
        r'a version-3 file cannot hold "action_inputs"',
    ),
    "action_inputs past the limit": (
        meta(format_version="5", action_inputs="5000"),
        r'"action_inputs" = 5000 is more than 4096',
    ),
    "format_version 1.0": (
        meta(format_version="1.0"),
        r'metadata "format_version" = "1\.0" is not valid',
    ),
    "format_version -1": (meta(format_version="-1"), r'"format_version" = "-1" is not valid'),
    **{
        f"metadata lacks {key}": (meta(**{key: None}), rf'lacks "{key}"|"format" is not')
        for key in METADATA_KEYS
    },
    "rows=cols=100000": (
        meta(rows="100000", cols="100000"),
        r"hyperparameters.*100000x100000.*limit",
    ),
    "rows 0": (meta(rows="0"), r"invalid hyperparameters.*rows=0"),
    "rows -1": (meta(rows="-1"), r'"rows" = "-1" is not valid'),
    "rows 4.5": (meta(rows="4.5"), r'"rows" = "4\.5" is not valid'),
    "rows empty": (meta(rows=""), r'"rows" = "" is not valid'),
    "rows 2**64": (meta(rows=str(2**64)), r'"rows" = "18446744073709551616" is not valid'),
    "rows and cols swapped shape": (
        meta(rows="8", cols="8"),
        r"codebook must have shape \[64, 4\]",
    ),
    "dim 5": (meta(dim="5"), r"tensor codebook must have shape \[16, 5\], got \[16, 4\]"),
    "dim 0": (meta(dim="0"), r"invalid hyperparameters: dim"),
    "n_actions 3": (meta(n_actions="3"), r"tensor transitions must have shape \[3, 16, 16\]"),
    "n_actions 0": (meta(n_actions="0"), r"invalid hyperparameters: n_actions"),
    "seed -1": (meta(seed="-1"), r'"seed" = "-1" is not valid'),
    "sigma0 0": (meta(sigma0="0"), r"invalid hyperparameters: sigma0"),
    "sigma0 NaN": (meta(sigma0="NaN"), r"sigma0"),
    "sigma0 inf": (meta(sigma0="inf"), r"sigma0"),
    "sigma_min -1": (meta(sigma_min="-1"), r"sigma_min"),
    "som_learning_rate 1.5": (meta(som_learning_rate="1.5"), r"som_learning_rate must be in"),
    "som_learning_rate nan": (meta(som_learning_rate="nan"), r"som_learning_rate"),
    "transition_learning_rate -0.1": (
        meta(transition_learning_rate="-0.1"),
        r"transition_learning",
    ),
    "support_threshold 1": (meta(support_threshold="1"), r"support_threshold"),
    "episodes_trained -1": (meta(episodes_trained="-1"), r'"episodes_trained" = "-1" is not valid'),
    "steps_trained 1e3": (meta(steps_trained="1e3"), r'"steps_trained" = "1e3" is not valid'),
    # tensors
    "codebook (4, 16)": (tensor("codebook", shape=[4, 16]), r"codebook must have shape \[16, 4\]"),
    "codebook (16, 4, 1)": (tensor("codebook", shape=[16, 4, 1]), r"codebook must have shape"),
    "codebook (64,)": (tensor("codebook", shape=[64]), r"codebook must have shape"),
    "transitions (1, 32, 16)": (tensor("transitions", shape=[1, 32, 16]), r"transitions must have"),
    "transitions (32, 16)": (tensor("transitions", shape=[32, 16]), r"transitions must have shape"),
    "codebook F64": (as_dtype("codebook", "F64", "<f8"), r"tensor codebook must be F32, got F64"),
    "codebook F16": (as_dtype("codebook", "F16", "<f2"), r"tensor codebook must be F32, got F16"),
    "transitions F64": (as_dtype("transitions", "F64", "<f8"), r"transitions must be F32, got F64"),
    "codebook I32": (tensor("codebook", dtype="I32"), r"tensor codebook must be F32, got I32"),
    "codebook U8 (shape/offsets disagree)": (tensor("codebook", dtype="U8"), r"safetensors"),
    "codebook BOOL": (tensor("codebook", dtype="BOOL", shape=[16, 4, 4]), r"F32, got BOOL"),
    "unknown dtype": (tensor("codebook", dtype="Q99"), r"safetensors"),
    "shape disagrees with offsets": (tensor("codebook", shape=[16, 5]), r"safetensors"),
    "giant shape": (tensor("codebook", shape=[2**40, 4]), r"safetensors"),
    "shape overflowing 64 bits": (tensor("transitions", shape=[2**62, 2**62, 2]), r"safetensors"),
    "negative shape": (tensor("codebook", shape=[-16, 4]), r"safetensors"),
    "offsets past the end": (tensor("transitions", data_offsets=[256, 99999]), r"safetensors"),
    "offsets reversed": (tensor("codebook", data_offsets=[256, 0]), r"safetensors"),
    "offsets overlapping": (tensor("transitions", data_offsets=[128, 2176]), r"safetensors"),
    "extra tensor": (
        edited(
            lambda h, d: (
                {**h, "extra": {"dtype": "U8", "shape": [1], "data_offsets": [2304, 2305]}},
                d + b"\0",
            )
        ),
        r'a version-3 file holds the tensors \["codebook", "transitions"\]',
    ),
    "missing transitions": (
        edited(lambda h, d: ({k: v for k, v in h.items() if k != "transitions"}, d[:256])),
        r"holds the tensors",
    ),
    "codebook renamed": (
        edited(lambda h, d: ({("Codebook" if k == "codebook" else k): v for k, v in h.items()}, d)),
        r"holds the tensors",
    ),
    "trailing bytes": (raw(lambda b: b + b"\0" * 16), r"safetensors"),
    "data short by 4 bytes": (raw(lambda b: b[:-4]), r"safetensors"),
    # values
    "NaN in the codebook": (poke(5, NAN), r"tensor codebook holds a non-finite value at 5"),
    "-inf in the codebook": (poke(0, -INF), r"tensor codebook holds a non-finite value at 0"),
    "inf in the transitions": (
        poke(64 + 100, INF),
        r"tensor transitions holds a non-finite value at 100",
    ),
    "NaN last in the transitions": (
        poke(-1, NAN),
        r"tensor transitions holds a non-finite value at 511",
    ),
}


@pytest.mark.parametrize(("make", "pattern"), BROKEN_FILES.values(), ids=BROKEN_FILES.keys())
def test_broken_model_bytes_raise_model_file_error(
    make: Callable[[], bytes], pattern: str, tmp_path: Path
) -> None:
    blob = make()
    error = refuse_bytes(blob, pattern)
    assert isinstance(error, OSError)
    # The same file from disk: the same refusal, naming the file.
    path = tmp_path / "broken.safetensors"
    path.write_bytes(blob)
    TRIED["broken model files"] += 1
    with pytest.raises(ModelFileError, match=re.escape(str(path))):
        SapSom.load(path)


def test_the_intact_file_loads() -> None:
    """The editing helpers themselves produce valid files when nothing is changed."""
    assert snapshot(SapSom.from_bytes(edited(lambda h, d: (h, d))())) == snapshot(
        SapSom.from_bytes(TRAINED)
    )


def test_truncated_at_every_offset() -> None:
    for blob in [TRAINED, SapSom(rows=2, cols=1, dim=1, n_actions=1).to_bytes()]:
        for end in range(len(blob)):
            refuse_bytes(blob[:end])
    big = SapSom(rows=16, cols=16).to_bytes()
    for end in np.linspace(0, len(big) - 1, 64).astype(int):
        refuse_bytes(big[:end])


def test_random_bytes() -> None:
    rng = np.random.default_rng(11)
    for n in [*range(0, 64), *rng.integers(64, 8192, size=100).tolist()]:
        refuse_bytes(rng.bytes(n))
    # ... and random bytes behind a plausible header length.
    for n in rng.integers(0, 4096, size=100).tolist():
        blob = rng.bytes(n)
        refuse_bytes(int(rng.integers(0, max(n, 1))).to_bytes(8, "little") + blob)
        refuse_bytes(b"\x40\0\0\0\0\0\0\0{" + blob)


def test_flipped_bytes_give_a_valid_model_or_model_file_error() -> None:
    """Every byte of a model file inverted in turn, and every header bit flipped in turn."""
    blob = TRAINED
    outcomes = {"refused": 0, "loaded": 0}
    n_header = 8 + _header_length(blob)
    flips = [(i, 0xFF) for i in range(len(blob))] + [
        (i, 1 << bit) for i in range(n_header) for bit in range(8)
    ]
    for i, mask in flips:
        mutated = bytearray(blob)
        mutated[i] ^= mask
        model = load_or_refuse(bytes(mutated))
        outcomes["loaded" if model is not None else "refused"] += 1
        if model is not None:  # whatever loads is a usable model
            assert np.all(np.isfinite(model.codebook))
            assert model.winner(np.zeros(model.dim)) in range(model.n_units)
    assert outcomes["refused"] > 0
    assert outcomes["loaded"] > 0  # flips inside the float data give other valid models


@settings(PROPERTY, max_examples=150)
@given(data=st.data())
def test_property_mutated_files(data: st.DataObject) -> None:
    blob = bytearray(TRAINED)
    for _ in range(data.draw(st.integers(1, 4))):
        kind = data.draw(st.sampled_from(["set", "insert", "delete", "truncate"]))
        i = data.draw(st.integers(0, len(blob) - 1))
        if kind == "set":
            blob[i] = data.draw(st.integers(0, 255))
        elif kind == "insert":
            blob[i:i] = data.draw(st.binary(min_size=1, max_size=16))
        elif kind == "delete":
            del blob[i : i + data.draw(st.integers(1, 16))]
        else:
            del blob[i:]
        if not blob:
            break
    load_or_refuse(bytes(blob))


@settings(PROPERTY, max_examples=150)
@given(blob=st.binary(max_size=4096))
def test_property_arbitrary_bytes(blob: bytes) -> None:
    load_or_refuse(blob)


def test_missing_files_and_directories(tmp_path: Path) -> None:
    TRIED["broken model files"] += 3
    with pytest.raises(FileNotFoundError):
        SapSom.load(tmp_path / "missing.safetensors")
    with pytest.raises(FileNotFoundError):
        SapSom.load(tmp_path / "no" / "such" / "dir.safetensors")
    with pytest.raises(IsADirectoryError):
        SapSom.load(tmp_path)
    empty = tmp_path / "empty.safetensors"
    empty.write_bytes(b"")
    TRIED["broken model files"] += 1
    with pytest.raises(ModelFileError, match=re.escape(str(empty))):
        SapSom.load(empty)


def test_a_file_larger_than_any_model_is_refused_without_reading_it(tmp_path: Path) -> None:
    path = tmp_path / "huge.safetensors"
    with path.open("wb") as f:  # sparse: takes no disk space
        f.write((2**62).to_bytes(8, "little"))
        f.truncate(6 << 30)
    TRIED["broken model files"] += 1
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    start = time.perf_counter()
    with pytest.raises(ModelFileError, match=r"larger than any valid model|header claims \d+"):
        SapSom.load(path)
    assert time.perf_counter() - start < QUICK_SECONDS
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before < 64 * 1024


def test_metadata_claiming_a_huge_map_is_refused_without_allocating() -> None:
    blob = meta(rows="100000", cols="100000")()
    result = run_python(
        """
        import resource, sys
        from sapsom_rs import ModelFileError, SapSom
        blob = bytes.fromhex(sys.argv[1])
        before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        try:
            SapSom.from_bytes(blob)
            print("loaded")
        except ModelFileError as e:
            print("refused", resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before)
        """,
        blob.hex(),
    )
    TRIED["broken model files"] += 1
    assert result.returncode == 0, result.stderr
    outcome, grown = result.stdout.split()
    assert outcome == "refused"
    assert int(grown) < 16 * 1024


@pytest.mark.parametrize("device", ["/dev/zero", "/dev/urandom"])
def test_an_endless_file_is_refused_quickly_and_without_a_huge_allocation(device: str) -> None:
    """A character device reports size 0 and never ends: the loader must read only what a
    model's header announces, not read to the end. The child gets 768 MiB of address space
    beyond what it uses at start, so a loader that reads to the end fails instead of
    exhausting the machine."""
    TRIED["broken model files"] += 1
    result = run_python(
        """
        import resource, sys, time
        from sapsom_rs import ModelFileError, SapSom
        pages = int(open("/proc/self/statm").read().split()[0])
        limit = pages * resource.getpagesize() + (768 << 20)
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
        before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        start = time.perf_counter()
        try:
            SapSom.load(sys.argv[1])
            outcome = "loaded"
        except ModelFileError as e:
            outcome = "ModelFileError"
        except OSError as e:
            outcome = f"{type(e).__name__}: {e}"
        grown = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before
        print(outcome, "|", time.perf_counter() - start, grown)
        """,
        device,
        timeout=60,
    )
    assert result.returncode == 0, result.stderr[-2000:]
    outcome, numbers = result.stdout.strip().split(" | ")
    took, grown_kib = float(numbers.split()[0]), int(numbers.split()[1])
    assert outcome == "ModelFileError", f"{outcome} after {took:.1f} s, {grown_kib >> 10} MiB"
    assert took < QUICK_SECONDS
    assert grown_kib < 64 * 1024


# -- saving: atomic, leaves nothing behind ---------------------------------------------------


def test_saving_leaves_no_temporary_files(tmp_path: Path) -> None:
    model = SapSom.from_bytes(TRAINED)
    path = tmp_path / "model.safetensors"
    for _ in range(5):
        model.save(path)
        model.train_episode(ROWS, ACTS)
    assert os.listdir(tmp_path) == ["model.safetensors"]
    assert SapSom.load(path).episodes_trained == model.episodes_trained - 1


@pytest.mark.parametrize(
    ("where", "error"),
    [
        ("missing/model.safetensors", FileNotFoundError),
        ("file/model.safetensors", NotADirectoryError),
        ("directory", IsADirectoryError),
    ],
)
def test_saving_to_an_impossible_path_raises_os_error_and_leaves_nothing(
    tmp_path: Path, where: str, error: type[OSError]
) -> None:
    (tmp_path / "file").write_bytes(b"not a directory")
    (tmp_path / "directory").mkdir()
    (tmp_path / "directory" / "inside").write_bytes(b"kept")
    before = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*"))
    TRIED["explicit bad inputs"] += 1
    with pytest.raises(error, match=re.escape(where.split("/")[0])):
        SapSom.from_bytes(TRAINED).save(tmp_path / where)
    assert sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*")) == before
    assert (tmp_path / "directory" / "inside").read_bytes() == b"kept"


@pytest.mark.parametrize("limit", [0, 7, 8, 100, 1000, 2000, 2900])
def test_a_save_failing_mid_write_leaves_the_old_file(tmp_path: Path, limit: int) -> None:
    """RLIMIT_FSIZE makes the write fail after ``limit`` bytes (EFBIG): the save raises an
    OSError, the old file is intact, and no temporary file is left."""
    path = tmp_path / "model.safetensors"
    old = SapSom(rows=4, cols=4, seed=7)
    old.save(path)
    old_bytes = path.read_bytes()
    result = run_python(
        """
        import resource, signal, sys
        from sapsom_rs import SapSom
        new = SapSom(rows=16, cols=16, seed=8)  # about 512 KiB
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        limit = int(sys.argv[2])
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
        try:
            new.save(sys.argv[1])
            print("saved")
        except OSError as e:
            print(type(e).__name__, e.errno)
        """,
        str(path),
        str(limit),
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.split()[0] == "OSError", result.stdout
    assert path.read_bytes() == old_bytes
    assert os.listdir(tmp_path) == ["model.safetensors"]


SAVER = """
import sys
from sapsom_rs import SapSom
path = sys.argv[1]
models = [SapSom(rows=32, cols=32, seed=s) for s in (1, 2)]
for m, s in zip(models, (1, 2)):
    m.train_episode([[0.0] * 4, [0.1 * s] * 4], [s - 1])
i = 0
while True:
    models[i % 2].save(path)
    i += 1
    print(i, flush=True)
"""


def test_a_save_killed_at_random_moments_leaves_the_old_or_the_new_file(tmp_path: Path) -> None:
    """SIGKILL a process that saves two 32x32 models (8 MiB each) to one path in a loop,
    at random moments: the path always holds one of the two models, complete."""
    path = tmp_path / "model.safetensors"
    expected = {}
    for s in (1, 2):
        m = SapSom(rows=32, cols=32, seed=s)
        m.train_episode([[0.0] * 4, [0.1 * s] * 4], [s - 1])
        expected[s] = snapshot(m)
    rng = random.Random(5)
    loads = []
    for _ in range(8):
        child = subprocess.Popen(
            [sys.executable, "-c", SAVER, str(path)],
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
        )
        assert child.stdout is not None
        child.stdout.readline()  # one save completed
        time.sleep(rng.uniform(0.0, 0.25))
        child.send_signal(signal.SIGKILL)
        child.wait(timeout=30)
        child.stdout.close()
        loaded = SapSom.load(path)  # never a partial file
        assert snapshot(loaded) == expected[loaded.seed]
        loads.append(loaded.seed)
    # A killed save may leave its temporary file behind, never a file under the real name.
    others = [p.name for p in tmp_path.iterdir() if p != path]
    print(f"\n8 kills: loaded seeds {loads}; {len(others)} kills landed inside a write")
    assert all(re.fullmatch(r"\.model\.safetensors\.tmp-\d+-\d+", n) for n in others), others
    for name in others:
        (tmp_path / name).unlink()


# -- determinism ----------------------------------------------------------------------------

TRAIN_AND_DIGEST = """
import hashlib, sys
import numpy as np
from sapsom_rs import CartPole, Goal, SapSom
streaming = sys.argv[1] == "streaming"
model = SapSom(rows=8, cols=8, seed=42)
pole, rng = CartPole(seed=3), np.random.default_rng(3)
for k in range(25):
    states, actions = [pole.reset(k)], []
    for _ in range(80):
        a = int(rng.integers(0, 2))
        obs, fell = pole.step(a)
        states.append(obs)
        actions.append(a)
        if fell:
            break
    if k < 5:
        model.pretrain_episode(states, sigma=3.0 / (k + 1), eta=0.3)
    elif streaming:
        model.begin_episode(states[0])
        for a, u in zip(actions, states[1:]):
            model.observe(a, u)
        model.end_episode()
    else:
        model.train_episode(states, actions)
goal = Goal([0.0] * 4, [0.0, 0.0, 1.0, 1.0])
probe = np.random.default_rng(9).normal(0, 0.05, size=(50, 4))
run = model.control_cartpole(goal, np.arange(20), horizon=2, max_steps=100)
parts = {
    "codebook": model.codebook.tobytes(),
    "transitions": model.transitions.tobytes(),
    "next_units": model.next_units().tobytes(),
    "actions": model.act_batch(probe, goal, horizon=3).tobytes(),
    "predict": model.predict(probe[0], [0, 1, 1, 0], readout="expectation").tobytes(),
    "control": run.states.tobytes() + run.actions.tobytes(),
    "counters": repr((model.steps_trained, model.transitions_trained)).encode(),
    "to_bytes": model.to_bytes(),
}
for name, value in parts.items():
    print(name, hashlib.sha256(value).hexdigest())
"""


def _digests(mode: str) -> dict[str, str]:
    result = run_python(TRAIN_AND_DIGEST, mode)
    assert result.returncode == 0, result.stderr
    return dict(line.split() for line in result.stdout.strip().splitlines())


@pytest.fixture(scope="module")
def digests() -> dict[str, dict[str, str]]:
    return {
        "episode, process 1": _digests("episode"),
        "episode, process 2": _digests("episode"),
        "streaming, process 3": _digests("streaming"),
    }


@pytest.mark.parametrize(
    "part", ["codebook", "transitions", "next_units", "actions", "predict", "control", "counters"]
)
def test_same_seed_same_bits_across_processes_and_call_forms(
    digests: dict[str, dict[str, str]], part: str
) -> None:
    values = {run: d[part] for run, d in digests.items()}
    assert len(set(values.values())) == 1, values


def test_model_files_are_bit_identical_for_identical_models(
    digests: dict[str, dict[str, str]],
) -> None:
    """``to_bytes`` of equal models must be equal bytes (a content hash of a model file is
    how users tell models apart), within a process and across processes."""
    model = SapSom.from_bytes(TRAINED)
    within = {hashlib.sha256(model.to_bytes()).hexdigest() for _ in range(5)}
    assert len(within) == 1, "to_bytes differs between two calls on one model"
    across = {run: d["to_bytes"] for run, d in digests.items()}
    assert len(set(across.values())) == 1, across


def test_streaming_and_episode_call_are_bit_identical() -> None:
    pole, rng = CartPole(seed=8), np.random.default_rng(8)
    by_episode, by_stream = SapSom(rows=6, cols=5, seed=2), SapSom(rows=6, cols=5, seed=2)
    for k in range(12):
        states, actions = _episode(pole, rng, k)
        learn = k % 3 != 2
        a = by_episode.train_episode(states, actions, learn_transitions=learn).as_dict()
        by_stream.begin_episode(states[0], learn_transitions=learn)
        for action, u in zip(actions, states[1:], strict=True):
            by_stream.observe(int(action), u)
        b = by_stream.end_episode().as_dict()
        assert np.array_equal(list(a.values()), list(b.values()), equal_nan=True)
        assert snapshot(by_episode) == snapshot(by_stream)


def test_a_reloaded_model_continues_bit_identically() -> None:
    original = SapSom.from_bytes(TRAINED)
    reloaded = SapSom.from_bytes(original.to_bytes())
    for model in (original, reloaded):
        model.train_episode(ROWS, ACTS)
        model.pretrain_episode(ROWS, sigma=0.5, eta=0.1)
    assert snapshot(original) == snapshot(reloaded)


# -- the count ----------------------------------------------------------------------------


def test_zz_report_how_many_bad_inputs_were_tried(capsys: pytest.CaptureFixture[str]) -> None:
    with capsys.disabled():
        total = sum(TRIED.values())
        print(f"\nbad inputs tried: {total} " + ", ".join(f"{k}: {v}" for k, v in TRIED.items()))
    assert total > 0
