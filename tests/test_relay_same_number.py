"""A relay socket named after a pty's number, served by a logger that does not hold that pty.

The socket is keyed by the device number (``chr-136-N``), which a pty
reuses as soon as it is free and which every devpts mount counts from 0,
while /tmp/legswing-<uid> is shared: a logger left on a vanished pty, or
on another mount's pty of the same number, serves the same name. Such a
logger is played here by a child process that listens on the name and
holds no lock. Neither a command client nor a new logger of the port may
take it for the port's logger (the flake of docs/lab/2026-12-21-flakes.md).
"""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest

from legswing.host.device import locate, relay
from legswing.host.device.port import close_port, open_port

_LISTEN = ("import socket, sys; s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM); "
           "s.bind(sys.argv[1]); s.listen(8); print('up', flush=True); sys.stdin.read()")


@pytest.fixture
def private_base(monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    """A RELAY_BASE of this test's own: no other session's sockets in it."""
    base = Path(tempfile.mkdtemp(prefix="legswing-test-", dir="/tmp"))
    monkeypatch.delenv("XDG_RUNTIME_DIR", raising=False)
    monkeypatch.setattr(locate, "RELAY_BASE", base)
    yield base
    shutil.rmtree(base, ignore_errors=True)


@pytest.fixture
def pts() -> Iterator[str]:
    master, slave = os.openpty()
    try:
        yield os.ttyname(slave)
    finally:
        os.close(slave)
        os.close(master)


@pytest.fixture
def foreign(private_base: Path, pts: str) -> Iterator[subprocess.Popen[str]]:
    """Another process listening on ``pts``'s relay name, holding no lock on ``pts``."""
    proc = subprocess.Popen([sys.executable, "-c", _LISTEN, str(relay.socket_path(pts))],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None and proc.stdout.readline() == "up\n"  # listening now
        yield proc
    finally:
        proc.kill()
        proc.wait()


def test_a_client_is_not_connected_to_a_logger_that_does_not_hold_its_port(
        pts: str, foreign: subprocess.Popen[str]) -> None:
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
        s.connect(str(relay.socket_path(pts)))
        assert locate.peer_cred(s)[0] == foreign.pid  # it does listen on the port's name
    assert locate.lock_holder(pts) is None
    assert relay.connect(pts) is None  # nobody holds the port: the command opens it itself


def test_the_port_s_own_logger_takes_the_name_over_and_is_the_one_found(
        pts: str, foreign: subprocess.Popen[str]) -> None:
    port = open_port(pts)  # locked, as the logger holds its port before its relay starts
    try:
        foreign_inode = os.lstat(relay.socket_path(pts)).st_ino
        server = relay.RelayServer(pts)  # not "another legswing log is recording"
        try:
            conn = relay.connect(pts)
            assert conn is not None
            with conn:
                assert locate.peer_cred(conn)[0] == os.getpid()
            # the other logger's cleanup leaves the name it no longer owns
            locate.unpublish(server.path, None, foreign_inode)
            assert os.lstat(server.path).st_ino != foreign_inode
            with pytest.raises(relay.RelayBusyError, match=f"pid {os.getpid()}"):
                relay.RelayServer(pts)  # the port's own logger is busy indeed
        finally:
            server.close()
        assert not os.path.lexists(server.path)
    finally:
        close_port(port)


def test_a_socket_connected_by_name_serves_only_its_lock_holder(
        pts: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    assert locate.serves_port(os.getpid(), pts) is False  # nobody holds it
    port = open_port(pts)
    try:
        assert locate.serves_port(os.getpid(), pts) is True
        assert locate.serves_port(os.getppid(), pts) is False
    finally:
        close_port(port)
    assert locate.serves_port(1, "socket://localhost:1") is True  # no lock to ask
    monkeypatch.setattr(locate, "PROC_LOCKS", tmp_path / "no-proc-locks")  # not Linux
    assert locate.serves_port(1, pts) is True  # nothing to ask: the name is trusted, as before

