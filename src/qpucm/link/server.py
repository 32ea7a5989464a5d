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
"""

from __future__ import annotations

import logging
import math
import os
import secrets
import selectors
import socket
import time
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .._validate import choice, positive
from ..errors import InvalidArgumentError
from ..robots import ROBOTS, Robot, load
from . import protocol as P

__all__ = ["SimServer", "SimRobot"]

log = logging.getLogger("qpucm.serve-sim")

_HELLO_TIMEOUT = 2.0  # [s] for the client's hello after connecting
_MAX_OUTBUF = 256 * 1024  # [bytes] queued to a client that does not read; states are dropped beyond


class SimRobot:
    """The simulated robot: a pose (no robot) or a joint configuration, and its velocity limits.

    Args:
        robot: "none", "hexapod" or "panda".
        max_linear_speed, max_angular_speed: without a robot, the largest ``||v||`` [m/s] and
            ``||omega||`` [rad/s] accepted (the scenarios' defaults, 0.05 and 1).
    """

    def __init__(self, robot: str, max_linear_speed: float = 0.05, max_angular_speed: float = 1.0) -> None:
        self.name = choice("robot", robot, ("none", *ROBOTS))
        self.max_linear_speed = positive("max_linear_speed", max_linear_speed)
        self.max_angular_speed = positive("max_angular_speed", max_angular_speed)
        self.robot: Robot | None = None if robot == "none" else load(robot)
        self.oMe = pin.SE3.Identity()
        self.q = None if self.robot is None else self.robot.q_nominal.copy()
        self._data = None if self.robot is None else self.robot.data()
        self.initialised = False

    @property
    def size(self) -> int:
        """The size of a command: 6 (a twist) or the robot's nv."""
        return 6 if self.robot is None else self.robot.nv

    def reset(self, start: tuple[float, ...], base: tuple[float, ...]) -> None:
        """Place the robot's base (12 floats) and put it at ``start`` (a pose, 12 floats, or q)."""
        if self.robot is None:
            self.oMe = P.pose_from_wire(start)
            return
        if base:
            self.robot = self.robot.placed(P.pose_from_wire(base))
            self._data = self.robot.data()
        q = np.asarray(start, dtype=float)
        if q.shape != (self.robot.nq,) or not np.all(np.isfinite(q)):
            raise P.ProtocolError("malformed", f"hello.start: expected {self.robot.nq} finite joint positions")
        self.q = np.clip(q, self.robot.q_min, self.robot.q_max)

    def check(self, v: tuple[float, ...]) -> tuple[str, str] | None:
        """None if ``v`` is a valid command, else ``(reason, text)``."""
        if len(v) != self.size:
            return "bad_command", f"velocity of size {len(v)}, expected {self.size}"
        if not P.finite(v):
            return "nonfinite", "velocity with NaN or inf"
        a = np.asarray(v)
        if self.robot is None:
            lin, ang = float(np.linalg.norm(a[:3])), float(np.linalg.norm(a[3:]))
            if lin > self.max_linear_speed * (1 + 1e-9) or ang > self.max_angular_speed * (1 + 1e-9):
                return "over_limit", (
                    f"twist |v| {lin:.3g} m/s, |w| {ang:.3g} rad/s beyond "
                    f"{self.max_linear_speed:g} m/s, {self.max_angular_speed:g} rad/s"
                )
        else:
            over = np.abs(a) > self.robot.v_max * (1 + 1e-9)
            if np.any(over):
                j = int(np.argmax(over))
                return "over_limit", f"joint {j} velocity {a[j]:.3g} beyond its limit {self.robot.v_max[j]:.3g}"
        return None

    def integrate(self, v: np.ndarray, h: float) -> None:
        """Move with velocity ``v`` for ``h`` [s], exactly as :func:`qpucm.simulate` does (plus the
        joint position limits, which a real robot enforces)."""
        if self.robot is None:
            self.oMe = self.oMe * pin.exp6(v * h)
        else:
            assert self.q is not None
            q = pin.integrate(self.robot.model, self.q, v * h)
            self.q = np.clip(q, self.robot.q_min, self.robot.q_max)

    def pose(self) -> pin.SE3:
        """The pose ``oMe`` of R_e in the world."""
        if self.robot is None:
            return self.oMe
        assert self.q is not None
        return self.robot.pose(self.q, self._data)


@dataclass
class _Client:
    sock: socket.socket
    peer: str
    reader: P.FrameReader
    outbuf: bytearray
    hello_by: float
    hello: P.Hello | None = None
    dropped_states: int = 0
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
    ) -> None:
        self.sim = SimRobot(robot, max_linear_speed, max_angular_speed)
        self.rate = positive("rate", rate)
        self.state_rate = positive("state_rate", state_rate)
        self.watchdog_override = None if watchdog is None else positive("watchdog", watchdog)
        if not isinstance(port, int) or not 0 <= port <= 65535:
            raise InvalidArgumentError("port", "an integer in 0 .. 65535", port)
        if not isinstance(max_frame, int) or not 16 <= max_frame <= P.MAX_FRAME:
            raise InvalidArgumentError("max_frame", f"an integer in 16 .. {P.MAX_FRAME}", max_frame)
        self.lockstep = bool(lockstep)
        self.secret = secret
        self.max_frame = max_frame
        self._listen = socket.create_server((host, port), reuse_port=False)
        self._listen.setblocking(False)
        self._sel = selectors.DefaultSelector()
        self._sel.register(self._listen, selectors.EVENT_READ)
        self._t0 = time.monotonic()
        self._client: _Client | None = None
        self._nonce = b""
        self._rx_at = 0.0  # [s, monotonic] when the data being handled arrived
        self._first_state_seq = 0
        self._running = False
        # the robot's command state
        self._velocity = np.zeros(self.sim.size)
        self._active: P.Command | None = None
        self._active_since = 0.0
        self._last_seq = -1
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
        """The connected controller's address ("host:port"), None if there is none."""
        return None if self._client is None else self._client.peer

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

    def stop_serving(self) -> None:
        """Make :meth:`serve_forever` return after its current iteration."""
        self._running = False

    def close(self) -> None:
        """Close every socket."""
        if self._client is not None:
            self._drop_client()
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
                        self._read()
                self._flush()
            except Exception:  # a bug must not take the robot's server down: stop, drop the client, go on
                log.exception("internal error; stopping the robot and dropping the controller")
                self._stop("internal", 0.0, "internal error")
                self._drop_client()
                wall = time.monotonic()
            if self._client is not None and self._client.hello is None and wall > self._client.hello_by:
                self._fault("unexpected", "no hello within 2 s", close=True)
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
        log.warning(
            "STOP reason=%s latency_ms=%.2f moving=%s mono=%.6f: %s",
            reason,
            1e3 * latency,
            "yes" if was_moving else "no",
            time.monotonic(),
            text,
        )
        self._publish(self.now())

    def _publish(self, t: float) -> None:
        t = max(t, self._last_pub)  # states are stamped in order (a stop may be stamped between ticks)
        self._last_pub = t
        self._state_seq += 1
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
        c = self._client
        if c is None or c.hello is None or c.broken:
            return
        if len(c.outbuf) > _MAX_OUTBUF:
            c.dropped_states += 1
            if c.dropped_states == 1:
                log.warning("client %s does not read; dropping states", c.peer)
            return
        c.outbuf += P.encode(state)

    # -- the connection -----------------------------------------------------------

    def _accept(self) -> None:
        try:
            sock, addr = self._listen.accept()
        except BlockingIOError:
            return
        peer = f"{addr[0]}:{addr[1]}"
        if self._client is not None:
            log.warning("FAULT busy: refused %s, controller %s is connected", peer, self._client.peer)
            self.faults["busy"] = self.faults.get("busy", 0) + 1
            try:
                sock.settimeout(0.5)
                sock.sendall(P.encode(P.Error("busy", f"another controller ({self._client.peer}) is connected")))
            except OSError:
                pass
            sock.close()
            return
        sock.setblocking(False)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        c = _Client(sock, peer, P.FrameReader(self.max_frame), bytearray(), time.monotonic() + _HELLO_TIMEOUT)
        self._client = c
        self._nonce = secrets.token_bytes(16)
        self._sel.register(sock, selectors.EVENT_READ)
        log.info("controller %s connected", peer)
        hello = P.Hello(
            P.VERSION,
            "server",
            self.sim.name,
            nonce=self._nonce,
            lockstep=self.lockstep,
            rate=self.rate,
            auth_required=self.secret is not None,
        )
        c.outbuf += P.encode(hello)

    def _drop_client(self) -> None:
        c = self._client
        if c is None:
            return
        self._flush()
        if self._client is not c:  # the flush found the link broken and dropped it already
            return
        try:
            self._sel.unregister(c.sock)
        except (KeyError, ValueError):
            pass
        c.sock.close()
        self._client = None
        log.info("controller %s gone", c.peer)

    def _flush(self) -> None:
        c = self._client
        if c is None or not c.outbuf or c.broken:
            return
        try:
            n = c.sock.send(c.outbuf)
            del c.outbuf[:n]
        except (BlockingIOError, InterruptedError):
            pass
        except OSError as exc:
            c.broken = True
            c.outbuf.clear()
            self._fault("disconnected", f"send failed ({exc})", close=True)

    def _read(self) -> None:
        c = self._client
        assert c is not None
        self._rx_at = time.monotonic()
        try:
            data = c.sock.recv(65536)
        except (BlockingIOError, InterruptedError):
            return
        except OSError as exc:
            data = b""
            log.info("recv from %s failed: %s", c.peer, exc)
        if not data:
            if c.reader.pending:
                self._fault("truncated", f"connection closed {c.reader.pending} bytes into a frame", close=True)
            else:
                self._fault("disconnected", "connection closed by the controller", close=True)
            return
        try:
            for payload in c.reader.feed(data):
                self._handle(P.decode(payload))
                if self._client is not c:
                    return
        except P.ProtocolError as exc:  # the stream cannot be trusted any more: stop, report, close
            self._fault(exc.code, exc.text, close=True)

    def _fault(self, code: str, text: str, close: bool) -> None:
        """Stop the robot, log the fault, tell the client (and close its connection if ``close``)."""
        self.faults[code] = self.faults.get(code, 0) + 1
        peer = self._client.peer if self._client is not None else "-"
        if self._client is not None and code == "disconnected":
            self._client.broken = True  # nothing more can reach the peer
        log.warning("FAULT %s from %s: %s", code, peer, text)
        self._stop(code, max(0.0, time.monotonic() - self._rx_at), text)  # from the faulty data's arrival
        c = self._client
        if c is not None and not c.broken:
            c.outbuf += P.encode(P.Error(code, text))
        if close:
            self._drop_client()

    def _handle(self, msg: P.Message) -> None:
        c = self._client
        assert c is not None
        if c.hello is None:
            if not isinstance(msg, P.Hello) or msg.role != "client":
                raise P.ProtocolError("unexpected", f"expected the client's hello, got a {msg.TYPE}")
            self._greet(msg)
            return
        if isinstance(msg, P.Command):
            self._command(msg)
        elif isinstance(msg, P.Stop):
            self._stop("client_stop", 0.0, f"the controller asked for a stop ({msg.reason})")
        else:
            self.faults["unexpected"] = self.faults.get("unexpected", 0) + 1
            log.warning("FAULT unexpected from %s: a %s after the hello (ignored)", c.peer, msg.TYPE)
            c.outbuf += P.encode(P.Error("unexpected", f"a {msg.TYPE} after the hello"))

    def _greet(self, hello: P.Hello) -> None:
        c = self._client
        assert c is not None
        if self.secret is not None:
            expected = P.auth_tag(self.secret, self._nonce, hello)
            if not hello.auth or not _compare(expected, hello.auth):
                raise P.ProtocolError("auth", "the hello's HMAC is missing or wrong")
        if hello.robot != self.sim.name:
            raise P.ProtocolError("robot", f"the controller expects robot {hello.robot!r}, this is {self.sim.name!r}")
        if not (math.isfinite(hello.dt) and 0.0 < hello.dt <= 1.0):
            raise P.ProtocolError("malformed", f"hello.dt: expected a control period in (0, 1] s, got {hello.dt}")
        if hello.start and (self.lockstep or not self.sim.initialised):
            # real time: the robot stays where it is between controllers (a restarted server starts where
            # the first one says); lock-step: every controller starts a new, reproducible run
            self.sim.reset(hello.start, hello.base)
            self.sim.initialised = True
        c.hello = hello
        self._last_seq = -1
        self._first_state_seq = self._state_seq + 1
        log.info("controller %s: hello ok, dt %g s, watchdog %.0f ms", c.peer, hello.dt, 1e3 * self.watchdog)
        self._publish(self.now())

    def _command(self, cmd: P.Command) -> None:
        t = self.now()
        bad = self.sim.check(cmd.velocity)
        if bad is None and cmd.seq <= self._last_seq:
            bad = "bad_command", f"sequence {cmd.seq} not newer than {self._last_seq} (a replay?)"
        if bad is None and not t < cmd.deadline:
            bad = "stale", f"command {cmd.seq} arrived {1e3 * (t - cmd.deadline):.1f} ms past its deadline"
        if bad is None and self.lockstep and cmd.state_seq != self._state_seq:
            bad = "stale", f"command {cmd.seq} answers state {cmd.state_seq}, the latest is {self._state_seq}"
        if bad is not None:
            self._fault(bad[0], bad[1], close=False)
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


def _compare(a: bytes, b: bytes) -> bool:
    import hmac

    return hmac.compare_digest(a, b)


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
