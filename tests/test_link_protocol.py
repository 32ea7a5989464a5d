"""The link's wire protocol: frames, messages, poses and the hello's HMAC (no sockets)."""

from __future__ import annotations

import struct
import subprocess

import msgpack
import numpy as np
import pinocchio as pin
import pytest
from link_support import COMMAND

from qpucm.link import protocol as P

MESSAGES: list[P.Message] = [
    P.Hello(P.VERSION, "server", "panda", nonce=b"\x01" * 16, lockstep=True, rate=1000.0, auth_required=True),
    P.Hello(P.VERSION, "client", "none", dt=0.01, start=tuple(range(12)), auth=b"tag"),
    P.State(7, 1.25, tuple(float(i) for i in range(12)), q=(0.1, 0.2), velocity=(0.0, 0.0), reason="watchdog"),
    P.Command(3, 7, (1e-3, 0.0, 0.0, 0.0, 0.0, -0.5), 1.3),
    P.Stop("end of path"),
    P.Error("busy", "another controller is connected"),
]


@pytest.mark.parametrize("msg", MESSAGES, ids=lambda m: m.TYPE)
def test_every_message_survives_a_round_trip(msg: P.Message) -> None:
    frame = P.encode(msg)
    assert struct.unpack("!I", frame[:4])[0] == len(frame) - 4
    assert P.decode(frame[4:]) == msg


def test_frames_split_anywhere_are_reassembled() -> None:
    stream = b"".join(P.encode(m) for m in MESSAGES)
    reader = P.FrameReader()
    out = []
    for i in range(0, len(stream), 7):
        out += [P.decode(p) for p in reader.feed(stream[i : i + 7])]
    assert out == MESSAGES and reader.pending == 0
    reader.feed(P.encode(MESSAGES[0])[:10])
    assert reader.pending == 10  # a truncated frame, if the stream ends here


@pytest.mark.parametrize(
    ("header", "code"), [(struct.pack("!I", 0), "malformed"), (struct.pack("!I", P.MAX_FRAME + 1), "oversized")]
)
def test_a_bad_length_is_a_fault_before_reading_the_body(header: bytes, code: str) -> None:
    with pytest.raises(P.ProtocolError) as err:
        P.FrameReader().feed(header)
    assert err.value.code == code


@pytest.mark.parametrize(
    ("payload", "match"),
    [
        (b"\xc1\xc1", "not msgpack"),
        (msgpack.packb([1, 2, 3]), "known 'type'"),
        (msgpack.packb({"type": "command", "seq": 1, "state_seq": 1, "velocity": [0.0]}), "without 'deadline'"),
        (msgpack.packb({"type": "command", "seq": "1", "state_seq": 1, "velocity": [], "deadline": 1.0}), "seq"),
        (msgpack.packb({"type": "stop", "reason": "x", "extra": 1}), "unknown field"),
        (msgpack.packb({"type": "command", "seq": 1, "state_seq": 1, "velocity": ["a"], "deadline": 1.0}), "numbers"),
    ],
)
def test_malformed_payloads_are_refused_with_a_reason(payload: bytes, match: str) -> None:
    with pytest.raises(P.ProtocolError, match=match) as err:
        P.decode(payload)
    assert err.value.code == "malformed"


def test_nan_decodes_so_that_the_receiver_can_name_it() -> None:
    cmd = P.decode(P.encode(P.Command(1, 1, (float("nan"),) * 6, 1.0))[4:])
    assert isinstance(cmd, P.Command) and not P.finite(cmd.velocity)


def test_a_hello_of_another_version_is_a_version_fault() -> None:
    with pytest.raises(P.ProtocolError) as err:
        P.decode(msgpack.packb({"type": "hello", "version": 1, "role": "client", "robot": "none", "dt": 0.01}))
    assert err.value.code == "version"


def test_poses_cross_the_wire_exactly() -> None:
    M = pin.SE3(pin.exp3(np.array([0.3, -0.2, 0.1])), np.array([0.01, -0.02, 0.3]))
    back = pin.SE3(P.pose_from_wire(P.decode(P.encode(P.State(1, 0.0, P.pose_to_wire(M)))[4:]).pose))  # type: ignore[union-attr]
    assert np.array_equal(back.homogeneous, M.homogeneous)
    with pytest.raises(P.ProtocolError):
        P.pose_from_wire((1.0,) * 12)  # not a rotation


def test_the_hmac_binds_the_nonce_and_every_field() -> None:
    h = P.Hello(P.VERSION, "client", "none", dt=0.01)
    tag = P.auth_tag(b"k", b"n1", h)
    assert tag == P.auth_tag(b"k", b"n1", P.Hello(P.VERSION, "client", "none", dt=0.01, auth=b"ignored"))
    assert tag != P.auth_tag(b"k", b"n2", h) and tag != P.auth_tag(b"k2", b"n1", h)
    assert tag != P.auth_tag(b"k", b"n1", P.Hello(P.VERSION, "client", "none", dt=0.02))


def test_link_commands_have_help_and_refuse_bad_input() -> None:
    for command in (["serve-sim"], ["drive"]):
        out = subprocess.run([*COMMAND, *command, "--help"], capture_output=True, text=True, timeout=60)
        assert out.returncode == 0 and "usage: qpucm" in out.stdout
    out = subprocess.run([*COMMAND, "serve-sim", "--rate", "0"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and out.stderr.strip() == "qpucm: error: rate: expected a finite number > 0, got 0.0"
    out = subprocess.run([*COMMAND, "serve-sim", "--port", "70000"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and "--port: expected an integer in 0 .. 65535" in out.stderr
    bad = ["drive", "paper-rcm-helix", "--camera-rate", "20", "--camera-noise-mm", "-1"]
    out = subprocess.run([*COMMAND, *bad], capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and "--camera-noise-mm: expected" in out.stderr and "Traceback" not in out.stderr


def test_drive_without_a_server_fails_after_its_reconnect_timeout() -> None:
    import socket

    with socket.socket() as probe:  # a port nobody listens on
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    args = ["drive", "paper-rcm-helix", "--port", str(port), "--reconnect-timeout", "0.5", "--out", "/nonexistent"]
    out = subprocess.run([*COMMAND, *args], capture_output=True, text=True, timeout=60)
    assert out.returncode == 1
    assert out.stderr.strip().splitlines()[-1].startswith("qpucm: run failed: LinkError: disconnected: cannot reach")


def test_the_hmac_covers_exactly_a_fixed_array_of_the_clients_fields() -> None:
    import hashlib
    import hmac

    h = P.Hello(P.VERSION, "client", "panda", dt=0.01, start=(0.5,) * 7, base=P.pose_to_wire(pin.SE3.Identity()))
    body = msgpack.packb([2, "client", "panda", 0.01, [0.5] * 7, list(P.pose_to_wire(pin.SE3.Identity()))])
    assert body[:2] == b"\x96\x02"  # a fixarray of 6, then the positive fixint 2
    assert P.auth_tag(b"k", b"n" * 16, h) == hmac.new(b"k", b"n" * 16 + body, hashlib.sha256).digest()
    no_start = P.Hello(P.VERSION, "client", "none", dt=1)
    body = msgpack.packb([2, "client", "none", 1.0, [], []])
    assert P.auth_tag(b"k", b"n", no_start) == hmac.new(b"k", b"n" + body, hashlib.sha256).digest()


def test_each_roles_hello_carries_only_its_own_fields() -> None:
    server = msgpack.unpackb(P.encode(MESSAGES[0])[4:])
    assert set(server) == {"type", "version", "role", "robot", "nonce", "lockstep", "rate", "auth_required"}
    client = msgpack.unpackb(P.encode(P.Hello(P.VERSION, "client", "none", dt=0.01))[4:])
    assert set(client) == {"type", "version", "role", "robot", "dt"}  # empty start, base, auth: absent
    for field, value in (("nonce", b""), ("lockstep", False), ("rate", 0.0), ("auth_required", False)):
        with pytest.raises(P.ProtocolError, match=f"hello.{field}: not a field of the client's hello"):
            P.decode(msgpack.packb({**client, field: value}))
    with pytest.raises(P.ProtocolError, match="hello.dt: not a field of the server's hello"):
        P.decode(msgpack.packb({**server, "dt": 0.01}))
    with pytest.raises(P.ProtocolError, match="without 'dt'"):
        P.decode(msgpack.packb({k: v for k, v in client.items() if k != "dt"}))
    with pytest.raises(P.ProtocolError, match="hello.role"):
        P.decode(msgpack.packb({**client, "role": ["client"]}))


def test_text_is_escaped_and_cut_for_the_log() -> None:
    assert P.printable("a\nb\r\x1b[2J\u2028é\\n") == "a\\nb\\r\\x1b[2J\\u2028\\xe9\\n"
    assert P.printable(P.printable("x\ny")) == P.printable("x\ny")  # escaping twice changes nothing
    cut = P.printable("z" * 1000)
    assert cut == "z" * P.MAX_TEXT + "... (744 more characters)"
    assert P.printable("\n" * 200, 10) == "\\n" * 5 + "... (195 more characters)"
