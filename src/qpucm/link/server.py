"""A simulated robot behind the link: ``qpucm serve-sim``.

One thread, one ``selectors`` loop. In real-time mode the robot integrates the last valid
command every ``1 / rate`` seconds of the server's monotonic clock (no robot:
``oMe <- oMe * exp6(v h)``; with a robot: ``q <- integrate(q, dq h)``, clipped to the joint
limits) and publishes its state at ``state_rate``. In lock-step mode it integrates one control
period ``dt`` per accepted command, exactly as :func:`qpucm.simulate` does, and answers with
the new state; its clock is then the simulated time.

Fail safe: the robot stops (zero velocity; the state says why) when no valid command arrived
within the watchdog period, when the active command reaches its deadline, and on any fault
(see :data:`~qpucm.link.protocol.REASONS`). It serves one controller at a time and keeps
serving after any fault.

Hostile clients: the controller slot goes only to a connection whose whole hello has been
validated (and authenticated, with a secret); until then a connection is *pending*: it has
``hello_timeout`` seconds to send its hello, at most ``max_pending`` wait at once (a new one
evicts the oldest), and nothing it sends can move or stop the robot. A refused hello changes
nothing. A controller that sends no command for ``idle_timeout`` is dropped. Client text is
escaped and cut before it is logged, and repeated faults are logged once per second with a count.
"""

from __future__ import annotations

import hmac
import logging
import math
import os
import secrets
import selectors
import socket
import time
from dataclasses import dataclass, field

import numpy as np

from .._validate import positive
from ..errors import InvalidArgumentError
from . import protocol as P
from .log_throttle import LogThrottle
from .sim_robot import SimRobot

__all__ = ["SimServer", "SimRobot"]

log = logging.getLogger("qpucm.serve-sim")

_MAX_OUTBUF = 256 * 1024  # [bytes] queued to a client that does not read; messages are dropped beyond
_LINE_TEXT = 2 * P.MAX_TEXT  # [characters] of a fault's text in a log line or an error: a sentence and a client's text


@dataclass
class _Client:
    """One connection: pending (``hello`` None) until its hello is validated, then the controller."""

    sock: socket.socket
    peer: str
    connected_at: float  # [s, monotonic]
    nonce: bytes
    reader: P.FrameReader
    outbuf: bytearray = field(default_factory=bytearray)
    hello: P.Hello | None = None
    last_command_at: float = 0.0  # [s, monotonic]: the last command (valid or not), or the hello
    dropped: int = 0  # messages not queued because the client does not read
    broken: bool = False


class SimServer:
    """The simulated robot server (see the module's docstring).

    Args:
        robot: "none", "hexapod" or "panda".
        host: address to bind; 127.0.0.1 unless another is asked for.
        port: TCP port (0: any free port, see :attr:`address`).
        rate: integration rate [Hz] in real-time mode (1 kHz by default).
        state_rate: rate [Hz] of the published states in real-time mode.
        watchdog: period [s] without a valid command after which the robot stops; None: three
            control periods of the connected client.
        lockstep: integrate one control period per command instead of in real time.
        secret: if given, the client's hello must carry its HMAC (see :func:`protocol.auth_tag`).
        max_linear_speed, max_angular_speed: velocity limits without a robot [m/s, rad/s].
        max_frame: largest frame payload accepted [bytes].
        hello_timeout: time [s] a new connection has to send a valid hello.
        max_pending: connections awaiting their hello at once; one more evicts the oldest.
        idle_timeout: time [s] after which a controller that sent no command is dropped; None:
            five watchdog periods, at least 1 s.
    """

    def __init__(
        self,
        robot: str = "none",
        host: str = "127.0.0.1",
        port: int = 0,
        rate: float = 1000.0,
        state_rate: float = 200.0,
        watchdog: float | None = None,
        lockstep: bool = False,
        secret: bytes | None = None,
        max_linear_speed: float = 0.05,
        max_angular_speed: float = 1.0,
        max_frame: int = P.MAX_FRAME,
        hello_timeout: float = 1.0,
        max_pending: int = 8,
        idle_timeout: float | None = None,
    ) -> None:
        self.sim = SimRobot(robot, max_linear_speed, max_angular_speed)
        self.rate = positive("rate", rate)
        self.state_rate = positive("state_rate", state_rate)
        self.watchdog_override = None if watchdog is None else positive("watchdog", watchdog)
        self.hello_timeout = positive("hello_timeout", hello_timeout)
        self.idle_override = None if idle_timeout is None else positive("idle_timeout", idle_timeout)
        if not isinstance(port, int) or not 0 <= port <= 65535:
            raise InvalidArgumentError("port", "an integer in 0 .. 65535", port)
        if not isinstance(max_frame, int) or not 16 <= max_frame <= P.MAX_FRAME:
            raise InvalidArgumentError("max_frame", f"an integer in 16 .. {P.MAX_FRAME}", max_frame)
        if not isinstance(max_pending, int) or isinstance(max_pending, bool) or not 1 <= max_pending <= 1024:
            raise InvalidArgumentError("max_pending", "an integer in 1 .. 1024 (connections)", max_pending)
        self.lockstep = bool(lockstep)
        self.secret = secret
        self.max_frame = max_frame
        self.max_pending = max_pending
        self._listen = socket.create_server((host, port), reuse_port=False)
        self._listen.setblocking(False)
        self._sel = selectors.DefaultSelector()
        self._sel.register(self._listen, selectors.EVENT_READ)
        self._t0 = time.monotonic()
        self._client: _Client | None = None  # the controller: its hello was validated
        self._pending: dict[socket.socket, _Client] = {}  # awaiting their hello, oldest first
        self._serving: _Client | None = None  # the connection whose data is being handled
        self._rx_at = 0.0  # [s, monotonic] when the data being handled arrived
        self._first_state_seq = 0
        self._running = False
        self._say = LogThrottle(log)
        # the robot's command state
        self._velocity = np.zeros(self.sim.size)
        self._active: P.Command | None = None
        self._active_since = 0.0
        self._last_seq = -1  # the last command accepted from the controller; -1: none yet
        self._stopped = True
        self._reason = ""
        self._stop_latency = 0.0
        self._state_seq = 0
        self._sim_t = 0.0  # lock-step clock [s]
        self._last_pub = -math.inf
        # statistics (logged every stats_every seconds)
        self.ticks = 0
        self.late_ticks = 0
        self.max_late = 0.0
        self.faults: dict[str, int] = {}

    @property
    def address(self) -> tuple[str, int]:
        """The bound ``(host, port)``."""
        host, port = self._listen.getsockname()[:2]
        return str(host), int(port)

    @property
    def controller(self) -> str | None:
        """The controller's address ("host:port"), None if there is none (pending connections are none)."""
        return None if self._client is None else self._client.peer

    @property
    def pending(self) -> int:
        """The number of connections awaiting their hello."""
        return len(self._pending)

    def now(self) -> float:
        """The server's clock [s]: monotonic time since start, or the simulated time in lock-step."""
        return self._sim_t if self.lockstep else time.monotonic() - self._t0

    @property
    def watchdog(self) -> float:
        """The watchdog period [s] for the connected client (3 of its control periods by default)."""
        if self.watchdog_override is not None:
            return self.watchdog_override
        dt = self._client.hello.dt if self._client is not None and self._client.hello is not None else 0.01
        return 3.0 * dt

    @property
    def idle_timeout(self) -> float:
        """The time [s] without a command after which the controller is dropped."""
        return self.idle_override if self.idle_override is not None else max(1.0, 5.0 * self.watchdog)

    def stop_serving(self) -> None:
        """Make :meth:`serve_forever` return after its current iteration."""
        self._running = False

    def close(self) -> None:
        """Close every socket."""
        if self._client is not None:
            self._drop_client()
        for c in list(self._pending.values()):
            self._close(c)
        self._say.flush(force=True)
        self._sel.close()
        self._listen.close()

    def serve_forever(self, stats_every: float = 10.0) -> None:
        """Run until :meth:`stop_serving` (or KeyboardInterrupt)."""
        host, port = self.address
        mode = "lock-step" if self.lockstep else f"real time, {self.rate:g} Hz, states at {self.state_rate:g} Hz"
        log.info(
            "listening on %s:%d, robot %s, %s, auth %s", host, port, self.sim.name, mode, "on" if self.secret else "off"
        )
        self._running = True
        h = 1.0 / self.rate
        next_tick = time.monotonic()
        next_stats = next_tick + stats_every
        while self._running:
            timeout = max(0.0, next_tick - time.monotonic()) if not self.lockstep else 0.05
            try:
                events = self._sel.select(timeout)
                wall = time.monotonic()
                if not self.lockstep:  # first the robot's motion up to now, then what arrived
                    late = wall - next_tick
                    if late > h:
                        self.late_ticks += 1
                    self.max_late = max(self.max_late, late)
                    while next_tick <= wall:  # catch up: the robot's time is the wall clock's
                        self._tick(next_tick - self._t0, h)
                        next_tick += h
                for key, _ in events:
                    if key.fileobj is self._listen:
                        self._accept()
                    elif self._client is not None and key.fileobj is self._client.sock:
                        self._read(self._client)
                    elif key.fileobj in self._pending:
                        self._read(self._pending[key.fileobj])
                self._serving = None
                self._timeouts(wall)
                self._flush_all()
            except Exception:  # a bug must not take the robot's server down: stop, drop the culprit, go on
                culprit, self._serving = self._serving, None
                log.exception("internal error; stopping the robot and dropping the connection at fault")
                if culprit is not None and culprit.hello is None:
                    self._refuse(culprit, "internal", "internal error")  # a pending connection: the robot is not its
                else:
                    self._stop("internal", 0.0, "internal error")
                    if self._client is not None:
                        self._queue(self._client, P.Error("internal", "internal error in the server"))
                        self._drop_client()
                wall = time.monotonic()
            self._say.flush()
            if wall >= next_stats:
                next_stats += stats_every
                log.info(
                    "stats ticks=%d late_ticks=%d max_late_ms=%.2f rss_kb=%d faults=%s",
                    self.ticks,
                    self.late_ticks,
                    1e3 * self.max_late,
                    _rss_kb(),
                    self.faults,
                )

    def _timeouts(self, wall: float) -> None:
        """Close pending connections past their hello deadline; drop an idle controller."""
        for c in list(self._pending.values()):
            if wall - c.connected_at > self.hello_timeout:
                self._refuse(c, "no_hello", f"no valid hello within {self.hello_timeout:g} s of connecting")
        ctrl = self._client
        if ctrl is not None and wall - ctrl.last_command_at > self.idle_timeout:
            self._fault("idle", f"no command for {self.idle_timeout:g} s; the controller is dropped", None, close=True)

    # -- the robot -------------------------------------------------------------

    def _tick(self, t: float, h: float) -> None:
        self.ticks += 1
        if self._active is not None:  # stop before a step that would run past the deadline or the watchdog
            if t + h > self._active.deadline + 1e-12:
                self._stop("expired", t - self._active_since, f"command {self._active.seq} reached its deadline")
            elif t + h - self._active_since > self.watchdog + 1e-12:
                self._stop("watchdog", t - self._active_since, f"no valid command for {1e3 * self.watchdog:.0f} ms")
        if self._active is not None:
            self.sim.integrate(self._velocity, h)
        if t - self._last_pub >= 1.0 / self.state_rate - 1e-9:
            self._publish(t)

    def _stop(self, reason: str, latency: float, text: str) -> None:
        """Zero velocity now; the state says why. ``latency`` [s]: from the fault's start to now."""
        was_moving = not self._stopped
        self._velocity = np.zeros(self.sim.size)
        self._active = None
        self._stopped = True
        self._reason = reason
        self._stop_latency = latency
        line = (
            f"STOP reason={reason} latency_ms={1e3 * latency:.2f} moving={'yes' if was_moving else 'no'} "
            f"mono={time.monotonic():.6f}: {P.printable(text, _LINE_TEXT)}"
        )
        self._say(f"STOP reason={reason}", logging.WARNING, line)
        self._publish(self.now())

    def _publish(self, t: float) -> None:
        t = max(t, self._last_pub)  # states are stamped in order (a stop may be stamped between ticks)
        self._last_pub = t
        self._state_seq += 1
        c = self._client
        if c is None or c.broken:
            return
        q = () if self.sim.q is None else tuple(self.sim.q.tolist())
        state = P.State(
            seq=self._state_seq,
            t=t,
            pose=P.pose_to_wire(self.sim.pose()),
            q=q,
            velocity=tuple(self._velocity.tolist()),
            stopped=self._stopped,
            reason=self._reason,
            stop_latency=self._stop_latency,
            command_seq=self._last_seq,
        )
        self._queue(c, state)

    # -- the connections -----------------------------------------------------------

    def _queue(self, c: _Client, msg: P.Message) -> None:
        """Queue ``msg`` to ``c``, or drop it (counted) if ``c`` does not read."""
        if c.broken:
            return
        if len(c.outbuf) > _MAX_OUTBUF:
            c.dropped += 1
            if c.dropped == 1:
                log.warning("client %s does not read; dropping the messages to it", c.peer)
            return
        c.outbuf += P.encode(msg)

    def _accept(self) -> None:
        try:
            sock, addr = self._listen.accept()
        except BlockingIOError:
            return
        peer = f"{addr[0]}:{addr[1]}"
        if self._client is not None:  # a validated controller holds the slot
            self._count("busy", peer, f"refused, controller {self._client.peer} is connected")
            try:
                sock.setblocking(False)  # a new socket's send buffer is empty: this never waits
                sock.send(P.encode(P.Error("busy", f"another controller ({self._client.peer}) is connected")))
            except OSError:
                pass
            sock.close()
            return
        if len(self._pending) >= self.max_pending:
            oldest = next(iter(self._pending.values()))
            self._refuse(oldest, "busy", f"{self.max_pending} connections await their hello; the oldest is dropped")
        sock.setblocking(False)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        c = _Client(sock, peer, time.monotonic(), secrets.token_bytes(16), P.FrameReader(self.max_frame))
        self._pending[sock] = c
        self._sel.register(sock, selectors.EVENT_READ)
        self._say("connection", logging.INFO, f"connection from {peer}, awaiting its hello")
        hello = P.Hello(
            P.VERSION,
            "server",
            self.sim.name,
            nonce=c.nonce,
            lockstep=self.lockstep,
            rate=self.rate,
            auth_required=self.secret is not None,
        )
        self._queue(c, hello)

    def _count(self, code: str, peer: str, text: str) -> None:
        """Count and log (throttled) one fault."""
        self.faults[code] = self.faults.get(code, 0) + 1
        self._say(f"FAULT {code}", logging.WARNING, f"FAULT {code} from {peer}: {P.printable(text, _LINE_TEXT)}")

    def _refuse(self, c: _Client, code: str, text: str) -> None:
        """Refuse a pending connection: log, tell it why, close it. The robot is not touched."""
        self._count(code, c.peer, text)
        self._queue(c, P.Error(code, P.printable(text, _LINE_TEXT)))
        self._close(c)

    def _close(self, c: _Client) -> None:
        """Close a pending connection (after one attempt to send what is queued to it)."""
        self._flush(c)
        self._pending.pop(c.sock, None)
        try:
            self._sel.unregister(c.sock)
        except (KeyError, ValueError):
            pass
        c.sock.close()

    def _drop_client(self) -> None:
        c = self._client
        if c is None:
            return
        self._flush(c)
        if self._client is not c:  # the flush found the link broken and dropped it already
            return
        try:
            self._sel.unregister(c.sock)
        except (KeyError, ValueError):
            pass
        c.sock.close()
        self._client = None
        log.info("controller %s gone", c.peer)

    def _flush_all(self) -> None:
        for c in list(self._pending.values()):
            self._flush(c)
        if self._client is not None:
            self._flush(self._client)

    def _flush(self, c: _Client) -> None:
        if not c.outbuf or c.broken:
            return
        try:
            n = c.sock.send(c.outbuf)
            del c.outbuf[:n]
        except (BlockingIOError, InterruptedError):
            pass
        except OSError as exc:
            c.broken = True
            c.outbuf.clear()
            if c is self._client:
                self._fault("disconnected", f"send failed ({exc})", None, close=True)
            # a pending connection that broke is closed by its next read (EOF) or its hello deadline

    def _read(self, c: _Client) -> None:
        self._serving = c
        self._rx_at = time.monotonic()
        try:
            data = c.sock.recv(65536)
        except (BlockingIOError, InterruptedError):
            return
        except OSError as exc:
            data = b""
            log.info("recv from %s failed: %s", c.peer, exc)
        if c.hello is None:
            self._read_pending(c, data)
            return
        if not data:
            if c.reader.pending:
                text = f"connection closed {c.reader.pending} bytes into a frame"
                self._fault("truncated", text, self._rx_at, close=True)
            else:
                self._fault("disconnected", "connection closed by the controller", self._rx_at, close=True)
            return
        try:
            for payload in c.reader.feed(data):
                self._handle(P.decode(payload))
                if self._client is not c:
                    return
        except P.ProtocolError as exc:  # the stream cannot be trusted any more: stop, report, close
            self._fault(exc.code, exc.text, self._rx_at, close=True)

    def _read_pending(self, c: _Client, data: bytes) -> None:
        """Data from a connection awaiting its hello: nothing it sends touches the robot until its
        hello is validated; then it becomes the controller and the rest of the data is its."""
        if not data:
            self._say("connection", logging.INFO, f"connection from {c.peer} closed before its hello")
            self._close(c)
            return
        try:
            payloads = c.reader.feed(data)
            for i, payload in enumerate(payloads):
                msg = P.decode(payload)
                if not isinstance(msg, P.Hello) or msg.role != "client":
                    role = f" ({P.printable(msg.role)})" if isinstance(msg, P.Hello) else ""
                    raise P.ProtocolError("unexpected", f"expected the client's hello, got a {msg.TYPE}{role}")
                self._greet(c, msg)
                if self._client is not c:  # refused as busy
                    return
                for rest in payloads[i + 1 :]:
                    self._handle(P.decode(rest))
                    if self._client is not c:
                        return
                return
        except P.ProtocolError as exc:
            if c.hello is None:
                self._refuse(c, exc.code, exc.text)
            else:
                self._fault(exc.code, exc.text, self._rx_at, close=True)

    def _fault(self, code: str, text: str, arrived: float | None, close: bool) -> None:
        """Stop the robot, log the fault, tell the controller (and drop it if ``close``).

        ``arrived`` [s, monotonic]: when the faulty data arrived (the stop latency is counted from
        it), None for a fault the server finds by itself (the stop is then immediate).
        """
        c = self._client
        assert c is not None
        if code == "disconnected":
            c.broken = True  # nothing more can reach the peer
        self._count(code, c.peer, text)
        self._stop(code, 0.0 if arrived is None else max(0.0, time.monotonic() - arrived), text)
        self._queue(c, P.Error(code, P.printable(text, _LINE_TEXT)))
        if close:
            self._drop_client()

    def _handle(self, msg: P.Message) -> None:
        c = self._client
        assert c is not None
        if isinstance(msg, P.Command):
            c.last_command_at = self._rx_at
            self._command(msg)
        elif isinstance(msg, P.Stop):
            self._stop("client_stop", 0.0, f"the controller asked for a stop ({P.printable(msg.reason)})")
        else:
            self._count("unexpected", c.peer, f"a {msg.TYPE} after the hello (ignored)")
            self._queue(c, P.Error("unexpected", f"a {msg.TYPE} after the hello"))

    def _check_hello(self, c: _Client, hello: P.Hello) -> None:
        """Raise :class:`~qpucm.link.protocol.ProtocolError` unless the whole hello is valid."""
        if self.secret is not None:
            expected = P.auth_tag(self.secret, c.nonce, hello)
            if not hello.auth or not hmac.compare_digest(expected, hello.auth):
                raise P.ProtocolError("auth", "the hello's HMAC is missing or wrong")
        if hello.robot != self.sim.name:
            robot = P.printable(repr(hello.robot))
            raise P.ProtocolError("robot", f"the controller expects robot {robot}, this is {self.sim.name!r}")
        if not (math.isfinite(hello.dt) and 0.0 < hello.dt <= 1.0):
            raise P.ProtocolError("malformed", f"hello.dt: expected a control period in (0, 1] s, got {hello.dt}")
        self.sim.check_start(hello.start, hello.base)

    def _greet(self, c: _Client, hello: P.Hello) -> None:
        """Validate the whole hello (a refusal changes nothing), then make ``c`` the controller."""
        self._check_hello(c, hello)
        if self._client is not None:
            self._refuse(c, "busy", f"another controller ({self._client.peer}) is connected")
            return
        if hello.start and (self.lockstep or not self.sim.initialised):
            # real time: the robot stays where it is between controllers (a restarted server starts where
            # the first one says); lock-step: every controller starts a new, reproducible run
            self.sim.reset(hello.start, hello.base)
            self.sim.initialised = True
        self._pending.pop(c.sock)
        self._client = c
        c.hello = hello
        c.last_command_at = time.monotonic()
        self._last_seq = -1
        self._first_state_seq = self._state_seq + 1
        log.info(
            "controller %s: hello ok, dt %g s, watchdog %.0f ms, idle limit %.2f s",
            c.peer,
            hello.dt,
            1e3 * self.watchdog,
            self.idle_timeout,
        )
        self._publish(self.now())

    def _command(self, cmd: P.Command) -> None:
        t = self.now()
        bad = self.sim.check(cmd.velocity)
        if bad is None and not math.isfinite(cmd.deadline):
            bad = "nonfinite", f"command.deadline: expected a finite time [s, server clock], got {cmd.deadline}"
        if bad is None and not (1 <= cmd.seq <= P.SEQ_MAX and 0 <= cmd.state_seq <= P.SEQ_MAX):
            bad = (
                "bad_command",
                (f"command.seq {cmd.seq}, state_seq {cmd.state_seq}: expected integers in 1 .. 2^63-1 and 0 .. 2^63-1"),
            )
        if bad is None and cmd.seq <= self._last_seq:
            bad = "bad_command", f"sequence {cmd.seq} not newer than {self._last_seq} (a replay?)"
        if bad is None and not t < cmd.deadline:
            bad = "stale", f"command {cmd.seq} arrived {1e3 * (t - cmd.deadline):.1f} ms past its deadline"
        if bad is None and self.lockstep and cmd.state_seq != self._state_seq:
            bad = "stale", f"command {cmd.seq} answers state {cmd.state_seq}, the latest is {self._state_seq}"
        if bad is not None:
            self._fault(bad[0], bad[1], self._rx_at, close=False)
            return
        if self._last_seq < 0:
            log.info(
                "first command seq=%d answers state %d; states of this connection start at %d",
                cmd.seq,
                cmd.state_seq,
                self._first_state_seq,
            )
        self._last_seq = cmd.seq
        self._velocity = np.array(cmd.velocity)
        self._active, self._active_since = cmd, t
        self._stopped, self._reason, self._stop_latency = False, "", 0.0
        if self.lockstep:
            assert self._client is not None and self._client.hello is not None
            dt = self._client.hello.dt
            self.sim.integrate(self._velocity, dt)
            self._sim_t += dt
            self._active = None  # one period per command
            self._publish(self._sim_t)


def _rss_kb() -> int:
    """This process's resident memory [kB] (Linux), 0 elsewhere."""
    try:
        with open(f"/proc/{os.getpid()}/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1])
    except OSError:
        pass
    return 0
