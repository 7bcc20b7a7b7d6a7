"""One JSON file per run, written atomically: ``DIR/runs/<task id>.json``.

A run file is written to a temporary file in the same folder, flushed and
fsynced, then moved over its name with :func:`os.replace` (atomic on POSIX
and Windows), and the folder is fsynced so the rename survives a power cut.
A reader therefore sees either no file or a whole one; a study killed
mid-write leaves at most a ``.<id>.*.tmp`` file, which readers ignore and
the next write of that run replaces.

A record holds ``format``, ``id``, ``experiment``, ``setting`` (name and
parameters), ``seed``, ``status`` (``"ok"`` or ``"failed"``), ``metrics``
(flat ``name -> float``), ``results`` (the experiment's numbers), ``error``
(the traceback or the engine's error text for a failed run), and how it ran
(``timings``: seconds per phase, ``duration_s``, ``host``, ``pid``,
``versions``), which summaries ignore.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from sapsom_rs.studies.grid import StudyError

__all__ = ["FORMAT", "read_run", "read_runs", "runs_dir", "write_run"]

#: The run files' format tag.
FORMAT = "sapsom-study-run/1"


def runs_dir(out: Path) -> Path:
    return out / "runs"


def _fsync_dir(folder: Path) -> None:
    if os.name != "posix":  # pragma: no cover - directories cannot be opened on Windows
        return
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def write_run(out: Path, record: dict[str, Any]) -> Path:
    """Writes ``record`` to ``out/runs/<record["id"]>.json`` atomically (see
    the module docstring); returns the path."""
    folder = runs_dir(out)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{record['id']}.json"
    text = json.dumps({"format": FORMAT, **record}, indent=1, allow_nan=True) + "\n"
    fd, temporary = tempfile.mkstemp(prefix=f".{record['id']}.", suffix=".tmp", dir=folder)
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(temporary, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(temporary)
        raise
    _fsync_dir(folder)
    return path


def read_run(path: Path) -> dict[str, Any]:
    """One run file; :class:`StudyError` if it is not one."""
    try:
        record: dict[str, Any] = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise StudyError(f"{path} is not a readable run file ({e})") from e
    if not isinstance(record, dict) or record.get("format") != FORMAT:
        raise StudyError(f"{path} is not a run file of format {FORMAT}")
    return record


def read_runs(out: Path, ids: Iterable[str]) -> dict[str, dict[str, Any]]:
    """The run files of ``ids`` that exist under ``out/runs``, by id."""
    folder = runs_dir(out)
    found = {}
    for task_id in ids:
        path = folder / f"{task_id}.json"
        if path.exists():
            found[task_id] = read_run(path)
    return found
