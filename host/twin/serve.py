"""The twin as a practice device: the firmware and its pendulum on a pty, in real time.

``legswing twin --serve`` prints a port (``/dev/pts/N``, or the ``--link``
path) and then behaves like a Teensy on ``/dev/ttyACM0``: it streams 200 Hz
telemetry to whoever opens the port and obeys commands, so the two-terminal
workflow of the rig can be practised without one:

    terminal 1: legswing twin --serve --link /tmp/ttyTWIN
    terminal 2: legswing log --port /tmp/ttyTWIN --out runs --live
    terminal 3: legswing params set variant 2Mo-2Me-2Ad --port /tmp/ttyTWIN
                legswing start --port /tmp/ttyTWIN

Unlike ``legswing twin``, nothing waits for the host: time runs with the wall
clock, and while nobody reads the port the telemetry is dropped (the
firmware counts it in ``tx_dropped``), as a Teensy's USB does with no host.

``free_swing`` releases the pendulum at once from ``initial`` with the motor
never armed: what ``legswing check`` asks a user to do by hand.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

from legswing.host.record.logger import sigterm_as_interrupt
from legswing.host.twin.backends import make_backend
from legswing.host.twin.device import Device, pty
from legswing.host.twin.options import DEFAULT_LAW, TwinError, TwinOptions, TwinSetup, build_setup
from legswing.host.twin.sih_setup import twin_serial
from legswing.host.wire import codec as P


class _ServedDevice(Device):
    """A device that never waits for its reader: bytes nobody reads are dropped."""

    running = False  # the last telemetry frame said the trial runs

    def _count_swings(self, tx: bytes) -> None:
        """Only whether the trial runs: the served twin counts no swings."""
        if not tx:
            return
        for msg in self.telemetry.feed(tx):
            if isinstance(msg, P.Telemetry):
                self.frames_sent += 1
                self.running = msg.mode == P.Mode.RUNNING

    def _write(self, data: bytes) -> None:
        # what the pty does not take is dropped; after a partial frame the decoder resyncs
        with contextlib.suppress(BlockingIOError):
            os.write(self.master, data)


def serve(opts: TwinOptions, *, link: Path | None = None, stop: threading.Event | None = None,
          announce: Callable[[str], None] | None = None, setup: TwinSetup | None = None,
          free_swing: bool = False, seconds: float | None = None) -> int:
    """Run until ``stop`` is set, ``seconds`` have passed or Ctrl-C; the ticks run."""
    setup = setup or build_setup(opts)
    if link is not None:  # the link's device: a restart on it is a reboot (twin_serial)
        setup = dataclasses.replace(setup, serial=twin_serial(str(link)))
    for line in not_applied(opts):
        print(f"legswing twin: {line}", file=sys.stderr, flush=True)
    with pty() as (master, _slave, port):
        if link is not None:
            _claim_link(link, port)
        # A free swing needs a plant that moves without a trial: the rig firmware with
        # upstream's ODrive ("odrive"); the SIH board releases its pendulum only at
        # a Start, which it does by itself.
        target = "odrive" if free_swing else opts.target
        dev = _ServedDevice(make_backend(setup, target), master, realtime=True)
        try:
            released = free_swing
            if free_swing:
                dev.release()
            if announce is not None:
                announce(str(link) if link is not None else port)
            t_end = None if seconds is None else time.monotonic() + seconds
            with contextlib.suppress(KeyboardInterrupt), sigterm_as_interrupt():
                while not (stop is not None and stop.is_set()):
                    if t_end is not None and time.monotonic() >= t_end:
                        break
                    dev.step(dev._read_available())
                    if not released and dev.running:
                        released = True
                        dev.release()  # a Start arrived: the trial swings the plant
            return dev.tick_count
        finally:
            dev.backend.close()
            if link is not None:
                with contextlib.suppress(OSError):
                    if os.readlink(link) == port:  # ours still: never another twin's link
                        link.unlink()


def _claim_link(link: Path, port: str) -> None:
    """Point ``link`` at ``port``; refuse a path that is not a symlink, or a live twin's link.

    A link whose pty still exists belongs to a running twin (a pty vanishes
    with its master); one whose pty is gone was left by a twin that was
    killed, and is replaced.
    """
    if link.is_symlink():
        if link.exists():
            raise TwinError(f"--link {link} is the link of a running twin (it points to "
                            f"{os.readlink(link)}): stop that twin or choose another --link")
        with contextlib.suppress(FileNotFoundError):
            link.unlink()
    elif link.exists():
        raise TwinError(f"--link {link} exists and is not a symlink; it is never replaced: "
                        "choose another path")
    try:
        link.symlink_to(port)
    except FileExistsError:  # another twin claimed it in between
        raise TwinError(f"--link {link} was just taken by another twin: choose another "
                        "--link") from None
    except OSError as exc:
        raise TwinError(f"cannot create the link {link}: {exc.strerror}") from None


def not_applied(opts: TwinOptions) -> list[str]:
    """What the served device does not take from ``opts``: it boots with the firmware's
    parameters, as a Teensy does, and is set like one (``legswing params``)."""
    defaults = TwinOptions()
    asked = [f"--law {opts.law}" if opts.law != DEFAULT_LAW else "",
             f"--variant {opts.variant}" if opts.variant != defaults.variant else "",
             "--fixed" if not opts.adaptive else ""]
    asked = [a for a in asked if a]
    if not asked and not opts.params:
        return []
    what = ", ".join(asked) or "the parameter overrides"
    return [f"{what}: not applied by --serve; the served device starts with the firmware's "
            "defaults, like a freshly booted Teensy (the paper's law, 1Mo-1Me-1Ad, adaptive). "
            "Set them as on the rig: `legswing params set law 1 --port PORT`, or `legswing params "
            "export RUN --out P.json` from a twin run and `legswing params load P.json --port PORT`"]
