"""The logger's claim on its tty is the kernel's (TIOCEXCL), not only an advisory flock.

pyserial's flock stops only programs that ask for it; a raw open() and
write() of a Stop frame from another process ran (issue 25 item 11). With
TIOCEXCL the kernel refuses such an open (EBUSY) for every user but root,
so the test opens the pty as an unprivileged user (CI runs as root).
"""

from __future__ import annotations

import errno
import os
import tty
from pathlib import Path

import pytest

from legswing.host.device.port import Link, PortError
from tests.conftest import IN_CI, become_nobody


def _open_as_nobody(path: str) -> int:
    """errno of an unprivileged raw open() of ``path`` (0 if it opened)."""
    pid = os.fork()
    if pid == 0:  # the child: drop root, try, report through the exit status
        code = 0
        try:
            become_nobody()
            os.close(os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK))
        except OSError as exc:
            code = exc.errno or 255
        os._exit(code)
    _, status = os.waitpid(pid, 0)
    return os.waitstatus_to_exitcode(status)


def test_while_the_logger_holds_the_port_nobody_else_can_open_it() -> None:
    if os.geteuid() != 0:
        if IN_CI:
            pytest.fail("this test drops root to try the port as another user: run it as root")
        pytest.skip("needs root (to try the port as an unprivileged user)")
    master, slave = os.openpty()  # the slave stays open here, as the twin holds its pty
    try:
        tty.setraw(slave)
        path = os.ttyname(slave)
        os.chmod(path, 0o666)  # the device's permissions let anyone in: only the claim refuses
        assert _open_as_nobody(path) == 0
        link = Link(path)
        link.open()
        try:
            assert _open_as_nobody(path) == errno.EBUSY
        finally:
            link.close()
        assert _open_as_nobody(path) == 0  # the claim went with the logger's close
        assert Path(path).exists()
    finally:
        os.close(master)
        os.close(slave)


def test_a_second_logger_is_told_who_holds_the_port() -> None:
    if os.geteuid() != 0:
        if IN_CI:
            pytest.fail("this test drops root to try the port as another user: run it as root")
        pytest.skip("needs root (to try the port as an unprivileged user)")
    master, slave = os.openpty()
    try:
        path = os.ttyname(slave)
        os.chmod(path, 0o666)
        link = Link(path)
        link.open()
        try:
            r, w = os.pipe()
            pid = os.fork()
            if pid == 0:  # as another user, the way a second `legswing log` opens it
                os.close(r)
                become_nobody()
                try:
                    Link(path).open()
                    os.write(w, b"opened")
                except PortError as exc:
                    os.write(w, str(exc).encode())
                os._exit(0)
            os.close(w)
            os.waitpid(pid, 0)
            said = os.read(r, 4096).decode()
            os.close(r)
        finally:
            link.close()
        # the holder found by its lock is named (host/device/locate.py)
        assert "is held by another process (pid" in said and "legswing log" in said, said
    finally:
        os.close(master)
        os.close(slave)
