"""Device identity: a reboot is the same device, anything else after a reopen is refused.

The devices are the real firmware loop (legswing._native.Firmware) with the
serial and boot id the twin would give it; their Identity replies and Acks
are the firmware's own bytes.
"""

from __future__ import annotations

from pathlib import Path

from legswing import _native
from legswing.host.device.identity import Same, compare
from legswing.host.record.identity_gate import IdentityGate
from legswing.host.record.recorder import Recorder
from legswing.host.wire import codec as P


class Device:
    """One firmware; ``answer(msg)`` -> the bytes of a few ticks after it arrives."""

    def __init__(self, serial: str, boot_id: int, version: str = "legswing twin") -> None:
        self.fw = _native.Firmware(serial=serial, boot_id=boot_id, firmware_version=version,
                                   odrive=None)  # identity only: no motor driver
        self.t_us = 1000
        self.seq = 0

    def answer(self, *msgs: P.Message, ticks: int = 5) -> bytes:
        rx = b""
        for msg in msgs:
            self.seq += 1
            rx += P.encode_frame(msg, seq=self.seq)
        out = b""
        for k in range(ticks):
            data, _, _ = self.fw.tick(self.t_us, rx=rx if k == 0 else b"")
            out += data
            self.t_us += 1000
        return out

    def identity(self) -> P.Identity:
        [ident] = [m for m in P.FrameDecoder().feed(self.answer(P.Identify()))
                   if isinstance(m, P.Identity)]
        return ident


def test_compare_same_reboot_other() -> None:
    a = Device("rig-A", 1).identity()
    assert compare(a, a).same is Same.SAME
    assert compare(a, Device("rig-A", 2).identity()).same is Same.REBOOT
    other = compare(a, Device("rig-B", 1).identity())
    assert other.same is Same.OTHER and "serial 'rig-A' -> 'rig-B'" in other.reason
    fw = compare(a, Device("rig-A", 1, version="legswing 0.2.0").identity())
    assert fw.same is Same.OTHER and "firmware_version" in fw.reason
    # no serial: a new boot id cannot be told from another device
    blank = Device("", 1).identity()
    assert compare(blank, Device("", 1).identity()).same is Same.SAME
    assert compare(blank, Device("", 2).identity()).same is Same.OTHER


def _gate(accepted: P.Identity) -> tuple[IdentityGate, list[int]]:
    asked: list[int] = []
    return IdentityGate(accepted, lambda: asked.append(1), timeout=3.0), asked


def test_a_reboot_is_released_and_filed(tmp_path: Path) -> None:
    first = Device("rig-A", 1)
    gate, asked = _gate(first.identity())
    (tmp_path / "run").mkdir()
    rec = Recorder(tmp_path / "run", source="test")
    rec.feed(first.answer(P.Identify()), 0.0)
    rebooted = Device("rig-A", 2)
    held = gate.admit(rebooted.answer(P.Estop()), 1.0, breaks=1)  # before it identified
    assert held == b"" and asked == [1]
    released = gate.admit(rebooted.answer(P.Identify()), 1.1, breaks=1)
    assert released and gate.reboots == 1 and not gate.checking
    rec.feed(released, 1.1)
    fw = rec.sidecar["firmware"]
    assert (fw["serial"], fw["boot_id"]) == ("rig-A", "0000000000000001")  # never rewritten
    [reboot] = rec.sidecar["reboots"]
    assert reboot["boot_id"] == "0000000000000002" and "rebooted" in reboot["reason"]


def test_another_device_is_refused_and_its_ack_never_reported(tmp_path: Path) -> None:
    """The fake answers an e-stop with "ok" (an Ack): no relay client may see it."""
    mine = Device("twin-uid1000", 1)
    gate, _ = _gate(mine.identity())
    (tmp_path / "run").mkdir()
    rec = Recorder(tmp_path / "run", source="test")
    heard: list[P.Message] = []
    rec.reply_listeners.append(heard.append)  # what the relay would broadcast
    rec.feed(mine.answer(P.Identify()), 0.0)
    fake = Device("twin-uid1001", 7)
    ack = fake.answer(P.Estop())
    assert any(isinstance(m, P.Ack) for m in P.FrameDecoder().feed(ack))  # it did say ok
    out = gate.admit(ack, 1.0, breaks=1) + gate.admit(fake.answer(P.Identify()), 1.1, breaks=1)
    assert out == b""
    assert gate.refused is not None and "serial 'twin-uid1000' -> 'twin-uid1001'" in gate.refused
    assert gate.admit(fake.answer(), 1.2, breaks=1) == b""  # refused for good
    rec.feed(out, 1.2)
    assert not any(isinstance(m, P.Ack) for m in heard)
    assert rec.sidecar["firmware"]["serial"] == "twin-uid1000"


def test_a_device_that_does_not_identify_is_refused_after_the_timeout() -> None:
    mine = Device("rig-A", 1)
    gate, asked = _gate(mine.identity())
    mute = Device("rig-A", 1)
    assert gate.admit(mute.answer(), 10.0, breaks=3) == b""
    assert gate.admit(mute.answer(), 10.6, breaks=3) == b"" and len(asked) == 2  # asked again
    assert gate.refused is None
    gate.admit(mute.answer(), 13.0, breaks=3)
    assert gate.refused is not None and "did not identify within 3 s" in gate.refused


def test_without_a_reopen_bytes_pass_untouched() -> None:
    dev = Device("rig-A", 1)
    gate, asked = _gate(dev.identity())
    data = dev.answer(ticks=10)
    assert gate.admit(data, 0.0, breaks=0) == data and asked == []


def test_the_recorder_never_rewrites_the_firmware_field(tmp_path: Path) -> None:
    """A raw capture with a replug to another firmware (no gate: `legswing decode`)."""
    (tmp_path / "run").mkdir()
    rec = Recorder(tmp_path / "run", source="test")
    rec.feed(Device("rig-A", 1).answer(P.Identify()), 0.0)
    rec.feed(Device("rig-A", 1, version="legswing 0.2.0").answer(P.Identify()), 1.0)
    assert rec.sidecar["firmware"]["firmware_version"] == "legswing twin"
    [foreign] = rec.sidecar["foreign_identities"]
    assert foreign["identity"]["firmware_version"] == "legswing 0.2.0"
