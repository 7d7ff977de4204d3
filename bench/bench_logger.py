"""Logger CPU per telemetry frame: the tree before this work and this one, one run.

Prints ``name: value unit`` lines. The stream is the firmware's own bytes
(legswing._native.Firmware swinging a synthetic pendulum, with set_param
commands and replies in it), written once to a file; each path then feeds
it to its Recorder in 4 KiB reads, as the logger's loop does, in a fresh
interpreter: "old" is ``--old-python`` (another checkout's interpreter, e.g.
main before this work; same protocol version), "new" this one. CPU is the
worker's process time over the feeding alone; the best of ``--repeat``
rounds, rounds alternate. Both must write the same ticks.csv bytes.
Optionally the live logger (``legswing log`` on a pty, the native device
writing at ``--live-rate``): its CPU per frame, start-up included.
Run: ``python bench/bench_logger.py --old-python OLD/.venv/bin/python``.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RATE_HZ = 200.0
CHUNK = 4096


def line(name: str, value: float, unit: str) -> None:
    print(f"{name}: {value:.4g} {unit}", flush=True)


def worker(stream_file: Path, out: Path) -> None:
    """Feed the stream to this interpreter's Recorder; print cpu, frames, csv hash."""
    from legswing.host.record.recorder import Recorder
    from legswing.host.run.folder import CSV_NAME, create_run_dir

    stream = stream_file.read_bytes()
    chunks = [stream[i:i + CHUNK] for i in range(0, len(stream), CHUNK)]
    run = create_run_dir(out)
    rec = Recorder(run, source="bench", host_clock=True)
    t0 = time.process_time()
    for c in chunks:
        rec.feed(c, 0.25)
        rec.service(0.0)
    rec.close("bench")
    cpu = time.process_time() - t0
    digest = hashlib.sha256((run / CSV_NAME).read_bytes()).hexdigest()
    print(json.dumps({"cpu": cpu, "frames": rec.telemetry_frames, "csv": digest}))


def _run_worker(python: str, stream_file: Path, out: Path) -> dict:
    done = subprocess.run([python, str(Path(__file__).resolve()), "--worker", str(stream_file),
                           "--out", str(out)], capture_output=True, text=True, cwd="/")
    if done.returncode != 0:
        raise SystemExit(f"{python}: worker failed: {done.stderr.strip()}")
    return json.loads(done.stdout.splitlines()[-1])


def bench_in_process(n_frames: int, repeat: int, old_python: str) -> None:
    sys.path.insert(0, str(ROOT))
    from legswing.host.wire import codec as P
    from tests.host_device import NativeDevice, capture

    commands = {i: [P.SetParam(id=P.param_id("lambda_a"), value=0.2 + 1e-4 * i),
                    P.GetAllParams()] for i in range(50, n_frames, 997)}
    stream, _ = capture(n_frames, device=NativeDevice(seed=1), commands=commands)
    best = {"old": float("inf"), "new": float("inf")}
    got: dict[str, dict] = {}
    with tempfile.TemporaryDirectory() as tmp:
        stream_file = Path(tmp) / "stream.bin"
        stream_file.write_bytes(stream)
        for r in range(repeat):
            for name, python in (("old", old_python), ("new", sys.executable)):
                got[name] = _run_worker(python, stream_file, Path(tmp) / f"{name}{r}")
                best[name] = min(best[name], got[name]["cpu"])
    counted = got["new"]["frames"]
    old_us = 1e6 * best["old"] / got["old"]["frames"]
    new_us = 1e6 * best["new"] / counted
    line("logger_frames", counted, "frames")
    line("logger_old_cpu_per_frame", old_us, "us")
    line("logger_new_cpu_per_frame", new_us, "us")
    line("logger_new_over_old", 100.0 * new_us / old_us, "%")
    line("logger_old_headroom_over_200hz", 1e6 / old_us / RATE_HZ, "x (one core)")
    line("logger_new_headroom_over_200hz", 1e6 / new_us / RATE_HZ, "x (one core)")
    line("logger_ticks_csv_identical", int(got["old"]["csv"] == got["new"]["csv"]), "bool")


def bench_live(frames: int, rate: float) -> None:
    from legswing.host.run.read import read_run

    with tempfile.TemporaryDirectory() as tmp_s:
        tmp = Path(tmp_s)
        w = subprocess.Popen([sys.executable, str(ROOT / "tests" / "host_device.py"), "--device",
                              "native", "--link", str(tmp / "tty"), "--truth",
                              str(tmp / "truth.jsonl"), "--frames", str(frames), "--linger", "0.5",
                              "--rate", str(rate)],
                             stdout=subprocess.PIPE, cwd=ROOT)
        assert w.stdout is not None and w.stdout.readline().strip() == b"READY"
        log = subprocess.Popen([sys.executable, "-m", "legswing", "log", "--port", str(tmp / "tty"),
                                "--out", str(tmp / "runs"), "--status-every", "60"],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=ROOT)
        w.wait()
        log.send_signal(signal.SIGTERM)
        _, _, usage = os.wait4(log.pid, 0)
        run = read_run(next((tmp / "runs").iterdir()))
        cpu = usage.ru_utime + usage.ru_stime
        n = run.sidecar["counters"]["telemetry_frames"]
        line("logger_live_frames", n, "frames")
        line("logger_live_cpu_per_frame", 1e6 * cpu / max(n, 1), "us (start-up included)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--old-python", help="interpreter of the old tree")
    ap.add_argument("--frames", type=int, default=40_000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--live-frames", type=int, default=0,
                    help="also run the live logger on a pty for this many frames")
    ap.add_argument("--live-rate", type=float, default=4000.0, help="frames/s of the live device")
    ap.add_argument("--worker", type=Path, help=argparse.SUPPRESS)
    ap.add_argument("--out", type=Path, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker is not None:
        worker(args.worker, args.out)
        return
    if args.old_python is None:
        ap.error("--old-python is required")
    bench_in_process(args.frames, args.repeat, args.old_python)
    if args.live_frames:
        bench_live(args.live_frames, args.live_rate)


if __name__ == "__main__":
    main()
