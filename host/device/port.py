"""The serial link: open any pyserial port or URL, and reopen it when it vanishes.

``serial_for_url`` takes a device path (``/dev/ttyACM0``, a pty such as
``/dev/pts/7``), ``socket://host:port`` or ``rfc2217://host:port``. A USB
cable pulled out of a Teensy, a twin that restarts or a TCP bridge that
drops all look the same from here: a read or write raises. :class:`Link`
then closes the port, retries every ``retry_s`` and records the gap (host
times of loss and recovery) so the run says where its data are missing.
"""

from __future__ import annotations

import select
import time
from dataclasses import dataclass, field
from typing import Any

import serial

# The Teensy's USB serial ignores the baud rate; a UART bridge does not.
DEFAULT_BAUD = 2_000_000
READ_TIMEOUT_S = 0.05
RETRY_S = 0.2


class PortError(RuntimeError):
    """The port cannot be opened at all; the message says which and why."""


@dataclass
class Gap:
    lost_at: float  # host time.time() when the link failed
    reason: str
    back_at: float | None = None  # host time when it was reopened
    row: int | None = None  # CSV rows written before the gap (set by the logger)

    def as_json(self) -> dict[str, Any]:
        return {"lost_at": self.lost_at, "back_at": self.back_at, "row": self.row,
                "reason": self.reason}


def open_port(url: str, baudrate: int = DEFAULT_BAUD, timeout: float = READ_TIMEOUT_S) -> Any:
    """An open pyserial port for ``url``; PortError with pyserial's reason."""
    try:
        return serial.serial_for_url(url, baudrate=baudrate, timeout=timeout,
                                     write_timeout=1.0, exclusive=_exclusive(url))
    except (serial.SerialException, OSError, ValueError) as exc:
        raise PortError(f"cannot open {url}: {exc}") from None


def _exclusive(url: str) -> bool | None:
    # Two loggers on one tty would each see half of the bytes; URL handlers
    # (socket://, rfc2217://) do not accept the option.
    return None if "://" in url else True


@dataclass
class Link:
    """A port that survives disconnection; ``read`` returns b"" while it is down."""

    url: str
    baudrate: int = DEFAULT_BAUD
    retry_s: float = RETRY_S
    gaps: list[Gap] = field(default_factory=list)
    reopens: int = 0
    _port: Any = None
    _next_try: float = 0.0

    def open(self) -> None:
        self._port = open_port(self.url, self.baudrate)

    @property
    def up(self) -> bool:
        return self._port is not None

    def read(self) -> bytes:
        """Whatever has arrived, waiting at most READ_TIMEOUT_S for the first byte."""
        if self._port is None:
            self._try_reopen()
            if self._port is None:
                time.sleep(min(self.retry_s, READ_TIMEOUT_S))
                return b""
        try:
            waiting = self._port.in_waiting
            data: bytes = self._port.read(waiting if waiting > 0 else 1)
            return data
        except (serial.SerialException, OSError) as exc:
            self._lost(str(exc))
            return b""

    def write(self, data: bytes) -> bool:
        """Send ``data``; False (and a recorded gap) if the link is down."""
        if self._port is None:
            return False
        try:
            # into the OS's queue, no tcdrain: waiting for each command to
            # leave would stall the logger behind a slow or flooded port
            self._port.write(data)
            return True
        except (serial.SerialException, OSError) as exc:
            self._lost(str(exc))
            return False

    def writable(self, timeout: float = 0.0) -> bool:
        """Has the port's output queue room (select)? True if it cannot tell."""
        if self._port is None:
            return False
        try:
            fd = self._port.fileno()
        except (serial.SerialException, OSError, AttributeError, NotImplementedError):
            return True  # a URL transport: its write does not block on a tty queue
        try:
            return bool(select.select([], [fd], [], timeout)[1])
        except (OSError, ValueError):
            return True

    def discard_output(self) -> None:
        """Drop bytes written but not yet sent to the device (tcflush TCOFLUSH)."""
        if self._port is None:
            return
        try:
            self._port.reset_output_buffer()
        except (serial.SerialException, OSError, AttributeError, NotImplementedError):
            pass  # a URL transport without an output queue of its own

    def close(self) -> None:
        if self._port is not None:
            try:
                self._port.close()
            except (serial.SerialException, OSError):
                pass
            self._port = None

    def _lost(self, reason: str) -> None:
        self.close()
        self.gaps.append(Gap(time.time(), reason))
        self._next_try = time.monotonic()

    def _try_reopen(self) -> None:
        now = time.monotonic()
        if now < self._next_try:
            return
        self._next_try = now + self.retry_s
        try:
            self._port = open_port(self.url, self.baudrate)
        except PortError:
            return
        self.reopens += 1
        if self.gaps and self.gaps[-1].back_at is None:
            self.gaps[-1].back_at = time.time()
