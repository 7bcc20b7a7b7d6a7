"""``sapsom study`` on a real Dask cluster: a
``distributed.LocalCluster`` of two worker processes with one thread each,
no mocks.

- The cluster's run files and summary.json are the local pool's, bit for bit.
- A worker killed with SIGKILL mid-study: the study ends (Dask reruns the
  lost task elsewhere, or the run is recorded as failed), and a rerun of the
  same study ends with the local pool's summary.
"""

from __future__ import annotations

import json
import logging
import os
import signal
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from distributed import Client, LocalCluster
from sapsom_rs.studies import DaskEngine, LocalEngine, StudyOutcome, read_grid, run_study, runfiles

TINY = """\
experiment = "reproduce"
seeds = "0-3"
backend = "native"
[base]
quick = true
train_episodes = 60
"qlearning.episodes" = 100
"qlearning.score_last" = 50
[grid]
rows = [6, 8]
"""


@pytest.fixture(scope="module")
def cluster() -> Iterator[LocalCluster]:
    with LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        silence_logs=logging.CRITICAL,
    ) as c:
        yield c


@pytest.fixture(scope="module")
def grid_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("grid") / "tiny.toml"
    path.write_text(TINY)
    return path


@pytest.fixture(scope="module")
def local(grid_file: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("local")
    grid = read_grid(grid_file, experiment="reproduce")
    outcome = run_study(grid, out, engine=LocalEngine(2), log=quiet, figures=False)
    assert (outcome.ran, outcome.failed) == (8, 0)
    return out


def quiet(_: str) -> None:
    pass


def numbers(out: Path) -> dict[str, Any]:
    """Each run file's numbers (what summaries read), by file name."""
    return {
        p.name: json.dumps({k: r[k] for k in ("id", "setting", "seed", "metrics", "results")})
        for p in sorted((out / "runs").glob("*.json"))
        for r in [runfiles.read_run(p)]
    }


def test_cluster_runs_equal_local_runs(
    cluster: LocalCluster, grid_file: Path, local: Path, tmp_path: Path
) -> None:
    grid = read_grid(grid_file, experiment="reproduce")
    engine = DaskEngine(cluster.scheduler_address)
    outcome = run_study(grid, tmp_path, engine=engine, log=quiet, figures=False)
    assert (outcome.ran, outcome.failed) == (8, 0)
    assert numbers(tmp_path) == numbers(local)
    assert (tmp_path / "summary.json").read_text() == (local / "summary.json").read_text()
    # The runs ran in the cluster's worker processes.
    pids = {runfiles.read_run(p)["pid"] for p in (tmp_path / "runs").glob("*.json")}
    with Client(cluster.scheduler_address) as client:
        assert pids <= set(client.run(os.getpid).values())


def test_worker_killed_mid_study_then_resumed(
    cluster: LocalCluster, grid_file: Path, local: Path, tmp_path: Path
) -> None:
    grid = read_grid(grid_file, experiment="reproduce")
    engine = DaskEngine(cluster.scheduler_address)
    with Client(cluster.scheduler_address) as client:
        pids = client.run(os.getpid)
    outcomes: list[StudyOutcome] = []
    study = threading.Thread(
        target=lambda: outcomes.append(
            run_study(grid, tmp_path, engine=engine, log=quiet, progress=False, figures=False)
        )
    )
    study.start()
    deadline = time.monotonic() + 60
    while not list((tmp_path / "runs").glob("*.json")) and time.monotonic() < deadline:
        time.sleep(0.01)
    victim = next(iter(pids.values()))
    os.kill(victim, signal.SIGKILL)
    done_at_kill = len(list((tmp_path / "runs").glob("*.json")))
    study.join(timeout=120)
    assert not study.is_alive()
    assert done_at_kill < 8, "the study ended before the worker was killed"
    (first,) = outcomes
    assert first.ran == 8
    # The nanny restarted the worker; a rerun finishes what failed, if anything.
    second = run_study(grid, tmp_path, engine=engine, log=quiet, figures=False)
    assert second.skipped == 8 - first.failed
    assert second.failed == 0
    assert (tmp_path / "summary.json").read_text() == (local / "summary.json").read_text()
    assert numbers(tmp_path) == numbers(local)
    with Client(cluster.scheduler_address) as client:
        client.wait_for_workers(2, timeout=60)
        assert victim not in client.run(os.getpid).values()
