"""The e-stop path through the logger's relay: nothing that can block or fail stops it.

In-process tests drive the real RelayServer and Link; the others run
``legswing log`` as its own process on a pty fed by the real firmware
(tests/host_device.py), as on a Teensy. Slow storage is real too: an
LD_PRELOAD shim (tests/slow_fsync.c, compiled here) makes every fsync of
the logger process sleep.
"""

from __future__ import annotations

import os
import pty
import resource
import select
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import tty
from collections.abc import Iterator
from pathlib import Path

import pytest

from legswing.host.device import commands as K
from legswing.host.device import relay
from legswing.host.device.port import Link
from legswing.host.run.folder import read_sidecar
from legswing.host.wire import codec as P
from tests.test_host_pty import Rig

ROOT = Path(__file__).resolve().parents[1]
SHIM_SRC = ROOT / "tests" / "slow_fsync.c"


@pytest.fixture
def private_base(monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    """A relay directory of this test's own (the logger processes get the same base)."""
    base = Path(tempfile.mkdtemp(prefix="legswing-estop-", dir="/tmp"))
    monkeypatch.setenv("XDG_RUNTIME_DIR", str(base))
    base.chmod(0o700)
    yield base
    shutil.rmtree(base, ignore_errors=True)


@pytest.fixture
def rig(tmp_path: Path, private_base: Path) -> Iterator[Rig]:
    r = Rig(tmp_path)
    yield r
    r.close()


def _client(server: relay.RelayServer) -> socket.socket:
    c = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    c.connect(str(server.path))
    return c


def _poll_until(server: relay.RelayServer, want: int, timeout: float = 5.0) -> list[bytes]:
    """poll() until ``want`` frames came (bounded by ``timeout``)."""
    frames = server.poll()
    deadline = time.monotonic() + timeout
    while len(frames) < want and time.monotonic() < deadline:
        select.select(server.wake_fds(), [], [], 0.01)
        frames += server.poll()
    return frames


def _fill(server: relay.RelayServer) -> list[socket.socket]:
    """relay.MAX_CLIENTS clients, each accepted by the server before the next connects."""
    clients = []
    for _ in range(relay.MAX_CLIENTS):
        clients.append(_client(server))
        _poll_until(server, 0, 0)
    return clients


def _estop_seq(frame: bytes) -> int | None:
    return int(P.decode_frame(frame[:-1]).seq) if relay.is_estop(frame) else None


def _estop(seq: int) -> bytes:
    return P.encode_frame(P.Estop(), seq=seq)


def _await_ack(conn: socket.socket, seq: int, timeout: float) -> bool:
    """Read ``conn`` until the Ack of the e-stop ``seq`` comes (True) or the time is up."""
    try:
        K.await_relay_reply(conn, seq, P.Estop(), timeout)
    except K.CommandError:
        return False
    return True


# ---------------------------------------------------------------- the relay itself


def test_an_estop_from_a_waiting_client_after_the_others_left_is_forwarded(
        private_base: Path) -> None:
    """Finding 1: 8 clients, a 9th waits over the cap, the 8 leave, the 9th sends Estop."""
    server = relay.RelayServer("/dev/ttyFAKE0")
    try:
        hogs = _fill(server)
        late = _client(server)
        assert server.poll() == []  # the 9th waits
        for c in hogs:
            c.close()
        assert server.poll() == []  # the relay sees them go; the 9th still waits
        late.sendall(_estop(7))
        frames = _poll_until(server, 1)
        assert [_estop_seq(f) for f in frames] == [7]
        assert server.faults == 0
        late.close()
    finally:
        server.close()


def test_a_fault_in_serving_is_counted_and_the_other_estops_still_come(
        private_base: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    server = relay.RelayServer("/dev/ttyFAKE0")
    try:
        a, b = _client(server), _client(server)
        _poll_until(server, 0, 0)
        bad_fd = server._clients[0].fileno()
        real_read = relay.RelayClient.read

        def read(self: relay.RelayClient, limit: int, now: float) -> list[bytes] | None:
            if self.fileno() == bad_fd:
                raise ValueError("a bug in serving one client")
            return real_read(self, limit, now)

        monkeypatch.setattr(relay.RelayClient, "read", read)
        a.sendall(_estop(1))
        b.sendall(_estop(2))
        frames = _poll_until(server, 1)
        assert [_estop_seq(f) for f in frames] == [2]
        assert server.faults == 1 and "ValueError: a bug in serving one client" in str(
            server.last_fault)
        server.broadcast(P.Ack(req_seq=2, req_type=P.Estop.TYPE, status=0))
        assert _await_ack(b, 2, 2.0)  # the relay still serves
        a.close()
        b.close()
    finally:
        server.close()


def test_a_client_that_does_not_read_loses_replies_not_its_estop(private_base: Path) -> None:
    """Finding 4: replies pile up unread; the client stays, its e-stop goes, its ack comes."""
    server = relay.RelayServer("/dev/ttyFAKE0")
    try:
        c = _client(server)
        c.sendall(b"".join(P.encode_frame(P.GetParam(id=1), seq=i) for i in range(1000)))
        assert len(_poll_until(server, 1000)) == 1000
        for i in range(20_000):  # far more than the socket and the relay hold
            server.broadcast(P.ParamValue(req_seq=i, id=1, status=0, value=0.5))
        c.sendall(_estop(424242))
        frames = _poll_until(server, 1)
        assert [_estop_seq(f) for f in frames] == [424242]
        server.broadcast(P.Ack(req_seq=424242, req_type=P.Estop.TYPE, status=0))
        deadline = time.monotonic() + 5.0
        found = False
        while not found and time.monotonic() < deadline:
            server.poll()  # pumps what waits for the client
            found = _await_ack(c, 424242, 0.05)
        assert found
        assert server.stats()["dropped_replies"] > 0
        c.close()
    finally:
        server.close()


def test_an_idle_client_gives_its_slot_to_a_new_one(private_base: Path,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    """Finding 5: 8 idle connections no longer lock every command but e-stop out."""
    monkeypatch.setattr(relay, "IDLE_EVICT_S", 0.05, raising=False)
    server = relay.RelayServer("/dev/ttyFAKE0")
    try:
        idle = _fill(server)
        time.sleep(0.1)  # older than IDLE_EVICT_S: what is measured, not a wait for an event
        late = _client(server)
        late.sendall(P.encode_frame(P.GetParam(id=1), seq=5))
        frames = _poll_until(server, 1)
        assert len(frames) == 1 and P.decode_frame(frames[0][:-1]).seq == 5
        assert server.stats()["evicted_idle"] == 1
        for c in [*idle, late]:
            c.close()
    finally:
        server.close()


def test_two_estops_queued_together_both_reach_the_device(pty_link: tuple[Link, int]) -> None:
    """Finding 4: the second e-stop no longer discards the first one still queued."""
    link, master = pty_link
    for _ in range(100_000):  # the device reads nothing: fill the pty until the logger queues
        link.write(P.encode_frame(P.GetParam(id=1), seq=1))
        if link.queued:
            break
    assert link.queued
    link.write(_estop(11), urgent=True)
    link.write(_estop(12), urgent=True)
    data = bytearray()
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline and not data.endswith(_estop(12)):
        select.select([master], [], [], 0.01)
        try:
            data += os.read(master, 65536)
        except BlockingIOError:
            pass
        link.pump()
    seqs = [_estop_seq(f + b"\x00") for f in bytes(data).split(b"\x00")]
    assert [s for s in seqs if s is not None] == [11, 12]


# ---------------------------------------------------------------- the logger process


def _end(rig: Rig, log: subprocess.Popen[bytes]) -> dict:
    code, text = rig.stop(log)
    assert code == 0, text
    [run] = list(rig.out.iterdir())
    sidecar = read_sidecar(run)
    assert sidecar["ended"]["reason"] == "interrupted"
    return sidecar


def test_the_logger_survives_finding_1_and_acks_the_estop(rig: Rig) -> None:
    rig.writer("--frames", "2000", "--linger", "0.3")
    log = rig.logger()
    rig.wait_rows(50)
    port = str(rig.link)
    hogs = [relay.connect(port) for _ in range(relay.MAX_CLIENTS)]
    time.sleep(0.05)  # the logger accepts them (its next turn); the 9th then waits
    late = relay.connect(port)
    assert late is not None
    time.sleep(0.05)
    for c in hogs:
        assert c is not None
        c.close()
    time.sleep(0.05)  # the logger sees them go (its next turn) while the 9th still waits
    late.sendall(_estop(99))
    assert _await_ack(late, 99, 3.0)
    late.close()
    assert log.poll() is None
    sidecar = _end(rig, log)
    assert sidecar["relay"]["faults"] == 0


@pytest.fixture(scope="module")
def slow_fsync_shim(tmp_path_factory: pytest.TempPathFactory) -> Path:
    cc = shutil.which("cc") or shutil.which("gcc")
    assert cc is not None, "a C compiler builds the slow-storage shim"
    out = tmp_path_factory.mktemp("shim") / "slow_fsync.so"
    subprocess.run([cc, "-shared", "-fPIC", "-O2", "-o", str(out), str(SHIM_SRC), "-ldl"],
                   check=True)
    return out


def test_slow_storage_does_not_delay_estops(rig: Rig, slow_fsync_shim: Path,
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    """Finding 3: every fsync takes 0.6 s; each e-stop is acked within 0.3 s all the same."""
    rig.writer("--frames", "3000", "--linger", "0.3")
    monkeypatch.setenv("LD_PRELOAD", str(slow_fsync_shim))
    monkeypatch.setenv("SLOW_FSYNC_S", "0.6")
    log = rig.logger("--raw")
    monkeypatch.delenv("LD_PRELOAD")
    rig.wait_rows(200, timeout=20)
    port = str(rig.link)
    took = []
    for _ in range(4):
        t = time.monotonic()
        K.estop(port, timeout=3.0)
        took.append(time.monotonic() - t)
        time.sleep(0.3)  # spread over the fsync schedule
    assert max(took) < 0.3, took
    # while it closes the run (its last fsyncs take seconds) it still serves e-stops
    log.send_signal(signal.SIGTERM)
    time.sleep(1.0)  # past the 0.5 s drain, into the close: what is measured
    assert log.poll() is None
    t = time.monotonic()
    K.estop(port, timeout=3.0)
    assert time.monotonic() - t < 0.3
    out, err = log.communicate(timeout=30)
    assert log.returncode == 0, err
    [run] = list(rig.out.iterdir())
    sidecar = read_sidecar(run)
    assert sidecar["ended"]["reason"] == "interrupted" and sidecar["counters"]["rows"] > 0


def test_a_flood_then_an_estop_on_one_unread_connection_is_acked(rig: Rig) -> None:
    """Finding 4: 10 000 frames over 2 s and an Estop, the replies left unread till then."""
    rig.writer("--frames", "3000", "--linger", "0.3")
    log = rig.logger()
    rig.wait_rows(50)
    conn = relay.connect(str(rig.link))
    assert conn is not None
    for k in range(100):  # paced, so the device answers hundreds of them
        conn.sendall(b"".join(P.encode_frame(P.GetParam(id=i % 40), seq=100 * k + i)
                              for i in range(100)))
        time.sleep(0.02)
    conn.sendall(_estop(777))
    assert _await_ack(conn, 777, 5.0)
    conn.close()
    assert _end(rig, log)["relay"]["faults"] == 0


def test_two_estops_at_once_are_both_acked(rig: Rig) -> None:
    rig.writer("--frames", "3000", "--linger", "0.3")
    log = rig.logger()
    rig.wait_rows(50)
    port = str(rig.link)
    missed = []
    for k in range(10):
        a = relay.connect(port)
        b = relay.connect(port)
        assert a is not None and b is not None
        time.sleep(0.02)  # both accepted before they send
        a.sendall(_estop(1000 + 2 * k))
        b.sendall(_estop(1001 + 2 * k))
        missed += [s for c, s in ((a, 1000 + 2 * k), (b, 1001 + 2 * k))
                   if not _await_ack(c, s, 2.0)]
        a.close()
        b.close()
    assert missed == []
    _end(rig, log)


def test_estop_times_out_on_a_suspended_logger_and_works_after(rig: Rig) -> None:
    """Finding 5: with the logger stopped (Ctrl-Z) and its backlog full, `estop --timeout 1`
    says so within its timeout; once the logger runs again an e-stop is delivered."""
    rig.writer("--frames", "3000", "--linger", "0.3")
    log = rig.logger()
    rig.wait_rows(50)
    port = str(rig.link)
    os.kill(log.pid, signal.SIGSTOP)
    waiting = []
    try:
        for _ in range(relay.LISTEN_BACKLOG + 2):  # fill the listen backlog
            s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            s.setblocking(False)
            try:
                s.connect(str(relay.socket_path(port)))
            except BlockingIOError:
                pass
            waiting.append(s)
        t = time.monotonic()
        out = subprocess.run([sys.executable, "-m", "legswing", "estop", "--port", port,
                              "--timeout", "1"], capture_output=True, text=True, timeout=10,
                             cwd=ROOT)
        took = time.monotonic() - t
        assert out.returncode == 2, out
        assert "does not answer" in out.stderr or "no reply" in out.stderr, out.stderr
        assert len(out.stderr.strip().splitlines()) == 1, out.stderr
        assert took < 5.0
    finally:
        os.kill(log.pid, signal.SIGCONT)
        for s in waiting:
            s.close()
    assert K.estop(port, timeout=3.0).status == 0
    _end(rig, log)


def test_idle_connections_do_not_lock_commands_out(rig: Rig) -> None:
    rig.writer("--frames", "3000", "--linger", "0.3")
    log = rig.logger()
    rig.wait_rows(50)
    port = str(rig.link)
    idle = [relay.connect(port) for _ in range(relay.MAX_CLIENTS)]
    time.sleep(0.7)  # longer than relay.IDLE_EVICT_S: what is measured, not a wait for an event
    assert K.get_param(port, "lambda_a", timeout=3.0) > 0
    for c in idle:
        if c is not None:
            c.close()
    assert _end(rig, log)["relay"]["evicted_idle"] >= 1


def _few_descriptors() -> None:
    resource.setrlimit(resource.RLIMIT_NOFILE, (16, 16))


def test_clients_cannot_take_the_recordings_descriptors(rig: Rig) -> None:
    """`ulimit -n 16`: many relay clients no longer stop the recording."""
    rig.writer("--frames", "2000", "--linger", "0.3")
    log = subprocess.Popen([sys.executable, "-m", "legswing", "log", "--port", str(rig.link),
                            "--out", str(rig.out), "--status-every", "1"],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=ROOT,
                           preexec_fn=_few_descriptors)
    rig.procs.append(log)
    rig.wait_rows(50)
    port = str(rig.link)
    clients = []
    for _ in range(20):
        s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        s.setblocking(False)
        try:
            s.connect(str(relay.socket_path(port)))
        except (BlockingIOError, OSError):
            pass
        clients.append(s)
    time.sleep(2.5)  # run.json is rewritten every second: twice with every client connected
    assert log.poll() is None, log.communicate()
    for s in clients:
        s.close()
    assert K.estop(port, timeout=3.0).status == 0
    _end(rig, log)


def test_a_fault_in_the_loggers_relay_step_is_written_to_the_run(
        private_base: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The logger's own boundary: whatever the relay raises, the recording goes on."""
    from legswing.host.record import logger
    from legswing.host.record.recorder import Recorder

    master, slave = pty.openpty()
    tty.setraw(slave)
    link = Link(os.ttyname(slave))
    link.open()
    server = relay.RelayServer(os.ttyname(slave))
    rec = Recorder(tmp_path, source="test", background=True)
    try:
        def broken() -> list[bytes]:
            raise RuntimeError("a bug in the relay")

        monkeypatch.setattr(server, "poll", broken)
        logger._serve_relay(link, server, rec)  # does not raise
        assert rec.sidecar["relay"]["faults"] == 1
        assert "RuntimeError: a bug in the relay" in rec.sidecar["relay"]["last_fault"]
        rec.close("test")
        assert read_sidecar(tmp_path)["relay"]["faults"] == 1
    finally:
        server.close()
        link.close()
        os.close(master)
        os.close(slave)
