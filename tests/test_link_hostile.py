"""The robot link under hostile clients, over real sockets (issue 15, items 1-4).

Who may hold the controller slot, what a refused hello may change (nothing), what a client can
write into the server's log, and the protocol's corner cases (sequence numbers, non-finite
deadlines, ints for reals, long stop reasons, an internal error). Set ``QPUCM_HOSTILE_TABLE=FILE``
to write the measured table (docs/link.md's "hostile cases tried").
"""

from __future__ import annotations

import math
import os
import pathlib
import re
import socket
import time
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import pinocchio as pin
import pytest
from link_support import SLACK, Mover, RawPeer, ServerProcess, ThreadServer, hello, session, wait_state

from qpucm.link import protocol as P
from qpucm.link.client import LinkClient, LinkError

DT = 0.02  # the test client's control period [s]
SECRET = b"hostile-test-secret"
HELLO_DEADLINE = 1.0  # [s] the server's default
MEASURED: list[tuple[str, str, str]] = []  # (case, outcome, measured)


@pytest.fixture(scope="module", autouse=True)
def _table() -> Iterator[None]:
    yield
    path = os.environ.get("QPUCM_HOSTILE_TABLE")
    if path:
        lines = ["| hostile case | outcome | measured |", "|---|---|---|"]
        lines += [f"| {case} | {outcome} | {measured} |" for case, outcome, measured in MEASURED]
        pathlib.Path(path).write_text("\n".join(lines) + "\n")


def _silent(port: int) -> RawPeer:
    """A connection that reads the server's hello and never answers."""
    peer = RawPeer(port)
    first = peer.next()
    assert first is not None and first["type"] in ("hello", "error")
    return peer


def _connect(port: int, secret: bytes | None = SECRET, timeout: float = 5.0, **fields: object) -> LinkClient:
    """A test client connected (hello accepted: a state received), without retrying on ``busy``."""
    c = LinkClient("127.0.0.1", port, hello(DT, **fields), secret=secret)
    c.connect()
    first = c.latest_state(timeout)
    c._pending.insert(0, first)  # left for the test to read (lock-step sends no other)
    return c


# -- item 1: who gets the controller slot ----------------------------------------------------------


@pytest.mark.parametrize("n_silent", [3, 20])
def test_silent_connections_do_not_lock_out_the_controller(n_silent: int) -> None:
    with ThreadServer(secret=SECRET) as srv:
        silent = [_silent(srv.port) for _ in range(n_silent)]
        # each has the server's hello: the server has accepted them all
        t0 = time.monotonic()
        c = _connect(srv.port)  # main: LinkError busy, as long as the silent ones reconnect
        took = time.monotonic() - t0
        assert srv.server.controller is not None and Mover(c).moving().stopped is False
        assert took < SLACK, took
        outcome = "the legitimate client gets in at once" + (
            ""
            if n_silent <= srv.server.max_pending
            else f"; the oldest beyond {srv.server.max_pending} pending get `busy`"
        )
        MEASURED.append(
            (f"{n_silent} silent connections, then the controller (secret set)", outcome, f"in {1e3 * took:.1f} ms")
        )
        c.close()
        for s in silent:
            s.close()


def test_a_silent_connection_is_closed_at_its_hello_deadline_without_touching_the_robot() -> None:
    with ThreadServer(secret=SECRET) as srv:  # the default deadline, 1 s
        t0 = time.monotonic()
        peer = _silent(srv.port)
        msgs = peer.until_closed(timeout=HELLO_DEADLINE + 2)
        took = time.monotonic() - t0
        assert HELLO_DEADLINE <= took <= HELLO_DEADLINE + SLACK  # main: 2 s
        assert [m["code"] for m in msgs] == ["no_hello"]
        log = srv.log()
        line = next(x for x in log.splitlines() if "FAULT no_hello" in x)
        assert "no valid hello within 1 s of connecting" in line
        assert "STOP" not in log and "latency_ms" not in log  # main: "STOP reason=unexpected latency_ms=59760"
        MEASURED.append(
            (
                "a connection that never sends its hello",
                "`error` `no_hello`, closed; no stop",
                f"closed after {took:.2f} s (deadline 1 s)",
            )
        )


def test_a_pending_connection_can_neither_stop_nor_take_over_the_robot() -> None:
    with ThreadServer(secret=SECRET, watchdog=5.0) as srv:  # no watchdog stop on a loaded machine either
        early = _silent(srv.port)  # connected first (main: it holds the slot, the controller gets busy)
        c = _connect(srv.port)
        m = Mover(c)
        m.moving()
        early.sock.sendall(b"\x00\x00\x00\x08" + b"\xc1" * 8)  # garbage from the unauthenticated one
        assert [x["code"] for x in early.until_closed()] == ["malformed"]
        still = m.moving()  # the controller was not stopped: no stop in between
        assert not still.stopped and srv.server.faults.get("malformed") == 1
        assert "STOP" not in srv.log()
        MEASURED.append(
            (
                "garbage from a connection pending its hello while a controller drives",
                "that connection closed (`malformed`); the robot keeps moving",
                "0 stops",
            )
        )
        c.close()


def test_an_idle_controller_is_dropped_and_the_next_one_gets_in() -> None:
    with ThreadServer(secret=SECRET) as srv:
        idle = _connect(srv.port)
        Mover(idle).moving()  # one command, then nothing
        t0 = time.monotonic()
        end = t0 + 5.0
        while True:  # a legitimate controller retrying, as drive does
            try:
                c = _connect(srv.port)
                break
            except LinkError as exc:
                assert exc.code == "busy" and time.monotonic() < end, exc  # main: busy for as long as it idles
                time.sleep(0.02)
        took = time.monotonic() - t0
        limit = srv.server.idle_timeout
        assert limit == 1.0 and limit - 0.1 <= took <= limit + SLACK, took
        assert any(e.code == "idle" for e in idle.errors) or "idle" in [
            m.code for m in idle.receive(0.5) if isinstance(m, P.Error)
        ]
        assert wait_state(c, lambda s: True).reason == "idle"
        MEASURED.append(
            (
                "an authenticated controller that stops sending commands",
                "`error` `idle`, dropped; the next controller gets in",
                f"after {took:.2f} s (limit 1 s: 5 watchdog periods, at least 1 s)",
            )
        )
        c.close()
        idle.close()


# -- item 2: a refused hello changes nothing -------------------------------------------------------

PANDA_Q = (0.1, -0.6, 0.1, -2.2, 0.1, 1.7, 0.9)  # within the joint limits, away from q_nominal
MOVED_BASE = (1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)  # the base 1 m away
NAN = float("nan")
INF = float("inf")


def _good_hello() -> dict[str, Any]:
    return {"type": "hello", "version": P.VERSION, "role": "client", "robot": "panda", "dt": DT}


def _set(**changes: Any) -> Callable[[dict[str, Any]], None]:
    def apply(d: dict[str, Any]) -> None:
        for k, v in changes.items():
            if v is _DROP:
                d.pop(k, None)
            else:
                d[k] = v

    return apply


_DROP = object()
REFUSED: list[tuple[str, Callable[[dict[str, Any]], None], str]] = [
    ("version 1 (the old protocol)", _set(version=1), "version"),
    ("version missing", _set(version=_DROP), "version"),
    ("role 'server'", _set(role="server"), "malformed"),
    ("role 'robot'", _set(role="robot"), "malformed"),
    ("role missing", _set(role=_DROP), "malformed"),
    ("robot 'none' (the server is a panda)", _set(robot="none"), "robot"),
    ("robot with a newline", _set(robot="panda\nFAULT forged"), "robot"),
    ("robot missing", _set(robot=_DROP), "malformed"),
    ("dt 0", _set(dt=0.0), "malformed"),
    ("dt -0.01", _set(dt=-0.01), "malformed"),
    ("dt 1.5 s", _set(dt=1.5), "malformed"),
    ("dt NaN", _set(dt=NAN), "malformed"),
    ("dt inf", _set(dt=INF), "malformed"),
    ("dt missing", _set(dt=_DROP), "malformed"),
    ("dt a string", _set(dt="0.02"), "malformed"),
    ("dt a bool", _set(dt=True), "malformed"),
    ("start with a NaN", _set(start=[*PANDA_Q[:6], NAN]), "malformed"),
    ("start with an inf", _set(start=[INF, *PANDA_Q[1:]]), "malformed"),
    ("start of 6 joints", _set(start=list(PANDA_Q[:6])), "malformed"),
    ("start of 65 numbers", _set(start=[0.0] * 65), "malformed"),
    ("start not a list", _set(start=0.1), "malformed"),
    ("start of strings", _set(start=["0"] * 7), "malformed"),
    ("base 1 m away and start with a NaN (issue 15)", _set(base=list(MOVED_BASE), start=[NAN] * 7), "malformed"),
    ("base 1 m away and robot 'none'", _set(base=list(MOVED_BASE), start=list(PANDA_Q), robot="none"), "robot"),
    ("base 1 m away and dt 0", _set(base=list(MOVED_BASE), start=list(PANDA_Q), dt=0.0), "malformed"),
    ("base with a NaN", _set(base=[*MOVED_BASE[:11], NAN], start=list(PANDA_Q)), "malformed"),
    ("base of 11 numbers", _set(base=list(MOVED_BASE[:11]), start=list(PANDA_Q)), "malformed"),
    ("base not a rotation", _set(base=[1.0] * 12, start=list(PANDA_Q)), "malformed"),
    ("base a mirror (det -1)", _set(base=[0, 0, 0, -1, 0, 0, 0, 1, 0, 0, 0, 1], start=list(PANDA_Q)), "malformed"),
    ("auth missing", _set(base=list(MOVED_BASE), start=list(PANDA_Q), auth=_DROP), "auth"),
    ("auth wrong", _set(base=list(MOVED_BASE), start=list(PANDA_Q), auth=b"\x00" * 32), "auth"),
    ("auth empty", _set(base=list(MOVED_BASE), start=list(PANDA_Q), auth=b""), "auth"),
    ("auth a string", _set(auth="x" * 32), "malformed"),
    ("nonce (a server's field)", _set(nonce=b"\x00" * 16), "malformed"),
    ("lockstep (a server's field)", _set(lockstep=False), "malformed"),
    ("rate (a server's field)", _set(rate=1000.0), "malformed"),
    ("auth_required (a server's field)", _set(auth_required=False), "malformed"),
    ("an unknown field", _set(extra=1), "malformed"),
    ("a state instead of a hello", _set(type="state"), "malformed"),
    ("a command instead of a hello", lambda d: d.clear() or d.update(_command_map(1, 1, [0.0] * 7, 1e9)), "unexpected"),
]


def _command_map(seq: int, state_seq: int, velocity: list[Any], deadline: Any) -> dict[str, Any]:
    return {"type": "command", "seq": seq, "state_seq": state_seq, "velocity": velocity, "deadline": deadline}


def _sign(d: dict[str, Any], nonce: bytes) -> None:
    """Give ``d`` the HMAC a client with the secret would compute for its values (if they have one)."""
    try:
        h = P.Hello(d["version"], d["role"], d["robot"], dt=float(d["dt"]))
        h = P.Hello(h.version, h.role, h.robot, dt=h.dt, start=tuple(d.get("start", ())), base=tuple(d.get("base", ())))
        d["auth"] = P.auth_tag(SECRET, nonce, h)
    except (KeyError, TypeError, ValueError):
        d["auth"] = b"\x00" * 32  # refused for its types before its HMAC is looked at


@pytest.fixture(scope="module")
def panda() -> Iterator[tuple[ThreadServer, P.State]]:
    """A fresh Panda server with a secret (its first controller's start would set the robot) and
    the state an observer (a hello without start) sees there."""
    with ThreadServer("panda", secret=SECRET) as srv:
        _observe(srv)  # the observer's own leaving sets the reason "disconnected"
        yield srv, _observe(srv)


def _observe(srv: ThreadServer) -> P.State:
    c = _connect(srv.port, robot=srv.server.sim.name, start=())
    s = wait_state(c, lambda s: True)
    c.close()
    srv.until(lambda: srv.server.controller is None)
    return s


@pytest.mark.parametrize(("case", "mutate", "code"), REFUSED, ids=[c[0] for c in REFUSED])
def test_a_refused_hello_changes_nothing(
    panda: tuple[ThreadServer, P.State], case: str, mutate: Callable[[dict[str, Any]], None], code: str
) -> None:
    srv, before = panda
    sim = srv.server.sim
    peer = RawPeer(srv.port)
    first = peer.next()
    assert first is not None and first["type"] == "hello" and first["auth_required"] is True
    d = _good_hello()
    d["start"], d["base"] = list(PANDA_Q), list(MOVED_BASE)
    mutate(d)
    if "auth" not in d and case != "auth missing" and d.get("type") == "hello":
        _sign(d, first["nonce"])
    peer.send_map(d)
    msgs = peer.until_closed()
    peer.close()
    assert [m["code"] for m in msgs if m["type"] == "error"] == [code], msgs
    assert not [m for m in msgs if m["type"] == "state"]  # a refused connection never sees a state
    assert "\n" not in msgs[-1].get("text", "")
    # the server's state is unchanged ...
    assert sim.robot is not None and np.array_equal(sim.robot.base.homogeneous, np.eye(4))  # main: 1 m away
    assert not sim.initialised and srv.server.controller is None
    # ... and the next good client sees the original state
    after = _observe(srv)
    assert after.pose == before.pose and after.q == before.q
    assert (after.stopped, after.reason, after.velocity) == (before.stopped, before.reason, before.velocity)


def test_every_refused_hello_field_case_is_recorded() -> None:
    MEASURED.append(
        (
            f"refused hellos: each field bad in turn, {len(REFUSED)} cases (`test_a_refused_hello_changes_nothing`)",
            "each refused with its code; nothing changes: base, pose, q, stop reason, and the next client's view",
            f"{len(REFUSED)}/{len(REFUSED)}",
        )
    )


def test_a_valid_hello_still_places_the_base_and_the_start() -> None:
    with ThreadServer("panda") as srv:
        c = _connect(srv.port, secret=None, robot="panda", start=PANDA_Q, base=MOVED_BASE)
        s = wait_state(c, lambda s: True)
        c.close()
    np.testing.assert_allclose(s.q, PANDA_Q)
    base = pin.SE3(np.eye(3), np.array(MOVED_BASE[:3]))
    assert srv.server.sim.robot is not None and srv.server.sim.robot.base.isApprox(base)


def test_a_refused_hello_does_not_reset_a_lockstep_run() -> None:
    with ThreadServer(lockstep=True) as srv:
        c = _connect(srv.port, secret=None)
        m = Mover(c)
        moved = m.moving()
        c.close()
        srv.until(lambda: srv.server.controller is None)
        bad = LinkClient("127.0.0.1", srv.port, hello(DT, start=(1.0,) * 12))  # not a pose
        bad.connect()
        with pytest.raises(ConnectionError):
            wait_state(bad, lambda s: False)
        assert [e.code for e in bad.errors] == ["malformed"] and "hello.start" in bad.errors[0].text
        bad.close()
        srv.until(lambda: srv.server.pending == 0)
        after = _connect(srv.port, secret=None, start=())
        assert wait_state(after, lambda s: True).pose == moved.pose
        after.close()


# -- item 3: the log ----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def logged(tmp_path_factory: pytest.TempPathFactory) -> Iterator[ServerProcess]:
    srv = ServerProcess(tmp_path_factory.mktemp("hostile") / "serve-sim.log")
    yield srv
    assert srv.alive() and srv.stop() == 0


FORGED = "2099-01-01 00:00:00,000 qpucm.serve-sim WARNING FAULT forged"


def _no_forged_line(log: str) -> None:
    assert not [line for line in log.splitlines() if line.startswith("2099") or "\x1b" in line or "\r" in line]


def test_a_stop_reason_cannot_forge_log_lines(logged: ServerProcess) -> None:
    c = session(logged.port, DT)
    m = Mover(c)
    m.moving()
    c.send(P.Stop(f"bye\n{FORGED}\r\x1b[2J"))
    m.stopped("client_stop")
    c.send(P.Stop("x" * 60000))  # near the frame limit: still a stop, its reason cut in the log
    m.stopped("client_stop")
    c.close()
    end = time.monotonic() + 5
    while "x" * 256 not in logged.log() and time.monotonic() < end:
        time.sleep(0.01)
    log = logged.log()
    _no_forged_line(log)
    assert "bye\\n2099-01-01" in log and "\\r\\x1b[2J" in log
    long_line = next(line for line in log.splitlines() if "x" * 256 in line)
    assert len(long_line) < 600 and "more characters" in long_line
    MEASURED.append(
        (
            "a stop reason with a newline, CR and an ANSI escape",
            "escaped (`\\n`, `\\r`, `\\x1b`) on one log line",
            "0 forged lines",
        )
    )
    MEASURED.append(
        (
            "a stop reason of 60,000 characters",
            "the robot stops; the reason cut to 256 characters in the log",
            f"log line of {len(long_line)} characters",
        )
    )


def test_text_in_a_refused_hello_cannot_forge_log_lines(logged: ServerProcess) -> None:
    peer = _silent(logged.port)
    peer.send_map({"type": "hello", "version": P.VERSION, "role": "client", "robot": f"x\n{FORGED}", "dt": DT})
    assert [m["code"] for m in peer.until_closed()] == ["robot"]
    peer = _silent(logged.port)
    peer.send_map(
        {"type": "hello", f"\n{FORGED}": 1, "version": P.VERSION, "role": "client", "robot": "none", "dt": DT}
    )
    assert [m["code"] for m in peer.until_closed()] == ["malformed"]
    peer = _silent(logged.port)
    peer.send_map({"type": "hello", "version": f"\n{FORGED}" * 1000, "role": "client"})
    assert [m["code"] for m in peer.until_closed()] == ["version"]
    time.sleep(0.1)
    log = logged.log()
    _no_forged_line(log)
    assert max(len(line) for line in log.splitlines()) < 700


def _log_lines(log: str, kind: str) -> int:
    """How many faults of ``kind`` the log accounts for: its lines plus the counts of 'repeated' lines."""
    total = 0
    for line in log.splitlines():
        if kind not in line:
            continue
        m = re.search(r"repeated (\d+) times?", line)
        total += int(m.group(1)) if m else 1
    return total


def test_a_flood_of_replayed_commands_grows_the_log_by_a_bounded_amount() -> None:
    n = 20000
    # its log in the format of serve-sim's; an idle limit beyond the test's own pauses (on a busy machine the drain
    # of the replies after the flood took over the default 1 s without a command, and the server dropped the link)
    with ThreadServer(idle_timeout=30.0) as srv:
        c = _connect(srv.port, secret=None)
        m = Mover(c, validity=60.0)
        m.moving()
        size0 = len(srv.log().encode())
        replay = P.encode(P.Command(m.seq, m.state.seq, Mover.V, m.state.t + 60.0))
        t0 = time.monotonic()
        for _ in range(n // 500):
            c.send_raw(replay * 500)
            c.receive(0.0)
        srv.until(lambda: srv.server.faults.get("bad_command", 0) == n, timeout=60)
        took = time.monotonic() - t0
        while (ctrl := srv.server._client) is not None and ctrl.outbuf:
            c.receive(0.01)
        m.moving()  # the link still works
        c.close()
    log = srv.log()  # the server has stopped: it logged the counts it still held
    grown = len(log.encode()) - size0
    assert _log_lines(log, "FAULT bad_command") == n  # every replay is accounted for ...
    assert _log_lines(log, "STOP reason=bad_command") == n
    assert grown < 20_000, grown  # ... in a few lines (main: 5.7 MB)
    MEASURED.append(
        (
            f"{n:,} replayed commands (the same seq)",
            "each one refused (`bad_command`); logged once per second with a count",
            f"log grew by {grown / 1e3:.1f} kB in {took:.2f} s",
        )
    )


def test_a_client_that_floods_and_never_reads_cannot_grow_the_servers_memory() -> None:
    from qpucm.link.server import _MAX_OUTBUF

    with ThreadServer() as srv:
        sock = socket.socket()
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)  # a small window, and it never reads
        sock.connect(("127.0.0.1", srv.port))
        sock.sendall(P.encode(hello(DT)))
        replay = P.encode(P.Command(1, 1, Mover.V, 1e9))
        worst = 0
        for _ in range(40):
            sock.sendall(replay * 500)
            if srv.server._client is not None:
                worst = max(worst, len(srv.server._client.outbuf))
        srv.until(lambda: srv.server.faults.get("bad_command", 0) >= 40 * 500 - 1, timeout=30)
        assert srv.server._client is not None
        worst = max(worst, len(srv.server._client.outbuf))
        assert worst <= _MAX_OUTBUF + P.MAX_FRAME, worst  # main: every error queued (1.1 MB here)
        sock.close()
    MEASURED.append(
        (
            "20,000 replayed commands from a client that never reads",
            "messages to it dropped beyond 256 kB",
            f"largest send queue {worst / 1e3:.0f} kB",
        )
    )


# -- item 4: the protocol's corner cases -------------------------------------------------------------


@pytest.fixture(scope="module")
def plain() -> Iterator[ThreadServer]:
    with ThreadServer() as srv:
        yield srv


def _fresh(srv: ThreadServer) -> tuple[LinkClient, Mover]:
    srv.until(lambda: srv.server.controller is None)
    c = _connect(srv.port, secret=None)
    return c, Mover(c)


def test_the_servers_hello_carries_exactly_the_servers_fields(plain: ThreadServer) -> None:
    peer = RawPeer(plain.port)
    first = peer.next()
    peer.close()
    assert first is not None
    assert set(first) == {"type", "version", "role", "robot", "nonce", "lockstep", "rate", "auth_required"}
    assert first["version"] == 2 and len(first["nonce"]) == 16


def test_the_first_state_of_a_fresh_server(plain: ThreadServer) -> None:
    with ThreadServer() as srv:
        c = _connect(srv.port, secret=None, start=())
        s = wait_state(c, lambda s: True)
        c.close()
    assert s.seq >= 1 and s.stopped and s.reason == "" and s.stop_latency == 0.0 and s.command_seq == -1
    assert s.velocity == (0.0,) * 6 and s.q == () and s.pose == P.pose_to_wire(pin.SE3.Identity())


@pytest.mark.parametrize(
    ("seq", "reason"),
    [(0, "bad_command"), (-1, "bad_command"), (2**63, "bad_command"), (2**64 - 1, "bad_command"), (2**63 - 1, None)],
)
def test_command_sequence_numbers_are_1_to_2_63_minus_1(plain: ThreadServer, seq: int, reason: str | None) -> None:
    c, m = _fresh(plain)
    m.seq = seq - 1
    cmd = m.send()
    if reason is None:
        s = wait_state(c, lambda s: s.command_seq == cmd.seq and not s.stopped)
        m.send()  # nothing is newer than 2^63-1: the controller must reconnect
        m.stopped("bad_command")
        assert s.command_seq == P.SEQ_MAX
    else:
        m.stopped(reason)
        assert "1 .. 2^63-1" in c.errors[-1].text
    c.close()
    outcome = (
        "accepted; the next command is a replay (`bad_command`): reconnect" if reason is None else f"`{reason}` stop"
    )
    name = {2**63 - 1: "2^63-1", 2**63: "2^63", 2**64 - 1: "2^64-1"}.get(seq, str(seq))
    MEASURED.append((f"command seq {name}", outcome, "asserted"))


@pytest.mark.parametrize("deadline", [NAN, INF, -INF])
def test_a_non_finite_deadline_is_refused(plain: ThreadServer, deadline: float) -> None:
    c, m = _fresh(plain)
    m.moving()
    m.send(deadline=deadline)  # main: inf was a command valid for ever (the watchdog aside)
    stop = m.stopped("nonfinite")
    assert "command.deadline" in c.errors[-1].text and not any(stop.velocity)
    c.close()
    MEASURED.append((f"command deadline {deadline}", "`nonfinite` stop, the link stays", "asserted"))


def test_ints_are_accepted_where_reals_are_specified(plain: ThreadServer) -> None:
    c, m = _fresh(plain)
    s = m.state
    raw = {"type": "command", "seq": 1, "state_seq": s.seq, "velocity": [0, 0, 0, 0, 0, 0], "deadline": int(s.t) + 60}
    body = __import__("msgpack").packb(raw)
    c.send_raw(len(body).to_bytes(4, "big") + body)
    applied = wait_state(c, lambda x: x.command_seq == 1)
    assert not applied.stopped
    c.close()
    MEASURED.append(
        ("ints for reals (velocity, deadline; dt and start in the conformance test)", "accepted as float64", "asserted")
    )


def test_a_stop_of_any_reason_length_is_honoured(plain: ThreadServer) -> None:
    c, m = _fresh(plain)
    m.moving()
    c.send(P.Stop("y" * 60000))
    stop = m.stopped("client_stop")
    assert not any(stop.velocity) and not c.errors
    c.close()


def test_an_internal_error_stops_the_robot_and_drops_only_the_controller() -> None:
    with ThreadServer() as srv:
        c = _connect(srv.port, secret=None)
        m = Mover(c)
        m.moving()
        real = srv.server.sim.integrate

        def broken(v: np.ndarray, h: float) -> None:
            srv.server.sim.integrate = real  # once
            raise RuntimeError("a bug")

        srv.server.sim.integrate = broken  # type: ignore[method-assign]
        with pytest.raises(ConnectionError):
            wait_state(c, lambda s: False)
        assert [e.code for e in c.errors] == ["internal"]
        c.close()
        srv.until(lambda: srv.server.controller is None)
        after = _connect(srv.port, secret=None)
        s = wait_state(after, lambda s: True)
        assert s.stopped and s.reason == "internal"
        assert Mover(after).moving().stopped is False  # and the server goes on
        after.close()
        assert "Traceback" in srv.log() and "RuntimeError: a bug" in srv.log()
    MEASURED.append(
        (
            "a bug in the server (an exception while integrating)",
            "`error` `internal` to the controller, dropped; the robot stops; the server goes on",
            "next client sees reason `internal`",
        )
    )


def test_hostile_timing_constants_are_sane() -> None:
    from qpucm.link.server import SimServer

    for bad in ({"hello_timeout": 0.0}, {"hello_timeout": math.nan}, {"max_pending": 0}, {"idle_timeout": -1.0}):
        with pytest.raises(Exception, match=next(iter(bad))):
            SimServer(**bad)  # type: ignore[arg-type]
