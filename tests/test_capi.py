"""The C ABI end to end: examples/c/decide.c, compiled with gcc against
include/sapsom.h and the static library of crates/sapsom_capi, loads an
artifact written by ``Planner.save_policy`` and decides as ``act_batch`` on
1,000 states.

The binary is ``$SAPSOM_C_DECIDE`` when set (``make c-example`` builds it);
otherwise this module builds it (cargo and gcc needed)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from sapsom_rs import Goal, SapSom
from test_planners import train

ROOT = Path(__file__).resolve().parent.parent


def build_decide(out: Path, example: str = "decide") -> Path:
    """`cargo build --release -p sapsom_capi`, then gcc on ``examples/c/{example}.c``."""
    cargo = subprocess.run(
        ["cargo", "build", "--release", "-p", "sapsom_capi", "--message-format=json"],
        cwd=ROOT, check=True, capture_output=True, text=True,
    )  # fmt: skip
    staticlib = None
    for line in cargo.stdout.splitlines():
        message = json.loads(line)
        if (
            message.get("reason") == "compiler-artifact"
            and message["target"]["name"] == "sapsom_capi"
        ):
            staticlib = next(f for f in message["filenames"] if f.endswith(".a"))
    assert staticlib is not None, "cargo built no libsapsom_capi.a"
    binary = out / example
    subprocess.run(
        [
            "gcc", "-O2", "-std=c11", "-Wall", "-Wextra", "-Werror", f"-I{ROOT / 'include'}",
            str(ROOT / "examples" / "c" / f"{example}.c"), staticlib,
            "-lpthread", "-ldl", "-lm", "-o", str(binary),
        ],
        check=True,
    )  # fmt: skip
    return binary


@pytest.fixture(scope="module")
def decide_binary(tmp_path_factory: pytest.TempPathFactory) -> Path:
    given = os.environ.get("SAPSOM_C_DECIDE")
    if given:
        return Path(given)
    assert shutil.which("gcc"), "the C example needs gcc"
    assert shutil.which("cargo"), "the C example needs cargo"
    return build_decide(tmp_path_factory.mktemp("c"))


def run(binary: Path, *args: object) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(binary), *map(str, args)], capture_output=True, text=True)


@pytest.mark.parametrize("weights", [None, [1e-4, 1e-4, 100.0, 1.0]])
def test_c_decisions_are_python_decisions(
    tmp_path: Path, decide_binary: Path, weights: list[float] | None
) -> None:
    model = train(SapSom(rows=16, cols=16, seed=2, recognition_weights=weights), 150, seed=5)
    planner = model.planner(Goal([0.0] * 4, [0.0, 0.0, 1.0, 1.0]), planner="value")
    planner.save_policy(tmp_path / "policy.bin")
    rng = np.random.default_rng(11)
    states = (rng.uniform(-1, 1, (1000, 4)) * [2.4, 2.0, 0.21, 2.5]).astype("<f4")
    (tmp_path / "states.f32").write_bytes(states.tobytes())
    expected = planner.act_batch(states)
    assert 0 < expected.sum() < len(expected), "both actions occur: the comparison can fail"
    (tmp_path / "expected.u8").write_bytes(expected.astype(np.uint8).tobytes())

    done = run(decide_binary, tmp_path / "policy.bin", tmp_path / "states.f32",
               tmp_path / "expected.u8", 20)  # fmt: skip
    assert done.returncode == 0, done.stdout + done.stderr
    assert "units 256, dim 4, actions 2" in done.stdout
    assert "decisions 1000, matching 1000" in done.stdout

    # One wrong expectation is found and reported.
    wrong = expected.astype(np.uint8)
    wrong[123] ^= 1
    (tmp_path / "wrong.u8").write_bytes(wrong.tobytes())
    done = run(decide_binary, tmp_path / "policy.bin", tmp_path / "states.f32",
               tmp_path / "wrong.u8", 0)  # fmt: skip
    assert done.returncode == 1
    assert "decisions 1000, matching 999" in done.stdout
    assert "state 123" in done.stderr


def test_c_refuses_damaged_artifacts_with_a_message(tmp_path: Path, decide_binary: Path) -> None:
    model = train(SapSom(rows=4, cols=4, seed=1), 20, seed=1)
    model.planner(Goal([0.0] * 4, [0.0, 0.0, 1.0, 1.0])).save_policy(tmp_path / "policy.bin")
    data = bytearray((tmp_path / "policy.bin").read_bytes())
    (tmp_path / "states.f32").write_bytes(np.zeros((3, 4), "<f4").tobytes())
    data[100] ^= 0x10
    (tmp_path / "damaged.bin").write_bytes(bytes(data))
    done = run(decide_binary, tmp_path / "damaged.bin", tmp_path / "states.f32")
    assert done.returncode == 2
    assert "checksum does not match" in done.stderr
    (tmp_path / "model.bin").write_bytes(model.to_bytes())
    done = run(decide_binary, tmp_path / "model.bin", tmp_path / "states.f32")
    assert done.returncode == 2
    assert "bad magic" in done.stderr
