"""A logger left on a vanished pty, and the next twin that the kernel gives the same number.

Twin A serves a pty through a link; ``legswing log`` records it; twin A ends
(the pty goes, the link too), the logger stays, reopening its port. Twin B
then comes up, normally on the same /dev/pts/N (the kernel reuses the lowest
free number), and a second ``legswing log`` records it, and ``legswing
start`` commands it. Both must reach twin B's own logger, never the first
(docs/lab/2026-12-21-flakes.md). Prints ``name: value unit`` lines.

    python bench/bench_pty_reuse.py
"""

from __future__ import annotations

import os
import select
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from tests.served_twin import served_twin  # noqa: E402

LOG = [sys.executable, "-m", "legswing", "log", "--status-every", "100"]


def _device_line(proc: subprocess.Popen[bytes], timeout: float) -> str:
    """The logger's "device:" line, or its last words if it exits first (bounded wait)."""
    assert proc.stderr is not None
    seen = b""
    deadline = time.monotonic() + timeout
    while b"device: " not in seen and (left := deadline - time.monotonic()) > 0:
        if select.select([proc.stderr], [], [], left)[0]:
            chunk = os.read(proc.stderr.fileno(), 65536)
            if not chunk:
                break
            seen += chunk
    text = seen.decode(errors="replace").strip()
    return "recording" if "device: " in text else (text.splitlines() or ["nothing"])[-1]


def main() -> None:
    tmp = Path(tempfile.mkdtemp(prefix="pty-reuse-"))
    loggers: list[subprocess.Popen[bytes]] = []
    try:
        with served_twin(tmp / "ttyA") as a:
            pts_a = os.path.realpath(a)
            loggers.append(subprocess.Popen([*LOG, "--port", str(a), "--out", str(tmp / "A")],
                                            stderr=subprocess.PIPE, stdout=subprocess.DEVNULL))
            print(f"first_logger: {_device_line(loggers[0], 30)}")
        with served_twin(tmp / "ttyB") as b:
            pts_b = os.path.realpath(b)
            print(f"same_pty_number: {pts_a == pts_b} ({pts_a}, {pts_b})")
            print(f"first_logger_alive: {loggers[0].poll() is None}")
            loggers.append(subprocess.Popen([*LOG, "--port", str(b), "--out", str(tmp / "B")],
                                            stderr=subprocess.PIPE, stdout=subprocess.DEVNULL))
            print(f"second_logger: {_device_line(loggers[1], 30)}")
            start = subprocess.run([sys.executable, "-m", "legswing", "start", "--port", str(b)],
                                   capture_output=True, text=True, timeout=60)
            print(f"start_on_B: {(start.stdout + start.stderr).strip().splitlines()[-1]}")
    finally:
        for proc in loggers:
            proc.kill()
            proc.wait()
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
