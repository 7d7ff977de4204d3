"""The README's practice set-up end to end: `legswing twin --serve --link L` and a real `legswing log`.

- kill -9 the logger mid-trial: the firmware's host-link watchdog stops the
  trial; the device's own telemetry (read from the pty afterwards) shows
  torque zero within host_timeout_s + one frame of the logger's death;
- restart the twin: a reboot (same serial, new boot id), recorded on;
  another account's twin on the same path: refused, exit 2, one line;
- a logger left on a twin's /dev/pts/N refuses the next twin that gets N.

Every wait polls a condition with a deadline.
"""

from __future__ import annotations

import contextlib
import json
import os
import select
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from legswing.host.device import commands as K
from legswing.host.twin.sih_setup import twin_serial
from legswing.host.wire import codec as P
from tests.conftest import NOBODY

ROOT = Path(__file__).resolve().parents[1]
FRAME_S = P.TICKS_PER_FRAME * P.TICK_US / 1e6


def wait_for(what: str, ok: Callable[[], bool], timeout: float = 20.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if ok():
            return
        time.sleep(0.02)
    raise AssertionError(f"{what}: not within {timeout} s")


class Procs:
    def __init__(self) -> None:
        self.all: list[subprocess.Popen[str]] = []
        self.children: list[int] = []
        self.cleanup: list[Path] = []
        self.ports: dict[int, str] = {}  # a twin's pid -> the port it announced

    def twin(self, link: Path | None) -> subprocess.Popen[str]:
        """``twin --serve`` (on ``link`` if given): serving once it says so, its port in ``ports``."""
        p = subprocess.Popen([sys.executable, "-m", "legswing", "twin", "--serve",
                              *(["--link", str(link)] if link is not None else [])],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
        self.all.append(p)
        assert p.stdout is not None
        line = p.stdout.readline()
        assert line.startswith("twin serving on"), line + (p.stderr.read() if p.stderr else "")
        self.ports[p.pid] = line.split()[3]
        return p

    def logger(self, link: Path, out: Path) -> subprocess.Popen[str]:
        p = subprocess.Popen([sys.executable, "-m", "legswing", "log", "--port", str(link),
                              "--out", str(out), "--status-every", "3600"],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
        self.all.append(p)
        return p

    def twin_as(self, user: int, link: Path) -> int:
        """The same twin (host/twin/serve.py) run by another account: a forked child as ``user``.

        Forked rather than exec'd: that account may not reach this Python
        (a pyenv under /root); the code it runs is the same.
        """
        from legswing.host.twin.serve import serve
        from legswing.host.twin.twin import TwinOptions

        pid = os.fork()
        if pid == 0:
            code = 1
            try:
                os.setgroups([])
                os.setgid(user)
                os.setuid(user)
                serve(TwinOptions(), link=link)
                code = 0
            finally:
                os._exit(code)
        self.children.append(pid)
        return pid

    def close(self) -> None:
        for pid in self.children:
            with contextlib.suppress(ProcessLookupError, ChildProcessError):
                os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
        for p in self.all:
            if p.poll() is None:
                p.kill()
                p.wait(timeout=10)
        for path in self.cleanup:
            shutil.rmtree(path, ignore_errors=True)


@pytest.fixture
def procs() -> Iterator[Procs]:
    p = Procs()
    yield p
    p.close()


def sidecar(out: Path) -> dict:
    runs = list(out.glob("run-*/run.json"))
    if not runs:
        return {}
    try:
        return json.loads(runs[0].read_text())
    except ValueError:  # replaced between the glob and the read: read again
        return {}


def running_rows(out: Path) -> bool:
    rows = list(out.glob("run-*/ticks.csv"))
    if not rows:
        return False
    lines = rows[0].read_text().splitlines()
    if len(lines) < 2:
        return False
    mode = lines[0].split(",").index("mode")
    return any(line.split(",")[mode] == "1" for line in lines[-50:] if line.count(",") > mode)


def test_kill_9_of_the_logger_stops_the_trial_within_the_timeout(tmp_path: Path,
                                                                  procs: Procs) -> None:
    link, out = tmp_path / "ttyTWIN", tmp_path / "runs"
    procs.twin(link)
    log = procs.logger(link, out)
    wait_for("the logger's handshake", lambda: bool(sidecar(out).get("firmware")))
    assert K.start(str(link)).status == P.CommandStatus.OK
    wait_for("the trial in ticks.csv", lambda: running_rows(out))
    os.kill(log.pid, signal.SIGKILL)
    killed = time.monotonic()
    log.wait(timeout=10)
    # The device as it goes on: its telemetry, read from the port (nothing written to it).
    fd = os.open(link, os.O_RDONLY | os.O_NOCTTY | os.O_NONBLOCK)
    dec = P.FrameDecoder()
    frames: list[tuple[float, P.Telemetry]] = []
    try:
        deadline = killed + 5.0
        while time.monotonic() < deadline and not any(f.errors & P.ErrorBit.LINK for _, f in frames):
            ready, _, _ = select.select([fd], [], [], 0.05)
            if ready:
                try:
                    data = os.read(fd, 65536)
                except BlockingIOError:
                    continue
                now = time.monotonic()
                frames += [(now, m) for m in dec.feed(data) if isinstance(m, P.Telemetry)]
    finally:
        os.close(fd)
    fault = [(t, f) for t, f in frames if f.errors & P.ErrorBit.LINK]
    assert fault, "the trial was not stopped"
    seen_at, first = fault[0]
    [t_fault] = [r.t_us for r in first.ticks if r.hw_faults & P.ErrorBit.LINK]
    # the device's clock is the wall clock here (twin --serve runs in real time)
    running_before = [f for _, f in frames if f.mode == P.Mode.RUNNING and not f.errors]
    assert running_before, "the trial ran on after the kill until the watchdog"
    last_running_t = running_before[-1].ticks[-1].t_us
    assert 0 < t_fault - last_running_t <= P.TICK_US * P.TICKS_PER_FRAME
    # killed -> zero torque (host clock): host_timeout_s + one frame, plus this read's own
    # delay and the twin's scheduling on a loaded machine (the exact tick is
    # test_firmware_link.py's, on the simulated clock)
    delay = seen_at - killed
    assert delay <= 1.0 + FRAME_S + 0.5, delay
    after = [f for _, f in frames if f.ticks[0].t_us > t_fault]
    assert all(f.u_applied == 0.0 and f.motor_torque == 0.0 and f.mode == P.Mode.FAULT
               for f in [first, *after][1:])
    print(f"kill -9 -> link fault seen: {delay * 1000:.0f} ms (host_timeout_s 1.0)")


def test_a_twin_restart_is_a_reboot_and_another_users_twin_is_refused(tmp_path: Path,
                                                                       procs: Procs) -> None:
    if os.geteuid() != 0:
        if os.environ.get("CI"):
            raise AssertionError("CI runs this as root (the other user's twin needs setuid)")
        pytest.skip("needs root to start a twin as another user")
    # like /tmp: both accounts may create the link (pytest's tmp_path is root's alone)
    shared = Path(tempfile.mkdtemp(prefix="legswing-shared-", dir="/tmp"))
    shared.chmod(0o1777)
    procs.cleanup.append(shared)
    link, out = shared / "ttyTWIN", tmp_path / "runs"
    first = procs.twin(link)
    log = procs.logger(link, out)
    wait_for("the logger's handshake", lambda: bool(sidecar(out).get("firmware")))
    serial = sidecar(out)["firmware"]["serial"]
    assert serial == twin_serial(str(link))  # the link's: a restart on it is the same device
    first.terminate()
    first.wait(timeout=10)
    wait_for("the first twin gone", lambda: not link.is_symlink())
    restarted = procs.twin(link)
    wait_for("the reboot in run.json", lambda: bool(sidecar(out).get("reboots")))
    assert sidecar(out)["firmware"]["serial"] == serial
    restarted.terminate()
    restarted.wait(timeout=10)
    wait_for("the restarted twin gone", lambda: not link.is_symlink())
    procs.twin_as(NOBODY, link)  # another account takes the path
    code = log.wait(timeout=20)
    err = log.stderr.read() if log.stderr else ""
    assert code == 2, err
    errors = [line for line in err.splitlines() if line.startswith("legswing log:")]
    assert len(errors) == 1 and "refused the device on the reopened port" in errors[0], err
    tag = serial.rsplit("-", 1)[1]
    assert f"serial 'twin-uid{os.getuid()}-{tag}' -> 'twin-uid{NOBODY}-{tag}'" in errors[0]
    assert "Traceback" not in err
    car = sidecar(out)
    assert "refused" in car["ended"]["reason"] and car["firmware"]["serial"] == serial


def test_a_logger_left_on_a_twins_pty_number_refuses_the_next_twin_there(tmp_path: Path,
                                                                         procs: Procs) -> None:
    """A logger started by hand on ``/dev/pts/N`` outlives its twin; the next twin gets N.

    Which number a pty gets depends on every process of the machine, so the
    path the logger was given is modelled by a link of the test's own: it
    names the first twin's pty, then nothing (the pty is gone), then the
    next twin's, as /dev/pts/N does when the number is reused. Neither twin
    has a --link: each is its own device, so the logger stops, as for a
    real board swapped on its port.
    """
    port, out = tmp_path / "pts-N", tmp_path / "runs"
    first = procs.twin(None)
    port.symlink_to(procs.ports[first.pid])
    log = procs.logger(port, out)
    wait_for("the logger's handshake", lambda: bool(sidecar(out).get("firmware")))
    serial = sidecar(out)["firmware"]["serial"]
    first.terminate()
    first.wait(timeout=10)
    port.unlink()
    wait_for("the logger to see its port gone", lambda: bool(sidecar(out).get("gaps")))
    nxt = procs.twin(None)
    port.symlink_to(procs.ports[nxt.pid])
    try:
        code = log.wait(timeout=20)
    except subprocess.TimeoutExpired:
        raise AssertionError(f"the logger took the next twin for its own: {sidecar(out)}") from None
    err = log.stderr.read() if log.stderr else ""
    assert code == 2, err
    errors = [line for line in err.splitlines() if line.startswith("legswing log:")]
    assert len(errors) == 1 and "refused the device on the reopened port" in errors[0], err
    assert f"serial '{serial}' -> 'twin-uid{os.getuid()}-" in errors[0], errors[0]
    assert "Traceback" not in err
    assert sidecar(out)["firmware"]["serial"] == serial
