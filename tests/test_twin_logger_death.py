"""`legswing twin` ends with one line and exit 2 when its logger dies.

Nothing else reads the twin's pty: with the logger gone the twin used to
block on the full pty for ever (issue 24 item 4, issue 25 item 6). Real
processes: a real logger killed with SIGKILL, and a real file system that
fills up (a small tmpfs, mounted here: CI runs as root).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from tests.conftest import IN_CI
from tests.twin_process import Twin

LONG = ["--swings", "300"]  # far more than the test waits for (about 120 MB of disk)


def _twin_ended_by(args: list[str], harm: Callable[[Twin], None]) -> tuple[str, str]:
    """The twin harmed by ``harm`` at its fifth swing: (its stderr, its last line).

    Whatever the harm, the twin ends with exit 2 and no traceback."""
    twin = Twin(args)
    try:
        twin.wait_for("swing 5/")
        harm(twin)
        rc = twin.finish(timeout=30)
    finally:
        twin.kill_all()
    err = twin.err.decode()
    assert rc == 2, err
    assert "Traceback" not in err
    return err, err.strip().splitlines()[-1]


def test_a_killed_logger_ends_the_twin(tmp_path: Path) -> None:
    err, last = _twin_ended_by([*LONG, "--out", str(tmp_path)],
                               lambda twin: os.kill(twin.logger_pid(), signal.SIGKILL))
    assert last.startswith("legswing twin: the logger (legswing log) was killed by SIGKILL"), err
    assert str(tmp_path) in last  # where what reached the disk is
    # and that run, cut by the crash, verifies as far as it reached the disk
    [run] = tmp_path.glob("run-*")
    verify = subprocess.run([sys.executable, "-m", "legswing", "verify", str(run)],
                            capture_output=True, text=True, timeout=120)
    assert verify.returncode == 0, verify.stdout + verify.stderr
    assert "PASS (cut run)" in verify.stdout


@pytest.fixture
def small_disk(tmp_path: Path) -> Iterator[Path]:
    """A 16 MB tmpfs (root only: CI runs as root)."""
    if os.geteuid() != 0:
        if IN_CI:
            pytest.fail("the full-disk tests mount a tmpfs: run them as root")
        pytest.skip("mounting a tmpfs needs root")
    disk = tmp_path / "disk"
    disk.mkdir()
    subprocess.run(["mount", "-t", "tmpfs", "-o", "size=16m", "tmpfs", str(disk)], check=True)
    try:
        yield disk
    finally:
        subprocess.run(["umount", "-l", str(disk)], check=True)


def _fill(disk: Path) -> None:
    """Write until the file system is full."""
    with open(disk / "filler", "wb") as f:
        try:
            while True:
                f.write(b"\0" * (1 << 20))
                f.flush()
        except OSError as exc:
            assert exc.errno == 28  # ENOSPC


def test_a_disk_that_fills_during_the_run_ends_the_twin(small_disk: Path) -> None:
    # ~12 MB: passes the check
    err, last = _twin_ended_by(["--swings", "30", "--out", str(small_disk)],
                               lambda twin: _fill(small_disk))
    assert last.startswith("legswing twin: the logger (legswing log) exited with status 2"), err
    assert "No space left on device" in last


def test_a_full_disk_at_the_start_is_named(small_disk: Path) -> None:
    _fill(small_disk)
    twin = Twin(["--swings", "5", "--out", str(small_disk)])
    rc = twin.finish(timeout=60)
    err = twin.err.decode()
    assert rc == 2, err
    assert err.count("\n") == 1 and "No space left on device" in err, err
    assert "relay socket" not in err
