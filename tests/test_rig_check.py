"""``legswing check`` against the twin: a free swing from an initial angle stands in for the
hand. A correct twin passes; one with a flipped θ̇ sign, or a θ offset, fails with the fix."""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np
import pytest

from legswing.host.analysis import check
from legswing.host.cli.main import main
from legswing.host.twin.twin import TwinOptions, build_setup
from tests.odrive_upstream_fixture import require_upstream_odrive
from tests.served_twin import served_twin


def _check(tmp_path: Path, capsys, firmware_config: dict[str, float], *extra: str,
           odrive_error: int = 0) -> tuple[int, str]:
    require_upstream_odrive()  # the free-swing twin's ODrive is upstream's
    setup = build_setup(TwinOptions(plant="rig"))
    # the rig's own rig_config(), changed where a test asks: a free swing from 0.5 rad
    setup = dataclasses.replace(setup, initial=(0.5, 0.0), firmware_config=firmware_config,
                                odrive_error=odrive_error)
    with served_twin(tmp_path / "ttyTWIN", TwinOptions(plant="rig"), setup=setup,
                     free_swing=True) as link:
        time.sleep(0.2)
        code = main(["check", "--port", str(link), "--duration", "4", "--yes", *extra])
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


def test_an_armed_check_says_the_firmware_arms_only_for_a_trial(tmp_path: Path, capsys) -> None:
    # the firmware owns the ODrive: closed loop only while a trial runs, idle otherwise
    code, out = _check(tmp_path, capsys, {}, "--armed")
    assert code == 1 and "FAIL  ODrive: answers, idle" in out
    assert "the firmware arms the ODrive itself" in out


def test_an_odrive_axis_error_fails_with_its_fix(tmp_path: Path, capsys) -> None:
    # an injected motor failure: upstream's ODrive answers its error query with MOTOR_FAILED
    code, out = _check(tmp_path, capsys, {}, odrive_error=0x40)
    assert code == 1
    assert "FAIL  ODrive: answers with an axis error" in out and "odrv0.axis0.error" in out


class _Telemetry:
    """A recorded run reduced to its motor_state column (what the ODrive check reads)."""

    def __init__(self, states: list[float]) -> None:
        self.states = np.array(states, dtype=float)

    def array(self, name: str) -> np.ndarray:
        assert name == "motor_state"
        return self.states


@pytest.mark.parametrize(("states", "armed", "ok", "words"), [
    ([np.nan, 0, np.nan, 0], False, False, "does not answer"),  # silent: wiring
    ([1, np.nan, 1], False, True, "answers, idle"),
    ([1, 1], True, False, "armed: expected closed loop"),
    ([4, 4], False, False, "neither idle nor in closed loop"),
    ([5], False, True, "SIH image"),
    ([np.nan], False, False, "no motor state"),
])
def test_each_odrive_state_has_its_verdict(states, armed, ok, words) -> None:
    finding = check._odrive(_Telemetry(states), armed)  # type: ignore[arg-type]
    assert finding.ok == ok and words in finding.measured
    assert ok or finding.fix


@pytest.mark.parametrize("duration", ["0", "-1"])
def test_a_bad_duration_is_one_line(duration: str, capsys) -> None:
    assert main(["check", "--port", "/dev/null", "--duration", duration, "--yes"]) == 2
    assert "--duration must be positive" in capsys.readouterr().err
