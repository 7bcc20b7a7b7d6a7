"""The distribution: the wheel installs and runs where no Rust toolchain is,
and the sdist builds into a working package.

``$SAPSOM_WHEEL`` and ``$SAPSOM_SDIST`` name the files to test (``make wheel``
and ``make sdist`` write them, and ``make py-test`` passes them); without them
this module builds each once with maturin. Each test makes a fresh virtualenv
under a temporary directory; the sdist build reuses cargo's cache in
``<target>/sdist-check`` with a light release profile (no LTO, no optimization
level), since what it checks is that the sources build, not their speed."""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import sysconfig
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
from sapsom_rs import Goal, SapSom
from test_planners import train

ROOT = Path(__file__).resolve().parent.parent
SCRIPTS = sysconfig.get_path("scripts")
RUST = ("cargo", "rustc")


def maturin(*args: str, out: Path) -> Path:
    """Runs this environment's maturin into `out` and returns the file made."""
    exe = shutil.which("maturin", path=SCRIPTS) or shutil.which("maturin")
    assert exe, "maturin is a dev dependency"
    subprocess.run([exe, *args, "--out", str(out)], cwd=ROOT, check=True)
    (made,) = out.iterdir()
    return made


@pytest.fixture(scope="session")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    given = os.environ.get("SAPSOM_WHEEL")
    if given:
        return Path(given)
    return maturin("build", "--release", out=tmp_path_factory.mktemp("wheel"))


@pytest.fixture(scope="session")
def sdist(tmp_path_factory: pytest.TempPathFactory) -> Path:
    given = os.environ.get("SAPSOM_SDIST")
    if given:
        return Path(given)
    return maturin("sdist", out=tmp_path_factory.mktemp("sdist"))


def no_rust_path() -> str:
    """A PATH of the system directories only: no cargo, no rustc."""
    dirs = [d for d in ("/usr/local/bin", "/usr/bin", "/bin") if Path(d).is_dir()]
    return os.pathsep.join(d for d in dirs if not any((Path(d) / t).exists() for t in RUST))


def fresh_venv(where: Path) -> Path:
    """A new virtualenv (with pip) at `where`; returns its bin directory."""
    subprocess.run([sys.executable, "-m", "venv", str(where)], check=True)
    return where / "bin"


SMOKE = """
import shutil, sys, numpy as np, sapsom_rs
from sapsom_rs import Goal, SapSom
assert shutil.which("cargo") is None, "cargo is on PATH"
assert shutil.which("rustc") is None, "rustc is on PATH"
assert "site-packages" in sapsom_rs.__file__, sapsom_rs.__file__
model = SapSom.load(sys.argv[1])
states = np.load(sys.argv[2])
goal = Goal([0.0] * 4, [0.0, 0.0, 1.0, 1.0])
np.save(sys.argv[3], model.planner(goal, planner="value").act_batch(states))
"""


def smoke(bin_dir: Path, tmp_path: Path, env: dict[str, str]) -> None:
    """The installed package loads a model file saved here and acts as here."""
    model = train(SapSom(rows=8, cols=8, seed=6), 60, seed=2)
    model.save(tmp_path / "model.safetensors")
    states = np.random.default_rng(3).uniform(-0.2, 0.2, (200, 4)).astype(np.float32)
    np.save(tmp_path / "states.npy", states)
    (tmp_path / "smoke.py").write_text(SMOKE)
    subprocess.run(
        [str(bin_dir / "python"), str(tmp_path / "smoke.py"), str(tmp_path / "model.safetensors"),
         str(tmp_path / "states.npy"), str(tmp_path / "actions.npy")],
        check=True, env=env, cwd=tmp_path,
    )  # fmt: skip
    expected = model.planner(Goal([0.0] * 4, [0.0, 0.0, 1.0, 1.0]), planner="value")
    np.testing.assert_array_equal(np.load(tmp_path / "actions.npy"), expected.act_batch(states))


def test_wheel_is_abi3_manylinux_and_small(wheel: Path) -> None:
    name = wheel.name
    assert name.startswith("sapsom_rs-"), name
    assert name.endswith(".whl"), name
    assert "-cp310-abi3-" in name, name
    assert "manylinux" in name, name
    assert wheel.stat().st_size <= 2 * 1024 * 1024, wheel.stat().st_size
    files = zipfile.ZipFile(wheel).namelist()
    assert any(f.startswith("sapsom_rs/_core") and f.endswith(".so") for f in files), files
    assert "sapsom_rs/py.typed" in files
    assert "sapsom_rs/_core.pyi" in files


def test_wheel_installs_and_runs_without_a_rust_toolchain(wheel: Path, tmp_path: Path) -> None:
    bin_dir = fresh_venv(tmp_path / "venv")
    env = {**os.environ, "PATH": os.pathsep.join([str(bin_dir), no_rust_path()])}
    for var in ("CARGO_HOME", "RUSTUP_HOME", "CARGO_TARGET_DIR", "VIRTUAL_ENV", "PYTHONPATH"):
        env.pop(var, None)
    start = time.perf_counter()
    subprocess.run([str(bin_dir / "pip"), "install", "--quiet", str(wheel)], check=True, env=env)
    subprocess.run([str(bin_dir / "python"), "-c", "import sapsom_rs"], check=True, env=env)
    print(f"install + import: {time.perf_counter() - start:.1f} s")
    smoke(bin_dir, tmp_path, env)
    out = tmp_path / "reproduce"
    done = subprocess.run(
        [str(bin_dir / "sapsom"), "reproduce", "--quick", "--backend", "native", "--out", str(out)],
        env=env, cwd=tmp_path, capture_output=True, text=True,
    )  # fmt: skip
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-4000:]
    assert (out / "report.md").is_file()
    assert (out / "results.json").is_file()


def test_sdist_builds_and_runs(sdist: Path, tmp_path: Path) -> None:
    assert sdist.name == "sapsom_rs-0.1.0.tar.gz", sdist.name
    bin_dir = fresh_venv(tmp_path / "venv")
    # A build directory of this sdist's own: maturin writes an sdist's files
    # with one fixed time stamp, so cargo would take an older sdist's build as
    # fresh.
    checks = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target")) / "sdist-check"
    digest = hashlib.sha256(sdist.read_bytes()).hexdigest()[:16]
    if checks.is_dir():
        for old in checks.iterdir():
            if old.name != digest:
                shutil.rmtree(old, ignore_errors=True)
    target = checks / digest
    env = {
        **os.environ,
        "PATH": os.pathsep.join([str(bin_dir), os.environ["PATH"]]),
        "CARGO_TARGET_DIR": str(target),
        "CARGO_PROFILE_RELEASE_LTO": "off",
        "CARGO_PROFILE_RELEASE_CODEGEN_UNITS": "16",
        "CARGO_PROFILE_RELEASE_OPT_LEVEL": "0",
    }
    env.pop("VIRTUAL_ENV", None)
    subprocess.run([str(bin_dir / "pip"), "install", "--quiet", str(sdist)], check=True, env=env)
    smoke(bin_dir, tmp_path, env | {"PATH": os.pathsep.join([str(bin_dir), no_rust_path()])})
