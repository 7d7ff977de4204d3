"""`legswing estop` reaches the logger under any name of the port, from any shell and any account.

A real logger (`legswing log`, its own process) records a real pty: the
served twin (`legswing twin --serve --link PATH`). The e-stop is then sent
by the CLI, as its own process, by another name of the port, from an
environment without XDG_RUNTIME_DIR, or as another user: uid/gid 65534
(nobody), which needs root (CI runs as root; elsewhere those tests skip,
under CI=true they fail). Whether the e-stop arrived is asked of the
firmware itself: a latched e-stop makes the next `start` answer "faulted".
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import select
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from legswing.host.device import commands as K
from legswing.host.device import relay
from legswing.host.wire import codec as P
from tests.conftest import become_nobody, need_root, run_as_nobody

ROOT = Path(__file__).resolve().parents[1]


def _env(xdg: Path | None) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != "XDG_RUNTIME_DIR"}
    if xdg is not None:
        env["XDG_RUNTIME_DIR"] = str(xdg)
    return env


def _cli(*args: str, xdg: Path | None = None, as_nobody: bool = False,
         timeout: float = 20.0) -> subprocess.CompletedProcess[str]:
    """`legswing ARGS` as its own process: from the user's shell, or as nobody."""
    if as_nobody:
        return _cli_as_nobody(list(args), timeout)
    return subprocess.run([sys.executable, "-m", "legswing", *args], cwd=ROOT, env=_env(xdg),
                          capture_output=True, text=True, timeout=timeout)


def _cli_as_nobody(args: list[str], timeout: float) -> subprocess.CompletedProcess[str]:
    """The CLI's main() in a forked child that became uid/gid 65534, without XDG_RUNTIME_DIR.

    Forked rather than exec'd: the interpreter may live where nobody cannot
    read it (/root/.pyenv); what the command imports is imported here first.
    """
    from legswing.host.cli import main as cli_main
    from legswing.host.cli import params as _params  # noqa: F401 - imported before setuid

    out, err = tempfile.TemporaryFile(), tempfile.TemporaryFile()
    pid = os.fork()
    if pid == 0:  # the child: never returns into pytest
        code = 99
        try:
            signal.alarm(int(timeout))  # a hang ends the child, never the suite
            # pytest's capture stands in for sys.stdout/stderr: the child writes to files
            sys.stdout = open(out.fileno(), "w", closefd=False)  # noqa: SIM115
            sys.stderr = open(err.fileno(), "w", closefd=False)  # noqa: SIM115
            os.environ.pop("XDG_RUNTIME_DIR", None)
            become_nobody()
            code = cli_main.main(args)
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 98
        except BaseException as exc:  # noqa: BLE001 - reported to the parent
            print(f"error {exc!r}", file=sys.stderr)
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(code)
    _, status = os.waitpid(pid, 0)
    texts = []
    for f in (out, err):
        f.seek(0)
        texts.append(f.read().decode())
        f.close()
    return subprocess.CompletedProcess(args, os.waitstatus_to_exitcode(status), *texts)


class Served:
    """The served twin on a pty with a link, and a logger recording it by one of its names."""

    def __init__(self, base: Path) -> None:
        self.base = base
        self.link = base / "ttyTWIN"
        self.procs: list[subprocess.Popen[str]] = []
        twin = subprocess.Popen([sys.executable, "-m", "legswing", "twin", "--serve", "--link",
                                 str(self.link)], cwd=ROOT, stdout=subprocess.PIPE, text=True)
        self.procs.append(twin)
        assert twin.stdout is not None
        assert "twin serving on" in twin.stdout.readline()
        self.pts = os.path.realpath(self.link)
        assert self.pts.startswith("/dev/pts/")
        self.xdg = base / "xdg"  # the logger's shell has a private XDG_RUNTIME_DIR
        self.xdg.mkdir(mode=0o700)

    def log(self, name: str) -> subprocess.Popen[str]:
        p = subprocess.Popen([sys.executable, "-m", "legswing", "log", "--port", name,
                              "--out", str(self.base / "runs"), "--status-every", "100"],
                             cwd=ROOT, env=_env(self.xdg), stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
        self.procs.append(p)
        assert p.stderr is not None
        first = p.stderr.readline()  # the firmware's identity: the handshake is over
        assert "legswing" in first.lower() or "firmware" in first.lower(), first
        self.logger = p
        return p

    def latched(self) -> bool:
        """Does the firmware hold an e-stop? Asked through the logger as its own user."""
        try:
            K.start(str(self.link), timeout=2.0)
        except K.CommandError as exc:
            assert "faulted" in str(exc), exc
            K.clear_faults(str(self.link), timeout=2.0)
            return True
        K.stop(str(self.link), timeout=2.0)
        return False

    def close(self) -> None:
        for p in reversed(self.procs):
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
                try:
                    p.communicate(timeout=10)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.communicate(timeout=5)


@contextlib.contextmanager
def _served() -> Iterator[Served]:
    # in /tmp and world-searchable: another account must be able to follow the link
    base = Path(tempfile.mkdtemp(prefix="legswing-anywhere-test-", dir="/tmp"))
    base.chmod(0o755)
    s = Served(base)
    try:
        yield s
    finally:
        s.close()
        shutil.rmtree(base, ignore_errors=True)


@pytest.fixture
def served() -> Iterator[Served]:
    """The served twin, no logger yet."""
    with _served() as s:
        yield s


@pytest.fixture(scope="module")
def recorded() -> Iterator[Served]:
    """The served twin recorded by a logger through the link, shared: each test leaves the
    device as it found it (no trial, no latched e-stop)."""
    with _served() as s:
        s.log(str(s.link))
        yield s


def _estop_ok(r: subprocess.CompletedProcess[str], route: str) -> None:
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("estop: ok") and route in r.stdout, r.stdout


def test_estop_by_every_other_name_of_the_port_reaches_the_logger(recorded: Served) -> None:
    """Recorded through the link; e-stopped as /dev/pts/N, through a second link, and back."""
    by_id = recorded.base / "usb-legswing-by-id"  # like /dev/serial/by-id/…: a link to a link
    by_id.symlink_to(recorded.link)
    for name in (recorded.pts, str(by_id), str(recorded.link)):
        _estop_ok(_cli("estop", "--port", name, xdg=recorded.xdg), "through the logger")
        assert recorded.latched(), name


def test_estop_by_the_link_reaches_a_logger_recording_the_pts_name(served: Served) -> None:
    served.log(served.pts)
    _estop_ok(_cli("estop", "--port", str(served.link), xdg=served.xdg), "through the logger")
    assert served.latched()


def test_estop_from_a_shell_without_xdg_runtime_dir(recorded: Served) -> None:
    """The logger's shell had XDG_RUNTIME_DIR; su, sudo -u, cron and ssh shells may not."""
    _estop_ok(_cli("estop", "--port", str(recorded.link), xdg=None), "through the logger")
    assert recorded.latched()
    r = _cli("params", "get", "lambda_a", "--port", recorded.pts, xdg=None)
    assert r.returncode == 0 and r.stdout.startswith("lambda_a = "), r.stderr


def test_estop_from_another_account_goes_through_the_estop_socket(recorded: Served) -> None:
    need_root()
    K.start(str(recorded.link), timeout=2.0)  # a trial runs
    for name in (str(recorded.link), recorded.pts):
        r = _cli("estop", "--port", name, as_nobody=True)
        _estop_ok(r, f"through the e-stop socket of pid {recorded.logger.pid}")
        assert "uid 0 (root)" in r.stdout
        assert recorded.latched(), name


def test_other_commands_from_another_account_stay_refused(recorded: Served) -> None:
    need_root()
    r = _cli("start", "--port", str(recorded.link), as_nobody=True)
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert f"is held by pid {recorded.logger.pid}" in r.stderr
    assert "only that user can command the motor" in r.stderr
    assert "legswing estop --port" in r.stderr
    # a hand-made client on the e-stop socket itself: refused with a reason, nothing forwarded
    [door] = [p for p in Path("/tmp").glob(f"legswing-estop-{recorded.logger.pid}-*.sock")]
    got = _as_nobody_send(door, P.encode_frame(P.Start(), seq=7))
    assert got.startswith(b"refused: this socket takes Estop frames only"), got
    assert not recorded.latched()  # the refused Start started nothing: ours then starts


def _as_nobody_send(path: Path, frame: bytes) -> bytes:
    """Connect to ``path`` as nobody, send ``frame``, return all it answered until it closed."""
    def send() -> bytes:
        s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        s.settimeout(5.0)
        s.connect(str(path))
        s.sendall(frame)
        out = b""
        while data := s.recv(4096):
            out += data
        return out

    return run_as_nobody(send)


def test_a_planted_estop_socket_is_never_used(recorded: Served) -> None:
    """nobody plants sockets under the logger's pid that answer "ok": never talked to."""
    need_root()
    log = recorded.logger
    fakes = [Path(f"/tmp/legswing-estop-{log.pid}-{name}.sock") for name in ("0000", "zzzz")]
    ready_r, ready_w = os.pipe()
    pid = os.fork()
    if pid == 0:  # the squatter: answers every connection with a fake Ack
        try:
            os.close(ready_r)
            become_nobody()
            listening = []
            for path in fakes:
                s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
                s.bind(str(path))
                os.chmod(path, 0o666)
                s.listen(4)
                listening.append(s)
            os.write(ready_w, b"up")
            while True:
                for s in select.select(listening, [], [])[0]:
                    c, _ = s.accept()
                    os.write(ready_w, b"!")  # tells the test it was talked to
                    c.sendall(P.encode_frame(P.Ack(req_type=P.Estop.TYPE), seq=1))
        finally:
            os._exit(0)
    os.close(ready_w)
    try:
        assert os.read(ready_r, 2) == b"up"
        _estop_ok(_cli("estop", "--port", recorded.pts, as_nobody=True),
                  f"through the e-stop socket of pid {log.pid}")
        assert recorded.latched()
        os.set_blocking(ready_r, False)
        with pytest.raises(BlockingIOError):
            os.read(ready_r, 1)  # no client ever connected to a fake
    finally:
        os.close(ready_r)
        os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)
        for path in fakes:
            path.unlink(missing_ok=True)


def test_every_name_of_a_device_gives_one_relay_socket_whatever_xdg_runtime_dir(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    master, slave = os.openpty()
    try:
        pts = os.ttyname(slave)
        link = tmp_path / "ttyLINK"
        link.symlink_to(pts)
        monkeypatch.delenv("XDG_RUNTIME_DIR", raising=False)
        without = relay.socket_path(pts)
        xdg = tmp_path / "xdg"
        xdg.mkdir(mode=0o700)
        monkeypatch.setenv("XDG_RUNTIME_DIR", str(xdg))
        assert relay.socket_path(str(link)) == relay.socket_path(pts) == without
        assert without.parent == Path("/tmp") / f"legswing-{os.getuid()}"
    finally:
        os.close(master)
        os.close(slave)


def test_a_port_locked_by_a_process_without_relay_is_named(tmp_path: Path) -> None:
    """Never just "cannot open the port": the process holding it is named, pid first."""
    master, slave = os.openpty()
    pts = os.ttyname(slave)
    holder = os.open(pts, os.O_RDWR | os.O_NOCTTY)
    fcntl.flock(holder, fcntl.LOCK_EX | fcntl.LOCK_NB)  # as pyserial's exclusive open does
    try:
        r = _cli("start", "--port", pts, "--timeout", "0.3")
        assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
        assert f"is held by pid {os.getpid()}" in r.stderr, r.stderr
        r = _cli("estop", "--port", pts, "--timeout", "0.3")
        assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
        assert "the e-stop was NOT delivered" in r.stderr and f"pid {os.getpid()}" in r.stderr
    finally:
        os.close(holder)
        os.close(master)
        os.close(slave)


def test_the_new_name_after_a_replug_still_finds_the_logger(tmp_path: Path) -> None:
    """The cable is pulled and the device comes back as another pty (a new st_rdev): the
    logger reopens it through the link; its new /dev/pts/N name finds the logger by the lock.

    The device takes its new pty before it frees the old one (tests/host_device.py), so the
    new number differs whatever ptys other processes take and free meanwhile.
    """
    writer_py = ROOT / "tests" / "host_device.py"
    link = tmp_path / "ttyLEGSWING"
    writer = subprocess.Popen([sys.executable, str(writer_py), "--link", str(link), "--truth",
                               str(tmp_path / "truth.jsonl"), "--frames", "2000",
                               "--close-at", "100", "--closed-s", "1"],
                              cwd=ROOT, stdout=subprocess.PIPE)
    logger = None
    try:
        assert writer.stdout is not None and writer.stdout.readline().strip() == b"READY"
        old = os.stat(link).st_rdev
        logger = subprocess.Popen([sys.executable, "-m", "legswing", "log", "--port", str(link),
                                   "--out", str(tmp_path / "runs"), "--status-every", "100"],
                                  cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        _until(lambda: _rdev(link) not in (None, old), 20.0, "the port back as another device")
        new = os.path.realpath(link)
        _until(lambda: _reopened(tmp_path / "runs"), 10.0, "the logger to reopen the port")
        _estop_ok(_cli("estop", "--port", new), "through the logger")
        with pytest.raises(K.CommandError, match="faulted"):
            K.start(new, timeout=2.0)
    finally:
        for p in (logger, writer):
            if p is not None and p.poll() is None:
                p.kill()
                p.communicate(timeout=5)


def _rdev(link: Path) -> int | None:
    """The device ``link`` names now (None while it is away)."""
    try:
        return os.stat(link).st_rdev
    except FileNotFoundError:
        return None


def _reopened(runs: Path) -> bool:
    """Has the logger written (run.json) that the port came back after its gap?"""
    for sidecar in runs.glob("run-*/run.json"):
        try:
            gaps = json.loads(sidecar.read_text()).get("gaps") or []
        except ValueError:  # being replaced right now
            return False
        return any(g.get("back_at") is not None for g in gaps)
    return False


def _until(cond: Callable[[], bool], timeout: float, what: str) -> None:
    """Poll ``cond`` (a state the test waits for, not a delay) until true or ``timeout``."""
    deadline = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.01)


def test_estop_still_arrives_when_the_relay_socket_is_gone(served: Served) -> None:
    """Someone (a /tmp cleaner) removed the relay's socket file: the lock names the logger,
    the e-stop goes through its e-stop socket, any other command names who holds the port."""
    log = served.log(str(served.link))
    inode = _relay_inode(log.pid)
    for sock in Path(f"/tmp/legswing-{os.getuid()}").glob("*.sock"):
        if os.lstat(sock).st_ino == inode:  # its name by the device, and by its pid
            sock.unlink()
    _estop_ok(_cli("estop", "--port", str(served.link)), f"e-stop socket of pid {log.pid}")
    r = _cli("params", "get", "lambda_a", "--port", served.pts)
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert f"is held by pid {log.pid}" in r.stderr and "no relay socket" in r.stderr


def _relay_inode(pid: int) -> int:
    """The inode of the relay socket the logger ``pid`` published under its pid."""
    return os.stat(f"/tmp/legswing-{os.getuid()}/pid-{pid}.sock").st_ino


def test_a_suspended_logger_is_named_with_how_to_resume_it(recorded: Served) -> None:
    log = recorded.logger
    os.kill(log.pid, signal.SIGSTOP)
    try:
        r = _cli("estop", "--port", recorded.pts, "--timeout", "0.5")
    finally:
        os.kill(log.pid, signal.SIGCONT)
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert "is suspended" in r.stderr and f"kill -CONT {log.pid}" in r.stderr, r.stderr
    assert recorded.latched()  # resumed, the logger read the e-stop that waited for it


def test_a_second_logger_by_another_name_is_told_which_logger_holds_the_port(
        recorded: Served) -> None:
    log = recorded.logger
    r = _cli("log", "--port", recorded.pts, "--out", str(recorded.base / "runs2"))
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert f"is held by another process (pid {log.pid} (legswing log --port" in r.stderr


def test_no_logger_and_no_answer_says_so(tmp_path: Path) -> None:
    master, slave = os.openpty()
    try:
        r = _cli("estop", "--port", os.ttyname(slave), "--timeout", "0.2")
    finally:
        os.close(master)
        os.close(slave)
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert "no reply to Estop" in r.stderr and "no legswing log is recording" in r.stderr
