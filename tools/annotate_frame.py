#!/usr/bin/env python3
"""Annotated bytes of wire frames, for docs/protocol.md.

    python tools/annotate_frame.py          # print the two examples as Markdown
    python tools/annotate_frame.py --check  # exit 1 if docs/protocol.md differs

The examples come from the real firmware loop (legswing._native.Firmware): one
command the host sends (SetParam lambda_a = 0.2) and the telemetry frame in
which the firmware applied a Start and set the start pulse. Field layouts
are read from firmware/proto/schema.toml, so the annotation cannot drift
from the generated code either.
"""

from __future__ import annotations

import argparse
import struct
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tools"))

import gen_protocol  # noqa: E402

from legswing.host.wire import codec as p  # noqa: E402

DOC = ROOT / "docs" / "protocol.md"
BEGIN = "<!-- annotate_frame.py: begin -->"
END = "<!-- annotate_frame.py: end -->"
_CODES = {"u8": "<B", "i8": "<b", "u16": "<H", "u32": "<I", "f64": "<d"}


def _hex(b: bytes) -> str:
    return " ".join(f"{x:02x}" for x in b)


class _Walker:
    def __init__(self, raw: bytes, structs: dict[str, gen_protocol.Struct]) -> None:
        self.raw = raw
        self.pos = 0
        self.structs = structs
        self.lines: list[str] = []

    def take(self, n: int, label: str, value: str) -> bytes:
        chunk = self.raw[self.pos : self.pos + n]
        self.lines.append(f"{self.pos:4d}  {_hex(chunk):<24}  {label} = {value}")
        self.pos += n
        return chunk

    def scalar(self, t: str, label: str) -> int | float:
        size = struct.calcsize(_CODES[t])
        (v,) = struct.unpack(_CODES[t], self.raw[self.pos : self.pos + size])
        self.take(size, label, repr(v) if isinstance(v, float) else str(v))
        return v

    def fields(self, name: str, prefix: str) -> None:
        for f in self.structs[name].fields:
            label = f"{prefix}{f.name}"
            if f.is_str:
                n = self.raw[self.pos]
                self.take(1, f"{label} length", str(n))
                self.take(n, label, repr(self.raw[self.pos : self.pos + n].decode()))
                continue
            if f.max is not None:
                n = int(self.scalar("u8", f"{label} count"))
            else:
                n = f.count or 1
            for i in range(n):
                item = f"{label}[{i}]" if (f.count or f.max) else label
                if f.scalar:
                    self.scalar(f.type, item)
                else:
                    self.fields(f.type, item + ".")


def annotate(frame: bytes) -> list[str]:
    """Lines 'offset  hex  field = value' of one frame (with its 0x00)."""
    _, structs = gen_protocol.load(gen_protocol.SCHEMA)
    raw = p.cobs_decode(frame[:-1])
    msg = p.decode_frame(frame[:-1])
    w = _Walker(raw, structs)
    w.scalar("u8", "header.version")
    w.take(1, "header.type", f"0x{raw[1]:02x} ({type(msg).__name__})")
    w.scalar("u32", "header.seq")
    w.scalar("u32", "header.t_us")
    w.fields(type(msg).__name__, "")
    crc = raw[-2:]
    w.take(2, "crc16 (little-endian)", f"0x{int.from_bytes(crc, 'little'):04x}")
    assert w.pos == len(raw)
    return w.lines


def examples() -> tuple[bytes, bytes]:
    from legswing import _native  # type: ignore[attr-defined]

    command = p.encode_frame(p.SetParam(id=p.param_id("lambda_a"), value=0.2), seq=1)
    fw = _native.Firmware({"motor_min": -20.0, "motor_max": 20.0}, odrive=None)
    dec = p.FrameDecoder()
    t = 1000
    for i in range(150):  # boot; tick 150 starts a frame and carries an IMU sample
        dec.feed(fw.tick(t, imu=(0.0, 0.0) if i % 10 == 0 else None)[0])
        t += 1000
    start = p.encode_frame(p.Start(), seq=2)
    for i in range(150, 170):
        out = fw.tick(t, imu=(0.0, 0.0) if i % 10 == 0 else None, rx=start if i == 150 else b"")[0]
        t += 1000
        for chunk in out.split(b"\x00")[:-1]:
            msg = p.decode_frame(chunk)
            if isinstance(msg, p.Telemetry) and msg.cmds and msg.decisions:
                return command, chunk + b"\x00"
    raise RuntimeError("no telemetry frame with a command and a decision")


def markdown() -> str:
    command, telemetry = examples()
    out = [BEGIN, "", "### One command: `SetParam(lambda_a = 0.2)`, seq 1", ""]
    out += ["On the wire (COBS-encoded, with the 0x00 delimiter):", "", "```", _hex(command), "```",
            "", "Decoded (offset, bytes, field):", "", "```", *annotate(command), "```", ""]
    out += ["### One telemetry frame (the frame in which Start was applied and the",
            "start pulse set)", "", f"{len(telemetry)} bytes on the wire; decoded:", "", "```",
            *annotate(telemetry), "```", "", END]
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--check", action="store_true")
    args = ap.parse_args(argv)
    text = markdown()
    if not args.check:
        print(text)
        return 0
    doc = DOC.read_text()
    if BEGIN not in doc or END not in doc:
        print("annotate_frame: docs/protocol.md has no annotated section", file=sys.stderr)
        return 1
    current = doc[doc.index(BEGIN) : doc.index(END) + len(END)]
    if current != text:
        print("annotate_frame: docs/protocol.md is out of date; run "
              "python tools/annotate_frame.py and paste the output", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
