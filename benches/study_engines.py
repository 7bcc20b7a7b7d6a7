"""The same study on the local pool and on a 2-worker Dask ``LocalCluster``,
back to back: wall time of each ``sapsom study`` command and whether the two
``summary.json`` files are identical (the target: Dask adds <= 20 %).

    python benches/study_engines.py [--seeds 0-19] [--out DIR]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def study(out: Path, seeds: str, *extra: str) -> float:
    command = [sys.executable, "-m", "sapsom_rs", "study", "reproduce", "--seeds", seeds]
    command += ["--backend", "native", "--out", str(out), "--no-progress", *extra]
    start = time.perf_counter()
    subprocess.run(command, check=True, capture_output=True)
    return time.perf_counter() - start


def main() -> None:
    from distributed import LocalCluster

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", default="0-19")
    parser.add_argument("--out", type=Path, default=Path(tempfile.mkdtemp(prefix="engines-")))
    args = parser.parse_args()
    local = study(args.out / "local", args.seeds)
    with LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None) as cluster:
        dask = study(args.out / "dask", args.seeds, "--scheduler", cluster.scheduler_address)
    same = (args.out / "local" / "summary.json").read_bytes() == (
        args.out / "dask" / "summary.json"
    ).read_bytes()
    print(f"local pool {local:.1f} s, Dask LocalCluster {dask:.1f} s ({dask / local - 1:+.0%})")
    print(f"summary.json identical: {same}")


if __name__ == "__main__":
    main()
