"""The policy artifact kinds beyond the table (``lqr``, ``lookahead``,
``continuous_lqr``, ``interpolated``): written by ``save_policy`` and by ``sapsom solve``, read
by :class:`sapsom_rs.Policy` (the no_std crate's code) and by the C ABI
(``examples/c/decide.c``, ``examples/c/cartpole.c``), deciding exactly as the
planners do; damaged, truncated and newer-version artifacts of every kind are
refused with a reason.

The C binaries are ``$SAPSOM_C_DECIDE`` and ``$SAPSOM_C_CARTPOLE`` when set
(``make c-example`` builds them), and so is ``$SAPSOM_NO_STD_CHECK``, the
no_std build's ``check_decisions`` example; otherwise this module builds
them."""

from __future__ import annotations

import json
import os
import shutil
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from sapsom_rs import ContinuousPlanner, Goal, Planner, Policy, PolicyFileError, SapSomError
from sapsom_rs.agent import SapSomAgent
from sapsom_rs.recipes import MODEL_PREDICTIVE, train_agent
from sapsom_rs.tasks.registry import get
from test_capi import ROOT, build_decide, run
from test_continuous_actions import pendulum_step, trained

#: The box around CartPole's goal the decisions are compared on.
BOX = np.array([1.0, 1.0, 0.2, 1.5], dtype=np.float32)


def binary(name: str, variable: str, tmp_path_factory: pytest.TempPathFactory) -> Path:
    given = os.environ.get(variable)
    if given:
        return Path(given)
    assert shutil.which("gcc"), "the C examples need gcc"
    assert shutil.which("cargo"), "the C examples need cargo"
    return build_decide(tmp_path_factory.mktemp(name), name)


@pytest.fixture(scope="module")
def decide_binary(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return binary("decide", "SAPSOM_C_DECIDE", tmp_path_factory)


@pytest.fixture(scope="module")
def cartpole_binary(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return binary("cartpole", "SAPSOM_C_CARTPOLE", tmp_path_factory)


@pytest.fixture(scope="module")
def no_std_binary() -> Path:
    """``crates/sapsom_infer/examples/check_decisions.rs``, built with the
    crate alone (no ``std`` feature: the code a firmware runs)."""
    given = os.environ.get("SAPSOM_NO_STD_CHECK")
    if given:
        return Path(given)
    assert shutil.which("cargo"), "the no_std check needs cargo"
    built = subprocess.run(
        ["cargo", "build", "--release", "-p", "sapsom_infer", "--example", "check_decisions",
         "--message-format=json"],
        cwd=ROOT, check=True, capture_output=True, text=True,
    )  # fmt: skip
    for line in built.stdout.splitlines():
        message = json.loads(line)
        if message.get("reason") == "compiler-artifact" and message.get("executable"):
            return Path(message["executable"])
    raise AssertionError("cargo built no check_decisions")


@pytest.fixture(scope="module")
def agent() -> SapSomAgent:
    """CartPole's model-predictive recipe (about 400 environment steps)."""
    return train_agent(MODEL_PREDICTIVE, seed=0, backend="native")


@pytest.fixture(scope="module")
def planners(agent: SapSomAgent) -> dict[str, Planner]:
    goal = agent.planned(get("CartPole-v1").goal())
    return {
        "lqr": agent.model.planner(goal, **MODEL_PREDICTIVE.planning.as_dict()),
        "lookahead": agent.model.planner(goal, **MODEL_PREDICTIVE.reach_planning.as_dict()),
        # The value planner's action values over the 8 units nearest the state.
        "interpolated": agent.model.planner(goal, "value", discount=0.95, neighbours=8),
    }


@pytest.fixture(scope="module")
def continuous() -> ContinuousPlanner:
    model = trained(pendulum_step, seed=3)
    return model.continuous_planner(Goal([0.0, 0.0], [1.0, 1.0]), discount=0.95,
                                    action_cost=0.5, bounds=([-1.5], [1.5]))  # fmt: skip


def states(seed: int, n: int = 2000) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return (rng.uniform(-1.0, 1.0, (n, 4)) * BOX).astype("<f4")


@pytest.mark.parametrize("kind", ["lqr", "lookahead", "interpolated"])
def test_exported_decisions_are_the_planners_bit_for_bit(
    kind: str,
    planners: dict[str, Planner],
    decide_binary: Path,
    no_std_binary: Path,
    tmp_path: Path,
) -> None:
    planner = planners[kind]
    path = tmp_path / "policy.bin"
    planner.save_policy(path)
    policy = Policy.load(path)
    assert (policy.kind, policy.dim, policy.n_units, policy.n_actions) == (kind, 4, 256, 2)
    assert path.stat().st_size <= 64 * 1024
    u = states(7)
    expected = planner.act_batch(u)
    assert 0.2 < expected.mean() < 0.8, "both actions occur: the comparison can fail"
    assert [policy.decide(s) for s in u] == expected.tolist()
    assert isinstance(policy.decide(u[0]), int)
    (tmp_path / "states.f32").write_bytes(u.tobytes())
    (tmp_path / "expected.u8").write_bytes(expected.astype(np.uint8).tobytes())
    for binary in [decide_binary, no_std_binary]:
        done = run(binary, path, tmp_path / "states.f32", tmp_path / "expected.u8", 0)
        assert done.returncode == 0, done.stdout + done.stderr
        assert f"decisions {len(u)}, matching {len(u)}" in done.stdout
    with pytest.raises(SapSomError, match="4 numbers"):
        policy.decide([0.0, 0.0, 0.0])
    with pytest.raises(SapSomError, match="finite"):
        policy.decide([0.0, np.nan, 0.0, 0.0])


def test_continuous_lqr_decides_what_the_planner_acts(
    continuous: ContinuousPlanner, decide_binary: Path, no_std_binary: Path, tmp_path: Path
) -> None:
    path = tmp_path / "policy.bin"
    continuous.save_policy(path)
    policy = Policy.load(path)
    assert (policy.kind, policy.dim, policy.n_units, policy.n_actions) == (
        "continuous_lqr",
        2,
        0,
        1,
    )
    rng = np.random.default_rng(3)
    u = rng.uniform(-1.5, 1.5, (2000, 2)).astype(np.float32)
    ours = np.array([policy.decide(s) for s in u])
    theirs = np.array([continuous.act(s) for s in u])
    assert ours.dtype == np.float32
    assert ours.shape == (2000, 1)
    assert np.abs(theirs).max() > 0.1, "not clamped everywhere"
    assert (np.abs(theirs) == 1.5).any(), "clamped somewhere"
    np.testing.assert_allclose(ours, theirs, rtol=1e-6, atol=1e-30)
    # The C ABI and the no_std build against the planner's actions, to 1e-6
    # relative; a component moved by 1e-5 relative is found.
    (tmp_path / "states.f32").write_bytes(u.astype("<f4").tobytes())
    expected = theirs.astype("<f4")
    wrong = expected.copy()
    k = int(np.argmax((np.abs(expected[:, 0]) > 0.1) & (np.abs(expected[:, 0]) < 1.5)))
    wrong[k, 0] *= 1.0 + 1e-5
    for binary in [decide_binary, no_std_binary]:
        for given, returncode, matching in [(expected, 0, 2000), (wrong, 1, 1999)]:
            (tmp_path / "expected.f32").write_bytes(given.tobytes())
            done = run(binary, path, tmp_path / "states.f32", tmp_path / "expected.f32", 0)
            assert done.returncode == returncode, done.stdout + done.stderr
            assert f"decisions 2000, matching {matching}" in done.stdout


def test_planners_without_an_artifact_form_say_why(agent: SapSomAgent, tmp_path: Path) -> None:
    model, goal = agent.model, agent.planned(get("CartPole-v1").goal())
    cases = [
        ({"planner": "mpc"}, "samples action sequences"),
        ({"planner": "search", "horizon": 2, "readout": "local_linear"}, "looks one step ahead"),
        ({"planner": "lqr", "readout": "local_linear_density"}, "recognition density"),
        ({"planner": "value", "neighbours": 65}, "at most 64 neighbours"),
    ]
    for kwargs, needle in cases:
        with pytest.raises(SapSomError, match=needle):
            model.planner(goal, **kwargs).save_policy(tmp_path / "x.bin")
    ilqr = trained(pendulum_step, seed=3)
    with pytest.raises(SapSomError, match="optimises 10 actions"):
        ilqr.continuous_planner(Goal([0.0, 0.0], [1.0, 1.0]), planner="ilqr",
                                horizon=10).save_policy(tmp_path / "x.bin")  # fmt: skip
    assert not (tmp_path / "x.bin").exists()


def artifacts(planners: dict[str, Planner], continuous: ContinuousPlanner, tmp_path: Path):
    for kind, planner in [*planners.items(), ("continuous_lqr", continuous)]:
        path = tmp_path / f"{kind}.bin"
        planner.save_policy(path)
        yield kind, path.read_bytes()


def with_checksum(data: bytearray) -> bytes:
    """``data`` with its FNV-1a checksum made right again."""
    h = 0x811C9DC5
    for b in data[:40] + data[44:]:
        h = ((h ^ b) * 0x01000193) & 0xFFFFFFFF
    data[40:44] = struct.pack("<I", h)
    return bytes(data)


def test_damaged_truncated_and_newer_artifacts_of_every_kind_are_refused(
    planners: dict[str, Planner], continuous: ContinuousPlanner, tmp_path: Path
) -> None:
    for kind, data in artifacts(planners, continuous, tmp_path):
        assert Policy.from_bytes(data).kind == kind
        for length in [0, 8, 63, 64, len(data) // 2, len(data) - 8]:
            with pytest.raises(PolicyFileError, match="truncated"):
                Policy.from_bytes(data[:length])
        rng = np.random.default_rng(len(data))
        for at in rng.choice(np.arange(64, len(data)), 50, replace=False):
            damaged = bytearray(data)
            damaged[at] ^= 1 << int(rng.integers(8))
            with pytest.raises(PolicyFileError, match="checksum"):
                Policy.from_bytes(bytes(damaged))
        newer = bytearray(data)
        newer[8:12] = struct.pack("<I", 4)
        with pytest.raises(PolicyFileError, match="version 4 is newer than this reader"):
            Policy.from_bytes(with_checksum(newer))
        # A value out of range with a right checksum: caught by the value checks.
        bad = bytearray(data)
        bad[len(data) - 8 : len(data)] = struct.pack("<d", float("nan"))
        with pytest.raises(PolicyFileError, match="not finite"):
            Policy.from_bytes(with_checksum(bad))
    path = tmp_path / "missing.bin"
    with pytest.raises(FileNotFoundError):
        Policy.load(path)


def test_solve_writes_the_lqr_artifact_that_balances_cartpole_in_c(
    tmp_path: Path, cartpole_binary: Path
) -> None:
    out = tmp_path / "solve"
    done = subprocess.run(
        [sys.executable, "-m", "sapsom_rs.cli", "solve", "CartPole-v1", "--episodes", "2",
         "--backend", "native", "--out", str(out)],
        capture_output=True, text=True,
    )  # fmt: skip
    assert done.returncode == 0, done.stdout + done.stderr
    assert "Policy artifact: `policy.bin`, kind `lqr`" in (out / "report.md").read_text()
    assert Policy.load(out / "policy.bin").kind == "lqr"
    done = run(cartpole_binary, out / "policy.bin", 3, 1000, 0, 3)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "balanced 3 of 3 episodes for 1000 steps" in done.stdout
    done = run(cartpole_binary, tmp_path / "missing.bin")
    assert done.returncode == 2


def test_solve_says_why_it_wrote_no_artifact() -> None:
    from sapsom_rs.tasks.export import describe

    sentence = describe({"file": None, "reason": "the task draws its goal each episode"})
    assert sentence == "No policy artifact: the task draws its goal each episode."
