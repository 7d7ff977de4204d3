"""COBS decoding of real telemetry frames: the hand-written decoder
(legswing.host.wire.codec) against the `cobs` package's C extension, on the
same frames, results checked equal. Prints ``name: value unit`` lines; the
`cobs` line says "unavailable" when the package is not installed
(``pip install cobs``). For the logger's choice (issue 14, item 4).
"""

from __future__ import annotations

import argparse
import time

from legswing import _native  # type: ignore[attr-defined]
from legswing.host.wire import codec as P


def telemetry_frames(n: int) -> list[bytes]:
    """COBS-encoded telemetry frames (without the 0x00) from the firmware binding."""
    fw = _native.Firmware(odrive=None)  # telemetry only: no motor driver
    frames: list[bytes] = []
    k = 0
    while len(frames) < n:
        k += 1
        tx, _, _ = fw.tick((1000 * k) & 0xFFFFFFFF, imu=(0.1, 0.2), rx=b"")
        frames += [f for f in bytes(tx).split(b"\x00") if f]
    return frames[:n]


def per_frame_us(decode, frames: list[bytes], repeats: int = 5) -> float:  # type: ignore[no-untyped-def]
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for f in frames:
            decode(f)
        best = min(best, time.perf_counter() - t0)
    return 1e6 * best / len(frames)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=20_000)
    ap.add_argument("--tiny", action="store_true", help="a second or two of the same path (tests/test_benches.py runs it in CI)")
    args = ap.parse_args()
    frames = telemetry_frames(500 if args.tiny else args.frames)
    print(f"cobs_frames: {len(frames)} frames of {sum(map(len, frames)) / len(frames):.0f} bytes")
    print(f"cobs_handwritten_decode: {per_frame_us(P.cobs_decode, frames):.2f} us/frame")
    try:
        from cobs import cobs
    except ImportError:
        print("cobs_package_decode: unavailable (pip install cobs)")
        return
    if any(cobs.decode(f) != P.cobs_decode(f) for f in frames):
        raise SystemExit("cobs: the two decoders disagree")
    print(f"cobs_package_decode: {per_frame_us(cobs.decode, frames):.2f} us/frame")
    print("cobs_results_identical: 1 bool")


if __name__ == "__main__":
    main()
