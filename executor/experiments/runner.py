"""Run a list of trials: worker processes on this machine, or an existing Dask cluster.

Local: a ``concurrent.futures.ProcessPoolExecutor`` of ``workers`` processes, each building its
own PyBullet and planner. They are forked where the platform can and the parent runs one thread
(the ``tumble experiment`` command): a forked worker starts with the parent's modules already
imported, where a spawned one imports them again (0.7 s of each worker's start, serial in every
sweep). A parent with other threads (a test process holding Zenoh sessions, say) spawns them:
forking copies locks another thread may hold. Cluster: ``distributed.Client(ADDRESS)``
(the optional extra ``tumble-stack[cluster]``); the trial function goes by reference, so the
workers need this package installed. Either way a trial that raises becomes a failed result
carrying the error text, and the sweep goes on; a progress bar goes to stderr.
"""

from __future__ import annotations

import multiprocessing
import os
import sys
import threading
import time
import traceback
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import IO, Any

from executor.experiments.base import ERROR_KEY, Experiment, Trial
from lattice_planner.errors import BadInput, Unavailable


class ClusterUnavailable(Unavailable):
    """No Dask cluster to run on (not installed, or not reachable)."""

    code = "cluster_unavailable"


def guarded(run_trial: Callable[[Trial], dict], trial: Trial) -> dict:
    """``run_trial(trial)``, or a failed result naming the error; the worker's wall time and
    process id beside it."""
    t0 = time.perf_counter()
    try:
        result = dict(run_trial(trial))
    except Exception as exc:  # a trial that raises is a failed trial, never a lost sweep
        last = traceback.extract_tb(exc.__traceback__)[-1:]
        where = f" ({last[0].filename}:{last[0].lineno})" if last else ""
        result = {ERROR_KEY: f"{type(exc).__name__}: {exc}{where}", "success": False}
    result["wall_s"] = round(time.perf_counter() - t0, 3)
    result["worker_pid"] = os.getpid()
    return result


class Progress:
    """``done/total`` with a bar, failures and an estimate of the time left, on ``stream``:
    redrawn in place on a terminal, one line every tenth of the sweep otherwise."""

    WIDTH = 30

    def __init__(self, total: int, *, label: str, stream: IO[str] | None = None) -> None:
        self.total, self.label = total, label
        self.stream = stream if stream is not None else sys.stderr
        self.done = self.failed = 0
        self.t0 = time.perf_counter()
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._shown = -1

    def step(self, result: dict) -> None:
        self.done += 1
        self.failed += ERROR_KEY in result
        tenth = 10 * self.done // max(1, self.total)
        if self.tty or tenth != self._shown or self.done == self.total:
            self._shown = tenth
            self._draw()

    def _draw(self) -> None:
        elapsed = time.perf_counter() - self.t0
        left = elapsed / self.done * (self.total - self.done) if self.done else 0.0
        fill = self.WIDTH * self.done // max(1, self.total)
        line = (
            f"{self.label} [{'#' * fill}{'.' * (self.WIDTH - fill)}] {self.done}/{self.total}"
            f" trials, {self.failed} failed, {elapsed:.0f} s, about {left:.0f} s left"
        )
        end = "\n" if not self.tty or self.done == self.total else ""
        self.stream.write(("\r" if self.tty else "") + line + end)
        self.stream.flush()


def run_trials(
    experiment: Experiment,
    trials: list[Trial],
    *,
    workers: int | None = None,
    cluster: str | None = None,
    stream: IO[str] | None = None,
) -> list[dict]:
    """The results of ``trials``, in their order."""
    if workers is not None and workers < 1:
        raise BadInput(f"--workers must be >= 1, got {workers}")
    progress = Progress(len(trials), label=experiment.name, stream=stream)
    if not trials:
        return []
    if cluster is not None:
        done = _on_cluster(experiment.run_trial, trials, cluster, progress)
    else:
        done = _in_processes(experiment.run_trial, trials, workers or os.cpu_count() or 1, progress)
    return [done[i] for i in range(len(trials))]


def _in_processes(
    run_trial: Callable[[Trial], dict], trials: list[Trial], workers: int, progress: Progress
) -> dict[int, dict]:
    done: dict[int, dict] = {}
    pool = ProcessPoolExecutor(
        max_workers=min(workers, len(trials)),
        mp_context=multiprocessing.get_context(start_method()),
        initializer=watch_parent,
        initargs=(os.getpid(),),
    )
    try:
        futures = {pool.submit(guarded, run_trial, t): i for i, t in enumerate(trials)}
        for fut in as_completed(futures):
            done[futures[fut]] = _result_of(fut)
            progress.step(done[futures[fut]])
    except BaseException:  # Ctrl-C: drop the queued trials, leave the running ones to die
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown()
    return done


def start_method() -> str:
    """``fork`` where the platform has it and this process runs one thread, else ``spawn``."""
    if "fork" in multiprocessing.get_all_start_methods() and threading.active_count() == 1:
        return "fork"
    return "spawn"


def watch_parent(parent_pid: int, *, period_s: float = 1.0) -> None:
    """In a worker: exit as soon as the process that started it is gone (killed, or
    interrupted mid-sweep), so no worker outlives its sweep."""

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(period_s)
        os._exit(1)

    threading.Thread(target=watch, name="watch-parent", daemon=True).start()


def _result_of(fut: Any) -> dict:
    """A future's result; a worker that died (or a result that could not come back) is a
    failed trial."""
    try:
        return fut.result()
    except Exception as exc:
        return {ERROR_KEY: f"worker: {type(exc).__name__}: {exc}", "success": False}


def _on_cluster(
    run_trial: Callable[[Trial], dict], trials: list[Trial], address: str, progress: Progress
) -> dict[int, dict]:
    client = connect(address)
    try:
        futures = client.map(guarded, [run_trial] * len(trials), trials, pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        done: dict[int, dict] = {}
        for fut in _as_completed(futures):
            done[index[fut.key]] = _result_of(fut)
            progress.step(done[index[fut.key]])
        return done
    finally:
        client.close()


def connect(address: str, *, timeout_s: float = 10.0) -> Any:
    """A Dask ``distributed.Client`` of the scheduler at ``address``."""
    try:
        from distributed import Client
    except ImportError:
        raise ClusterUnavailable(
            "--cluster needs Dask distributed: pip install 'tumble-stack[cluster]'"
        ) from None
    try:
        return Client(address, timeout=timeout_s)
    except (OSError, TimeoutError) as exc:
        raise ClusterUnavailable(f"--cluster {address}: no Dask scheduler there ({exc})") from None


def _as_completed(futures: list[Any]) -> Iterable[Any]:
    from distributed import as_completed as dask_as_completed

    return dask_as_completed(futures)
