"""The twin's device: a backend ticked on the simulated clock, and the pty it talks through."""

from __future__ import annotations

import contextlib
import os
import select
import time
import tty
from collections.abc import Iterator

from legswing.host.device import relay as control
from legswing.host.device.commands import CommandError, await_relay_reply
from legswing.host.record.logger_process import LoggerHandle, RunInfo
from legswing.host.twin.backends import Backend
from legswing.host.twin.options import REPLY_TIMEOUT_S, TwinError
from legswing.host.wire import codec as P
from legswing.host.wire.bulk import PLAIN_DTYPE, BulkFrameDecoder, PlainTelemetry

# The mode and error word of a plain telemetry frame (bulk.PLAIN_DTYPE), read
# without decoding the frame: the twin watches every frame for a fault.
_MODE_AT = PLAIN_DTYPE.fields["mode"][1]
_ERRORS_AT = PLAIN_DTYPE.fields["errors"][1]
# A Start waits for the motor driver to arm the ODrive, at most 1 s
# (App::kArmTimeoutUs): the twin ticks on until its Ack.
START_ARM_TICKS = 1100


class Device:
    """A firmware backend (backends.py) and the pty's master end: the twin's clock."""

    def __init__(self, backend: Backend, master: int, realtime: bool) -> None:
        self.backend = backend
        self.master = master
        self.realtime = realtime
        self.tick_count = 0
        self.rx = bytearray()  # host bytes not yet handed to the firmware
        # Swings and frames are counted from the telemetry the firmware sends,
        # as a user watching the stream would count them, not from its memory.
        self.telemetry = BulkFrameDecoder()  # plain frames (no decisions) cost little
        self.rising_events = 0
        self.frames_sent = 0
        self.fault: tuple[int, float] | None = None  # (error bits, s) of the first FAULT frame
        self.acked: set[int] = set()  # req_seq of every Ack the firmware sent
        self.loop_seconds = 0.0  # time spent in free_run's ticks
        self._pace_origin: tuple[float, int] | None = None
        self._logger: LoggerHandle | None = None

    # -- the logger -------------------------------------------------------
    def watch(self, logger: LoggerHandle) -> None:
        """Stop at once if ``logger`` dies: nothing else reads the pty, so the
        twin would otherwise block on a full pty for ever (disk full, kill -9)."""
        self._logger = logger

    def unwatch(self) -> None:
        """The twin itself is stopping the logger now."""
        self._logger = None

    def check_logger(self) -> None:
        """TwinError if the logger has exited (it says why on its stderr)."""
        if self._logger is not None and not self._logger.running():
            logger, self._logger = self._logger, None
            raise TwinError(logger_death(logger))

    def _waits(self) -> list[int]:
        """Descriptors a blocking wait also wakes on: the logger's exit."""
        fd = self._logger.exit_fd if self._logger is not None else None
        return [fd] if fd is not None else []

    # -- time -------------------------------------------------------------
    @property
    def sim_seconds(self) -> float:
        return self.tick_count * 1e-3

    def release(self) -> None:
        """The trial has started: the plant swings from now on."""
        self.backend.release()

    def step(self, host_bytes: bytes = b"", ticks: int = 1) -> None:
        """``ticks`` 1 kHz ticks, ``host_bytes`` arriving before the first."""
        tx = self.backend.run(host_bytes, ticks)
        self._write(tx)
        self._count_swings(tx)
        self.tick_count += ticks
        if self.realtime:
            self._pace()

    def _count_swings(self, tx: bytes) -> None:
        """Rising crossings decided while the trial runs, from telemetry frames."""
        if not tx:
            return
        for msg in self.telemetry.feed(tx):
            if type(msg) is PlainTelemetry:  # a good frame without decisions
                self.frames_sent += 1
                if self.fault is None and msg.raw[_MODE_AT] == P.Mode.FAULT:
                    self._faulted(int.from_bytes(msg.raw[_ERRORS_AT:_ERRORS_AT + 4], "little"))
            elif isinstance(msg, P.Ack):
                self.acked.add(msg.req_seq)
            elif isinstance(msg, P.Telemetry):
                self.frames_sent += 1
                if msg.mode == P.Mode.RUNNING:
                    self.rising_events += sum(1 for d in msg.decisions if d.event == 1)
                elif self.fault is None and msg.mode == P.Mode.FAULT:
                    self._faulted(msg.errors)

    def _faulted(self, errors: int) -> None:
        self.fault = (errors, self.sim_seconds)

    def _pace(self) -> None:
        now = time.monotonic()
        if self._pace_origin is None:
            self._pace_origin = (now, self.tick_count)
            return
        t0, k0 = self._pace_origin
        ahead = t0 + (self.tick_count - k0) * 1e-3 - now
        if ahead > 0.002:
            time.sleep(ahead)

    def free_run(self, ticks: int) -> None:
        """Ticks without waiting for the host (its bytes still reach the firmware).

        USB flow control: the pty is read only while the device's link has
        room (4 KiB, as the Teensy's), so what the host wrote and the device
        has not taken stays in the pty, where the logger can still discard it
        (tcflush) ahead of an e-stop. The pty is read before every tick, or,
        for a backend that runs in batches (qemu: one round trip per batch),
        before every batch; runs in which the host speaks only through the
        twin's commands do not depend on it.
        """
        t0 = time.perf_counter()
        batch = self.backend.batch
        while ticks > 0:
            n = min(batch, ticks)
            room = self.backend.rx_room if self.backend.rx_waiting() == 0 else 0
            self.step(self._read_available(room), n)
            ticks -= n
        self.loop_seconds += time.perf_counter() - t0

    # -- the pty ----------------------------------------------------------
    def _write(self, data: bytes) -> None:
        view = memoryview(data)
        while view:  # a full pty blocks the twin: backpressure, nothing is dropped
            try:
                n = os.write(self.master, view)
                view = view[n:]
            except BlockingIOError:
                select.select(self._waits(), [self.master], [], 1.0)
                self.check_logger()

    def _read_available(self, limit: int = 65536) -> bytes:
        if limit <= 0:
            return b""
        try:
            data = os.read(self.master, limit)
        except (BlockingIOError, OSError):
            return b""
        return data

    def next_frame(self, timeout: float) -> bytes | None:
        """The next complete host frame (with its 0x00), waiting up to ``timeout``."""
        deadline = time.monotonic() + timeout
        while True:
            end = self.rx.find(0)
            if end >= 0:
                frame = bytes(self.rx[: end + 1])
                del self.rx[: end + 1]
                return frame
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            ready, _, _ = select.select([self.master, *self._waits()], [], [], left)
            if self.master in ready:
                self.rx += self._read_available()
            else:
                self.check_logger()

    def serve_host(self, quiet_s: float) -> int:
        """Lockstep: one tick per host frame, until the host is quiet for ``quiet_s``."""
        served = 0
        while (frame := self.next_frame(quiet_s)) is not None:
            self.step(frame)
            served += 1
        return served

    def serve_handshake(self, logger: LoggerHandle, timeout: float) -> RunInfo:
        """Lockstep: one tick per host frame until the logger is ready and no frame waits.

        Ready is the logger's own word that its handshake ended (its ready
        line), so no fixed quiet time is waited.
        """
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            frame = self.next_frame(0.005)
            if frame is not None:
                self.step(frame)
            elif (info := logger.poll_ready()) is not None:
                return info
        raise TwinError(f"the logger's handshake did not end within {timeout:g} s")

    def command(self, port: str, msg: P.Message) -> P.Message:
        """Send ``msg`` through the logger, as `legswing params/start/stop` do; its reply."""
        seq = int.from_bytes(os.urandom(4), "little")
        try:
            conn = control.connect(port)
        except control.RelaySecurityError as exc:
            raise TwinError(str(exc)) from None
        if conn is None:
            self.check_logger()  # a logger that died says why (a full disk, a bad --udp)
            raise TwinError("the logger's relay socket is not there (did `legswing log` fail?)")
        with conn:
            conn.sendall(P.encode_frame(msg, seq=seq))
            frame = self.next_frame(REPLY_TIMEOUT_S)
            if frame is None:
                raise TwinError(f"{type(msg).__name__} did not arrive through the logger")
            self.step(frame)  # the firmware answers within this tick ...
            if isinstance(msg, P.Start):  # ... but a Start once the ODrive is armed
                for _ in range(START_ARM_TICKS):
                    if seq in self.acked:
                        break
                    self.step()
            try:
                return await_relay_reply(conn, seq, msg, REPLY_TIMEOUT_S)
            except CommandError as exc:
                raise TwinError(str(exc)) from None


@contextlib.contextmanager
def pty() -> Iterator[tuple[int, int, str]]:
    master, slave = os.openpty()
    try:
        tty.setraw(slave)  # binary frames: no echo, no CR/LF translation
        os.set_blocking(master, False)
        yield master, slave, os.ttyname(slave)
    finally:
        os.close(master)
        os.close(slave)


def logger_death(logger: LoggerHandle) -> str:
    """One line: how the logger ended, its own last word, and where the run is."""
    logger.poll_ready()  # a ready line written before it died still says where the run is
    said = logger.exit_reason()
    where = ""
    if logger.run_info is not None:
        run = str(logger.run_info.run_dir)
        where = "" if run in said else f"; what reached the disk is in {run}"
    return f"the logger (legswing log) {said}; the twin stopped{where}"
