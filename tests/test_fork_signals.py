"""A Ctrl-C that arrives while the twin forks (its plotting process, its logger) is not lost.

Under load the fork is slow, and a signal that came during it used to run
its handler inside an at-fork hook, where the KeyboardInterrupt was printed
("Exception ignored in: <function _releaseLock ...>") and dropped: the twin
ran its 20 swings on (docs/lab/2026-12-21-flakes.md). Here the signal is
sent from an at-fork hook, i.e. exactly during the fork, in a process of
its own (a hook cannot be unregistered).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

# sent once, by the first fork's "before" hook: the moment a slow fork would receive it
_DURING_FORK = """
import os, signal, sys
sent = []
def ctrl_c_now():
    if not sent:
        sent.append(1)
        os.kill(os.getpid(), signal.SIGINT)
os.register_at_fork(before=ctrl_c_now)
try:
    {forks}
except KeyboardInterrupt:
    print("interrupted")
else:
    print("lost")
"""

_PLOTTER = "from legswing.host.twin.plotter import Plotter; Plotter().close()"
_LOGGER = ("from legswing.host.record.logger_process import LoggerProcess; "
           "LoggerProcess.start(sys.argv[1], sys.argv[2]).abort()")


@pytest.mark.parametrize("forks", [_PLOTTER, _LOGGER], ids=["plotter", "logger"])
def test_a_ctrl_c_during_the_fork_interrupts_the_twin(forks: str, tmp_path: Path) -> None:
    master, slave = os.openpty()
    try:
        done = subprocess.run(
            [sys.executable, "-c", _DURING_FORK.format(forks=forks), os.ttyname(slave),
             str(tmp_path)], capture_output=True, text=True, timeout=60)
    finally:
        os.close(slave)
        os.close(master)
    assert done.stdout.strip() == "interrupted", (done.stdout, done.stderr)
    assert "Exception ignored" not in done.stderr, done.stderr


# The sweep forks its pool's workers while its progress bar's monitor thread
# runs: a blocked mask in the main thread would not hold the signal there.
_SWEEP_DURING_FORK = """
import os, signal, sys
from legswing.host.cli.main import main
sent = []
def ctrl_c_now():
    if not sent:
        sent.append(1)
        os.kill(os.getpid(), signal.SIGINT)
os.register_at_fork(before=ctrl_c_now)
sys.exit(main(["sim", "sweep", "--engine", "native", "--grid", "2", "--block", "1",
               "--workers", "2", "--out", sys.argv[1]]))
"""


def test_a_ctrl_c_during_the_fork_of_the_sweeps_workers_interrupts_the_sweep(
        tmp_path: Path) -> None:
    done = subprocess.run([sys.executable, "-c", _SWEEP_DURING_FORK, str(tmp_path)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 130, (done.returncode, done.stderr[-800:])
    assert done.stderr.strip().endswith("legswing sim: interrupted"), done.stderr[-800:]
    assert "Exception ignored" not in done.stderr and "Traceback" not in done.stderr, done.stderr
