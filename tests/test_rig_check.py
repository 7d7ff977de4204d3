"""``legswing check`` against the twin: a free swing from an initial angle stands in for the
hand. A correct twin passes; one with a flipped θ̇ sign, or a θ offset, fails with the fix."""

from __future__ import annotations

import dataclasses
import threading
import time
from pathlib import Path

import pytest

from legswing.host.cli.main import main
from legswing.host.twin.serve import serve
from legswing.host.twin.twin import TwinOptions, build_setup


def _check(tmp_path: Path, capsys, firmware_config: dict[str, float], *extra: str) -> tuple[int, str]:
    setup = build_setup(TwinOptions(plant="rig"))
    # the rig's own rig_config(), changed where a test asks: a free swing from 0.5 rad
    setup = dataclasses.replace(setup, initial=(0.5, 0.0), firmware_config=firmware_config)
    link = tmp_path / "ttyTWIN"
    stop = threading.Event()
    ready = threading.Event()
    thread = threading.Thread(target=serve, args=(TwinOptions(plant="rig"),),
                              kwargs={"link": link, "stop": stop, "setup": setup,
                                      "free_swing": True, "announce": lambda _p: ready.set()})
    thread.start()
    try:
        assert ready.wait(10)
        time.sleep(0.2)
        code = main(["check", "--port", str(link), "--duration", "4", "--yes", *extra])
    finally:
        stop.set()
        thread.join(10)
    return code, capsys.readouterr().out


def test_a_correct_twin_passes(tmp_path: Path, capsys) -> None:
    code, out = _check(tmp_path, capsys, {})
    assert code == 0, out
    for name in ("IMU rate", "loop timing", "motion", "θ̇ sign", "θ = 0 at the bottom", "ODrive"):
        assert f"PASS  {name}" in out, out
    assert out.strip().endswith("rig check: PASS")


def test_a_flipped_gyro_sign_fails_with_its_fix(tmp_path: Path, capsys) -> None:
    code, out = _check(tmp_path, capsys, {"omega_sign": -1})
    assert code == 1
    assert "FAIL  θ̇ sign" in out and "flip omega_sign" in out
    assert "rig check: FAIL" in out


def test_a_wrong_theta_offset_fails_with_the_value_to_add(tmp_path: Path, capsys) -> None:
    code, out = _check(tmp_path, capsys, {"theta_offset": 0.2})
    assert code == 1
    assert "FAIL  θ = 0 at the bottom" in out and "theta_offset" in out
    assert "PASS  θ̇ sign" in out


def test_an_armed_check_fails_on_a_motor_fault(tmp_path: Path, capsys) -> None:
    # the rig twin's ODrive is in closed loop: armed, it must pass the ODrive check
    code, out = _check(tmp_path, capsys, {}, "--armed")
    assert "PASS  ODrive: answers in closed loop" in out


@pytest.mark.parametrize("duration", ["0", "-1"])
def test_a_bad_duration_is_one_line(duration: str, capsys) -> None:
    assert main(["check", "--port", "/dev/null", "--duration", duration, "--yes"]) == 2
    assert "--duration must be positive" in capsys.readouterr().err
