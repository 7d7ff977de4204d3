"""The logger's relay socket: only the user who runs the logger commands the motor.

Threat model in docs/host.md. These tests run the real RelayServer and
connect(); "another user" is a child process that drops to uid 65534
(nobody), which needs root (CI runs as root; elsewhere those tests skip,
under CI=true they fail).
"""

from __future__ import annotations

import os
import resource
import shutil
import socket
import stat
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from legswing.host.device import locate, relay
from legswing.host.wire import codec as P
from tests.conftest import NOBODY, become_nobody, need_root, run_as_nobody


@pytest.fixture
def private_base(monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    """A fresh RELAY_BASE (a /tmp of our own, reachable by every user), no XDG_RUNTIME_DIR."""
    base = Path(tempfile.mkdtemp(prefix="legswing-test-", dir="/tmp"))
    base.chmod(0o1777)
    monkeypatch.delenv("XDG_RUNTIME_DIR", raising=False)
    monkeypatch.setattr(locate, "RELAY_BASE", base)
    yield base
    shutil.rmtree(base, ignore_errors=True)


def test_socket_is_0600_in_a_0700_directory_whatever_the_umask(private_base: Path) -> None:
    old = os.umask(0)
    try:
        server = relay.RelayServer("/dev/ttyFAKE0")
    finally:
        os.umask(old)
    try:
        d = os.lstat(server.path.parent)
        assert stat.S_ISDIR(d.st_mode) and stat.S_IMODE(d.st_mode) == 0o700
        assert d.st_uid == os.getuid()
        assert stat.S_IMODE(os.lstat(server.path).st_mode) == 0o600
        assert server.path.parent == private_base / f"legswing-{os.getuid()}"
    finally:
        server.close()


def test_xdg_runtime_dir_does_not_move_the_relay(tmp_path: Path,
                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    """Every shell of the user (with or without XDG_RUNTIME_DIR) finds the same socket."""
    run = tmp_path / "run"
    run.mkdir(mode=0o700)
    monkeypatch.setenv("XDG_RUNTIME_DIR", str(run))
    assert relay.socket_path("/dev/null").parent == Path("/tmp") / f"legswing-{os.getuid()}"


def test_a_directory_made_in_advance_by_another_user_is_refused(private_base: Path) -> None:
    need_root()
    planted = private_base / f"legswing-{os.getuid()}"
    planted.mkdir(mode=0o777)
    os.chown(planted, NOBODY, NOBODY)
    with pytest.raises(relay.RelaySecurityError, match="not a private directory"):
        relay.RelayServer("/dev/ttyFAKE0")
    with pytest.raises(relay.RelaySecurityError):
        relay.connect("/dev/ttyFAKE0")


def test_a_symlinked_directory_is_refused(private_base: Path, tmp_path: Path) -> None:
    target = tmp_path / "elsewhere"
    target.mkdir(mode=0o700)
    (private_base / f"legswing-{os.getuid()}").symlink_to(target)
    with pytest.raises(relay.RelaySecurityError):
        relay.RelayServer("/dev/ttyFAKE0")


def test_a_dangling_symlink_or_stale_socket_at_the_path_is_replaced(private_base: Path) -> None:
    path = relay.socket_path("/dev/ttyFAKE0")
    path.symlink_to(private_base / "nowhere")
    server = relay.RelayServer("/dev/ttyFAKE0")
    server.close()
    stale = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    stale.bind(str(path))
    stale.close()  # a killed logger's socket: nobody listens
    server = relay.RelayServer("/dev/ttyFAKE0")
    try:
        assert stat.S_ISSOCK(os.lstat(path).st_mode)
        with pytest.raises(relay.RelayBusyError):
            relay.RelayServer("/dev/ttyFAKE0")
    finally:
        server.close()


def test_another_user_cannot_reach_or_talk_to_the_relay(private_base: Path) -> None:
    need_root()
    server = relay.RelayServer("/dev/ttyFAKE0")
    frame = P.encode_frame(P.Start(), seq=5)

    def send() -> bytes:
        c = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        try:
            c.connect(str(server.path))
            c.sendall(frame)
            time.sleep(0.2)
            return b"sent"
        except OSError as exc:
            return f"refused {exc.errno}".encode()
    try:
        r = run_as_nobody(send)
        assert r.startswith(b"refused"), r  # the 0700 directory
        # even with the directory opened up by mistake, the peer's uid is checked
        os.chmod(server.path.parent, 0o777)
        os.chmod(server.path, 0o666)
        r = run_as_nobody(send)
        assert r == b"sent", r
        frames: list[bytes] = []
        for _ in range(20):
            frames += server.poll()
            time.sleep(0.01)
        assert frames == [] and server.refused == 1
    finally:
        server.close()


def test_a_client_never_talks_to_a_socket_served_by_another_user(
        private_base: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    need_root()
    spoof = private_base / "spoof"
    spoof.mkdir()
    spoof.chmod(0o777)
    path = spoof / "relay.sock"
    ready_r, ready_w = os.pipe()
    pid = os.fork()
    if pid == 0:  # a fake logger of another user
        try:
            os.close(ready_r)
            become_nobody()
            s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            s.bind(str(path))
            s.listen(1)
            os.write(ready_w, b"up")
            c, _ = s.accept()
            c.sendall(b"estop: ok")
            time.sleep(1)
        finally:
            os._exit(0)
    os.close(ready_w)
    try:
        assert os.read(ready_r, 2) == b"up"
        monkeypatch.setattr(locate, "socket_path", lambda url: path)
        with pytest.raises(relay.RelaySecurityError, match=f"uid {NOBODY}"):
            relay.connect("/dev/ttyFAKE0")
    finally:
        os.close(ready_r)
        os.kill(pid, 9)
        os.waitpid(pid, 0)


def test_clients_are_capped_and_a_descriptor_flood_does_not_crash(private_base: Path) -> None:
    server = relay.RelayServer("/dev/ttyFAKE0")
    clients: list[socket.socket] = []
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    try:
        for _ in range(3 * relay.MAX_CLIENTS):
            c = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            c.setblocking(False)
            try:
                c.connect(str(server.path))
            except BlockingIOError:
                pass
            clients.append(c)
            server.poll()
        assert sum(c.admitted for c in server._clients) == relay.MAX_CLIENTS
        assert server.refused >= 2 * relay.MAX_CLIENTS - relay.LISTEN_BACKLOG - 1
        # exhaust the descriptors: accept() meets EMFILE, the relay carries on
        resource.setrlimit(resource.RLIMIT_NOFILE, (len(os.listdir("/proc/self/fd")) + 4, hard))
        with pytest.raises(OSError):
            for _ in range(64):
                c = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
                clients.append(c)
                c.setblocking(False)
                try:
                    c.connect(str(server.path))
                except BlockingIOError:
                    pass
        for _ in range(5):
            server.poll()
    finally:
        resource.setrlimit(resource.RLIMIT_NOFILE, (soft, hard))
        for c in clients:
            c.close()
        server.close()


def test_an_estop_goes_ahead_of_queued_relay_traffic(private_base: Path) -> None:
    server = relay.RelayServer("/dev/ttyFAKE0")
    c = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        c.connect(str(server.path))
        flood = b"".join(P.encode_frame(P.GetParam(id=1), seq=i) for i in range(100))
        c.sendall(flood + P.encode_frame(P.Estop(), seq=999))
        time.sleep(0.05)
        frames: list[bytes] = []
        for _ in range(50):
            frames += server.poll()
            if len(frames) >= 101:
                break
        assert relay.is_estop(frames[0]) and len(frames) == 101
        assert not any(relay.is_estop(f) for f in frames[1:])
    finally:
        c.close()
        server.close()


def test_an_estop_client_is_served_even_when_the_clients_are_capped(private_base: Path) -> None:
    server = relay.RelayServer("/dev/ttyFAKE0")
    hogs = []
    try:
        for _ in range(relay.MAX_CLIENTS):
            c = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            c.connect(str(server.path))
            hogs.append(c)
            server.poll()
        assert sum(c.admitted for c in server._clients) == relay.MAX_CLIENTS
        late = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        late.connect(str(server.path))
        late.sendall(P.encode_frame(P.GetParam(id=1), seq=1))
        time.sleep(0.05)
        assert server.poll() == []  # turned away: the cap holds for ordinary commands
        estop = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        hogs += [late, estop]
        estop.connect(str(server.path))
        estop.sendall(P.encode_frame(P.Estop(), seq=2))
        time.sleep(0.05)
        frames = server.poll()
        assert len(frames) == 1 and relay.is_estop(frames[0])
        assert sum(c.admitted for c in server._clients) == relay.MAX_CLIENTS
    finally:
        for c in hogs:
            c.close()
        server.close()
