"""``legswing log`` as a child process with a typed handle: start, ready, run folder, stop.

A program that records a port through the logger (the twin) starts it with
:meth:`LoggerProcess.start`, learns that the handshake is over, where the
run is and what the device said from :meth:`LoggerHandle.wait_ready` (or
:meth:`LoggerHandle.poll_ready`), and ends it with :meth:`LoggerHandle.stop`.
Readiness travels on a pipe passed to the child as ``--ready-fd``
(:mod:`legswing.host.record.ready`), the exit on a pidfd where there is one.
"""

from __future__ import annotations

import contextlib
import os
import select
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from legswing.host.device.printable import printable
from legswing.host.record.ready import parse_ready
from legswing.sim.fork_signals import release_in_child, stop_signals_held


class LoggerProcessError(RuntimeError):
    """The logger did not start, did not get ready, or did not stop; the message says why."""


@dataclass(frozen=True)
class LoggerOptions:
    """What the child is asked to do (the ``legswing log`` options it gets)."""

    raw: bool = True  # keep raw.bin
    host_time: bool = True  # False: an empty host_s column (a simulated clock)
    handshake_timeout: float = 3.0  # s the logger waits for the device's replies
    status_every: float = 3600.0  # s between status lines on its stderr
    udp: str | None = None  # HOST:PORT for the JSON datagrams of `legswing log --udp`
    heartbeat: bool = True  # False: no heartbeat to the firmware's host-link watchdog


@dataclass(frozen=True)
class RunInfo:
    """What the logger reports once its handshake is over."""

    run_dir: Path
    device: str  # its "device: ..." line: what the firmware says it is


@dataclass(frozen=True)
class LoggerStopped:
    stdout: str  # its summary
    stderr: str  # its status lines


def _die_with_parent() -> None:
    """In the child: SIGTERM when the parent dies, even by kill -9 (Linux).

    Otherwise an orphaned logger keeps reopening its vanished pty and can
    grab the next pty, which the kernel numbers the same.
    """
    import ctypes

    pr_set_pdeathsig = 1
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None, use_errno=True).prctl(pr_set_pdeathsig, signal.SIGTERM)


def _in_child() -> None:
    release_in_child()
    _die_with_parent()


class LoggerProcess:
    """Starts ``legswing log`` children."""

    @staticmethod
    def start(port: str, out: Path, options: LoggerOptions | None = None) -> LoggerHandle:
        opts = options or LoggerOptions()
        read_end, write_end = os.pipe()
        cmd = [sys.executable, "-m", "legswing", "log", "--port", port, "--out", str(out),
               "--status-every", f"{opts.status_every:g}", "--ready-fd", str(write_end),
               "--handshake-timeout", f"{opts.handshake_timeout:g}"]
        if opts.raw:
            cmd.append("--raw")
        if opts.udp is not None:
            cmd += ["--udp", opts.udp]
        if not opts.host_time:
            cmd.append("--no-host-time")
        if not opts.heartbeat:
            cmd.append("--no-heartbeat")
        linux = sys.platform.startswith("linux")
        proc: subprocess.Popen[str] | None = None
        try:
            # A preexec_fn runs the at-fork hooks, where a Ctrl-C would be lost:
            # held across the fork (sim/fork_signals.py), released in the child.
            with stop_signals_held() if linux else contextlib.nullcontext():
                # its own session: a terminal's Ctrl-C reaches the parent only, which then
                # ends the logger itself, so that the run's sidecar is closed and right
                proc = subprocess.Popen(
                    cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                    pass_fds=(write_end,),
                    preexec_fn=_in_child if linux else None,  # noqa: PLW1509 - a prctl and a mask
                    start_new_session=True)
        except BaseException:
            os.close(read_end)
            if proc is not None:  # Ctrl-C came during the fork: no run started yet
                proc.kill()
                proc.wait()
            raise
        finally:
            os.close(write_end)  # the child's copy is the only writer: its exit reads as EOF
        return LoggerHandle(proc, read_end)


class LoggerHandle:
    """A running logger: its ready line, its exit, its stop."""

    def __init__(self, proc: subprocess.Popen[str], ready_fd: int) -> None:
        self._proc = proc
        self._ready_fd: int | None = ready_fd
        self._ready_buf = b""
        self.run_info: RunInfo | None = None  # set once the ready line arrived
        self.exit_fd: int | None = None  # readable once the logger has exited (pidfd: Linux 5.3+)
        with contextlib.suppress(AttributeError, OSError):
            self.exit_fd = os.pidfd_open(proc.pid)

    @property
    def pid(self) -> int:
        return self._proc.pid

    @property
    def returncode(self) -> int | None:
        """None while it runs; its exit status (negative: the signal) after."""
        return self._proc.poll()

    def running(self) -> bool:
        return self._proc.poll() is None

    # -- ready ------------------------------------------------------------
    def poll_ready(self) -> RunInfo | None:
        """The run, if the ready line has arrived; never blocks."""
        if self.run_info is None and self._ready_fd is not None:
            self._read_ready(0.0)
        return self.run_info

    def wait_ready(self, timeout: float) -> RunInfo:
        """The run once the handshake is over; LoggerProcessError if it exits or times out."""
        deadline = time.monotonic() + timeout
        while self.run_info is None:
            left = deadline - time.monotonic()
            if self._ready_fd is None:  # the channel closed without its line: the logger exits
                with contextlib.suppress(subprocess.TimeoutExpired):
                    self._proc.wait(timeout=max(left, 0.0))
            if self._ready_fd is None or left <= 0:
                why = self.exit_reason() if not self.running() else f"not ready within {timeout:g} s"
                raise LoggerProcessError(f"the logger (legswing log) {why}")
            self._read_ready(left)
        return self.run_info

    def _read_ready(self, timeout: float) -> None:
        assert self._ready_fd is not None
        ready, _, _ = select.select([self._ready_fd], [], [], timeout)
        if not ready:
            return
        chunk = os.read(self._ready_fd, 4096)
        self._ready_buf += chunk
        if b"\n" in self._ready_buf or not chunk:  # the line, or EOF: the channel is done
            os.close(self._ready_fd)
            self._ready_fd = None
            with contextlib.suppress(ValueError):  # EOF without a line: it exited first
                run, device = parse_ready(self._ready_buf.split(b"\n", 1)[0])
                self.run_info = RunInfo(run, device)

    # -- the end ----------------------------------------------------------
    def exit_reason(self) -> str:
        """How it ended and its own last word (after it exited), e.g. "exited with status 1: ..."."""
        try:
            _, err = self._proc.communicate(timeout=2.0)
        except (subprocess.TimeoutExpired, OSError, ValueError):
            err = ""
        rc = self._proc.returncode
        if rc is not None and rc < 0:
            try:
                how = f"was killed by {signal.Signals(-rc).name}"
            except ValueError:
                how = f"was killed by signal {-rc}"
        else:
            how = f"exited with status {rc}"
        # its error line when it stopped itself (a signal leaves only its status lines)
        said = [line.strip() for line in (err or "").splitlines() if line.strip()]
        last = said[-1].removeprefix("legswing log: ") if said and not how.startswith("was") else ""
        last = printable(last, 400)  # it may quote the device
        return how + (f": {last}" if last else "")

    def stop(self, finished: bool = True, timeout: float = 15.0) -> LoggerStopped:
        """End the run and wait for the exit; LoggerProcessError if it fails.

        ``finished``: the source is done (SIGUSR1, the run ends as "source
        finished"); otherwise it was interrupted (SIGTERM). The logger records
        what the port still holds before it closes the run.
        """
        self._proc.send_signal(signal.SIGUSR1 if finished else signal.SIGTERM)
        try:
            out, err = self._proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            raise LoggerProcessError(f"the logger did not stop within {timeout:g} s") from None
        finally:
            self.close()
        if self._proc.returncode != 0:
            raise LoggerProcessError(f"legswing log failed: {err.strip() or out.strip()}")
        return LoggerStopped(out, err)

    def abort(self) -> None:
        """After a failure elsewhere: SIGTERM (it still closes the run), kill after 2 s."""
        if self._proc.poll() is None:
            self._proc.send_signal(signal.SIGTERM)
            try:
                self._proc.wait(timeout=2.0)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait()
        self.close()

    def close(self) -> None:
        """Release the descriptors (the process is not touched)."""
        for name in ("_ready_fd", "exit_fd"):
            fd = getattr(self, name)
            if fd is not None:
                with contextlib.suppress(OSError):
                    os.close(fd)
                setattr(self, name, None)
