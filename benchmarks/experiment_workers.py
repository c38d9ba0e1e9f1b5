"""`tumble experiment window --quick` with 1 and 2 workers: local processes and Dask, side by side.

Four runs of the same command (the same 36 trials, the same seed), each timed as a whole from
the shell's point of view (process start, worker start-up, the trials, the report):

- local processes: ``--workers 1`` and ``--workers 2`` (a spawned ProcessPoolExecutor);
- Dask distributed: a LocalCluster on 127.0.0.1 of 1 and of 2 single-threaded worker
  processes, started by this script before the timing (the cluster's own start-up is not
  timed: an existing cluster is what ``--cluster`` is for), then ``--cluster ADDRESS``.

The speedup is the 1-worker time over the 2-worker time (the issue's target: >= 1.7x on this
2-core machine). Beside it: the trials running at once on average (the trials' own wall times
over the sweep's: 2 workers should give about 2), the share of the machine's CPU left idle
during the run (/proc/stat) and the load average before and after: other jobs on the machine
take cores from the 2-worker runs first.

    python benchmarks/experiment_workers.py [--experiment window] [--trials N]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def timed(cmd: list[str]) -> tuple[float, float]:
    """The command's wall time and the share of the machine's CPU time that was idle meanwhile
    (/proc/stat: near 0 means other jobs had the cores)."""
    idle0, total0 = cpu_times()
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    idle1, total1 = cpu_times()
    return wall, (idle1 - idle0) / max(1, total1 - total0)


def cpu_times() -> tuple[int, int]:
    with open("/proc/stat") as fh:
        fields = [int(x) for x in fh.readline().split()[1:]]
    return fields[3] + fields[4], sum(fields)


def concurrency(out: str, name: str, wall: float) -> float:
    """Trials running at once on average: the trials' own wall times over the sweep's."""
    lines = Path(out, f"{name}.trials.jsonl").read_text().splitlines()
    return sum(json.loads(x)["result"]["wall_s"] for x in lines) / wall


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
            out = f"{tmp}/local{n}"
            wall, idle = timed(base + ["--out", out, "--workers", str(n)])
            busy = concurrency(out, args.experiment, wall)
            rows.append(("local processes", n, wall, busy, idle, before, load()))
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
                out = f"{tmp}/dask{n}"
                wall, idle = timed(base + ["--out", out, "--cluster", cluster.scheduler_address])
                busy = concurrency(out, args.experiment, wall)
                rows.append(("Dask LocalCluster", n, wall, busy, idle, before, load()))
    print(f"`tumble experiment {args.experiment} --quick`, {os.cpu_count()} cores")
    print(
        "| runner | workers | wall (s) | speedup vs 1 worker | target | trials at once | "
        "machine CPU idle | load before | after |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    one = {r[0]: r[2] for r in rows if r[1] == 1}
    for kind, n, wall, busy, idle, before, after in rows:
        speedup = one[kind] / wall
        target = ">= 1.7x: " + ("met" if speedup >= 1.7 else "missed") if n == 2 else ""
        print(
            f"| {kind} | {n} | {wall:.1f} | {speedup:.2f}x | {target} | {busy:.2f} | "
            f"{100 * idle:.0f} % | {before} | {after} |"
        )


if __name__ == "__main__":
    main()
