"""Fault injection over real sockets against a ``qpucm serve-sim`` subprocess.

Every case: the simulated robot moves, the fault is injected, and the robot stops (zero velocity,
a state that names the reason) within one watchdog period; the server process survives and its
log names the fault. Stop latencies are measured on the server's own clock (``State.stop_latency``:
from the last valid command, or the fault's arrival, to the integration tick that stopped the
robot). Set ``QPUCM_FAULT_TABLE=FILE`` to write the measured table (the README's).
"""

from __future__ import annotations

import os
import pathlib
import re
import signal
import socket
import struct
import subprocess
import time
from collections.abc import Iterator

import msgpack
import numpy as np
import pytest
from link_support import COMMAND, SLACK, Mover, ServerProcess, hello, session, wait_state

from qpucm.link import protocol as P
from qpucm.link.client import LinkClient, LinkError
from qpucm.link.server import SimServer

DT = 0.02  # the test client's control period [s]
WATCHDOG = 3 * DT  # the server's default: three control periods
TICK = 1e-3  # 1 kHz
MEASURED: list[tuple[str, str, float, float]] = []


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[ServerProcess]:
    srv = ServerProcess(tmp_path_factory.mktemp("link") / "serve-sim.log", "--state-rate", "500")
    yield srv
    assert srv.alive(), "the server survived every fault"
    assert srv.stop() == 0  # SIGTERM: a clean exit
    table = os.environ.get("QPUCM_FAULT_TABLE")
    if table:
        lines = ["| fault | stop reason | stop latency, server clock [ms] | injection to stop, test clock [ms] |"]
        lines += ["|---|---|---|---|"]
        lines += [f"| {f} | `{r}` | {1e3 * lat:.3g} | {1e3 * wall:.3g} |" for f, r, lat, wall in MEASURED]
        pathlib.Path(table).write_text("\n".join(lines) + "\n")


def _stopped_for_good(c: LinkClient, stop: P.State) -> None:
    """After ``stop``, the robot stays where it stopped with zero velocity."""
    later = wait_state(c, lambda s: s.seq > stop.seq + 5)
    assert later.stopped and not any(later.velocity)
    np.testing.assert_array_equal(later.pose, stop.pose)


def _check(fault: str, srv: ServerProcess, m: Mover, reason: str, bound: float) -> None:
    """The stop state names ``reason``, came within ``bound`` [s] on the server's clock (and
    within ``bound + SLACK`` of the injection on the test's clock); the log names the fault."""
    stop = m.state
    assert stop.stopped and stop.reason == reason and not any(stop.velocity)
    assert 0.0 <= stop.stop_latency <= bound, (fault, stop.stop_latency)
    wall = m.stop_seen - m.sent_at
    assert 0.0 < wall <= bound + SLACK, (fault, wall)
    assert f"STOP reason={reason}" in srv.log()
    assert srv.alive()
    MEASURED.append((fault, reason, stop.stop_latency, wall))


def test_dropped_commands_stop_the_robot_at_the_watchdog(server: ServerProcess) -> None:
    c = session(server.port, DT)
    m = Mover(c)
    moving = m.moving()
    stop = m.stopped("watchdog")  # no more commands: every one is dropped from here on
    _check("commands dropped", server, m, "watchdog", WATCHDOG + 1e-9)
    assert stop.pose != moving.pose  # it did move before
    _stopped_for_good(c, stop)
    c.close()


def test_a_command_delayed_past_the_watchdog_stops_the_robot_and_is_refused_as_stale(
    server: ServerProcess,
) -> None:
    c = session(server.port, DT)
    m = Mover(c, validity=5 * DT)  # the drive client's default deadline: 5 control periods
    m.moving()
    delayed_answer_to = m.state
    stop = m.stopped("watchdog")
    _check("command delayed past the watchdog", server, m, "watchdog", WATCHDOG + 1e-9)
    time.sleep(5 * DT)
    m.state = delayed_answer_to
    m.send()  # the late command, for the state it answered
    stale = m.stopped("stale")
    assert stale.pose == stop.pose  # refused: the robot did not move again
    assert "FAULT stale" in server.log()
    c.close()


@pytest.mark.parametrize(
    ("fault", "frame", "reason"),
    [
        ("garbage bytes (a frame of non-msgpack)", struct.pack("!I", 8) + b"\xc1" * 8, "malformed"),
        ("garbage bytes (no framing)", b"GET / HTTP/1.1\r\n\r\n", "oversized"),
        ("a map without a known type", P.encode(P.Stop()).replace(b"stop", b"stap"), "malformed"),
        ("oversized frame (16 MiB header)", struct.pack("!I", 16 << 20) + b"x" * 100, "oversized"),
    ],
)
def test_a_bad_frame_stops_the_robot_at_once_and_closes_the_link(
    server: ServerProcess, fault: str, frame: bytes, reason: str
) -> None:
    c = session(server.port, DT)
    m = Mover(c)
    m.moving()
    m.inject(frame)
    stop = m.stopped(reason)
    _check(fault, server, m, reason, TICK)
    assert any(e.code == reason for e in c.errors)
    with pytest.raises(ConnectionError):
        wait_state(c, lambda s: False, timeout=2.0)  # the server closed the link
    c.close()
    _robot_at_rest(server, stop)


def _robot_at_rest(server: ServerProcess, stop: P.State) -> None:
    """A new client finds the robot where it stopped, at rest, the reason still stated."""
    c = session(server.port, DT)
    s = wait_state(c, lambda s: True)
    assert s.stopped and not any(s.velocity) and s.reason == stop.reason
    np.testing.assert_allclose(s.pose, stop.pose, atol=1e-15)
    c.close()


def test_a_truncated_frame_stops_the_robot(server: ServerProcess) -> None:
    c = session(server.port, DT)
    m = Mover(c)
    m.moving()
    whole = P.encode(P.Command(m.seq + 1, m.state.seq, Mover.V, m.state.t + 10))
    m.inject(whole[: len(whole) // 2])
    assert c.sock is not None
    c.sock.shutdown(socket.SHUT_WR)  # the frame will never be completed
    m.stopped("truncated")
    _check("truncated frame (connection closed mid-frame)", server, m, "truncated", TICK)
    c.close()
    # a frame that stalls half-way is a silent link: the watchdog stops the robot
    c = session(server.port, DT)
    m = Mover(c)
    m.moving()
    m.sent_at = time.monotonic()  # the last valid command was just seen applied
    c.send_raw(whole[: len(whole) // 2])
    m.stopped("watchdog")
    _check("truncated frame (rest never sent)", server, m, "watchdog", WATCHDOG + 1e-9)
    c.close()


@pytest.mark.parametrize(
    ("fault", "velocity", "reason"),
    [
        ("NaN in a command", (np.nan, 0.0, 0.0, 0.0, 0.0, 0.0), "nonfinite"),
        ("inf in a command", (0.0, 0.0, 0.0, 0.0, np.inf, 0.0), "nonfinite"),
        ("command beyond the velocity limit (1 m/s)", (1.0, 0.0, 0.0, 0.0, 0.0, 0.0), "over_limit"),
        ("command of the wrong size", (0.0,) * 7, "bad_command"),
    ],
)
def test_an_invalid_command_stops_the_robot_and_the_link_stays(
    server: ServerProcess, fault: str, velocity: tuple[float, ...], reason: str
) -> None:
    c = session(server.port, DT)
    m = Mover(c)
    m.moving()
    m.send(velocity)
    stop = m.stopped(reason)
    _check(fault, server, m, reason, TICK)
    _stopped_for_good(c, stop)
    assert m.moving().pose != stop.pose  # the link is still usable: a valid command moves it again
    c.close()


def test_a_stale_deadline_or_a_replayed_sequence_stops_the_robot(server: ServerProcess) -> None:
    c = session(server.port, DT)
    m = Mover(c)
    m.moving()
    m.send(deadline=m.state.t - 0.001)
    m.stopped("stale")
    _check("command past its deadline", server, m, "stale", TICK)
    m.moving()
    m.seq -= 1  # the same sequence number again: a replay
    m.send()
    m.stopped("bad_command")
    _check("replayed command (old sequence)", server, m, "bad_command", TICK)
    c.close()


def test_a_version_mismatch_is_refused(server: ServerProcess) -> None:
    s = socket.create_connection(("127.0.0.1", server.port), timeout=5)
    reader = P.FrameReader()
    first = P.decode(reader.feed(s.recv(65536))[0])
    assert isinstance(first, P.Hello) and first.version == P.VERSION
    body = msgpack.packb({"type": "hello", "version": 99, "role": "client", "robot": "none", "dt": DT})
    s.sendall(struct.pack("!I", len(body)) + body)
    msgs: list[bytes] = []
    while not msgs or all(b"error" not in p for p in msgs):
        data = s.recv(65536)
        assert data, "an error before the close"
        msgs += reader.feed(data)
    err = [P.decode(p) for p in msgs if b"error" in p][0]
    assert isinstance(err, P.Error) and err.code == "version"
    s.close()
    assert "FAULT version" in server.log() and server.alive()


def test_a_controller_for_another_robot_is_refused(server: ServerProcess) -> None:
    c = session(server.port, DT, robot="hexapod", start=(0.0,) * 6)
    with pytest.raises(ConnectionError):
        wait_state(c, lambda s: False)
    assert [e.code for e in c.errors] == ["robot"]
    c.close()
    assert "FAULT robot" in server.log() and server.alive()


def test_a_second_client_is_refused_and_the_first_keeps_control(server: ServerProcess) -> None:
    c = session(server.port, DT)
    m = Mover(c)
    m.moving()
    other = LinkClient("127.0.0.1", server.port, hello(DT))
    with pytest.raises(LinkError, match="busy"):
        other.connect()
    assert "FAULT busy" in server.log()
    assert not m.moving().stopped  # the refused client never had any say
    m.stopped("watchdog")
    _check("second client (refused; then the first goes silent)", server, m, "watchdog", WATCHDOG + 1e-9)
    c.close()


def test_the_controller_killed_mid_run_stops_the_robot(tmp_path: pathlib.Path) -> None:
    # a watchdog of 1 s and long deadlines keep the robot moving through scheduling hiccups on a loaded
    # machine, so that it is moving when the controller dies, and the stop seen is the disconnect's, not the watchdog's
    server = ServerProcess(tmp_path / "serve.log", "--watchdog", "1.0")
    args = ["drive", "paper-rcm-helix", "--port", str(server.port), "--deadline-periods", "100", "--out", str(tmp_path)]
    drive = subprocess.Popen([*COMMAND, *args], stderr=subprocess.DEVNULL, stdout=subprocess.DEVNULL)
    watcher = None
    try:
        end = time.monotonic() + 60
        while time.monotonic() < end and "first command" not in server.log():
            time.sleep(0.05)
        time.sleep(1.0)  # in the run
        killed_at = time.monotonic()
        drive.send_signal(signal.SIGKILL)
        drive.wait(10)
        end = time.monotonic() + 5
        while "STOP reason=disconnected" not in server.log() and time.monotonic() < end:
            time.sleep(0.01)
        line = server.log().split("STOP reason=disconnected")[1].splitlines()[0]
        assert "moving=yes" in line  # it was moving when the controller died
        stopped_at = float(line.split("mono=")[1].split(":")[0])  # the server's CLOCK_MONOTONIC
        latency = 1e-3 * float(line.split("latency_ms=")[1].split()[0])  # from the EOF's arrival
        MEASURED.append(
            (
                "controller killed mid-run (SIGKILL; this server's watchdog 1 s)",
                "disconnected",
                latency,
                stopped_at - killed_at,
            )
        )
        assert stopped_at - killed_at <= WATCHDOG + SLACK  # far below the 1 s watchdog: the disconnect stopped it
        assert server.alive()
        watcher = session(server.port, DT)
        s = wait_state(watcher, lambda s: True)
        assert s.stopped and s.reason == "disconnected" and not any(s.velocity)
    finally:
        drive.kill()
        drive.wait()
        if watcher is not None:
            watcher.close()
        server.stop()


def test_the_controller_reconnects_to_a_restarted_server_without_replaying(tmp_path: pathlib.Path) -> None:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    first = ServerProcess(tmp_path / "first.log", port=port)
    drive = subprocess.Popen(
        [*COMMAND, "drive", "paper-rcm-helix", "--port", str(port), "--duration", "4", "--out", str(tmp_path / "o")]
        + ["--deadline-periods", "50"],
        stderr=open(tmp_path / "drive.log", "w"),  # noqa: SIM115
        stdout=subprocess.DEVNULL,
    )
    second = None
    try:
        end = time.monotonic() + 60
        while time.monotonic() < end and "first command" not in first.log():
            time.sleep(0.05)
        time.sleep(0.5)
        first.proc.kill()  # the server dies under a connected, commanding controller
        first.stop()
        second = ServerProcess(tmp_path / "second.log", port=port)
        code = drive.wait(60)
        log = second.log()
        assert code == 1, (tmp_path / "drive.log").read_text()  # a 4 s run does not reach the end: exit 1
        assert "link lost" in (tmp_path / "drive.log").read_text()
        assert "hello ok" in log and "FAULT bad_command" not in log
        first_command = re.search(r"answers state (\d+); states of this connection start at (\d+)", log)
        assert first_command is not None  # it commanded the new server ...
        assert int(first_command.group(1)) >= int(first_command.group(2))  # ... from one of its own states
        assert second.alive()
    finally:
        drive.kill()
        drive.wait()
        first.stop()
        if second is not None:
            second.stop()


def test_the_hello_hmac_is_checked_when_a_secret_is_set() -> None:
    import threading

    srv = SimServer("none", secret=b"s3cret")
    thread = threading.Thread(target=srv.serve_forever, daemon=True)
    thread.start()
    port = srv.address[1]
    try:
        with pytest.raises(LinkError, match="auth"):  # the client has no secret
            session(port, DT)
        _until_gone(srv)
        wrong = session(port, DT, secret=b"wrong")
        with pytest.raises(ConnectionError):
            wait_state(wrong, lambda s: False)
        assert [e.code for e in wrong.errors] == ["auth"]
        wrong.close()
        assert srv.faults.get("auth") == 1
        _until_gone(srv)
        good = session(port, DT, secret=b"s3cret")
        assert Mover(good).moving().stopped is False
        good.close()
    finally:
        srv.stop_serving()
        thread.join(5)
        srv.close()


def _until_gone(srv: SimServer, timeout: float = 5.0) -> None:
    """Wait until the server has seen the last client go (else the next one would be refused as busy)."""
    end = time.monotonic() + timeout
    while srv.controller is not None and time.monotonic() < end:
        time.sleep(0.01)
    assert srv.controller is None
