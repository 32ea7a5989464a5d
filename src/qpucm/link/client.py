"""The controller side of the link: :class:`LinkClient` (the protocol) and :func:`drive` (a run).

``drive`` runs a scenario's :class:`~qpucm.Controller` against a robot server at the scenario's
control period and returns the same :class:`~qpucm.sim.Result` as :func:`qpucm.simulate`, its
trajectory logged from the states the server reports (the true robot state). It reconnects
with exponential back-off when the link breaks and never replays a command: after a reconnect
it waits for a fresh state and computes a new command from it.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import selectors
import socket
import time
from collections import Counter
from collections.abc import Callable
from typing import Any, cast

import numpy as np
import pinocchio as pin

from .._validate import positive
from ..clearance_log import ClearanceLog
from ..controller import BackendName, Controller
from ..errors import InvalidArgumentError
from ..hierarchy import Projector
from ..metrics import compute_metrics
from ..robots import Robot
from ..scenario import Scenario
from ..sensor import PoseSensor, errors_at
from ..sim import Result, Trajectory, run_outcome, trajectory_row
from . import protocol as P

__all__ = ["LinkClient", "LinkError", "drive"]

log = logging.getLogger("qpucm.drive")

#: Faults after which retrying cannot help: the server refuses this client as configured.
_FATAL = ("version", "auth", "robot")


class LinkError(RuntimeError):
    """The link failed: refused (``code`` "version", "auth", "robot", "busy", ...) or lost for good."""

    def __init__(self, code: str, text: str) -> None:
        self.code = code
        super().__init__(f"{code}: {text}")


class LinkClient:
    """One connection to a robot server, blocking with timeouts.

    Args:
        host, port: the server.
        hello: the client's hello (its ``auth`` is filled in from ``secret`` if the server asks).
        secret: the shared secret for the HMAC of the hello, if any.
        timeout: how long [s] to wait for the connection and the server's hello.
    """

    def __init__(self, host: str, port: int, hello: P.Hello, secret: bytes | None = None, timeout: float = 2.0):
        self.host, self.port = host, port
        self.hello = hello
        self.secret = secret
        self.timeout = positive("timeout", timeout)
        self.sock: socket.socket | None = None
        self.server_hello: P.Hello | None = None
        self.errors: list[P.Error] = []
        self._reader = P.FrameReader()
        self._pending: list[P.Message] = []
        self._eof = False

    def connect(self) -> P.Hello:
        """Connect and exchange hellos; returns the server's. Raises :class:`LinkError` or ``OSError``."""
        self.close()
        self._reader = P.FrameReader()
        self._pending = []
        self._eof = False
        sock = socket.create_connection((self.host, self.port), timeout=self.timeout)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.sock = sock
        first = self._next(self.timeout)
        if isinstance(first, P.Error):
            self.close()
            raise LinkError(first.code, first.text)
        if not isinstance(first, P.Hello) or first.role != "server":
            self.close()
            raise LinkError("unexpected", f"expected the server's hello, got {first!r}")
        hello = self.hello
        if first.auth_required:
            if self.secret is None:
                self.close()
                raise LinkError("auth", "the server asks for a shared secret (--secret-file)")
            hello = dataclasses.replace(hello, auth=P.auth_tag(self.secret, first.nonce, hello))
        self.send(hello)
        self.server_hello = first
        return first

    def close(self) -> None:
        """Close the connection (if any)."""
        if self.sock is not None:
            self.sock.close()
            self.sock = None

    def send(self, msg: P.Message) -> None:
        """Send one message (raises ``OSError`` if the link is down)."""
        self.send_raw(P.encode(msg))

    def send_raw(self, data: bytes) -> None:
        """Send bytes as they are (for fault injection)."""
        if self.sock is None:
            raise ConnectionError("not connected")
        self.sock.sendall(data)

    def receive(self, timeout: float) -> list[P.Message]:
        """Every message that arrives within ``timeout`` [s] (at least one unless it times out),
        plus any already buffered. Raises ``ConnectionError`` once the server has closed the link
        and every message sent before the close has been returned."""
        out = self._pending
        self._pending = []
        if self.sock is None:
            raise ConnectionError("not connected")
        if self._eof:
            if out:
                return out
            raise ConnectionError("the server closed the link")
        end = time.monotonic() + timeout
        with selectors.DefaultSelector() as sel:
            sel.register(self.sock, selectors.EVENT_READ)
            while True:
                wait = 0.0 if out else max(0.0, end - time.monotonic())
                if not sel.select(wait):
                    break
                data = self.sock.recv(65536)
                if not data:
                    self._eof = True
                    if out:
                        break
                    raise ConnectionError("the server closed the link")
                for payload in self._reader.feed(data):
                    m = P.decode(payload)
                    if isinstance(m, P.Error):
                        self.errors.append(m)
                    out.append(m)
        return out

    def _next(self, timeout: float) -> P.Message:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            msgs = self.receive(max(0.0, end - time.monotonic()))
            if msgs:
                self._pending = msgs[1:] + self._pending
                return msgs[0]
        raise TimeoutError(f"no message from {self.host}:{self.port} within {timeout} s")

    def latest_state(self, timeout: float, newer_than: int = -1) -> P.State:
        """The newest state received with ``seq > newer_than``, waiting up to ``timeout`` [s] for one.

        Raises :class:`LinkError` on a refusal (an error message that ends the link),
        ``ConnectionError`` when the link closes, ``TimeoutError`` without a fresh state.
        """
        end = time.monotonic() + timeout
        best: P.State | None = None
        while True:
            msgs = self.receive(0.0 if best is not None else max(0.0, end - time.monotonic()))
            for m in msgs:
                if isinstance(m, P.State) and m.seq > newer_than and (best is None or m.seq > best.seq):
                    best = m
                elif isinstance(m, P.Error):
                    if m.code in (*_FATAL, "busy"):
                        raise LinkError(m.code, m.text)
                    log.warning("server reported %s: %s", P.printable(m.code), P.printable(m.text))
            if best is not None and not msgs:
                return best
            if best is None and time.monotonic() >= end:
                raise TimeoutError(f"no fresh state within {timeout} s")


def drive(
    scenario: Scenario,
    host: str = "127.0.0.1",
    port: int = 5555,
    backend: BackendName = "projection",
    robot: str | Robot | None = None,
    solver: str | None = None,
    projector: Projector = "exact",
    sensor: PoseSensor | None = None,
    secret: bytes | None = None,
    deadline_periods: float = 5.0,
    reconnect_timeout: float = 10.0,
    progress: Callable[[float, float], None] | None = None,
) -> Result:
    """Run ``scenario`` against the robot server at ``host:port`` (see the module's docstring).

    One step per control period ``scenario.dt`` (real-time server) or per state (lock-step
    server). Each command is void ``deadline_periods`` control periods after the state it
    answers (server clock). ``sensor`` (no robot only) turns the reported pose into a camera
    measurement, as in :func:`qpucm.simulate`. Raises :class:`LinkError` when the server refuses
    the client or cannot be reached again within ``reconnect_timeout`` [s].
    """
    if sensor is not None and (robot is not None or not isinstance(sensor, PoseSensor)):
        raise InvalidArgumentError("sensor", "None, or a qpucm.PoseSensor in a run without a robot", sensor)
    deadline_periods = positive("deadline_periods", deadline_periods)
    reconnect_timeout = positive("reconnect_timeout", reconnect_timeout)
    ctrl = Controller(scenario, backend=backend, solver=solver, robot=robot, projector=projector)
    dt = scenario.dt
    n_max = int(np.ceil(scenario.duration / dt)) + 1
    r = ctrl.robot
    start = P.pose_to_wire(scenario.start) if r is None else tuple(ctrl.start_state.tolist())
    base = () if r is None else P.pose_to_wire(r.base)
    hello = P.Hello(P.VERSION, "client", "none" if r is None else r.name, dt=dt, start=start, base=base)
    link = LinkClient(host, port, hello, secret)
    _connect(link, reconnect_timeout)
    if sensor is not None:
        sensor.reset()
    rec = _Recorder(ctrl)
    lockstep = bool(link.server_hello and link.server_hello.lockstep)
    seq, used, t_first, t_last = 0, -1, math.nan, 0.0
    next_tick = time.monotonic()
    completed = False
    k = 0
    while k < n_max:
        try:
            if not lockstep:
                time.sleep(max(0.0, next_tick - time.monotonic()))
                next_tick += dt
            state = link.latest_state(max(1.0, 10 * dt), newer_than=used)
        except (ConnectionError, TimeoutError, OSError, P.ProtocolError, LinkError) as exc:
            if isinstance(exc, LinkError) and exc.code in _FATAL:
                raise
            log.warning("link lost (%s); reconnecting", P.printable(str(exc)))
            _connect(link, reconnect_timeout)
            used = -1  # a new connection: wait for its own fresh state, never resend the old command
            t_first = math.nan  # a restarted server has restarted its clock
            lockstep = bool(link.server_hello and link.server_hello.lockstep)
            next_tick = time.monotonic()
            continue
        used = state.seq
        if math.isnan(t_first):
            t_first = state.t - (t_last + dt if k else 0.0)
        t_last = state.t - t_first
        true = P.pose_from_wire(state.pose) if r is None else np.array(state.q)
        measured = true if sensor is None else sensor.measure(t_last, true)
        cmd = ctrl.step(measured)
        rec.add(t_last, cmd, true, sensor is not None)
        if progress is not None:
            progress(cmd.errors.progress, scenario.path.length)
        k += 1
        if cmd.phase == "done":
            completed = True
            _send_quietly(link, P.Stop("end of path"))
            break
        if cmd.status == "stalled":  # the controller stopped the run (see qpucm.progress)
            _send_quietly(link, P.Stop("stalled"))
            break
        seq += 1
        velocity = tuple(cmd.velocity.tolist())
        if not P.finite(velocity):  # Controller never returns NaN; the link must not carry one either
            _send_quietly(link, P.Stop("non-finite command"))
            continue
        _send_quietly(link, P.Command(seq, state.seq, velocity, state.t + deadline_periods * dt))
    else:
        _send_quietly(link, P.Stop("time limit"))
    link.close()
    return rec.result(backend, projector, completed)


def _connect(link: LinkClient, within: float) -> None:
    """Connect with exponential back-off (50 ms doubling to 1 s) for up to ``within`` [s]."""
    end = time.monotonic() + within
    wait = 0.05
    while True:
        try:
            link.connect()
            return
        except LinkError as exc:
            if exc.code in _FATAL:
                raise
            last: Exception = exc
        except (OSError, TimeoutError, P.ProtocolError) as exc:
            last = exc
        if time.monotonic() + wait > end:
            raise LinkError("disconnected", f"cannot reach {link.host}:{link.port} ({last})")
        log.info("connect to %s:%d failed (%s); retrying in %.2f s", link.host, link.port, last, wait)
        time.sleep(wait)
        wait = min(1.0, 2 * wait)


def _send_quietly(link: LinkClient, msg: P.Message) -> None:
    """Send, and leave a broken link to the next receive (which reconnects)."""
    try:
        link.send(msg)
    except OSError as exc:
        log.info("send failed: %s", exc)


class _Recorder:
    """The rows of :class:`~qpucm.sim.Trajectory`, as :func:`qpucm.simulate` logs them."""

    def __init__(self, ctrl: Controller) -> None:
        self.ctrl = ctrl
        sc = ctrl.scenario
        self.rMo = sc.incision.inverse()
        self.tip_e = sc.tool.tip
        self.rows: list[tuple[Any, ...]] = []
        self.notes: Counter[str] = Counter()
        self.last_notes: tuple[str, ...] = ()
        self.clearance = ClearanceLog(ctrl)

    def add(self, t: float, cmd: Any, true: pin.SE3 | np.ndarray, measured: bool) -> None:
        ctrl = self.ctrl
        oMe = cast(pin.SE3, true) if measured else cmd.oMe  # a measured run (no robot) logs the true pose
        e = errors_at(ctrl, oMe) if measured else cmd.errors
        self.rows.append(trajectory_row(ctrl, t, cmd, oMe, e, true, self.rMo, self.tip_e, self.clearance))
        self.notes.update(note.split(" (")[0] for note in cmd.notes)
        self.last_notes = cmd.notes

    def result(self, backend: str, projector: str, completed: bool) -> Result:
        ctrl = self.ctrl
        if not self.rows:
            raise LinkError("disconnected", "no state received")
        traj = Trajectory(*(np.array(c) for c in zip(*self.rows, strict=True)))
        metrics = compute_metrics(traj, completed, ctrl.robot, obstacles=bool(ctrl.scenario.obstacles))
        metrics.update(run_outcome(traj, completed, self.last_notes))
        solver = ctrl.backend.solver
        return Result(ctrl.scenario, backend, projector, solver, ctrl.robot, traj, metrics, completed, dict(self.notes))
