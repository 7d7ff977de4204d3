"""The firmware as a byte source, without hardware: for tests, fuzzing and benches.

``NativeDevice`` runs the firmware's own app loop compiled natively
(``legswing._native.Firmware``) over a synthetic 1 kHz swing, so every byte
it yields (telemetry, replies, the handling of each command) comes from the
real firmware code, never from a Python copy of it. ``capture`` records
what a logger would read from it; ``corrupt`` damages bytes at a rate.
"""

from __future__ import annotations

import random
from typing import Any

from legswing.host.wire import codec as P
from legswing.sim.synthetic import swinging_stream


class NativeDevice:
    """The firmware's app loop compiled natively (legswing._native.Firmware): real bytes.

    Fed a synthetic swing as 100 Hz IMU samples (theta, omega); a Start is
    sent to it after 100 ticks, as a host would, so the stream has decisions.
    With no motor driver (``odrive=None``, the bytes are the host's business)
    unless given an upstream ODrive (``legswing.host.twin.odrive_upstream``).
    """

    def __init__(self, seed: int = 0, n_ticks: int = 400_000, amplitude: float = 0.8,
                 period_s: float = 0.5, start_at: int = 100, odrive: Any = None) -> None:
        from legswing import _native  # type: ignore[attr-defined]  # compiled extension

        self.fw = _native.Firmware(odrive=odrive)
        self.stream = swinging_stream(n_ticks, seed=seed, amplitude=amplitude,
                                      period_s=period_s, noise=0.002)
        self.k = 0
        self.rx = bytearray()
        self.start_at = start_at

    def receive(self, data: bytes) -> None:
        self.rx += data

    def frame(self) -> tuple[bytes, bytes]:
        out = bytearray()
        for _ in range(P.TICKS_PER_FRAME):
            i = self.k % len(self.stream.t_us)
            imu = ((float(self.stream.theta[i]), float(self.stream.omega[i]))
                   if self.stream.fresh[i] else None)
            if self.k == self.start_at:
                self.rx += P.encode_frame(P.Start(), seq=0xFFFFFFF0)
            rx, self.rx = bytes(self.rx), bytearray()
            data, _torque, _sent = self.fw.tick((1000 * (self.k + 1)) & 0xFFFFFFFF, imu=imu, rx=rx)
            out += data
            self.k += 1
        return split_streams(bytes(out))


def split_streams(data: bytes) -> tuple[bytes, bytes]:
    """The firmware's output as (reply frames, telemetry frames), each kept whole.

    The tests corrupt telemetry but not the handshake's replies, and count
    telemetry frames alone.
    """
    replies, telemetry = bytearray(), bytearray()
    for chunk in data.split(b"\x00")[:-1]:
        frame = chunk + b"\x00"
        msg = P.decode_frame(chunk)
        (telemetry if P.STREAM_OF_TYPE[msg.TYPE] == P.Stream.TELEMETRY else replies).extend(frame)
    return bytes(replies), bytes(telemetry)


def corrupt(data: bytes, rate: float, rng: random.Random) -> bytes:
    """Replace about ``rate`` of the bytes by other random values."""
    if rate <= 0.0:
        return data
    out = bytearray(data)
    for i in range(len(out)):
        if rng.random() < rate:
            out[i] = (out[i] + rng.randrange(1, 256)) & 0xFF
    return bytes(out)


def capture(n_frames: int, *, seed: int = 1, commands: dict[int, list[P.Message]] | None = None,
            device: NativeDevice | None = None) -> tuple[bytes, list[bytes]]:
    """A byte stream as a logger would read it: handshake replies, then frames.

    ``commands[i]`` are sent to the device before frame ``i``. Returns the
    whole stream and the telemetry frames alone (each with its delimiter).
    """
    dev = device if device is not None else NativeDevice(seed=seed)
    hello = [P.GetConfig(), P.Identify(), P.GetAllParams()]
    dev.receive(b"".join(P.encode_frame(m, seq=100 + k) for k, m in enumerate(hello)))
    out = bytearray()
    frames: list[bytes] = []
    for i in range(n_frames):
        for k, m in enumerate((commands or {}).get(i, [])):
            dev.receive(P.encode_frame(m, seq=1000 * i + k))
        replies, frame = dev.frame()
        out += replies + frame
        frames.append(frame)
    return bytes(out), frames
