"""The ``sapsom`` command end to end, on shrunk budgets."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from sapsom_rs.cli import main

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"

#: Keys other tools read from results.json.
REQUIRED = {
    "seed": None,
    "versions": None,
    "timings": None,
    "training": {
        "episodes_pretrain",
        "episodes_train",
        "steps",
        "quantization_error",
        "topographic_error",
    },
    "rmse_theta": {"mode", "expectation", "persistence"},
    "balancing": {"episodes", "success_rate", "mean_steps"},
    "qlearning": {"episodes", "last1000_success_rate", "last1000_mean_steps"},
}
TILT_ROW = {
    "goal_theta_dot",
    "final_theta_dot_mean",
    "final_theta_dot_std",
    "action_excess_mean",
    "steps_mean",
}
TILTED_ROW = {"goal_theta", "mean_tilt_mean", "mean_tilt_std", "steps_mean"}


def run(*args: str) -> subprocess.CompletedProcess[str]:
    """The installed command, as a user runs it (``python -m sapsom_rs``)."""
    return subprocess.run(
        [sys.executable, "-m", "sapsom_rs", *args],
        capture_output=True,
        text=True,
        check=False,
        timeout=300,
    )


#: The quick reproduction the module reads: seed 2 in two worker processes.
QUICK = ("reproduce", "--quick", "--seed", "2", "--no-progress")


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("reproduce")
    done = run(*QUICK, "--out", str(out), "--workers", "2")
    assert done.returncode == 0, done.stderr
    assert "in 2 worker processes" in done.stderr
    return out


def load(path: Path) -> dict[str, Any]:
    results: dict[str, Any] = json.loads(path.read_text())
    return results


def test_help_explains_every_command() -> None:
    done = run("--help")
    assert done.returncode == 0
    for command in ("reproduce", "train", "evaluate", "plot"):
        assert command in done.stdout


def test_results_have_the_keys_other_tools_read(quick_run: Path) -> None:
    results = load(quick_run / "results.json")
    for key, inner in REQUIRED.items():
        assert key in results
        if inner:
            assert inner <= set(results[key]), key
    assert results["seed"] == 2
    assert results["quick"] is True
    assert all(len(results["rmse_theta"][k]) == 7 for k in ("mode", "expectation", "persistence"))
    assert results["controlled_tilt"]
    assert all(set(r) >= TILT_ROW for r in results["controlled_tilt"])
    assert results["tilted_balancing"]
    assert all(set(r) >= TILTED_ROW for r in results["tilted_balancing"])
    assert {"training", "balancing", "qlearning", "total"} <= set(results["timings"])


def test_every_figure_is_a_valid_png_and_the_report_links_them(quick_run: Path) -> None:
    pngs = sorted(quick_run.glob("*.png"))
    assert len(pngs) >= 7
    for png in pngs:
        data = png.read_bytes()
        assert data.startswith(PNG_SIGNATURE), png.name
        assert len(data) > 5000, png.name
    report = (quick_run / "report.md").read_text()
    for png in pngs:
        assert f"({png.name})" in report
    assert (quick_run / "model.safetensors").stat().st_size > 0


def test_one_worker_and_two_give_the_same_results(quick_run: Path, tmp_path: Path) -> None:
    """The same seed run again in one process (every part in order) gives the results
    and the model of the two-worker run, bit for bit."""
    done = run(*QUICK, "--out", str(tmp_path), "--workers", "1")
    assert done.returncode == 0, done.stderr
    assert "worker processes" not in done.stderr
    two, one = load(quick_run / "results.json"), load(tmp_path / "results.json")
    two.pop("timings")
    one.pop("timings")
    assert one == two
    model = (quick_run / "model.safetensors").read_bytes()
    assert (tmp_path / "model.safetensors").read_bytes() == model


def test_the_native_backend_runs_too(tmp_path: Path) -> None:
    assert main(["reproduce", "--quick", "--backend", "native", "--out", str(tmp_path)]) == 0
    assert load(tmp_path / "results.json")["backend"] == "native"


def test_train_evaluate_plot(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    model = tmp_path / "m.safetensors"
    assert main(["train", "--out", str(model), "--pretrain", "20", "--episodes", "60"]) == 0
    assert "quantization error" in capsys.readouterr().out
    out = tmp_path / "eval"
    code = main(
        ["evaluate", str(model), "--experiments", "balancing", "--quick", "--out", str(out)]
    )
    assert code == 0
    results = load(out / "results.json")
    assert set(results) >= {"balancing", "model"}
    assert "controlled_tilt" not in results
    assert "balancing:" in capsys.readouterr().out
    redrawn = tmp_path / "redrawn"
    assert main(["plot", str(out / "results.json"), "--out", str(redrawn)]) == 0
    assert (redrawn / "report.md").exists()


def test_bad_arguments_exit_with_usage() -> None:
    done = run("reproduce")
    assert done.returncode == 2
    assert "--out" in done.stderr
    done = run("reproduce", "--out", "x", "--backend", "mujoco")
    assert done.returncode == 2
    assert "invalid choice" in done.stderr


def test_plot_of_a_missing_or_broken_file_is_a_clear_error(tmp_path: Path) -> None:
    broken = tmp_path / "results.json"
    broken.write_text("{not json")
    done = run("plot", str(broken))
    assert done.returncode != 0
    assert "not a results.json" in done.stderr
    assert "Traceback" not in done.stderr
