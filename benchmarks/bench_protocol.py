"""Protocol and bus figures (docs/protocol.md records them).

1. codec: decode + validate a real tumble Segment and a GoalRequest with msgspec
   (executor.wire.protocol) vs equivalent pydantic v2 models (same fields, same checks).
2. rtt: goal and plan round trips to a `tumble serve` in another process over
   tcp/127.0.0.1, minus the search time itself (p50/p99 over N queries).
3. stream: a 100 Hz RobotState stream, then the same with a 100 Hz stream of
   real Segments (89 kB) beside it, from another process; lateness = arrival -
   scheduled send time, transit = arrival - actual send time (p50/p99).

Run: python benchmarks/bench_protocol.py [--n 1000] [--seconds 10] [--only codec,rtt,stream]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from executor.wire import protocol as P  # noqa: E402

SMALL_MAP = """\
name: bench room
bounds: [0.0, 0.0, 4.0, 2.0]
resolution: 0.05
obstacles:
  - {name: wall, box: [2.0, 0.0, 2.3, 2.0]}
start: {xy: [0.7, 0.7], limbs: [1, 2, 3, 0]}
"""


SPIN_S = 0.001


def pct(values: list[float], q: float) -> float:
    s = sorted(values)
    return s[min(len(s) - 1, int(math.ceil(q / 100.0 * len(s))) - 1)]


def summary(name: str, values_ms: list[float]) -> dict[str, Any]:
    row = {
        "name": name,
        "n": len(values_ms),
        "p50_ms": pct(values_ms, 50),
        "p99_ms": pct(values_ms, 99),
        "max_ms": max(values_ms),
    }
    print(
        f"  {name:44} n={row['n']:5d}  p50 {row['p50_ms']:8.3f} ms  p99 {row['p99_ms']:8.3f} ms  "
        f"max {row['max_ms']:8.3f} ms",
        flush=True,
    )
    return row


def real_segment(index: int = 0, segment_id: str | None = None) -> P.Segment:
    from executor.motion.config import load_gait
    from executor.motion.segments import build_segment
    from executor.robot.file import load_robot
    from lattice_planner.lattice import Lattice, State, Tumble

    seg = build_segment(
        run_id="bench",
        index=index,
        start=State.of(0, 1, 1, 1, 2, 3, 0),
        move=Tumble(0),
        lattice=Lattice(),
        robot=load_robot(),
        gait=load_gait(),
        robot_id="bench",
    )
    if segment_id is None:
        return seg
    fields = {f: getattr(seg, f) for f in seg.__struct_fields__}
    fields["segment_id"] = segment_id
    return P.Segment(**fields)


# --------------------------------------------------------------------------- 1. codec


def time_per_call_us(
    fns: dict[str, Callable[[], Any]], *, rounds: int = 15, round_s: float = 0.1
) -> dict[str, float]:
    """Least mean time per call of each candidate.

    The candidates take turns, so load shifts hit all alike.
    """
    best = {name: math.inf for name in fns}
    for fn in fns.values():
        fn()
    for _ in range(rounds):
        for name, fn in fns.items():
            n = 0
            t0 = time.perf_counter()
            while True:
                fn()
                n += 1
                dt = time.perf_counter() - t0
                if dt >= round_s:
                    break
            best[name] = min(best[name], dt / n)
    return {name: v * 1e6 for name, v in best.items()}


def bench_codec() -> list[dict[str, Any]]:
    print(
        "codec: decode + validate, microseconds per message (least mean of 15 interleaved windows)",
        flush=True,
    )
    seg_raw = P.encode(real_segment())
    goal_raw = P.encode(
        P.GoalRequest(x_m=1.5, y_m=0.7, goal_up=0, moves=["tumble", "pivot"], client="bench")
    )
    rows: list[dict[str, Any]] = []
    try:
        from bench_protocol_models import pydantic_models

        GoalPd, SegPd = pydantic_models()
    except ImportError:
        GoalPd = None
        SegPd = None
        print("  pydantic is not installed: msgspec figures only", flush=True)
    import msgspec
    from bench_protocol_models import SegmentConstrained

    cases = [
        ("GoalRequest", goal_raw, P.GoalRequest, GoalPd, None),
        ("Segment (real tumble)", seg_raw, P.Segment, SegPd, SegmentConstrained),
    ]
    for name, raw, kind, pd, alt in cases:
        row: dict[str, Any] = {"message": name, "bytes": len(raw)}
        fns: dict[str, Callable[[], Any]] = {
            "msgspec_us": lambda raw=raw, kind=kind: P.decode(raw, kind),
            "json_untyped_us": lambda raw=raw: msgspec.json.decode(raw),
        }
        if pd is not None:
            assert pd.model_validate_json(raw) is not None
            fns["pydantic_us"] = lambda raw=raw, pd=pd: pd.model_validate_json(raw)
        if alt is not None:
            assert msgspec.json.decode(raw, type=alt) is not None
            fns["msgspec_meta_constraints_us"] = lambda raw=raw, alt=alt: msgspec.json.decode(
                raw, type=alt
            )
        row.update(time_per_call_us(fns))
        print(
            f"  {name:22} {len(raw):6d} B "
            + "  ".join(f"{k[:-3]} {v:8.1f} us" for k, v in row.items() if k.endswith("_us")),
            flush=True,
        )
        if "pydantic_us" in row:
            print(
                f"  {'':22} pydantic / msgspec = {row['pydantic_us'] / row['msgspec_us']:.2f}",
                flush=True,
            )
        rows.append(row)
    return rows


# --------------------------------------------------------------------------- helpers: processes


def free_endpoint() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def spawn(args: list[str], log_path: Path) -> subprocess.Popen:
    env = dict(
        os.environ,
        PYTHONUNBUFFERED="1",
        PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""),
    )
    with open(log_path, "wb") as fh:
        return subprocess.Popen(
            [sys.executable, *args], stdout=fh, stderr=subprocess.STDOUT, env=env, cwd=str(ROOT)
        )


def stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(5.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5.0)


def wait_until(pred: Callable[[], Any], timeout_s: float, what: str) -> Any:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        v = pred()
        if v:
            return v
        time.sleep(0.05)
    raise SystemExit(f"bench_protocol: timed out waiting for {what}")


# --------------------------------------------------------------------------- 2. round trips


def spawn_stack(tmp: Path, ep: str) -> tuple[subprocess.Popen, subprocess.Popen]:
    """``tumble serve`` on a small map and a minimal backend, both listening at ``ep``."""
    (tmp / "map.yaml").write_text(SMALL_MAP, encoding="utf-8")
    serve = spawn(
        [
            "-m",
            "lattice_planner.cli.dispatch",
            "serve",
            "--map",
            str(tmp / "map.yaml"),
            "--listen",
            ep,
            "--runs-dir",
            str(tmp / "runs"),
        ],
        tmp / "serve.log",
    )
    backend = spawn(
        [
            "-m",
            "executor.testing.minimal_backend",
            "--robot",
            "r1",
            "--connect",
            ep,
            "--segment-delay",
            "0",
        ],
        tmp / "backend.log",
    )
    return serve, backend


def plan_rows(link: Any, n: int) -> list[dict[str, Any]]:
    """Plan queries: the round trip, the planner's own search time and the difference."""
    plan_req = P.encode(P.PlanRequest(x_m=1.5, y_m=1.4))
    rtt, search, overhead = [], [], []
    for i in range(n + 50):
        t0 = time.perf_counter()
        raw = link.query(link.keys.plan, plan_req, timeout_s=5.0)
        dt = (time.perf_counter() - t0) * 1e3
        s_ms = 1e3 * (json.loads(raw)["stats"]["search_s"])
        if i >= 50:
            rtt.append(dt)
            search.append(s_ms)
            overhead.append(dt - s_ms)
    return [
        summary("plan round trip", rtt),
        summary("plan search time (reported by the planner)", search),
        summary("plan overhead = round trip - search", overhead),
    ]


def goal_rows(link: Any, n: int) -> list[dict[str, Any]]:
    """Goals in the robot's own cell: the whole goal path (checks, state, plan, run start), no
    motion; each waits for its result before the next."""
    done = threading.Event()
    link.subscribe(link.keys.result, P.Result, lambda _r: done.set())
    time.sleep(0.2)
    goal_req = P.encode(P.GoalRequest(x_m=0.7, y_m=0.7))
    plan_same = P.encode(P.PlanRequest(x_m=0.7, y_m=0.7))
    g_rtt, g_search = [], []
    for i in range(n + 20):
        done.clear()
        raw = link.query(link.keys.plan, plan_same, timeout_s=5.0)
        s_ms = 1e3 * json.loads(raw)["stats"]["search_s"]
        t0 = time.perf_counter()
        reply = P.decode(link.query(link.keys.goal, goal_req, timeout_s=5.0), P.GoalReply)
        dt = (time.perf_counter() - t0) * 1e3
        if not reply.ok:
            raise SystemExit(f"bench_protocol: goal refused: {reply.error}")
        done.wait(5.0)
        if i >= 20:
            g_rtt.append(dt)
            g_search.append(s_ms)
    med_search = statistics.median(g_search)
    return [
        summary("goal round trip (0-move goal)", g_rtt),
        summary("goal overhead = round trip - median search", [v - med_search for v in g_rtt]),
    ]


def bench_rtt(n: int, tmp: Path) -> list[dict[str, Any]]:
    from executor.wire.link import Link

    print(f"rtt: goal / plan queries to tumble serve in another process, n={n}", flush=True)
    ep = free_endpoint()
    serve, backend = spawn_stack(tmp, ep)
    link = None
    try:
        wait_until(
            lambda: "tumble serve: robot" in (tmp / "serve.log").read_text(), 30.0, "tumble serve"
        )
        link = Link(robot="r1", role="bench", connect=[ep], token=False, wait_s=10.0)
        wait_until(lambda: link.alive("minimal"), 10.0, "the minimal backend")
        return plan_rows(link, n) + goal_rows(link, n)
    finally:
        if link is not None:
            link.close()
        stop(backend)
        stop(serve)


# --------------------------------------------------------------------------- 3. streams


def streamer(endpoint: str, seconds: float, rate_hz: float, segments: bool, sent_path: Path) -> int:
    """The other process: states (and segments) at rate_hz.

    It writes the actual send times to sent_path.
    """
    from executor.wire.link import Link

    link = Link(robot="bench", role="sim", connect=[endpoint], wait_s=10.0)
    template = real_segment()
    fields = {f: getattr(template, f) for f in template.__struct_fields__}
    time.sleep(0.5)
    period = 1.0 / rate_hz
    t_start = time.monotonic() + 0.2
    sent: list[tuple[int, float, float]] = []
    k = 0
    while k * period < seconds:
        sched = t_start + k * period
        delay = sched - time.monotonic() - SPIN_S
        if delay > 0:
            time.sleep(delay)
        while (
            time.monotonic() < sched
        ):  # a real-time loop's last millisecond: spin, do not oversleep
            pass
        t_state = time.monotonic()
        link.publish(
            link.keys.state,
            P.RobotState(
                backend="sim",
                t_s=sched,
                seq=k,
                tips_m=[[0.0, 0.0, 0.0]] * 4,
                contacts=[True, True, True, False],
            ),
        )
        t_seg = math.nan
        if segments:
            fields["index"] = k
            seg = P.Segment(**fields)
            t_seg = time.monotonic()
            link.publish(link.keys.segment, seg)
        sent.append((k, t_state, t_seg))
        k += 1
    time.sleep(0.3)
    link.close()
    sent_path.write_text(json.dumps(sent), encoding="utf-8")
    return 0


def run_streamer(
    ep: str, tmp: Path, *, seconds: float, rate_hz: float, segments: bool
) -> dict[int, tuple[float, float]]:
    """The streamer process against ``ep`` until it ends; seq -> (state sent, segment sent)."""
    sent_path = tmp / "sent.json"
    proc = spawn(
        [
            str(Path(__file__).resolve()),
            "--streamer",
            ep,
            "--seconds",
            str(seconds),
            "--rate",
            str(rate_hz),
        ]
        + (["--segments"] if segments else [])
        + ["--sent", str(sent_path)],
        tmp / "streamer.log",
    )
    try:
        proc.wait(seconds + 30.0)
    finally:
        stop(proc)
    return {k: (ts, tg) for k, ts, tg in json.loads(sent_path.read_text())}


def stream_rows(
    states: dict[int, tuple[float, float]],
    segs: dict[int, float],
    sent: dict[int, tuple[float, float]],
    *,
    segments: bool,
    rate_hz: float,
) -> list[dict[str, Any]]:
    """Lateness (against the schedule) and transit (against the send) of what arrived."""
    tag = "state+segment" if segments else "state only"
    rows = [
        summary(
            f"[{tag}] state lateness (arrival - schedule)",
            [(arr - sched) * 1e3 for sched, arr in states.values()],
        ),
        summary(
            f"[{tag}] state transit (arrival - send)",
            [(arr - sent[k][0]) * 1e3 for k, (_, arr) in states.items() if k in sent],
        ),
    ]
    if segments:
        period = 1.0 / rate_hz
        first_sched = min(s for s, _ in states.values()) if states else 0.0
        rows.append(
            summary(
                f"[{tag}] segment lateness (arrival - schedule)",
                [(arr - (first_sched + k * period)) * 1e3 for k, arr in segs.items()],
            )
        )
        rows.append(
            summary(
                f"[{tag}] segment transit (arrival - send)",
                [(arr - sent[k][1]) * 1e3 for k, arr in segs.items() if k in sent],
            )
        )
    return rows


def bench_stream(
    seconds: float, tmp: Path, *, segments: bool, rate_hz: float = 100.0
) -> list[dict[str, Any]]:
    from executor.wire.link import Link

    what = f"{rate_hz:g} Hz RobotState" + (
        f" + {rate_hz:g} Hz Segment ({len(P.encode(real_segment()))} B)" if segments else ""
    )
    print(f"stream: {what} from another process for {seconds:g} s", flush=True)
    ep = free_endpoint()
    link = Link(robot="bench", role="executor", listen=[ep], wait_s=0)
    states: dict[int, tuple[float, float]] = {}  # seq -> (scheduled, arrived)
    segs: dict[int, float] = {}  # index -> arrived
    link.subscribe(
        link.keys.state,
        P.RobotState,
        lambda m: states.__setitem__(m.seq, (m.t_s, time.monotonic())),
    )
    link.subscribe(
        link.keys.segment, P.Segment, lambda m: segs.__setitem__(m.index, time.monotonic())
    )
    try:
        sent = run_streamer(ep, tmp, seconds=seconds, rate_hz=rate_hz, segments=segments)
    finally:
        link.close()
    expected = len(sent)
    rows = stream_rows(states, segs, sent, segments=segments, rate_hz=rate_hz)
    lost = expected - len(states)
    print(
        f"  received {len(states)}/{expected} states"
        + (f", {len(segs)}/{expected} segments" if segments else "")
        + (f"  ({lost} states lost)" if lost else ""),
        flush=True,
    )
    for r in rows:
        r["expected"] = expected
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--n", type=int, default=1000, help="queries per round-trip figure (default 1000)"
    )
    ap.add_argument("--seconds", type=float, default=10.0, help="stream duration (default 10 s)")
    ap.add_argument("--only", default="codec,rtt,stream", help="comma list of codec, rtt, stream")
    ap.add_argument("--json", metavar="FILE", help="also write the figures here")
    ap.add_argument("--streamer", metavar="EP", help=argparse.SUPPRESS)
    ap.add_argument("--rate", type=float, default=100.0, help=argparse.SUPPRESS)
    ap.add_argument("--segments", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--sent", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.streamer:
        return streamer(args.streamer, args.seconds, args.rate, args.segments, Path(args.sent))
    parts = {p.strip() for p in args.only.split(",")}
    out: dict[str, Any] = {"cpus": os.cpu_count(), "python": sys.version.split()[0]}
    with tempfile.TemporaryDirectory(prefix="bench_protocol_") as d:
        tmp = Path(d)
        if "codec" in parts:
            out["codec"] = bench_codec()
        if "rtt" in parts:
            out["rtt"] = bench_rtt(args.n, tmp)
        if "stream" in parts:
            out["stream"] = bench_stream(args.seconds, tmp, segments=False) + bench_stream(
                args.seconds, tmp, segments=True
            )
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
