"""`legswing check`'s ODrive rows: what the firmware read from upstream's ODrive, and each fix.

The settings come from the real firmware (App + OdriveAscii) reading upstream
fw-v0.5.6 (or its 0.5.3 replies, emulated) through its OdriveInfo reply, as
the recorder stores it in the sidecar; the rows are
legswing.host.analysis.odrive_check's, through check.odrive_settings.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import Any

import pytest

from legswing import _native
from legswing.host.analysis import check, odrive_check
from legswing.host.cli.main import main
from legswing.host.run.read import Run
from legswing.host.twin import odrive_upstream as up
from legswing.host.twin.twin import TwinOptions, build_setup
from legswing.host.wire import codec as p
from tests.odrive_upstream_fixture import require_upstream_odrive
from tests.served_twin import served_twin


@pytest.fixture(autouse=True)
def _library() -> None:
    require_upstream_odrive()


def _read_settings(setup: dict[str, Any] | None = None, release: str = "0.5.6") -> dict[str, Any]:
    """Boot the ODrive, the Teensy 0.71 s later, 1.5 s on, then GetConfig: its OdriveInfo fields."""
    od = up.upstream_odrive(setup, release)
    od.step(710_000)
    fw = _native.Firmware({}, odrive=od)  # rig_config(): motor_max 1 N*m
    dec = p.FrameDecoder()
    msgs: list[p.Message] = []
    for i in range(1510):
        rx = p.encode_frame(p.GetConfig(), seq=7) if i == 1500 else b""
        tx, _, _ = fw.tick(1000 * (i + 1), imu=(0.0, 0.0) if i % 10 == 0 else None, rx=rx)
        msgs += dec.feed(bytes(tx))
    info = [m for m in msgs if isinstance(m, p.OdriveInfo) and m.req_seq == 7]
    assert info, "no OdriveInfo after the Config reply"
    fields = dataclasses.asdict(info[0])
    for key in ("req_seq", "seq", "t_us"):  # as the recorder stores it
        fields.pop(key)
    return fields


def _findings(info: dict[str, Any]) -> list[check.Finding]:
    return check.odrive_settings(Run(Path("."), {"odrive": info}, {}))


def test_a_correctly_set_up_odrive_passes_every_row() -> None:
    info = _read_settings()
    assert info["complete"] == 1 and info["reason"] == p.OdriveReason.OK
    found = _findings(info)
    assert len(found) == 10 and all(f.ok for f in found), [f.line() for f in found]
    assert any(f.name == "ODrive torque cap" and "1.0000 N*m" in f.measured for f in found)


@pytest.mark.parametrize(("setup", "release", "row", "fix", "reason"), [
    ({"current_lim": up.DEFAULT_CURRENT_LIM}, "0.5.6", "axis0.motor.config.current_lim",
     "odrv0.axis0.motor.config.current_lim = 35", p.OdriveReason.CURRENT_LIM),
    ({"enable_watchdog": False}, "0.5.6", "axis0.config.enable_watchdog",
     "odrv0.axis0.config.enable_watchdog = True", p.OdriveReason.WATCHDOG_OFF),
    ({}, "0.5.3", "firmware", "upgrade the ODrive's firmware to 0.5.6 with odrivetool",
     p.OdriveReason.FIRMWARE_VERSION),
])
def test_a_bad_odrive_fails_with_the_right_fix(setup, release, row, fix, reason) -> None:
    info = _read_settings(setup, release)
    assert info["reason"] == reason
    found = _findings(info)
    bad = [f for f in found if not f.ok]
    assert f"ODrive {row}" in [f.name for f in bad], [f.line() for f in found]
    assert any(fix in f.fix for f in bad)
    if reason == p.OdriveReason.CURRENT_LIM:  # the cap row says so too
        cap = next(f for f in bad if f.name == "ODrive torque cap")
        assert "0.3062 N*m" in cap.measured  # floored, below upstream's 0.30630
    assert len(bad) == (2 if reason == p.OdriveReason.CURRENT_LIM else 1)


def test_without_the_settings_the_firmware_reason_is_one_line() -> None:
    run = Run(Path("."), {}, {"motor_reason": [None, p.OdriveReason.CURRENT_LIM]})
    (finding,) = check.odrive_settings(run)
    assert not finding.ok and "current_lim = 35" in finding.measured
    assert odrive_check.reason_line(99).startswith("unknown ODrive reason code 99")


def test_check_on_the_twin_prints_the_bad_row_and_its_fix(tmp_path: Path, capsys) -> None:
    """`legswing check` end to end, on a twin whose ODrive has upstream's default current_lim."""
    setup = build_setup(TwinOptions(plant="rig"))
    setup = dataclasses.replace(setup, initial=(0.5, 0.0),
                                odrive_setup={"current_lim": up.DEFAULT_CURRENT_LIM})
    with served_twin(tmp_path / "ttyTWIN", TwinOptions(plant="rig"), setup=setup,
                     free_swing=True) as link:
        time.sleep(0.2)
        code = main(["check", "--port", str(link), "--duration", "3", "--yes"])
    out = capsys.readouterr().out
    assert code == 1, out
    assert "FAIL  ODrive axis0.motor.config.current_lim: 10 A" in out, out
    assert "fix: odrv0.axis0.motor.config.current_lim = 35" in out
    assert "PASS  ODrive axis0.config.enable_watchdog" in out
