"""A telemetry source for the host tests: the writer process behind a real pty.

The device is the firmware itself (legswing.host.device.simulated's
``NativeDevice``: the firmware's own app loop compiled natively), so every
byte the host tests read comes from the real firmware code.

Run as a script it is the writer process: it opens a pty (raw mode), points
a stable symlink at the slave (like /dev/serial/by-id), prints ``READY``,
streams frames at 200 Hz, answers commands, and writes a truth file (one
JSON line per frame: seq, host time written, intact) for the tests to check
what reached disk. Options inject corruption, truncation and a closed port.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import select
import sys
import time
import tty
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from legswing.host.device.simulated import NativeDevice, capture, corrupt  # noqa: E402

__all__ = ["NativeDevice", "capture", "corrupt", "record"]


def make_device(kind: str, seed: int) -> NativeDevice:
    if kind == "native":
        return NativeDevice(seed=seed)
    raise SystemExit(f"unknown device {kind!r} (the only device is 'native')")


class PtyEnd:
    """The device side of a pty, with a stable symlink to the slave."""

    def __init__(self, link: Path, pair: tuple[int, int] | None = None) -> None:
        self.link = link
        self.master, self.slave = pair or os.openpty()
        tty.setraw(self.slave)  # binary frames: no echo, no CR/LF translation
        os.set_blocking(self.master, False)
        tmp = link.with_name(link.name + ".new")
        if tmp.is_symlink() or tmp.exists():
            tmp.unlink()
        tmp.symlink_to(os.ttyname(self.slave))
        os.replace(tmp, link)

    def write(self, data: bytes) -> None:
        view = memoryview(data)
        while view:
            try:
                n = os.write(self.master, view)
                view = view[n:]
            except BlockingIOError:
                select.select([], [self.master], [], 0.05)

    def read(self) -> bytes:
        try:
            return os.read(self.master, 4096)
        except (BlockingIOError, OSError):
            return b""

    def close(self) -> None:
        # A pulled cable takes its device node with it. Left dangling, the
        # link could name a pts number another process's pty takes next.
        self.link.unlink(missing_ok=True)
        os.close(self.master)
        os.close(self.slave)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--link", type=Path, required=True, help="symlink to create to the pty slave")
    ap.add_argument("--truth", type=Path, required=True, help="JSON lines: one per frame written")
    ap.add_argument("--frames", type=int, default=400)
    ap.add_argument("--rate", type=float, default=200.0, help="frames per second")
    ap.add_argument("--device", default="native", choices=("native",))
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--corrupt", type=float, default=0.0, help="fraction of bytes corrupted")
    ap.add_argument("--truncate", action="store_true", help="end in the middle of a frame")
    ap.add_argument("--close-at", type=int, default=-1, help="close the pty after this frame")
    ap.add_argument("--closed-s", type=float, default=0.5, help="how long the port stays away")
    ap.add_argument("--wait-reader", type=float, default=10.0,
                    help="seconds to wait for the first command (the logger's handshake)")
    ap.add_argument("--linger", type=float, default=0.5, help="seconds to stay open at the end")
    args = ap.parse_args(argv)

    dev = make_device(args.device, args.seed)
    rng = random.Random(args.seed)
    end = PtyEnd(args.link)
    print("READY", flush=True)
    # Wait for the logger's handshake so the test's stream starts with it.
    deadline = time.monotonic() + args.wait_reader
    while time.monotonic() < deadline:
        r, _, _ = select.select([end.master], [], [], 0.05)
        if r:
            dev.receive(end.read())
            break
    period = 1.0 / args.rate
    t_next = time.monotonic()
    prev_delim_ok = True
    with args.truth.open("w") as truth:
        for i in range(args.frames):
            dev.receive(end.read())
            replies, frame = dev.frame()
            # Only telemetry is damaged: the handshake replies must get through
            # for the logger to start at all (decode tests cover the rest).
            sent = replies + corrupt(frame, args.corrupt, rng)
            if args.truncate and i == args.frames - 1:
                sent = sent[: len(sent) // 2]
            tel = sent[len(replies):]
            # The telemetry frame decodes iff its bytes and the delimiter
            # before it (a reply's or the previous frame's) are untouched.
            before_ok = (sent[len(replies) - 1] == 0) if replies else prev_delim_ok
            intact = tel == frame and before_ok
            prev_delim_ok = bool(sent) and sent[-1] == 0
            now = time.monotonic()
            if now < t_next:
                time.sleep(t_next - now)
            t_next += period
            away = int(args.closed_s * args.rate)
            closing = args.close_at >= 0
            up = not (closing and args.close_at < i <= args.close_at + away)
            if up:
                end.write(sent)
            if not up:
                prev_delim_ok = True  # a reopened port starts a fresh stream
            truth.write(json.dumps({"seq": i, "t": time.time(), "sent": up,
                                    "intact": up and intact, "bytes": len(sent)}) + "\n")
            truth.flush()
            if closing and i == args.close_at:
                # The pty it comes back as is taken before the old one is freed, so
                # it has another number whatever other processes open meanwhile.
                spare = os.openpty()
                end.close()  # the "cable" is pulled; frames keep being produced
            if closing and i == args.close_at + away:
                end = PtyEnd(args.link, spare)  # and comes back as that other pty
        time.sleep(args.linger)
        dev.receive(end.read())
    end.close()
    return 0


def record(stream: bytes, tmp: Path) -> Path:
    """``stream`` through the recorder into a new run folder under ``tmp``, as `legswing log` would."""
    from legswing.host.record.recorder import Recorder
    from legswing.host.run.folder import create_run_dir

    run = create_run_dir(tmp)
    rec = Recorder(run, source="test", host_clock=False)
    rec.feed(stream, None)
    rec.close("test")
    return run


if __name__ == "__main__":
    sys.exit(main())
