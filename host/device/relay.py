"""Commands to a port that a logger is recording: a local relay socket.

A serial port has one reader: while ``legswing log`` holds it, ``legswing
start`` cannot open it too (two readers would each get half of the bytes).
So the logger listens on a Unix socket named after the port; a command
client that finds it sends its framed command there, the logger writes it
to the device unchanged, and copies every reply-stream frame back to each
connected client, which keeps the one whose ``req_seq`` it is waiting for.
The command and its reply are then in the run's byte stream too.
"""

from __future__ import annotations

import hashlib
import os
import socket
import tempfile
from pathlib import Path

from legswing.host.wire import codec as P

_BACKLOG = 4
_MAX_CLIENT_BYTES = 4 * P.MAX_ENCODED_FRAME


def socket_path(url: str) -> Path:
    """The relay socket for ``url`` (a device path is made absolute first)."""
    key = url if "://" in url else os.path.abspath(url)
    digest = hashlib.sha1(key.encode()).hexdigest()[:16]
    return Path(tempfile.gettempdir()) / f"legswing-{digest}.sock"


class RelayBusyError(RuntimeError):
    """Another logger already records this port."""


class RelayServer:
    """The logger's side: non-blocking, served once per loop turn."""

    def __init__(self, url: str) -> None:
        self.path = socket_path(url)
        if self.path.exists():
            if _alive(self.path):
                raise RelayBusyError(f"another legswing log is recording {url} "
                                     f"(relay socket {self.path})")
            self.path.unlink()  # left by a logger that was killed
        self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        self._sock.bind(str(self.path))
        self._sock.listen(_BACKLOG)
        self._sock.setblocking(False)
        self._clients: list[tuple[socket.socket, bytearray]] = []
        self.forwarded = 0

    def poll(self) -> list[bytes]:
        """Accept clients; return the complete frames they sent (with delimiter)."""
        while True:
            try:
                conn, _ = self._sock.accept()
            except (BlockingIOError, InterruptedError):
                break
            conn.setblocking(False)
            self._clients.append((conn, bytearray()))
        frames: list[bytes] = []
        for conn, buf in list(self._clients):
            try:
                data = conn.recv(4096)
            except (BlockingIOError, InterruptedError):
                continue
            except OSError:
                data = b""
            if not data:
                self._drop(conn)
                continue
            buf += data
            while (end := buf.find(0)) >= 0:
                frames.append(bytes(buf[: end + 1]))
                del buf[: end + 1]
            if len(buf) > _MAX_CLIENT_BYTES:
                self._drop(conn)
        self.forwarded += len(frames)
        return frames

    def broadcast(self, msg: P.Message) -> None:
        """Send a reply-stream message to every client."""
        if not self._clients:
            return
        data = P.encode_frame(msg, msg.seq, msg.t_us)
        for conn, _ in list(self._clients):
            try:
                conn.sendall(data)
            except OSError:
                self._drop(conn)

    def _drop(self, conn: socket.socket) -> None:
        self._clients = [(c, b) for c, b in self._clients if c is not conn]
        conn.close()

    def close(self) -> None:
        for conn, _ in self._clients:
            conn.close()
        self._clients = []
        self._sock.close()
        try:
            self.path.unlink()
        except FileNotFoundError:
            pass


def _alive(path: Path) -> bool:
    s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        s.connect(str(path))
        return True
    except OSError:
        return False
    finally:
        s.close()


def connect(url: str) -> socket.socket | None:
    """A connection to the logger recording ``url``, or None if there is none."""
    path = socket_path(url)
    if not path.exists():
        return None
    s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        s.connect(str(path))
    except OSError:
        s.close()
        return None
    return s
