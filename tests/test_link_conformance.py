"""Conformance: a controller client written from ``docs/link-protocol.md`` alone, against qpucm's server.

The client (``SpecClient`` and the helpers above the line "the tests") uses only ``socket``,
``struct``, ``hmac``, ``hashlib``, ``math``, ``time`` and ``msgpack``; it imports nothing of qpucm
(asserted by reading this file's imports). Only the tests' fixture starts the server through qpucm,
in a thread of this process, over a real socket on loopback.
"""

from __future__ import annotations

import hashlib
import hmac
import math
import socket
import struct
import time
from collections.abc import Iterator
from typing import Any

import msgpack
import pytest

VERSION = 2
IDENTITY = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]  # translation, then R row by row


class SpecClient:
    """A controller client from the specification: frames, hellos, the HMAC, states, commands, stops."""

    def __init__(self, port: int, timeout: float = 5.0) -> None:
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=timeout)
        self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.buf = b""
        self.server_hello: dict[str, Any] = {}

    def send(self, msg: dict[str, Any]) -> None:
        payload = msgpack.packb(msg, use_bin_type=True)
        assert 1 <= len(payload) <= 65536
        self.sock.sendall(struct.pack("!I", len(payload)) + payload)  # 4-byte big-endian length, then the map

    def receive(self, timeout: float = 5.0) -> dict[str, Any]:
        """The next message; ConnectionError when the server closes the link."""
        self.sock.settimeout(timeout)
        while True:
            if len(self.buf) >= 4:
                (n,) = struct.unpack("!I", self.buf[:4])
                assert 1 <= n <= 65536
                if len(self.buf) >= 4 + n:
                    payload, self.buf = self.buf[4 : 4 + n], self.buf[4 + n :]
                    msg = msgpack.unpackb(payload, raw=False)
                    assert isinstance(msg, dict) and isinstance(msg["type"], str)
                    return msg
            data = self.sock.recv(65536)
            if not data:
                raise ConnectionError("closed")
            self.buf += data

    def state(self, pred: Any = None, timeout: float = 5.0) -> dict[str, Any]:
        """The first state (that satisfies ``pred``), skipping other messages but errors."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            msg = self.receive(max(0.01, end - time.monotonic()))
            if msg["type"] == "error":
                raise AssertionError(f"error {msg['code']}: {msg.get('text')}")
            if msg["type"] == "state" and (pred is None or pred(msg)):
                return msg
        raise AssertionError("no such state")

    def handshake(self, robot: str = "none", dt: float = 0.02, secret: bytes | None = None, **extra: Any) -> None:
        """Read the server's hello, send ours (signed if the server asks)."""
        h = self.receive()
        if h["type"] == "error" and h["code"] == "busy":  # the last controller is not gone yet
            raise ConnectionRefusedError(h.get("text"))
        assert h["type"] == "hello" and h["version"] == VERSION and h["role"] == "server"
        assert set(h) == {"type", "version", "role", "robot", "nonce", "lockstep", "rate", "auth_required"}
        assert isinstance(h["nonce"], bytes) and len(h["nonce"]) == 16
        self.server_hello = h
        hello: dict[str, Any] = {"type": "hello", "version": VERSION, "role": "client", "robot": robot, "dt": dt}
        hello.update(extra)
        if h["auth_required"]:
            assert secret is not None
            hello["auth"] = auth(secret, h["nonce"], hello)
        self.send(hello)

    def close(self) -> None:
        self.sock.close()


def connect(port: int, **hello: Any) -> SpecClient:
    """A client that has sent its hello, retrying for 2 s while the server answers ``busy``."""
    end = time.monotonic() + 2.0
    while True:
        c = SpecClient(port)
        try:
            c.handshake(**hello)
            return c
        except ConnectionRefusedError:
            c.close()
            if time.monotonic() > end:
                raise
            time.sleep(0.01)


def auth(secret: bytes, nonce: bytes, hello: dict[str, Any]) -> bytes:
    """HMAC-SHA256(secret, nonce || msgpack([version, role, robot, dt, start, base])), reals as float 64."""
    body = [
        hello["version"],
        hello["role"],
        hello["robot"],
        float(hello["dt"]),
        [float(x) for x in hello.get("start", [])],
        [float(x) for x in hello.get("base", [])],
    ]
    return hmac.new(secret, nonce + msgpack.packb(body, use_bin_type=True), hashlib.sha256).digest()


# -- the tests ---------------------------------------------------------------------------------------

SECRET = b"conformance secret"
V = [0.002, 0.0, 0.0, 0.0, 0.0, 0.0]  # 2 mm/s along x of R_e [m/s, rad/s]


@pytest.fixture(params=[None, SECRET], ids=["no auth", "auth"])
def server(request: pytest.FixtureRequest) -> Iterator[int]:
    from link_support import ThreadServer  # the server through qpucm; the client above knows nothing of it

    with ThreadServer(secret=request.param) as srv:
        yield srv.port


def test_the_client_uses_nothing_of_qpucm() -> None:
    import ast
    import pathlib

    text = pathlib.Path(__file__).read_text(encoding="utf-8")
    client_part = text.split("# -- the tests ---")[0]  # the module's docstring, imports and the client
    names = set()
    for node in ast.walk(ast.parse(client_part)):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module is not None:
            names.add(node.module)
    allowed = {"__future__", "hashlib", "hmac", "math", "socket", "struct", "time", "msgpack"}
    allowed |= {"collections.abc", "typing", "pytest"}  # annotations, and the tests' fixture decorator
    assert names <= allowed, names - allowed
    assert not [n for n in names if n.startswith("qpucm")]


def test_handshake_states_commands_motion_and_stop(server: int) -> None:
    c = SpecClient(server)
    c.handshake(secret=SECRET, start=IDENTITY)
    first = c.state()
    assert first["stopped"] is True and first["pose"] == IDENTITY and first["command_seq"] == -1
    assert first["seq"] >= 1 and math.isfinite(first["t"])
    s, seq = first, 0
    for _ in range(5):  # answer each state, as a controller does
        seq += 1
        c.send({"type": "command", "seq": seq, "state_seq": s["seq"], "velocity": V, "deadline": s["t"] + 0.1})
        s = c.state(lambda x, n=seq: x["command_seq"] == n)
        assert s["stopped"] is False and s["velocity"] == V
        time.sleep(0.02)
    moved = c.state(lambda x: x["seq"] > s["seq"])
    assert moved["pose"][0] > 1e-6  # the robot moved along x
    assert moved["pose"][1:3] == [0.0, 0.0]
    c.send({"type": "stop", "reason": "conformance: done"})
    stop = c.state(lambda x: x["stopped"] and x["reason"] == "client_stop")
    assert stop["velocity"] == [0.0] * 6
    later = c.state(lambda x: x["seq"] > stop["seq"] + 2)
    assert later["pose"] == stop["pose"] and later["stopped"]  # it stays where it stopped
    c.close()


def test_ints_where_reals_are_specified(server: int) -> None:
    c = SpecClient(server)
    c.handshake(dt=1, secret=SECRET, start=[0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1])  # ints: the HMAC reads them as floats
    s = c.state()
    deadline = math.floor(s["t"]) + 30  # an int
    c.send({"type": "command", "seq": 1, "state_seq": s["seq"], "velocity": [0, 0, 0, 0, 0, 0], "deadline": deadline})
    assert c.state(lambda x: x["command_seq"] == 1)["stopped"] is False
    c.close()


def test_refusals_are_errors_then_a_close(server: int) -> None:
    c = SpecClient(server)
    c.handshake(secret=SECRET, nonce=b"\x00" * 16)  # a server's field in the client's hello
    err = c.receive()
    assert err["type"] == "error" and err["code"] == "malformed" and "nonce" in err["text"]
    with pytest.raises(ConnectionError):
        c.receive()
    c.close()
    c = SpecClient(server)
    c.handshake(robot="panda", secret=SECRET)
    assert c.receive()["code"] == "robot"
    c.close()


def test_without_the_secret_a_server_that_asks_refuses(server: int) -> None:
    c = SpecClient(server)
    c.handshake(secret=b"not the secret")
    if not c.server_hello["auth_required"]:
        assert c.state()["type"] == "state"  # no secret asked: any hello of the right robot gets in
    else:
        assert c.receive()["code"] == "auth"
    c.close()


def test_sequence_and_deadline_rules(server: int) -> None:
    c = SpecClient(server)
    c.handshake(secret=SECRET)
    s = c.state()
    top = 2**63 - 1
    c.send({"type": "command", "seq": top, "state_seq": s["seq"], "velocity": V, "deadline": s["t"] + 5})
    assert c.state(lambda x: x["command_seq"] == top)["stopped"] is False
    c.send({"type": "command", "seq": top, "state_seq": s["seq"], "velocity": V, "deadline": s["t"] + 5})
    replay = c.state(lambda x: x["stopped"] and x["reason"] == "bad_command")  # nothing is newer than 2^63-1
    assert replay["command_seq"] == top
    c.close()
    c = connect(server, secret=SECRET)
    s = c.state()
    c.send({"type": "command", "seq": 1, "state_seq": s["seq"], "velocity": V, "deadline": math.inf})
    stop = c.state(lambda x: x["reason"] == "nonfinite")  # the first state may still say "disconnected"
    assert stop["stopped"] and stop["command_seq"] == -1
    c.close()
