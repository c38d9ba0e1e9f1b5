"""Long fuzz of a running `tumble serve`: does its memory level off? (docs/reliability.md)

    python benchmarks/fuzz_serve.py                       # 8 rounds of 10 000 fresh cases
    python benchmarks/fuzz_serve.py --rounds 4 --arena-max 2

Starts `tumble serve` (the fuzz room of tests/test_fuzz_messages.py) and the minimal backend
on a free loopback port, then sends rounds of 10 000 generated goal / plan / cancel queries and
segment / state / event / stop / e-stop / pose messages, each round with a new seed (new
payloads), and prints serve's RSS after each. ``--arena-max N`` starts serve with
MALLOC_ARENA_MAX=N, which bounds glibc's per-thread arenas.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))

import test_fuzz_messages as F  # noqa: E402  (the fuzz room and the replay live with the test)

import support.fuzz_messages as G  # noqa: E402  (the generator)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


KEY_NAMES = ("goal", "plan", "cancel", "segment", "state", "event", "stop", "estop", "pose")


def _start_stack(tmp: Path, *, endpoint: str, env: dict, log) -> list[subprocess.Popen]:
    """`tumble serve` on the fuzz map and a minimal backend, both on ``endpoint``."""
    room = tmp / "room.yaml"
    room.write_text(F.FUZZ_MAP, encoding="utf-8")
    runs = str(tmp / "runs")
    serve_argv = ["serve", "--map", str(room), "--listen", endpoint, "--runs-dir", runs]
    serve = subprocess.Popen(
        [sys.executable, "-m", "lattice_planner.cli.dispatch", *serve_argv],
        stdout=log,
        stderr=subprocess.STDOUT,
        env=env,
        cwd=REPO,
    )
    backend = subprocess.Popen(
        [sys.executable, "-m", "executor.testing.minimal_backend", "--connect", endpoint]
        + ["--segment-delay", "0.02"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env=env,
        cwd=REPO,
    )
    return [serve, backend]


def _wait_up(serve: subprocess.Popen, log_path: Path, *, timeout_s: float = 60.0) -> None:
    deadline = time.monotonic() + timeout_s
    while "tumble serve: robot" not in log_path.read_text():
        if time.monotonic() > deadline or serve.poll() is not None:
            raise SystemExit("tumble serve did not come up")
        time.sleep(0.2)


def _fuzz_rounds(endpoint: str, procs: list[subprocess.Popen], *, rounds: int, cases: int) -> None:
    """Replay ``rounds`` rounds of ``cases`` hostile messages at serve, printing its RSS."""
    import zenoh

    from executor.wire import protocol as P

    serve = procs[0]
    session = zenoh.open(F._client_cfg(endpoint))
    keys = P.Keys("r1")
    key_of = {k: getattr(keys, k) for k in KEY_NAMES}
    time.sleep(1.0)
    print(f"serve RSS at start: {F._rss_kib(serve.pid) / 1024:.0f} MiB")
    for r in range(rounds):
        batch = G.generate(cases, seed=G.SEED + 100 + r, targets=F.BAD_TARGETS)
        t0 = time.monotonic()
        F._replay(session, batch, key_of)
        alive = all(p.poll() is None for p in procs)
        print(
            f"round {r + 1}: {cases} cases in {time.monotonic() - t0:.1f} s, "
            f"serve RSS {F._rss_kib(serve.pid) / 1024:.0f} MiB, processes alive: {alive}",
            flush=True,
        )
    session.close()


def _stop(procs: list[subprocess.Popen]) -> None:
    for p in reversed(procs):
        p.terminate()
        try:
            p.wait(5)
        except subprocess.TimeoutExpired:
            p.kill()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rounds", type=int, default=8)
    ap.add_argument("--cases", type=int, default=G.N_CASES)
    ap.add_argument("--arena-max", type=int, default=None, metavar="N")
    args = ap.parse_args()
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    env = dict(os.environ, PYTHONPATH=str(REPO), PYTHONUNBUFFERED="1")
    if args.arena_max is not None:
        env["MALLOC_ARENA_MAX"] = str(args.arena_max)
    with tempfile.TemporaryDirectory(prefix="tumble-fuzz-serve-") as tmp:
        log_path = Path(tmp) / "serve.log"
        with open(log_path, "w") as log:
            procs = _start_stack(Path(tmp), endpoint=endpoint, env=env, log=log)
            try:
                _wait_up(procs[0], log_path)
                _fuzz_rounds(endpoint, procs, rounds=args.rounds, cases=args.cases)
            finally:
                _stop(procs)
    print(json.dumps({"arena_max": args.arena_max, "rounds": args.rounds}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
