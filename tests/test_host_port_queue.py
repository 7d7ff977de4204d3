"""The logger's own output queue (host/device/port.py Link.write/pump) on a real pty.

A port that stops taking bytes (the device side does not read) must not
block the logger; ordinary frames beyond the bounded queue are dropped and
counted; an e-stop discards what waits and goes next, never cutting the
frame already half on the wire.
"""

from __future__ import annotations

import os
import time

from legswing.host.device.port import OUT_QUEUE_BYTES, Link
from legswing.host.wire import codec as P


def _drain(master: int) -> bytes:
    out = bytearray()
    while True:
        try:
            chunk = os.read(master, 65536)
        except BlockingIOError:
            return bytes(out)
        if not chunk:
            return bytes(out)
        out += chunk


def test_a_full_port_never_blocks_and_an_estop_goes_next(pty_link: tuple[Link, int]) -> None:
    link, master = pty_link
    flood = [P.encode_frame(P.GetParam(id=i % 40), seq=i) for i in range(20000)]
    t0 = time.monotonic()
    accepted = sum(link.write(f) for f in flood)  # nobody reads the device side
    assert time.monotonic() - t0 < 2.0  # 20000 writes, none waited on the port
    assert accepted < len(flood) and link.dropped_writes == len(flood) - accepted
    assert 0 < link.queued <= OUT_QUEUE_BYTES + max(len(f) for f in flood)
    estop = b"\x00" + P.encode_frame(P.Estop(), seq=99)
    assert link.write(estop, urgent=True)
    waiting_before = link.queued
    got = bytearray()
    for _ in range(200):  # now the device side reads
        got += _drain(master)
        link.pump()
        if link.queued == 0:
            got += _drain(master)
            break
    assert link.queued == 0 and waiting_before <= len(estop) + max(len(f) for f in flood)
    frames = P.FrameDecoder().feed(bytes(got))
    assert isinstance(frames[-1], P.Estop)  # nothing queued after it went first...
    dec = P.FrameDecoder()
    dec.feed(bytes(got))
    assert dec.stats.bad_frames == 0  # ...and no frame on the wire was cut
