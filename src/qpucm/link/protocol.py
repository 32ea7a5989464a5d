"""The qpucm robot link, version 1: length-prefixed msgpack frames and their five messages.

The specification is ``docs/link-protocol.md``. In short: every frame is a 4-byte big-endian
unsigned payload length (1 .. :data:`MAX_FRAME`) then a msgpack map with a ``"type"`` key:
``hello``, ``state``, ``command``, ``stop`` or ``error``. Times are seconds on the *server's*
clock; poses are 12 floats (translation [m], then the rotation matrix row by row) in the world.
"""

from __future__ import annotations

import hashlib
import hmac
import math
import struct
from dataclasses import MISSING, asdict, dataclass, fields
from typing import Any, ClassVar

import msgpack
import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ..errors import QpucmError

__all__ = [
    "MAX_FRAME",
    "REASONS",
    "VERSION",
    "Command",
    "Error",
    "FrameReader",
    "HELLO_FIELDS",
    "Hello",
    "MAX_TEXT",
    "SEQ_MAX",
    "Message",
    "ProtocolError",
    "State",
    "Stop",
    "auth_tag",
    "decode",
    "encode",
    "finite",
    "pose_from_wire",
    "pose_to_wire",
    "printable",
]

VERSION = 2
#: Largest payload [bytes] a peer accepts; a longer header is a fault ("oversized").
MAX_FRAME = 65536
#: Largest command sequence number; a connection's first command may have any seq in 1 .. SEQ_MAX.
SEQ_MAX = 2**63 - 1
#: Characters of free text (``stop.reason``, ``error.text``) a receiver keeps; the rest is cut.
MAX_TEXT = 256
_HEADER = struct.Struct("!I")

#: Why the robot stopped or a peer refused something (``State.reason``, ``Error.code``).
REASONS: dict[str, str] = {
    "": "moving, or at rest since start",
    "watchdog": "no valid command within the watchdog period",
    "expired": "the active command reached its deadline",
    "stale": "a command arrived past its deadline",
    "nonfinite": "a command with NaN or inf",
    "over_limit": "a command beyond the velocity limits",
    "bad_command": "a command of the wrong size, or its seq out of 1 .. SEQ_MAX or not newer than the last",
    "malformed": "a frame that is not a valid message",
    "oversized": "a frame longer than MAX_FRAME",
    "truncated": "the connection ended inside a frame",
    "version": "a protocol version mismatch",
    "auth": "a missing or wrong HMAC in the hello",
    "robot": "the client expects another robot",
    "busy": "another controller is connected",
    "disconnected": "the controller's connection closed",
    "client_stop": "the controller asked for a stop",
    "unexpected": "a message the receiver does not expect now",
    "no_hello": "a connection sent no valid hello within the server's hello deadline",
    "idle": "the controller sent no command within the server's idle limit",
    "internal": "a bug in the server (logged with its traceback)",
}


class ProtocolError(QpucmError):
    """A peer broke the protocol; ``code`` is one of :data:`REASONS`."""

    def __init__(self, code: str, text: str) -> None:
        self.code = code
        self.text = text
        super().__init__(f"{code}: {text}")


@dataclass(frozen=True)
class Hello:
    """First message each way. The server sends ``nonce``, ``lockstep``, ``rate`` [Hz] and
    ``auth_required``; the client answers with ``dt`` (its control period [s]), for a simulated
    robot its ``start`` (a pose, 12 floats, or a configuration q) and ``base`` (12 floats, the
    robot's base), and ``auth``: the HMAC-SHA256 of the hello (see :func:`auth_tag`) when the
    server asks for one. Each role's hello carries only its own fields (:data:`HELLO_FIELDS`)."""

    TYPE: ClassVar[str] = "hello"
    version: int
    role: str
    robot: str
    nonce: bytes = b""
    lockstep: bool = False
    rate: float = 0.0
    auth_required: bool = False
    dt: float = 0.0
    start: tuple[float, ...] = ()
    base: tuple[float, ...] = ()
    auth: bytes = b""


@dataclass(frozen=True)
class State:
    """The robot's state at server time ``t`` [s]: ``pose`` of R_e (12 floats, world), ``q`` (empty
    without a robot), the ``velocity`` being applied, and whether it is ``stopped`` and why
    (``reason``, one of :data:`REASONS`; ``stop_latency`` [s]: from the fault's start to the stop,
    on the server's clock). ``command_seq`` is the last command accepted."""

    TYPE: ClassVar[str] = "state"
    seq: int
    t: float
    pose: tuple[float, ...]
    q: tuple[float, ...] = ()
    velocity: tuple[float, ...] = ()
    stopped: bool = True
    reason: str = ""
    stop_latency: float = 0.0
    command_seq: int = -1


@dataclass(frozen=True)
class Command:
    """A velocity command: a twist (6,) in R_e [m/s, rad/s] without a robot, joint velocities (nv,)
    with one. ``seq`` increases strictly; ``state_seq`` is the state it answers; it is void from
    ``deadline`` [s, server clock] on."""

    TYPE: ClassVar[str] = "command"
    seq: int
    state_seq: int
    velocity: tuple[float, ...]
    deadline: float


@dataclass(frozen=True)
class Stop:
    """Stop the robot now (zero velocity); the link stays open."""

    TYPE: ClassVar[str] = "stop"
    reason: str = "client_stop"


@dataclass(frozen=True)
class Error:
    """A refusal or a fault report: ``code`` (one of :data:`REASONS`) and a sentence."""

    TYPE: ClassVar[str] = "error"
    code: str
    text: str = ""


Message = Hello | State | Command | Stop | Error
_TYPES: dict[str, type[Any]] = {cls.TYPE: cls for cls in (Hello, State, Command, Stop, Error)}
_FLOAT_SEQ = ("start", "base", "pose", "q", "velocity")

#: The fields of each role's hello: (required, optional). Another role's field is ``malformed``.
HELLO_FIELDS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "server": (("version", "role", "robot", "nonce", "lockstep", "rate", "auth_required"), ()),
    "client": (("version", "role", "robot", "dt"), ("start", "base", "auth")),
}


def encode(msg: Message) -> bytes:
    """The frame of ``msg``: 4-byte length then the msgpack map (a hello: its role's fields only,
    a client's optional ones only when not empty)."""
    items = asdict(msg)
    if isinstance(msg, Hello) and msg.role in HELLO_FIELDS:
        required, optional = HELLO_FIELDS[msg.role]
        items = {k: v for k, v in items.items() if k in required or (k in optional and v)}
    d = {"type": msg.TYPE, **{k: list(v) if isinstance(v, tuple) else v for k, v in items.items()}}
    payload = msgpack.packb(d, use_bin_type=True)
    if len(payload) > MAX_FRAME:
        raise ProtocolError("oversized", f"a {msg.TYPE} of {len(payload)} bytes (max {MAX_FRAME})")
    return _HEADER.pack(len(payload)) + payload


def decode(payload: bytes) -> Message:
    """The message in one frame's payload; raises :class:`ProtocolError` ("malformed", "version").

    Types are checked here; values (NaN, limits, deadlines) are the receiver's business.
    """
    try:
        d = msgpack.unpackb(payload, raw=False, strict_map_key=True)
    except Exception as exc:  # msgpack raises several unrelated types on garbage
        raise ProtocolError("malformed", f"not msgpack ({type(exc).__name__}: {exc})") from None
    if not isinstance(d, dict) or d.get("type") not in _TYPES:
        raise ProtocolError("malformed", "not a map with a known 'type'")
    cls = _TYPES[d.pop("type")]
    required: tuple[str, ...] = tuple(f.name for f in fields(cls) if f.default is MISSING)
    if cls is Hello:
        if d.get("version") != VERSION:
            raise ProtocolError(
                "version", f"protocol version {printable(repr(d.get('version')))}, this peer speaks {VERSION}"
            )
        role = d.get("role")
        if not isinstance(role, str) or role not in HELLO_FIELDS:
            raise ProtocolError("malformed", f"hello.role: expected 'server' or 'client', got {printable(repr(role))}")
        required, optional = HELLO_FIELDS[role]
        foreign = sorted(k for k in d if k not in required and k not in optional and k in Hello.__dataclass_fields__)
        if foreign:
            raise ProtocolError("malformed", f"hello.{foreign[0]}: not a field of the {role}'s hello")
    kwargs: dict[str, Any] = {}
    for f in fields(cls):
        if f.name not in d:
            if f.name in required:
                raise ProtocolError("malformed", f"{cls.TYPE} without '{f.name}'")
            continue
        kwargs[f.name] = _checked(cls.TYPE, f.name, d.pop(f.name))
    if d:
        raise ProtocolError("malformed", f"{cls.TYPE} with unknown field(s) {printable(repr(sorted(map(str, d))))}")
    return cls(**kwargs)


_KIND: dict[str, type] = {
    "version": int,
    "seq": int,
    "state_seq": int,
    "command_seq": int,
    "role": str,
    "robot": str,
    "reason": str,
    "code": str,
    "text": str,
    "nonce": bytes,
    "auth": bytes,
    "lockstep": bool,
    "auth_required": bool,
    "stopped": bool,
    "rate": float,
    "dt": float,
    "t": float,
    "deadline": float,
    "stop_latency": float,
}


def _checked(kind: str, name: str, value: Any) -> Any:
    """``value`` as field ``name`` holds it; a msgpack int is accepted (and converted) where a real is."""
    if name in _FLOAT_SEQ:
        if not isinstance(value, list) or len(value) > 64 or not all(_is_number(x) for x in value):
            raise ProtocolError("malformed", f"{kind}.{name}: expected a list of numbers")
        return tuple(float(x) for x in value)
    want = _KIND[name]
    if want is float and _is_number(value):
        return float(value)
    if want is int and isinstance(value, int) and not isinstance(value, bool):
        return value
    if want in (str, bytes, bool) and type(value) is want:
        return value
    raise ProtocolError("malformed", f"{kind}.{name}: expected {want.__name__}, got {type(value).__name__}")


def _is_number(x: object) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


class FrameReader:
    """Splits a byte stream into frame payloads; a length of 0 or above ``max_frame`` is a fault."""

    def __init__(self, max_frame: int = MAX_FRAME) -> None:
        self.max_frame = max_frame
        self._buf = bytearray()

    @property
    def pending(self) -> int:
        """Bytes received but not yet part of a complete frame (> 0 at EOF: a truncated frame)."""
        return len(self._buf)

    def feed(self, data: bytes) -> list[bytes]:
        """Append ``data``; return the complete payloads it finishes, in order."""
        self._buf += data
        out: list[bytes] = []
        while len(self._buf) >= _HEADER.size:
            (n,) = _HEADER.unpack_from(self._buf)
            if n == 0 or n > self.max_frame:
                self._buf.clear()
                code = "oversized" if n else "malformed"
                raise ProtocolError(code, f"frame length {n} (expected 1 .. {self.max_frame})")
            if len(self._buf) < _HEADER.size + n:
                break
            out.append(bytes(self._buf[_HEADER.size : _HEADER.size + n]))
            del self._buf[: _HEADER.size + n]
        return out


def pose_to_wire(M: pin.SE3) -> tuple[float, ...]:
    """12 floats: the translation [m], then the rotation matrix row by row (exact, no quaternion)."""
    return (*M.translation.tolist(), *M.rotation.reshape(-1).tolist())


def pose_from_wire(x: tuple[float, ...], name: str = "pose") -> pin.SE3:
    """The ``pinocchio.SE3`` of :func:`pose_to_wire`; raises :class:`ProtocolError` naming field
    ``name`` if it is not a pose."""
    a: NDArray[np.float64] = np.asarray(x, dtype=float)
    if a.shape != (12,) or not np.all(np.isfinite(a)):
        raise ProtocolError(
            "malformed", f"{name}: expected a pose, 12 finite floats (translation [m], rotation row by row)"
        )
    R = a[3:].reshape(3, 3)
    if np.abs(R.T @ R - np.eye(3)).max() > 1e-6 or np.linalg.det(R) < 0.0:
        raise ProtocolError("malformed", f"{name}: the rotation must be orthonormal (to 1e-6) with det +1")
    return pin.SE3(R.copy(), a[:3].copy())


def auth_tag(secret: bytes, nonce: bytes, hello: Hello) -> bytes:
    """HMAC-SHA256 of the client's hello: ``HMAC(secret, nonce || msgpack([version, role, robot,
    dt, start, base]))``, every real as a float 64, absent ``start``/``base`` as empty arrays."""
    body = [hello.version, hello.role, hello.robot, float(hello.dt), [float(x) for x in hello.start]]
    body.append([float(x) for x in hello.base])
    return hmac.new(secret, nonce + msgpack.packb(body, use_bin_type=True), hashlib.sha256).digest()


def finite(values: tuple[float, ...]) -> bool:
    """True if every value is a finite float."""
    return all(math.isfinite(v) for v in values)


def printable(text: str, limit: int = MAX_TEXT) -> str:
    """``text`` safe for one log line: every character outside printable ASCII escaped (a newline
    as ``\\n``, ESC as ``\\x1b``, U+2028 as ``\\u2028``), cut to ``limit`` characters with a count
    of the characters left out. Applying it twice changes nothing more (backslashes are kept)."""
    out: list[str] = []
    n = 0
    for i, ch in enumerate(text):
        e = ch if " " <= ch <= "~" else ch.encode("unicode_escape").decode("ascii")
        if n + len(e) > limit:
            return "".join(out) + f"... ({len(text) - i} more characters)"
        out.append(e)
        n += len(e)
    return "".join(out)
