"""The attacks of issue 16, driven the way they were found: real processes on the open bus.

Every test runs a real `tumble serve` process and a real backend process
(executor.testing.minimal_backend, or the rig emulator behind the hw service), and an
*attacker*: a raw zenoh client session on serve's endpoint that has no key (it never reads the
key file; it builds its messages with msgspec and puts them as they are, or replays captured
samples byte for byte with their attachments). What each test asserts is the attack's failure:
no false `reached`, no segment run from a stranger or a replay, no release by the button, no
goal started past its deadline, no segment finished after a stop, no recording overwritten,
serve's RSS bounded after a 256 MiB query.

The parties that hold the key (serve, the backend, the tests' own links) find it where every
process finds it (``TUMBLE_KEY_FILE``, set for the test session in conftest.py).
"""

from __future__ import annotations

import hashlib
import json
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import pytest
from conftest import FAR, NEAR, REPO, SMALL_MAP, backend

from executor.testing.minimal_backend import segment_lattice
from executor.testing.pose import rest_hub_m, rest_tips
from executor.wire import protocol as P
from lattice_planner.lattice import Lattice, State

TUMBLE = ["-m", "lattice_planner.cli.dispatch"]
#: a big open hall: a goal that asks for an up limb far away searches the full state space, so
#: planning it takes the request's whole budget (timeout_s) on any machine
HALL = """\
name: attack hall
bounds: [0.0, 0.0, 120.0, 120.0]
resolution: 0.1
obstacles: []
start: {xy: [0.7, 0.7], limbs: [1, 2, 3, 0]}
"""


# --------------------------------------------------------------------------- the attacker


def raw_session(endpoint: str) -> Any:
    """A zenoh client session of its own, no key, no Link: what anybody on the bus can open."""
    import zenoh
    from test_fuzz_messages import _client_cfg

    return zenoh.open(_client_cfg(endpoint))


class Tap:
    """Every sample on ``tumble/r1/**`` as it crossed the bus: (time, key, payload, attachment)."""

    def __init__(self, session: Any, expr: str = "tumble/r1/**") -> None:
        self.items: list[tuple[float, str, bytes, bytes | None]] = []
        self._lock = threading.Lock()
        self._sub = session.declare_subscriber(expr, self._on)

    def _on(self, sample: Any) -> None:
        att = sample.attachment
        item = (
            time.monotonic(),
            str(sample.key_expr),
            sample.payload.to_bytes(),
            att.to_bytes() if att is not None else None,
        )
        with self._lock:
            self.items.append(item)

    def on(self, key: str) -> list[tuple[float, str, bytes, bytes | None]]:
        with self._lock:
            return [it for it in self.items if it[1] == key]

    def events(self, kind: str | None = None, *, after: float = 0.0) -> list[tuple[float, P.Event]]:
        out = []
        for t, _, data, _ in self.on("tumble/r1/event"):
            try:
                ev = P.decode(data, P.Event)
            except P.ProtocolError:
                continue
            if t >= after and (kind is None or ev.kind == kind):
                out.append((t, ev))
        return out


class Stack:
    """`tumble serve` and the minimal backend as processes; a keyed client link; the attacker."""

    def __init__(self, *, tmp_path: Path, endpoint: str, spawn, make_link, wait_for) -> None:
        self.tmp = tmp_path
        self.endpoint = endpoint
        self.spawn = spawn
        self.make_link = make_link
        self.wait_for = wait_for
        self.keys = P.Keys("r1")
        self.runs = tmp_path / "runs"
        self.serve_proc: Any = None
        self.backend_proc: Any = None
        self.link: Any = None
        self.attacker: Any = None
        self.tap: Tap | None = None
        self.results: list[P.Result] = []
        self.statuses: list[P.Status] = []

    def serve(self, *extra: str, world: str = SMALL_MAP, name: str = "serve") -> Any:
        room = self.tmp / "room.yaml"
        room.write_text(world, encoding="utf-8")
        proc = self.spawn(
            [
                *TUMBLE,
                "serve",
                "--map",
                str(room),
                "--listen",
                self.endpoint,
                "--runs-dir",
                str(self.runs),
                *extra,
            ],
            name=name,
        )
        self.wait_for(
            lambda: "tumble serve: robot r1" in proc.output() or proc.popen.poll() is not None,
            timeout_s=30.0,
        )
        assert proc.popen.poll() is None, proc.output()
        self.serve_proc = proc
        if self.link is None:
            self.link = self.make_link(robot="r1", role="cli", connect=[self.endpoint], token=False)
            self.link.subscribe(self.keys.result, P.Result, self.results.append)
            self.link.subscribe(self.keys.status, P.Status, self.statuses.append)
            self.attacker = raw_session(self.endpoint)
            self.tap = Tap(self.attacker)
        return proc

    def backend(self, *extra: str) -> Any:
        proc = backend(self.spawn, self.endpoint, *extra)
        before = len(self.tap.events("ready"))
        self.wait_for(lambda: len(self.tap.events("ready")) > before, timeout_s=20.0)
        self.wait_for(lambda: self.tap.on(self.keys.state), timeout_s=5.0)
        self.backend_proc = proc
        return proc

    def goal(self, xy, **fields: Any) -> P.GoalReply:
        req = P.GoalRequest(x_m=xy[0], y_m=xy[1], **fields)
        raw = self.link.query(self.keys.goal, req, timeout_s=15.0)
        assert raw is not None, "tumble serve did not answer"
        return P.decode(raw, P.GoalReply)

    def result_of(self, run_id: str, timeout_s: float = 20.0) -> P.Result:
        return self.wait_for(
            lambda: next((r for r in self.results if r.run_id == run_id), None),
            timeout_s=timeout_s,
        )

    def plan_doc(self, xy) -> dict:
        raw = self.link.query(self.keys.plan, P.PlanRequest(x_m=xy[0], y_m=xy[1]), timeout_s=10.0)
        return json.loads(raw)

    def close(self) -> None:
        if self.attacker is not None:
            self.attacker.close()


@pytest.fixture
def stack(tmp_path, endpoint, spawn, make_link, wait_for):
    s = Stack(
        tmp_path=tmp_path, endpoint=endpoint, spawn=spawn, make_link=make_link, wait_for=wait_for
    )
    yield s
    s.close()


def _rest_state(state: State, lattice: Lattice, *, backend: str = "minimal") -> P.RobotState:
    """A standing robot in ``state``, as a backend would report it."""
    return P.RobotState(
        backend=backend,
        t_s=0.0,
        pose_observed=True,
        base_pos_m=list(rest_hub_m(state, lattice)),
        tips_m=rest_tips(state, lattice).tolist(),
        contacts=[limb != state.up for limb in range(4)],
    )


def _last_state(plan_doc: dict) -> State:
    last = plan_doc["states"][-1]
    return State.from_tuple(list(last["cell"]) + list(last["limbs"]))


# --------------------------------------------------------------------------- 1. forged outcomes


def test_a_forged_segment_done_with_a_state_in_the_goal_cell_is_not_believed(stack, wait_for):
    stack.serve()
    stack.backend("--segment-delay", "0.3")
    goal_state = _last_state(stack.plan_doc(FAR))
    forged: list[str] = []

    def forge(sample: Any) -> None:  # the attacker answers every segment at once, "at the goal"
        seg = P.decode(sample.payload.to_bytes(), P.Segment)
        ev = P.Event(
            kind="segment_done",
            backend="minimal",
            t_s=0.0,
            segment_id=seg.segment_id,
            run_id=seg.run_id,
            state=_rest_state(goal_state, segment_lattice(seg)),
        )
        stack.attacker.put(stack.keys.event, P.encode(ev))
        forged.append(seg.segment_id)

    sub = stack.attacker.declare_subscriber(stack.keys.segment, forge)
    reply = stack.goal(FAR)
    assert reply.ok, reply
    result = stack.result_of(reply.run_id)
    sub.undeclare()
    done = [ev for _, ev in stack.tap.events("segment_done") if ev.run_id == reply.run_id]
    assert forged, "the attacker saw no segment"
    # every move of the run was the backend's own, and the backend really played all of them
    assert (result.outcome, result.moves_done) == ("reached", reply.moves_planned), result
    assert result.moves_done >= 4
    assert len(done) > result.moves_done  # the forgeries crossed the bus as well
    print(f"\nFIGURE forged: {len(forged)} forged segment_done dropped; {result.moves_done} real")


def test_forged_states_do_not_become_the_start_of_the_next_plan(stack, wait_for):
    stack.serve()
    stack.backend("--segment-delay", "0.02")
    reply = stack.goal(NEAR)
    assert reply.ok, reply
    real = stack.result_of(reply.run_id)
    assert real.outcome == "reached"
    lattice = Lattice(side_m=0.44)
    elsewhere = State.of(1, 3, 0, 1, 2, 3, 0)  # a cell the robot never reached
    for _ in range(20):
        stack.attacker.put(stack.keys.state, P.encode(_rest_state(elsewhere, lattice)))
        time.sleep(0.01)
    doc = stack.plan_doc((0.7, 0.7))
    start = doc["states"][0]
    assert start["cell"] == list(real.final_state[:3]), (start, real.final_state)


def test_a_forged_result_does_not_end_tumble_goal_wait(stack, wait_for):
    stack.serve()
    stack.backend("--segment-delay", "0.3")

    def forge(sample: Any) -> None:
        st = P.decode(sample.payload.to_bytes(), P.Status)
        if st.phase == "started":
            fake = P.Result(run_id=st.run_id, outcome="reached", moves_done=99, moves_planned=99)
            stack.attacker.put(stack.keys.result, P.encode(fake))

    sub = stack.attacker.declare_subscriber(stack.keys.status, forge)
    client = stack.spawn(
        [*TUMBLE, "goal", str(FAR[0]), str(FAR[1]), "--wait", "--connect", stack.endpoint],
        name="goal",
    )
    code = client.wait(60.0)
    sub.undeclare()
    out = client.output()
    real = [r for r in stack.results if r.outcome == "reached" and r.moves_done != 99]
    assert real, f"the run never ended on its own: {out}"
    assert code == 0 and "after 99 moves" not in out, out
    assert f"reached after {real[0].moves_done} moves" in out, out


# --------------------------------------------------------------------------- 2. strangers' segments


def _strangers_segment(segment_id: str) -> bytes:
    """A real tumble built the way serve builds one (executor.motion), by a stranger."""
    import msgspec
    from test_faults import tumble_segment

    seg = tumble_segment(segment_id)
    return P.encode(msgspec.structs.replace(seg, run_id="evil"))


def test_a_strangers_segment_is_not_run(stack, wait_for):
    stack.serve()
    stack.backend("--segment-delay", "0.02")
    t0 = time.monotonic()
    for k in range(4):  # four self-made tumbles, as in the report
        stack.attacker.put(stack.keys.segment, _strangers_segment(f"evil-{k}"))
        time.sleep(0.1)
    time.sleep(0.5)
    started = [ev for _, ev in stack.tap.events(after=t0) if ev.run_id == "evil"]
    assert started == [], [(e.kind, e.segment_id, e.reason) for e in started]
    # the robot was not moved: a goal from where it stands still runs
    reply = stack.goal(NEAR)
    assert reply.ok, reply
    assert stack.result_of(reply.run_id).outcome == "reached"


def test_replayed_segments_are_not_run_by_the_backend_nor_by_a_new_one(stack, wait_for):
    stack.serve()
    stack.backend("--segment-delay", "0.02")
    reply = stack.goal(NEAR)
    assert reply.ok, reply
    assert stack.result_of(reply.run_id).outcome == "reached"
    captured = stack.tap.on(stack.keys.segment)
    assert len(captured) >= 4
    ids = {P.decode(data, P.Segment).segment_id for _, _, data, _ in captured}

    def replay() -> float:
        t = time.monotonic()
        for _, key, data, att in captured:
            if att is None:
                stack.attacker.put(key, data)
            else:
                stack.attacker.put(key, data, attachment=att)
            time.sleep(0.05)
        time.sleep(0.5)
        return t

    t1 = replay()
    again = [ev for _, ev in stack.tap.events(after=t1) if ev.segment_id in ids]
    assert again == [], [(e.kind, e.segment_id, e.reason) for e in again]
    # a backend that starts afresh has never seen those sequence numbers: still not run
    stack.backend_proc.signal(signal.SIGKILL)
    stack.backend_proc.wait(5.0)
    stack.backend("--segment-delay", "0.02")
    t2 = replay()
    again = [ev for _, ev in stack.tap.events(after=t2) if ev.segment_id in ids]
    assert again == [], [(e.kind, e.segment_id, e.reason) for e in again]


# --------------------------------------------------------------------------- 3. e-stop release


def _estop_faults(stack: Stack) -> list[str]:
    states = [P.decode(d, P.RobotState) for _, _, d, _ in stack.tap.on(stack.keys.state)[-3:]]
    return states[-1].faults if states else []


def test_a_stranger_can_engage_the_estop_but_not_release_it(stack, wait_for):
    stack.serve()
    stack.backend("--segment-delay", "0.02")
    button = stack.attacker
    button.put(stack.keys.estop, P.encode(P.EStop(source="button", reason="test")))
    wait_for(lambda: "estop" in _estop_faults(stack), timeout_s=3.0)  # anybody may stop
    release = P.encode(P.EStop(source="button", engage=False))
    button.put(stack.keys.estop, release)
    button.put(f"{stack.keys.estop}/release", release)
    time.sleep(0.6)
    assert "estop" in _estop_faults(stack), "a stranger released the e-stop"
    refused = stack.goal(NEAR)
    assert not refused.ok and refused.error.code == "estop"
    # the operator's release (signed, on its own key) does
    operator = stack.make_link(robot="r1", role="operator", connect=[stack.endpoint])
    operator.publish(
        getattr(stack.keys, "estop_release", f"{stack.keys.estop}/release"),
        P.EStop(source="operator", engage=False),
    )
    wait_for(lambda: "estop" not in _estop_faults(stack), timeout_s=3.0)


# --------------------------------------------------------------------------- 4. deadlines


def _run_logs_of(runs: Path, client: str) -> list[Path]:
    """Run logs of the runs a given client's goal started (their first event names the client)."""
    found = []
    for path in runs.glob("*.jsonl"):
        first = path.read_text(encoding="utf-8").splitlines()[:1]
        if first and client in json.loads(first[0]).get("client", ""):
            found.append(path)
    return found


def test_a_goal_whose_client_gave_up_is_never_started_and_a_flood_is_refused_busy(stack, wait_for):
    stack.serve(world=HALL)
    stack.backend("--segment-delay", "0.02")
    answers: list[bytes] = []

    def keep(reply: Any) -> None:
        answers.append(reply.ok.payload.to_bytes() if reply.ok is not None else b"err")

    # 20 goals that each take their whole planning budget (0.4 s): 8 s in front of the client
    for k in range(20):
        slow = P.GoalRequest(  # a patient sender: it will wait a minute for its answer
            x_m=115.0 - 0.9 * k,
            y_m=115.0,
            goal_up=1,
            objective="time",
            timeout_s=0.4,
            deadline_s=60.0,
            client="junk",
        )
        stack.attacker.get(stack.keys.goal, keep, payload=P.encode(slow), timeout=60.0)
    client = stack.spawn(
        [*TUMBLE, "goal", "1.5", "0.7", "--timeout", "0.5", "--connect", stack.endpoint],
        name="late-goal",
    )
    time.sleep(2.0)  # the client's goal is in the queue now; then a flood of junk behind it
    for _ in range(300):
        stack.attacker.get(stack.keys.goal, keep, payload=b"junk", timeout=60.0)
    code = client.wait(30.0)
    assert code == 2, client.output()  # it gave up (or was told timeout / busy)
    wait_for(lambda: len(answers) >= 320, timeout_s=30.0)
    time.sleep(1.0)
    assert _run_logs_of(stack.runs, f"pid {client.pid}") == [], (
        "a goal started after its client gave up"
    )
    replies = [P.decode(a, P.GoalReply) for a in answers if a != b"err"]
    # a junk goal that planned within its 0.4 s is accepted (no error); the later ones are busy
    codes = [r.error.code for r in replies if r.error is not None]
    assert codes.count("busy") >= 200, {c: codes.count(c) for c in set(codes)}
    assert stack.serve_proc.popen.poll() is None
    refusal_lines = [ln for ln in stack.serve_proc.output().splitlines() if "refused" in ln]
    assert len(refusal_lines) < 20, f"{len(refusal_lines)} refusal lines for 320 refusals"
    print(
        f"\nFIGURE deadline: client exit {code}, not started; replies "
        f"{ {c: codes.count(c) for c in sorted(set(codes))} }; {len(refusal_lines)} log lines"
    )


# --------------------------------------------------------------------------- 5. stops


def test_a_frozen_backend_that_comes_back_finishes_no_segment_and_is_stopped_first(stack, wait_for):
    stack.serve("--backend-timeout", "0.4")
    backend = stack.backend("--segment-delay", "0.6")
    reply = stack.goal(FAR)
    assert reply.ok, reply
    wait_for(
        lambda: any(ev.run_id == reply.run_id for _, ev in stack.tap.events("segment_done")),
        timeout_s=10.0,
    )
    n = len(stack.tap.events("segment_started"))
    wait_for(lambda: len(stack.tap.events("segment_started")) > n, timeout_s=5.0)
    frozen = stack.tap.events("segment_started")[-1][1]
    backend.signal(signal.SIGSTOP)
    t_stop = time.monotonic()
    try:
        result = stack.result_of(reply.run_id, timeout_s=5.0)
        time.sleep(max(0.0, 0.75 - (time.monotonic() - t_stop)))  # frozen past the deadline
    finally:
        backend.signal(signal.SIGCONT)
    t_cont = time.monotonic()
    assert (result.outcome, result.reason) == ("failed", "backend_lost"), result
    time.sleep(1.0)
    finished = [
        ev
        for t, ev in stack.tap.events("segment_done", after=t_cont)
        if ev.segment_id == frozen.segment_id
    ]
    assert finished == [], "the backend finished a segment the executor had given up on"
    # the executor stops the returning backend before anything else
    states_back = [t for t, *_ in stack.tap.on(stack.keys.state) if t > t_cont]
    stops = [t for t, *_ in stack.tap.on(stack.keys.stop) if t > t_cont]
    segs = [t for t, *_ in stack.tap.on(stack.keys.segment) if t > t_cont]
    assert states_back and stops, (len(states_back), len(stops))
    assert not segs or min(stops) < min(segs)
    print(
        f"\nFIGURE frozen {t_cont - t_stop:.2f} s: first state back "
        f"{1e3 * (min(states_back) - t_cont):.0f} ms after SIGCONT, cmd/stop "
        f"{1e3 * (min(stops) - t_cont):.0f} ms after, no segment_done"
    )
    # and the next goal runs
    again = stack.goal(NEAR)
    assert again.ok, again
    assert stack.result_of(again.run_id).outcome in ("reached", "failed")


def test_a_backend_stops_its_segment_when_the_executor_goes_away(stack, wait_for):
    stack.serve()
    backend = stack.backend("--segment-delay", "3.0")
    reply = stack.goal(FAR)
    assert reply.ok, reply
    wait_for(lambda: stack.tap.events("segment_started"), timeout_s=5.0)
    stack.serve_proc.signal(signal.SIGKILL)
    stack.serve_proc.wait(5.0)
    wait_for(lambda: "executor is gone" in backend.output(), timeout_s=5.0)
    time.sleep(3.5)  # past the segment's own end: it must not be reported done
    assert "stopping" in backend.output() and "Traceback" not in backend.output()


def test_the_rig_vents_when_the_executor_goes_away(endpoint, make_link, wait_for):
    from test_faults import EmulatedRig, tumble_segment

    make_link(robot="r1", role="router", listen=[endpoint], token=False)
    executor = make_link(robot="r1", role="executor", connect=[endpoint])
    events: list[P.Event] = []
    executor.subscribe(executor.keys.event, P.Event, events.append)
    rig = EmulatedRig(endpoint=endpoint, make_link=make_link)
    try:
        wait_for(lambda: any(e.kind == "ready" for e in events), timeout_s=5.0)
        wait_for(lambda: executor.alive("hw", timeout_s=0.5), timeout_s=5.0)
        executor.publish(executor.keys.segment, tumble_segment("t-gone"), to=rig.link.sender)
        wait_for(lambda: max(rig.emu.ao_volts) > 1.0, timeout_s=3.0)
        t0 = time.monotonic()
        executor.close()  # its liveliness token goes away
        wait_for(lambda: rig.vented() and rig.svc.player.busy is None, timeout_s=2.0)
        print(f"\nFIGURE rig vented {1e3 * (time.monotonic() - t0):.0f} ms after the executor left")
        time.sleep(0.3)
        assert rig.vented() and rig.svc.player.busy is None
    finally:
        rig.close()


# --------------------------------------------------------------------------- 6. evidence


def test_a_restarted_serve_never_overwrites_the_recording_of_the_life_before(stack, wait_for):
    rrd = stack.tmp / "serve.rrd"
    first = stack.serve("--rrd", str(rrd))
    stack.backend("--segment-delay", "0.02")
    reply = stack.goal(NEAR)
    assert reply.ok and stack.result_of(reply.run_id).outcome == "reached"
    time.sleep(1.0)  # flushed (every 0.5 s)
    first.signal(signal.SIGKILL)
    first.wait(5.0)
    size, digest = rrd.stat().st_size, hashlib.sha256(rrd.read_bytes()).hexdigest()
    assert size > 0
    second = stack.serve("--rrd", str(rrd), name="serve-again")
    time.sleep(1.5)
    second.signal(signal.SIGKILL)  # a crash again: both lives' files must read back
    second.wait(10.0)
    assert rrd.stat().st_size == size and hashlib.sha256(rrd.read_bytes()).hexdigest() == digest
    newer = sorted(p.name for p in rrd.parent.glob("serve*.rrd"))
    assert newer[0] == "serve.rrd" and len(newer) == 2, newer
    assert (rrd.parent / newer[1]).stat().st_size > 0
    assert newer[1] in second.output(), second.output()


# --------------------------------------------------------------------------- 7. limits


def _rss_mib(pid: int) -> float:
    with open(f"/proc/{pid}/status", encoding="ascii") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    raise AssertionError(f"no VmRSS for {pid}")


BIG_QUERY = """
import json, sys, zenoh
cfg = zenoh.Config()
for k, v in (("mode", "client"), ("connect/endpoints", [sys.argv[1]]),
             ("scouting/multicast/enabled", False)):
    cfg.insert_json5(k, json.dumps(v))
s = zenoh.open(cfg)
replies = list(s.get("tumble/r1/goal", payload=bytes(256 << 20), timeout=3.0))
print("replies", len(replies), flush=True)
s.close()
"""


def test_a_256_mib_query_leaves_serve_under_300_mib(stack, wait_for):
    proc = stack.serve()
    before = _rss_mib(proc.pid)
    sent = subprocess.run(
        [sys.executable, "-c", BIG_QUERY, stack.endpoint],
        cwd=str(REPO),
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert sent.returncode == 0, sent.stderr
    time.sleep(0.5)
    after = _rss_mib(proc.pid)
    print(f"\nFIGURE serve RSS {before:.0f} -> {after:.0f} MiB after a 256 MiB query")
    assert after < 300.0, (before, after)
    assert proc.popen.poll() is None
    # serve still answers
    raw = stack.link.query(stack.keys.cancel, P.CancelRequest(), timeout_s=5.0)
    assert P.decode(raw, P.CancelReply).error.code == "not_running"
