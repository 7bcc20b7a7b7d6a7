"""A whole study: run what is not finished, then summarize everything.

:func:`run_study` writes into ``out``:

- ``runs/<task id>.json``: one record per task (see
  :mod:`sapsom_rs.studies.runfiles`), as soon as the task ends;
- ``study.json``: the grid (experiment, settings, seeds);
- ``summary.json``: per setting and metric the statistics of
  :mod:`sapsom_rs.studies.stats` over seeds, the per-seed values, the
  paper's number, the failed and missing seeds, and the probability of
  improvement of every other setting over the first; a pure function of the
  run files' metrics (no times, no hosts), so a resumed study's equals an
  uninterrupted one's;
- ``report.md`` and, with matplotlib, ``figures/*.png``
  (:mod:`sapsom_rs.studies.report`).
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import math
import os
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sapsom_rs.studies import runfiles, stats
from sapsom_rs.studies.experiments import EXPERIMENTS, Experiment
from sapsom_rs.studies.grid import Grid, StudyError, Task
from sapsom_rs.studies.runner import Engine, LocalEngine, Progress, execute, failed_record

__all__ = ["StudyOutcome", "run_study", "summarize_study", "write_summary"]

SUMMARY_FORMAT = "sapsom-study-summary/1"


@dataclass(frozen=True)
class StudyOutcome:
    """What one call of :func:`run_study` did."""

    out: Path
    tasks: int
    skipped: int
    ran: int
    failed: int
    wall_s: float
    written: tuple[Path, ...]


def _experiment(name: str) -> Experiment:
    if name not in EXPERIMENTS:
        raise StudyError(f"unknown experiment {name!r}; choose from {sorted(EXPERIMENTS)}")
    return EXPERIMENTS[name]


#: Lists with more values than this (or of lists) are figure data, left out
#: of run files: training curves and state traces.
LONGEST_LIST = 256


def strip_figure_data(value: Any) -> Any:
    """``value`` without its figure data: every list of lists or of more than
    :data:`LONGEST_LIST` values is dropped (the per-episode training curves,
    the state traces), every number kept."""
    if isinstance(value, dict):
        return {
            k: strip_figure_data(v)
            for k, v in value.items()
            if not (
                isinstance(v, list)
                and (len(v) > LONGEST_LIST or any(isinstance(x, list | dict) for x in v))
            )
        }
    return value


def _execute_stripped(task: Task) -> dict[str, Any]:
    record = execute(task)
    if record["results"] is not None:
        record["results"] = strip_figure_data(record["results"])
    return record


def run_study(
    grid: Grid,
    out: Path,
    *,
    engine: Engine | None = None,
    progress: bool | None = None,
    log: Callable[[str], None] = print,
    figures: bool = True,
) -> StudyOutcome:
    """Runs every task of ``grid`` without an ``"ok"`` run file under
    ``out/runs`` on ``engine`` (default: a local pool sized to the machine),
    writing each record as it ends, then writes ``summary.json``,
    ``report.md`` and the figures. ``progress``: None draws a tqdm bar on a
    terminal and plain lines otherwise, False prints only the last line."""
    experiment = _experiment(grid.experiment)
    for setting in grid.settings:
        try:
            experiment.check(setting.params)
        except StudyError as e:
            raise StudyError(f"setting {setting.name!r}: {e}") from None
    engine = engine if engine is not None else LocalEngine()
    out.mkdir(parents=True, exist_ok=True)
    _write_json(out / "study.json", _study_dict(grid))
    tasks = grid.tasks()
    existing = runfiles.read_runs(out, [t.id for t in tasks])
    pending = [t for t in tasks if existing.get(t.id, {}).get("status") != "ok"]
    skipped = len(tasks) - len(pending)
    log(
        f"study {grid.experiment}: {len(grid.settings)} settings x {len(grid.seeds)} seeds = "
        f"{len(tasks)} runs, {skipped} already done, {len(pending)} to run on {engine.description}"
    )
    wall = time.perf_counter()
    bar = Progress(len(tasks), skipped, bar=progress, every=2.0 if progress is not False else 1e9)
    failed = 0
    try:
        if pending:
            with engine.executor() as executor:
                futures = {executor.submit(_execute_stripped, task): task for task in pending}
                for future in cf.as_completed(futures):
                    task = futures[future]
                    try:
                        record = future.result()
                    except Exception as e:
                        record = failed_record(task, f"{type(e).__name__}: {e}")
                    runfiles.write_run(out, record)
                    ok = record["status"] == "ok"
                    failed += not ok
                    bar.update(ok)
    finally:
        bar.close()
    wall_s = time.perf_counter() - wall
    written = write_summary(grid, out, log=log, figures=figures, wall_s=wall_s, engine=engine)
    return StudyOutcome(out, len(tasks), skipped, len(pending), failed, wall_s, tuple(written))


def _study_dict(grid: Grid) -> dict[str, Any]:
    return {
        "experiment": grid.experiment,
        "settings": [s.to_dict() for s in grid.settings],
        "seeds": list(grid.seeds),
    }


def _write_json(path: Path, data: Any) -> None:
    temporary = path.with_name(f".{path.name}.tmp")
    temporary.write_text(json.dumps(data, indent=1, allow_nan=False) + "\n")
    os.replace(temporary, path)


def _clean(value: float) -> float | None:
    return None if value is None or math.isnan(value) else float(value)


def summarize_study(
    grid: Grid, records: Mapping[str, dict[str, Any]], *, reps: int = stats.REPS
) -> dict[str, Any]:
    """``summary.json`` from the run records (by task id) of ``grid``'s
    tasks: see the module docstring. NaN is written as null."""
    experiment = _experiment(grid.experiment)
    per_setting: list[dict[str, Any]] = []
    values: dict[str, dict[str, list[float]]] = {}
    names: dict[str, None] = {}
    for setting in grid.settings:
        ok, failed, missing = [], [], []
        for seed in grid.seeds:
            record = records.get(Task(grid.experiment, setting, seed).id)
            if record is None:
                missing.append(seed)
            elif record["status"] != "ok":
                failed.append({"seed": seed, "error": _last_line(record.get("error"))})
            else:
                ok.append((seed, record["metrics"]))
                names.update(dict.fromkeys(record["metrics"]))
        per_setting.append(
            {
                **setting.to_dict(),
                "seeds": [seed for seed, _ in ok],
                "failed": failed,
                "missing": missing,
                "_ok": ok,
            }
        )
    metrics: dict[str, Any] = {}
    for name in names:
        info = experiment.describe(name)
        entry: dict[str, Any] = {
            "better": info.better,
            "paper": info.paper,
            "paper_text": info.paper_text,
            "settings": {},
        }
        for s in per_setting:
            column = [float(m.get(name, math.nan)) for _, m in s["_ok"]]
            values.setdefault(s["name"], {})[name] = column
            summary = stats.summarize(column, reps=reps).to_dict() if column else None
            if summary is not None:
                summary = {k: _clean(v) if isinstance(v, float) else v for k, v in summary.items()}
                mean_ci = _mean_interval(column, reps)
                summary["mean_ci_low"], summary["mean_ci_high"] = mean_ci
            entry["settings"][s["name"]] = {
                "summary": summary,
                "values": [_clean(v) for v in column],
            }
        metrics[name] = entry
    improvement = _improvement(grid, metrics, values, reps)
    for s in per_setting:
        del s["_ok"]
    return {
        "format": SUMMARY_FORMAT,
        "experiment": grid.experiment,
        "description": experiment.description,
        "seeds": list(grid.seeds),
        "settings": per_setting,
        "statistics": {
            "confidence": stats.CONFIDENCE,
            "bootstrap_reps": reps,
            "bootstrap": "stratified, percentile; seed 0",
            "interval_of": "ci_low/ci_high: the IQM; mean_ci_low/mean_ci_high: the mean",
            "iqm": "25 % trimmed mean, floor(n/4) cut from each end (scipy.stats.trim_mean)",
            "std": "sample standard deviation (n - 1)",
            "improvement": "P(setting > first setting), ties half, in the better direction",
        },
        "metrics": metrics,
        "improvement": improvement,
    }


def _mean_interval(column: list[float], reps: int) -> tuple[float | None, float | None]:
    x = np.asarray(column, dtype=np.float64)
    x = x[~np.isnan(x)]
    if len(x) == 0:
        return None, None
    interval = stats.stratified_bootstrap_interval(x, stats.aggregate_mean, reps=reps)
    return _clean(interval.low), _clean(interval.high)


def _improvement(
    grid: Grid,
    metrics: dict[str, Any],
    values: dict[str, dict[str, list[float]]],
    reps: int,
) -> list[dict[str, Any]]:
    """P(setting beats the first setting) for each metric with a direction."""
    if len(grid.settings) < 2:
        return []
    baseline = grid.settings[0].name
    rows = []
    for name, entry in metrics.items():
        better = entry["better"]
        if better is None:
            continue
        sign = 1.0 if better == "higher" else -1.0
        y = np.asarray(values[baseline][name], dtype=np.float64)
        y = y[~np.isnan(y)]
        for setting in grid.settings[1:]:
            x = np.asarray(values[setting.name][name], dtype=np.float64)
            x = x[~np.isnan(x)]
            if len(x) == 0 or len(y) == 0:
                continue
            p = stats.probability_of_improvement(sign * x, sign * y)
            ci = stats.probability_of_improvement_interval(sign * x, sign * y, reps=reps)
            rows.append(
                {
                    "metric": name,
                    "setting": setting.name,
                    "baseline": baseline,
                    "better": better,
                    "probability": p,
                    "ci_low": ci.low,
                    "ci_high": ci.high,
                }
            )
    return rows


def _mean_timings(records: Iterable[dict[str, Any]]) -> dict[str, float]:
    """Mean seconds per phase (and per whole run) over the ok runs."""
    phases: dict[str, list[float]] = {}
    for record in records:
        if record["status"] != "ok":
            continue
        for phase, seconds in (record.get("timings") or {}).items():
            phases.setdefault(phase, []).append(seconds)
        if record.get("duration_s") is not None:
            phases.setdefault("whole run", []).append(record["duration_s"])
    return {phase: float(np.mean(v)) for phase, v in phases.items()}


def _last_line(text: str | None) -> str:
    lines = [line for line in (text or "").strip().splitlines() if line.strip()]
    return lines[-1] if lines else ""


def write_summary(
    grid: Grid,
    out: Path,
    *,
    log: Callable[[str], None] = print,
    figures: bool = True,
    wall_s: float | None = None,
    engine: Engine | None = None,
    reps: int = stats.REPS,
) -> list[Path]:
    """``summary.json``, ``report.md`` and the figures from the run files in
    ``out``; returns the paths written."""
    from sapsom_rs.studies import report

    records = runfiles.read_runs(out, [t.id for t in grid.tasks()])
    summary = summarize_study(grid, records, reps=reps)
    _write_json(out / "summary.json", summary)
    written = [out / "summary.json"]
    figure_files = report.write_figures(summary, out, log=log) if figures else []
    written += figure_files
    about = {
        "wall_s": wall_s,
        "engine": engine.description if engine else None,
        "timings": _mean_timings(records.values()),
    }
    written.append(report.write_report(summary, out, figure_files, about=about))
    return written
