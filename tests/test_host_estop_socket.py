"""The e-stop socket on its own: Estop only, answered with the device's Ack, not crowded out.

The real EstopSocket, served by the test as the logger's loop would; the
port it writes to records what it was given (the logger's Link, its two
calls). "Another user" is a forked child that became uid 65534 (nobody),
which needs root (CI runs as root; elsewhere these tests skip, under
CI=true they fail). End to end, with the real logger: test_host_estop_anywhere.py.
"""

from __future__ import annotations

import os
import select
import socket
import time
from collections.abc import Callable

from legswing.host.device import estop_socket as E
from legswing.host.device.locate import Holder
from legswing.host.wire import codec as P
from tests.conftest import NOBODY, fork_as_nobody, need_root


class _Port:
    """What the e-stop socket asks of the logger's Link, recorded."""

    def __init__(self, up: bool = True) -> None:
        self.up = up
        self.flushes = 0
        self.writes: list[tuple[bytes, bool]] = []

    def discard_output(self) -> None:
        self.flushes += 1

    def write(self, data: bytes, *, urgent: bool = False) -> bool:
        self.writes.append((data, urgent))
        return self.up


def _serve_until(door: E.EstopSocket, port: _Port, done: Callable[[], bool],
                 timeout: float = 5.0) -> None:
    """The logger's loop: wait on the socket's descriptors, serve, until ``done``."""
    deadline = time.monotonic() + timeout
    while not done():
        assert time.monotonic() < deadline, "the e-stop socket did not get there"
        select.select(door.wake_fds(), [], [], 0.05)
        door.serve(port)


def _connect(door: E.EstopSocket) -> socket.socket:
    c = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    c.settimeout(5.0)
    c.connect(str(door.path))
    return c


def test_an_estop_is_written_at_once_and_its_ack_goes_back() -> None:
    door, port = E.EstopSocket(), _Port()
    try:
        assert oct(os.lstat(door.path).st_mode & 0o777) == "0o666"
        c = _connect(door)
        c.sendall(P.encode_frame(P.Estop(), seq=41))
        _serve_until(door, port, lambda: bool(port.writes))
        [(data, urgent)] = port.writes
        assert urgent and port.flushes == 1 and isinstance(P.decode_frame(data.strip(b"\0")), P.Estop)
        door.reply(P.Ack(req_seq=41, req_type=P.Estop.TYPE))
        got = c.recv(4096)
        ack = P.decode_frame(got.rstrip(b"\0"))
        assert isinstance(ack, P.Ack) and ack.req_seq == 41
        assert c.recv(4096) == b""  # answered: closed
        assert door.delivered == 1
    finally:
        door.close()
    assert not door.path.exists()


def _answer(c: socket.socket) -> bytes:
    """Everything ``c`` received until the e-stop socket closed it."""
    got = b""
    while data := c.recv(4096):
        got += data
    return got


def test_anything_but_an_estop_is_refused_with_a_reason_and_never_written() -> None:
    door, port = E.EstopSocket(), _Port()
    try:
        junk = (P.encode_frame(P.Start(), seq=1), P.encode_frame(P.SetParam(id=1, value=0.5)),
                b"GET / HTTP/1.0\r\n\r\n\0", b"\x01" * (3 * P.MAX_ENCODED_FRAME))
        for k, data in enumerate(junk, 1):
            c = _connect(door)
            c.sendall(data)
            _serve_until(door, port, lambda k=k: door.refused == k)
            assert _answer(c) == E.REFUSED, data[:20]
            c.close()
        assert port.writes == []
    finally:
        door.close()


def test_an_estop_while_the_port_is_down_says_so() -> None:
    door, port = E.EstopSocket(), _Port(up=False)
    try:
        c = _connect(door)
        c.sendall(P.encode_frame(P.Estop(), seq=5))
        _serve_until(door, port, lambda: door.refused == 1)
        assert _answer(c) == E.NOT_DELIVERED
    finally:
        door.close()


def test_one_account_cannot_crowd_out_anothers_estop() -> None:
    """Root holds far more idle connections than the cap; nobody's e-stop still gets through."""
    need_root()
    door, port = E.EstopSocket(), _Port()
    hogs: list[socket.socket] = []
    try:
        for _ in range(3 * E.MAX_CLIENTS):
            hogs.append(_connect(door))
            door.serve(port)
        assert len(door._clients) <= E.MAX_PER_UID  # root keeps only its newest few

        def estop() -> bytes:
            c = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            c.settimeout(5.0)
            c.connect(str(door.path))
            c.sendall(P.encode_frame(P.Estop(), seq=77))
            return c.recv(4096)

        pid, answer = fork_as_nobody(estop)
        try:
            _serve_until(door, port, lambda: bool(port.writes))
            door.reply(P.Ack(req_seq=77, req_type=P.Estop.TYPE))
            with os.fdopen(answer, "rb") as f:
                got = f.read()
        finally:
            os.waitpid(pid, 0)
        ack = P.decode_frame(got.rstrip(b"\0"))
        assert isinstance(ack, P.Ack) and ack.req_seq == 77, got
    finally:
        for c in hogs:
            c.close()
        door.close()


def test_a_client_finds_only_a_socket_served_by_the_holder() -> None:
    """Sockets under the holder's pid but of another owner, or another pid: never used."""
    door = E.EstopSocket()
    try:
        me = os.getpid()
        assert E.candidates(Holder(me, os.getuid())) == [door.path]
        assert E.candidates(Holder(me, NOBODY)) == []  # not the owner said by the lock
        assert E.candidates(Holder(me + 1, os.getuid())) == []
        conn = E.connect(Holder(me, os.getuid()), 1.0)
        assert conn is not None
        conn.close()
    finally:
        door.close()


def test_sockets_left_by_a_killed_logger_are_swept() -> None:
    pid = os.fork()
    if pid == 0:
        os._exit(0)
    os.waitpid(pid, 0)  # a pid that is gone, as a kill -9'd logger's
    left = E.ESTOP_BASE / f"{E.PREFIX}{pid}-0123456789abcdef.sock"
    s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    s.bind(str(left))
    s.close()
    door = E.EstopSocket()
    try:
        assert not os.path.lexists(left)
        assert door.path.exists()
    finally:
        door.close()
        left.unlink(missing_ok=True)
