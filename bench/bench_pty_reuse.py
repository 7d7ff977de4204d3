"""A logger left on a vanished pty, and the next twin that the kernel gives the same number.

Twin A serves a pty through a link; ``legswing log`` records it; twin A ends
(the pty goes, the link too), the logger stays, reopening its port. Twin B
then comes up, normally on the same /dev/pts/N (the kernel reuses the lowest
free number), and a second ``legswing log`` records it, and ``legswing
start`` commands it. Both must reach twin B's own logger, never the first
(docs/lab/2026-12-21-flakes.md). Prints ``name: value unit`` lines (1 yes,
0 no) and what each logger and ``start`` said.

    python bench/bench_pty_reuse.py [--tiny]   (always this small: --tiny for CI)
"""

from __future__ import annotations

import argparse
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


def _say(name: str, yes: bool, text: str) -> None:
    print(f"{name}: {int(yes)} bool ({text})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--tiny", action="store_true",
                        help="the same run (it is a second or two already)")
    parser.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="pty-reuse-"))
    loggers: list[subprocess.Popen[bytes]] = []
    try:
        with served_twin(tmp / "ttyA") as a:
            pts_a = os.path.realpath(a)
            loggers.append(subprocess.Popen([*LOG, "--port", str(a), "--out", str(tmp / "A")],
                                            stderr=subprocess.PIPE, stdout=subprocess.DEVNULL))
            first = _device_line(loggers[0], 30)
            _say("first_logger_recording", first == "recording", first)
        with served_twin(tmp / "ttyB") as b:
            pts_b = os.path.realpath(b)
            _say("same_pty_number", pts_a == pts_b, f"{pts_a}, {pts_b}")
            _say("first_logger_alive", loggers[0].poll() is None, "its port vanished")
            loggers.append(subprocess.Popen([*LOG, "--port", str(b), "--out", str(tmp / "B")],
                                            stderr=subprocess.PIPE, stdout=subprocess.DEVNULL))
            second = _device_line(loggers[1], 30)
            _say("second_logger_recording", second == "recording", second)
            start = subprocess.run([sys.executable, "-m", "legswing", "start", "--port", str(b)],
                                   capture_output=True, text=True, timeout=60)
            said = (start.stdout + start.stderr).strip().splitlines() or ["nothing"]
            _say("start_on_b_ok", start.returncode == 0, said[-1])
    finally:
        for proc in loggers:
            proc.kill()
            proc.wait()
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
