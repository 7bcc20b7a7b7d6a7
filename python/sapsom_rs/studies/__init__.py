"""Studies: an experiment over a grid of settings x seeds, run on a local
process pool or a Dask cluster, resumable, with rliable-style statistics.

    sapsom study reproduce --seeds 0-19 --backend native --out DIR

- :mod:`~sapsom_rs.studies.grid`: settings, seeds, tasks and their ids, TOML grid files;
- :mod:`~sapsom_rs.studies.experiments`: the registry of what a study can run;
- :mod:`~sapsom_rs.studies.runner`: the engines (local pool, Dask) and the progress line;
- :mod:`~sapsom_rs.studies.runfiles`: one atomically written JSON file per run;
- :mod:`~sapsom_rs.studies.stats`: IQM, stratified bootstrap intervals, probability of
  improvement;
- :mod:`~sapsom_rs.studies.study`: run what is unfinished, then ``summary.json``;
- :mod:`~sapsom_rs.studies.report`: ``report.md`` and the figures.
"""

from sapsom_rs.studies.experiments import EXPERIMENTS, Experiment, MetricInfo, register
from sapsom_rs.studies.grid import Grid, Setting, StudyError, Task, parse_seeds, read_grid
from sapsom_rs.studies.runner import DaskEngine, InlineEngine, LocalEngine
from sapsom_rs.studies.study import StudyOutcome, run_study, summarize_study, write_summary

__all__ = [
    "EXPERIMENTS",
    "DaskEngine",
    "Experiment",
    "Grid",
    "InlineEngine",
    "LocalEngine",
    "MetricInfo",
    "Setting",
    "StudyError",
    "StudyOutcome",
    "Task",
    "parse_seeds",
    "read_grid",
    "register",
    "run_study",
    "summarize_study",
    "write_summary",
]
