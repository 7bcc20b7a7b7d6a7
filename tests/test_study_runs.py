"""Run files and resumption of ``sapsom study``, on tiny budgets.

- A run file is written atomically: a writer killed with SIGKILL at random
  moments, and a reader polling meanwhile, never see a half-written file.
- A study killed with SIGKILL at a random moment, then rerun, ends with the
  same summary.json (byte for byte) and run files as an uninterrupted one;
  its pool workers die with it; a finished study's rerun runs nothing.
- A run that raises is recorded as failed with its error, reported, and the
  command exits 1; the figures and the report show the intervals beside the
  paper's numbers.
"""

from __future__ import annotations

import json
import random
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import psutil
import pytest
from sapsom_rs.cli import main
from sapsom_rs.studies import StudyError, report, runfiles

#: The quick protocol, shrunk further: about 0.3 s per run.
TINY = """\
experiment = "reproduce"
backend = "native"
[base]
quick = true
train_episodes = 60
"qlearning.episodes" = 100
"qlearning.score_last" = 50
"""
SEEDS = "0-5"


def study_command(grid: Path, out: Path, *extra: str) -> list[str]:
    return [
        sys.executable, "-m", "sapsom_rs", "study", "reproduce", "--grid", str(grid),
        "--seeds", SEEDS, "--out", str(out), "--workers", "2", "--no-progress", *extra,
    ]  # fmt: skip


def run(command: list[str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run(command, capture_output=True, text=True, check=False, timeout=300)


@pytest.fixture(scope="module")
def grid(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("grid") / "tiny.toml"
    path.write_text(TINY)
    return path


@pytest.fixture(scope="module")
def uninterrupted(grid: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, float]:
    out = tmp_path_factory.mktemp("uninterrupted")
    start = time.perf_counter()
    done = run(study_command(grid, out, "--no-figures"))
    assert done.returncode == 0, done.stderr
    return out, time.perf_counter() - start


def run_files(out: Path) -> dict[str, dict[str, Any]]:
    return {p.name: runfiles.read_run(p) for p in sorted((out / "runs").glob("*.json"))}


def test_a_study_writes_one_run_file_per_task(uninterrupted: tuple[Path, float]) -> None:
    out, _ = uninterrupted
    files = run_files(out)
    assert len(files) == 6
    assert {r["seed"] for r in files.values()} == set(range(6))
    assert all(r["status"] == "ok" and r["error"] is None for r in files.values())
    record = next(iter(files.values()))
    assert record["results"]["balancing"]["episodes"] == 10
    assert (
        record["metrics"]["balancing.success_rate"]
        == record["results"]["balancing"]["success_rate"]
    )
    summary = json.loads((out / "summary.json").read_text())
    assert summary["settings"][0]["seeds"] == list(range(6))
    entry = summary["metrics"]["balancing.success_rate"]
    assert entry["paper"] == 0.61
    values = entry["settings"][summary["settings"][0]["name"]]["values"]
    assert values == [
        r["metrics"]["balancing.success_rate"]
        for r in sorted(files.values(), key=lambda r: r["seed"])
    ]
    assert "## Per seed" in (out / "report.md").read_text()


def test_rerun_of_a_finished_study_runs_nothing(
    grid: Path, uninterrupted: tuple[Path, float]
) -> None:
    out, _ = uninterrupted
    before = {p.name: p.stat().st_mtime_ns for p in (out / "runs").glob("*.json")}
    done = run(study_command(grid, out, "--no-figures"))
    assert done.returncode == 0, done.stderr
    assert "6 already done, 0 to run" in done.stderr
    assert {p.name: p.stat().st_mtime_ns for p in (out / "runs").glob("*.json")} == before


def test_killed_study_resumes_to_the_same_summary(
    grid: Path, uninterrupted: tuple[Path, float], tmp_path: Path
) -> None:
    reference, wall = uninterrupted
    delay = random.Random().uniform(0.3, 0.9) * wall
    process = subprocess.Popen(
        study_command(grid, tmp_path, "--no-figures"),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    time.sleep(delay)
    workers = psutil.Process(process.pid).children(recursive=True)
    process.send_signal(signal.SIGKILL)
    process.wait(timeout=30)
    # The pool workers die with the study (no orphan keeps computing).
    _, alive = psutil.wait_procs(workers, timeout=10)
    assert not alive, f"workers outlived the study killed after {delay:.2f} s"
    # Whatever was written is whole.
    partial = run_files(tmp_path)
    assert all(r["status"] == "ok" for r in partial.values())
    done = run(study_command(grid, tmp_path, "--no-figures"))
    assert done.returncode == 0, done.stderr
    assert f"{len(partial)} already done, {6 - len(partial)} to run" in done.stderr
    assert (tmp_path / "summary.json").read_text() == (reference / "summary.json").read_text(), (
        f"killed after {delay:.2f} s"
    )
    resumed, uninterrupted_files = run_files(tmp_path), run_files(reference)
    assert resumed.keys() == uninterrupted_files.keys()
    for name, record in resumed.items():
        assert json.dumps(record["results"]) == json.dumps(uninterrupted_files[name]["results"])


def test_a_study_killed_while_its_workers_start_leaves_no_orphan(
    grid: Path, tmp_path: Path
) -> None:
    """Killed before the workers have asked to die with it (they are still
    importing), the workers exit by themselves once they start."""
    for delay in (0.05, 0.2, 0.4):
        process = subprocess.Popen(
            study_command(grid, tmp_path / f"{delay}", "--no-figures"),
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        deadline = time.monotonic() + 10
        workers: list[psutil.Process] = []
        while time.monotonic() < deadline and len(workers) < 2:
            workers = psutil.Process(process.pid).children(recursive=True)
            time.sleep(0.01)
        time.sleep(delay)
        workers = psutil.Process(process.pid).children(recursive=True)
        process.send_signal(signal.SIGKILL)
        process.wait(timeout=30)
        _, alive = psutil.wait_procs(workers, timeout=20)
        assert not alive, f"workers outlived the study killed {delay} s after they spawned"


WRITER = """
import hashlib, json, sys
from pathlib import Path
from sapsom_rs.studies.runfiles import write_run
out, n = Path(sys.argv[1]), 0
while True:
    n += 1
    payload = [n + k / 7 for k in range(20_000)]
    digest = hashlib.sha256(json.dumps(payload).encode()).hexdigest()
    write_run(out, {"id": "same", "n": n, "payload": payload, "digest": digest})
    print(n, flush=True)
"""


def check_whole(record: dict[str, Any]) -> None:
    import hashlib

    digest = hashlib.sha256(json.dumps(record["payload"]).encode()).hexdigest()
    assert digest == record["digest"]


def test_run_files_are_never_half_written(tmp_path: Path) -> None:
    path = tmp_path / "runs" / "same.json"
    stop = threading.Event()
    reads: list[int] = []
    errors: list[BaseException] = []

    def reader() -> None:
        while not stop.is_set():
            if path.exists():
                try:
                    record = runfiles.read_run(path)
                    check_whole(record)
                    reads.append(record["n"])
                except BaseException as e:  # pragma: no cover - the failure being tested
                    errors.append(e)

    thread = threading.Thread(target=reader)
    thread.start()
    rng = random.Random()
    try:
        for _ in range(2):
            writer = subprocess.Popen(
                [sys.executable, "-c", WRITER, str(tmp_path)], stdout=subprocess.PIPE, text=True
            )
            assert writer.stdout is not None
            writer.stdout.readline()  # one whole write done
            time.sleep(rng.uniform(0.0, 0.4))
            writer.send_signal(signal.SIGKILL)
            writer.wait(timeout=10)
            writer.stdout.close()
            check_whole(runfiles.read_run(path))
    finally:
        stop.set()
        thread.join()
    assert not errors, errors[0]
    assert reads, "the reader never read a run file"
    # Left-over temporary files (a write killed mid-way) are not run files.
    assert [p.name for p in (tmp_path / "runs").glob("*.json")] == ["same.json"]


def test_read_run_refuses_what_is_not_a_run_file(tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "other"}')
    with pytest.raises(StudyError, match="is not a run file"):
        runfiles.read_run(bad)
    bad.write_text('{"format": ')
    with pytest.raises(StudyError, match="not a readable run file"):
        runfiles.read_run(bad)


def test_failed_runs_are_recorded_and_reported(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    grid = tmp_path / "grid.toml"
    grid.write_text(TINY + '[[settings]]\nname = "tiny"\n[[settings]]\nname = "broken"\nrows = 0\n')
    out = tmp_path / "study"
    command = ["study", "reproduce", "--grid", str(grid), "--seeds", "0-1", "--out", str(out)]
    assert main([*command, "--workers", "0", "--no-figures"]) == 1
    printed = capsys.readouterr()
    assert "4 runs: 0 already done, 4 run now (2 failed)" in printed.out
    failed = [r for r in run_files(out).values() if r["status"] == "failed"]
    assert {r["setting"]["name"] for r in failed} == {"broken"}
    assert all("Traceback" in r["error"] and "rows" in r["error"] for r in failed)
    summary = json.loads((out / "summary.json").read_text())
    broken = next(s for s in summary["settings"] if s["name"] == "broken")
    assert [f["seed"] for f in broken["failed"]] == [0, 1]
    report = (out / "report.md").read_text()
    assert "Failed runs" in report
    assert "| broken | 0 |" in report
    # A rerun tries the failed runs again (and they fail again).
    assert main([*command, "--workers", "0", "--no-figures"]) == 1
    assert "2 already done, 2 to run" in capsys.readouterr().err


def test_figures_and_report(uninterrupted: tuple[Path, float], tmp_path: Path) -> None:
    reference, _ = uninterrupted
    summary = json.loads((reference / "summary.json").read_text())
    figures = report.write_figures(summary, tmp_path, log=lambda _: None)
    names = sorted(p.name for p in figures)
    assert names == [
        "controlled_tilt.png",
        "rmse_theta.png",
        "success_rates.png",
        "tilted_balancing.png",
    ]
    for path in figures:
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    text = report.write_report(summary, tmp_path, figures).read_text()
    assert all(f"![{p.stem}](figures/{p.name})" in text for p in figures)
    # The paper's numbers stand beside the intervals.
    assert "| balancing.success_rate | 0.61 |" in text
    assert "| rmse_theta.mode[1] | 0.028 |" in text


def test_cli_errors_are_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    base = ["study", "reproduce", "--out", str(tmp_path)]
    for extra, message in (
        ([], "give --seeds"),
        (["--seeds", "4-1"], "not a range"),
        (["--seeds", "0", "--scheduler", "tcp://127.0.0.1:1", "--workers", "2"], "--workers"),
        (["--seeds", "0", "--grid", str(tmp_path / "missing.toml")], "missing.toml"),
    ):
        assert main(base + extra) == 1
        err = capsys.readouterr().err
        assert err.startswith("sapsom: error: ")
        assert message in err
        assert "Traceback" not in err
    assert not (tmp_path / "runs").exists()


def test_help_names_the_study_command(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(["study", "--help"])
    assert exit_.value.code == 0
    out = capsys.readouterr().out
    assert "--scheduler ADDRESS" in out
    assert "grid file" in out
    assert "{beyond,imitate,reproduce,reproduce-som,solve}" in out
