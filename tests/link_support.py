"""Helpers of the link tests: a ``qpucm serve-sim`` subprocess and a protocol-level test client."""

from __future__ import annotations

import io
import logging
import pathlib
import re
import socket
import struct
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from typing import Any

import msgpack
import pinocchio as pin

from qpucm.link import protocol as P
from qpucm.link.client import LinkClient, LinkError
from qpucm.link.server import SimServer

# the console script installed beside this interpreter (pip install -e .), else the module
_SCRIPT = pathlib.Path(sys.executable).with_name("qpucm")
COMMAND = [str(_SCRIPT)] if _SCRIPT.is_file() else [sys.executable, "-m", "qpucm"]

#: Scheduling slack [s] allowed on top of a stated bound for what is measured on a wall clock
#: across processes (two shared cores): generous, but far below the faults' own time scales.
SLACK = 0.5


class ServerProcess:
    """``qpucm serve-sim ARGS --port 0`` in a subprocess, its log (stderr) in a file."""

    def __init__(self, log: pathlib.Path, *args: str, port: int = 0) -> None:
        self.log_path = log
        self._log = open(log, "w", encoding="utf-8")  # noqa: SIM115 - closed in stop()
        self.proc = subprocess.Popen([*COMMAND, "serve-sim", "--port", str(port), *args], stderr=self._log)
        end = time.monotonic() + 60
        while time.monotonic() < end:
            m = re.search(r"listening on 127\.0\.0\.1:(\d+)", self.log())
            if m:
                self.port = int(m.group(1))
                return
            if self.proc.poll() is not None:
                raise RuntimeError("serve-sim exited: " + self.log())
            time.sleep(0.05)
        raise RuntimeError("serve-sim did not start: " + self.log())

    def log(self) -> str:
        return self.log_path.read_text(encoding="utf-8")

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stop(self) -> int:
        self.proc.terminate()
        try:
            code = self.proc.wait(10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            code = self.proc.wait(10)
        self._log.close()
        return code


START = pin.SE3.Identity()


def hello(dt: float = 0.01, robot: str = "none", **fields: object) -> P.Hello:
    """A client's hello (start: the identity pose, without a robot)."""
    base: dict[str, object] = {"dt": dt, "start": P.pose_to_wire(START)}
    base.update(fields)
    return P.Hello(P.VERSION, "client", robot, **base)  # type: ignore[arg-type]


def session(port: int, dt: float = 0.01, secret: bytes | None = None, **fields: object) -> LinkClient:
    """A connected test client (hello sent); its first state is waiting in its buffer."""
    c = LinkClient("127.0.0.1", port, hello(dt, **fields), secret=secret)
    end = time.monotonic() + 5.0
    while True:
        try:
            c.connect()
            return c
        except LinkError as exc:  # the previous test's client may not be gone yet
            if exc.code != "busy" or time.monotonic() > end:
                raise
            time.sleep(0.02)


def wait_state(c: LinkClient, pred: Callable[[P.State], bool], timeout: float = 5.0) -> P.State:
    """The first state that satisfies ``pred`` (AssertionError if none within ``timeout`` [s])."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        for m in c.receive(0.05):
            if isinstance(m, P.State) and pred(m):
                return m
    raise AssertionError("no such state within the timeout")


class Mover:
    """Sends constant-twist commands, each answering the latest state, with a given deadline allowance."""

    V = (2e-3, 0.0, 0.0, 0.0, 0.0, 0.0)  # 2 mm/s along x of R_e

    def __init__(self, c: LinkClient, validity: float = 10.0) -> None:
        self.c, self.validity, self.seq = c, validity, 0
        self.state = wait_state(c, lambda s: True)
        self.sent_at = self.stop_seen = 0.0  # [s, monotonic]: the last send, the stop state's receipt

    def inject(self, data: bytes) -> None:
        """Send raw bytes (a fault), noting the time."""
        self.sent_at = time.monotonic()
        self.c.send_raw(data)

    def send(self, velocity: tuple[float, ...] = V, deadline: float | None = None) -> P.Command:
        self.seq += 1
        s = self.state
        cmd = P.Command(self.seq, s.seq, velocity, s.t + self.validity if deadline is None else deadline)
        self.sent_at = time.monotonic()
        self.c.send(cmd)
        return cmd

    def moving(self) -> P.State:
        """Send one command and return the first state that shows it applied."""
        cmd = self.send()
        self.state = wait_state(self.c, lambda s: s.command_seq == cmd.seq and not s.stopped)
        return self.state

    def stopped(self, reason: str, timeout: float = 5.0) -> P.State:
        self.state = wait_state(self.c, lambda s: s.stopped and s.reason == reason, timeout)
        self.stop_seen = time.monotonic()
        return self.state


class ThreadServer:
    """A :class:`~qpucm.link.server.SimServer` serving in a thread of this process, its log in :meth:`log`.

    Over real sockets like :class:`ServerProcess`, but its options and state can be reached from the test.
    """

    def __init__(self, robot: str = "none", **options: Any) -> None:
        self.server = SimServer(robot, **options)
        self.port = self.server.address[1]
        self._log = io.StringIO()
        self._handler = logging.StreamHandler(self._log)
        self._handler.setFormatter(logging.Formatter("%(asctime)s %(name)s %(levelname)s %(message)s"))
        self._logger = logging.getLogger("qpucm.serve-sim")
        self._level = self._logger.level
        self._logger.addHandler(self._handler)
        self._logger.setLevel(logging.INFO)
        self._thread = threading.Thread(target=self.server.serve_forever, daemon=True)
        self._thread.start()

    def log(self) -> str:
        return self._log.getvalue()

    def until(self, pred: Callable[[], bool], timeout: float = 5.0) -> None:
        """Wait until ``pred()`` (AssertionError after ``timeout`` [s])."""
        end = time.monotonic() + timeout
        while not pred():
            if time.monotonic() > end:
                raise AssertionError("the condition did not come true within the timeout")
            time.sleep(0.005)

    def stop(self) -> None:
        self.server.stop_serving()
        self._thread.join(10)
        assert not self._thread.is_alive(), "the server's loop returned"
        self.server.close()
        self._logger.removeHandler(self._handler)
        self._logger.setLevel(self._level)

    def __enter__(self) -> ThreadServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


class RawPeer:
    """A bare socket speaking frames: for what :class:`~qpucm.link.client.LinkClient` would refuse to send."""

    def __init__(self, port: int, timeout: float = 5.0) -> None:
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=timeout)
        self.reader = P.FrameReader()
        self.buffered: list[dict[str, Any]] = []

    def send_map(self, d: dict[str, Any]) -> None:
        body = msgpack.packb(d, use_bin_type=True)
        self.sock.sendall(struct.pack("!I", len(body)) + body)

    def next(self, timeout: float = 5.0) -> dict[str, Any] | None:
        """The next message as a raw map; None once the server has closed the connection."""
        self.sock.settimeout(timeout)
        while not self.buffered:
            data = self.sock.recv(65536)
            if not data:
                return None
            self.buffered += [msgpack.unpackb(p, raw=False) for p in self.reader.feed(data)]
        return self.buffered.pop(0)

    def until_closed(self, timeout: float = 5.0) -> list[dict[str, Any]]:
        """Every message until the server closes the connection."""
        out = []
        end = time.monotonic() + timeout
        while (m := self.next(max(0.01, end - time.monotonic()))) is not None:
            out.append(m)
        return out

    def close(self) -> None:
        self.sock.close()
