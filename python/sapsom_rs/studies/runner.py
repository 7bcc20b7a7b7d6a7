"""Running a study's tasks on an engine, one run file per finished task.

The seam is :class:`concurrent.futures.Executor`: the local engine is a
:class:`~concurrent.futures.ProcessPoolExecutor`, the Dask engine
``distributed.Client(address).get_executor(pure=False)`` (``pure=False`` so
Dask never merges two calls; each task carries its own seed anyway). The
study process submits every unfinished task, and as each one ends it writes
its record with :func:`sapsom_rs.studies.runfiles.write_run` (on the study's
machine, so cluster workers need no shared disk). A rerun reads the run files
first and submits only the tasks without an ``"ok"`` record: a killed study
loses at most the runs in flight, and failed runs are tried again.

Each run is seeded by its task's seed only and computes the same bits in any
process, so the local and Dask engines give identical run files (bar
``duration_s``, ``host`` and ``pid``).

Threads: the Rust core's ``control_cartpole`` splits its episodes over
``std::thread::available_parallelism()`` threads, which on Linux is the size
of the calling thread's CPU affinity mask; nothing else limits it. With
``pin=True`` (the local engine's default where :func:`os.sched_setaffinity`
exists and there are no more workers than CPUs), each pool worker is bound to
one CPU of its own, so it runs one native thread and the workers never
oversubscribe the cores.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import multiprocessing
import os
import platform
import socket
import sys
import time
import traceback
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any, Protocol, TextIO

from sapsom_rs.studies.experiments import EXPERIMENTS
from sapsom_rs.studies.grid import StudyError, Task

__all__ = [
    "DaskEngine",
    "Engine",
    "InlineEngine",
    "LocalEngine",
    "Progress",
    "available_cpus",
    "execute",
    "failed_record",
]


def available_cpus() -> int:
    """CPUs this process may run on (its affinity mask where the OS has one)."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1  # pragma: no cover - macOS, Windows


def _base_record(task: Task) -> dict[str, Any]:
    return {
        "id": task.id,
        "experiment": task.experiment,
        "setting": task.setting.to_dict(),
        "seed": task.seed,
    }


def execute(task: Task) -> dict[str, Any]:
    """Runs one task (in a worker) and returns its record; an exception of
    the experiment becomes a ``"failed"`` record with its traceback."""
    from sapsom_rs.paper.reproduce import versions

    start = time.perf_counter()
    record = _base_record(task)
    try:
        experiment = EXPERIMENTS[task.experiment]
        results = experiment.run(task.setting.params, task.seed)
        timings = results.pop("timings", None)
        record.update(status="ok", metrics=experiment.metrics(results), results=results)
        record.update(error=None, timings=timings)
    except Exception:
        record.update(
            status="failed", metrics={}, results=None, error=traceback.format_exc(), timings=None
        )
    record.update(
        duration_s=time.perf_counter() - start,
        host=socket.gethostname(),
        pid=os.getpid(),
        versions=versions(),
    )
    return record


def failed_record(task: Task, error: str) -> dict[str, Any]:
    """The record of a task whose worker never returned (it died, the engine
    lost it)."""
    return {
        **_base_record(task),
        "status": "failed",
        "metrics": {},
        "results": None,
        "error": error,
        "timings": None,
        "duration_s": None,
        "host": None,
        "pid": None,
        "versions": None,
    }


# -- engines --------------------------------------------------------------------------------


class Engine(Protocol):
    """Where a study's tasks run: a name, how many run at once, and an
    executor for the duration of the study."""

    @property
    def description(self) -> str: ...

    def executor(self) -> contextlib.AbstractContextManager[cf.Executor]: ...


def _die_with_parent(parent: int) -> None:
    """Linux: the kernel sends this worker SIGKILL when the study process
    ``parent`` dies (``kill -9`` included), so no orphan keeps computing. A
    parent that died while the worker was still starting (before the signal
    was asked for) is caught by the parent pid having changed: the worker
    exits at once."""
    if sys.platform.startswith("linux"):
        import ctypes
        import signal

        pr_set_pdeathsig = 1
        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL(None, use_errno=True).prctl(pr_set_pdeathsig, signal.SIGKILL)
    if os.getppid() != parent:
        os._exit(1)


def _init_worker(cpus: Any, parent: int) -> None:
    _die_with_parent(parent)
    if cpus is not None:
        os.sched_setaffinity(0, {cpus.get()})


@dataclass(frozen=True)
class LocalEngine:
    """A process pool on this machine: ``workers`` processes (default: one
    per available CPU), started with ``spawn`` (no fork of a threaded
    parent), each pinned to a CPU of its own when ``pin`` (see the module
    docstring); None pins where possible."""

    workers: int | None = None
    pin: bool | None = None

    @property
    def size(self) -> int:
        return self.workers if self.workers is not None else available_cpus()

    @property
    def pinned(self) -> bool:
        possible = hasattr(os, "sched_setaffinity") and self.size <= available_cpus()
        return possible if self.pin is None else (self.pin and possible)

    @property
    def description(self) -> str:
        pinned = ", one CPU each" if self.pinned else ""
        return f"local pool of {self.size} processes{pinned}"

    @contextlib.contextmanager
    def executor(self) -> Iterator[cf.Executor]:
        if self.size < 1:
            raise StudyError(f"workers must be >= 1, got {self.size}")
        context = multiprocessing.get_context("spawn")
        cpus = None
        if self.pinned:
            cpus = context.Queue()
            for cpu in sorted(os.sched_getaffinity(0))[: self.size]:
                cpus.put(cpu)
        pool = cf.ProcessPoolExecutor(
            self.size, mp_context=context, initializer=_init_worker, initargs=(cpus, os.getpid())
        )
        try:
            yield pool
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
            if cpus is not None:
                cpus.close()
                cpus.join_thread()


class _InlineExecutor(cf.Executor):
    """Runs each call at submit, in this process (for debuggers and tests)."""

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> cf.Future[Any]:
        future: cf.Future[Any] = cf.Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except BaseException as e:
            future.set_exception(e)
        return future


@dataclass(frozen=True)
class InlineEngine:
    """Every run in the study's own process, one after the other
    (``--workers 0``): no parallelism, but a debugger stops in the run."""

    @property
    def description(self) -> str:
        return "this process (inline)"

    @contextlib.contextmanager
    def executor(self) -> Iterator[cf.Executor]:
        yield _InlineExecutor()


@dataclass(frozen=True)
class DaskEngine:
    """The workers of a Dask distributed scheduler at ``address`` (the
    ``cluster`` extra: ``pip install 'sapsom_rs[cluster]'``)."""

    address: str

    @property
    def description(self) -> str:
        return f"Dask scheduler at {self.address}"

    @contextlib.contextmanager
    def executor(self) -> Iterator[cf.Executor]:
        try:
            from distributed import Client
        except ImportError:
            raise StudyError(
                "--scheduler needs Dask's distributed: pip install 'sapsom_rs[cluster]'"
            ) from None
        try:
            client = Client(self.address, timeout=30)  # type: ignore[no-untyped-call]
        except OSError as e:
            raise StudyError(f"cannot reach the Dask scheduler at {self.address}: {e}") from e
        try:
            with client.get_executor(pure=False) as executor:  # type: ignore[no-untyped-call]
                yield executor
        finally:
            client.close()  # type: ignore[no-untyped-call]


# -- progress -------------------------------------------------------------------------------


def _duration(seconds: float) -> str:
    seconds = max(0, round(seconds))
    minutes, s = divmod(seconds, 60)
    hours, m = divmod(minutes, 60)
    return f"{hours}:{m:02d}:{s:02d}" if hours else f"{m}:{s:02d}"


class Progress:
    """Runs done, failed and remaining with an estimated time left: a tqdm
    bar when tqdm is installed and ``stream`` is a terminal (or ``bar`` is
    True), plain lines otherwise (at most one every ``every`` seconds, and
    the last)."""

    def __init__(
        self,
        total: int,
        done: int = 0,
        *,
        stream: TextIO | None = None,
        bar: bool | None = None,
        every: float = 2.0,
        log: Callable[[str], None] | None = None,
    ) -> None:
        self.total, self.done, self.failed = total, done, 0
        self.started_with = done
        self.stream = stream if stream is not None else sys.stderr
        self.every = every
        self.start = time.perf_counter()
        self.last_line = -float("inf")
        self.log = log or (lambda line: print(line, file=self.stream, flush=True))
        self._bar: Any = None
        if bar is None:
            bar = self.stream.isatty()
        if bar:
            try:
                from tqdm import tqdm
            except ImportError:
                bar = False
            else:
                self._bar = tqdm(
                    total=total, initial=done, file=self.stream, unit="run", dynamic_ncols=True
                )

    @property
    def remaining(self) -> int:
        return self.total - self.done - self.failed

    def eta(self) -> float | None:
        """Seconds left at this session's pace (None before the first run ends)."""
        finished = self.done + self.failed - self.started_with
        if finished <= 0:
            return None
        return (time.perf_counter() - self.start) / finished * self.remaining

    def line(self) -> str:
        eta = self.eta()
        left = "?" if eta is None else _duration(eta)
        elapsed = _duration(time.perf_counter() - self.start)
        return (
            f"study: {self.done}/{self.total} done, {self.failed} failed, "
            f"{self.remaining} remaining, {elapsed} elapsed, ETA {left}"
        )

    def update(self, ok: bool) -> None:
        if ok:
            self.done += 1
        else:
            self.failed += 1
        if self._bar is not None:
            self._bar.set_postfix(failed=self.failed, refresh=False)
            self._bar.update(1)
            return
        now = time.perf_counter()
        if now - self.last_line >= self.every or self.remaining == 0:
            self.last_line = now
            self.log(self.line())

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


def platform_line() -> str:
    return f"{platform.node()} ({available_cpus()} CPUs, Python {platform.python_version()})"
