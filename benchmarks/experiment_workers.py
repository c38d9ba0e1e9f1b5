"""`tumble experiment window --quick` with 1 and 2 workers: local processes and Dask, side by side.

Four runs of the same command (the same 36 trials, the same seed), each timed as a whole from
the shell's point of view (process start, worker start-up, the trials, the report):

- local processes: ``--workers 1`` and ``--workers 2`` (a spawned ProcessPoolExecutor);
- Dask distributed: a LocalCluster on 127.0.0.1 of 1 and of 2 single-threaded worker
  processes, started by this script before the timing (the cluster's own start-up is not
  timed: an existing cluster is what ``--cluster`` is for), then ``--cluster ADDRESS``.

The speedup is the 1-worker time over the 2-worker time (the issue's target: >= 1.7x on this
2-core machine). The load average before and after each run is printed beside it: other jobs
on the machine take cores from the 2-worker runs first.

    python benchmarks/experiment_workers.py [--experiment window] [--trials N]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def timed(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def load() -> str:
    return "/".join(f"{x:.2f}" for x in os.getloadavg())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--experiment", default="window")
    ap.add_argument("--trials", default=None, help="--trials of the experiment (default its own)")
    args = ap.parse_args()
    tumble = str(Path(sys.executable).with_name("tumble"))
    base = [tumble, "experiment", args.experiment, "--quick"]
    if args.trials:
        base += ["--trials", args.trials]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in (1, 2):
            before = load()
            wall = timed(base + ["--out", f"{tmp}/local{n}", "--workers", str(n)])
            rows.append(("local processes", n, wall, before, load()))
        from distributed import LocalCluster

        for n in (1, 2):
            with LocalCluster(
                n_workers=n,
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",
                dashboard_address=None,
            ) as cluster:
                before = load()
                wall = timed(
                    base + ["--out", f"{tmp}/dask{n}", "--cluster", cluster.scheduler_address]
                )
                rows.append(("Dask LocalCluster", n, wall, before, load()))
    print(f"`tumble experiment {args.experiment} --quick`, {os.cpu_count()} cores")
    print("| runner | workers | wall (s) | speedup vs 1 worker | target | load before | after |")
    print("|---|---|---|---|---|---|---|")
    one = {kind: wall for kind, n, wall, _, _ in rows if n == 1}
    for kind, n, wall, before, after in rows:
        speedup = one[kind] / wall
        target = ">= 1.7x: " + ("met" if speedup >= 1.7 else "missed") if n == 2 else ""
        print(f"| {kind} | {n} | {wall:.1f} | {speedup:.2f}x | {target} | {before} | {after} |")


if __name__ == "__main__":
    main()
