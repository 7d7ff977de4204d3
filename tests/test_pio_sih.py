"""The SIH image for a bare Teensy 4.1: ``pio run -e teensy41_sih``, offline.

It builds with the real Teensyduino core, fits, and links neither the
BNO055/Adafruit code nor the ODrive driver nor Serial1: an SIH image cannot
drive the rig's motor. Under CI=true a missing PlatformIO or tarball fails;
elsewhere it skips.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

from legswing.host.target import pio as pio_build
from legswing.host.target.build import TOOL_PREFIX
from tests.conftest import require_pio


@pytest.fixture(scope="module")
def sih_build(tmp_path_factory) -> tuple[pio_build.PioResult, Path]:
    require_pio()
    build = tmp_path_factory.mktemp("pio-sih")
    return pio_build.run_pio(["run", "-e", "teensy41_sih"], build), build


def test_teensy41_sih_builds_and_fits(sih_build) -> None:
    result, _ = sih_build
    assert result.returncode == 0, result.output[-4000:]
    sizes = [line for line in result.output.splitlines() if line.startswith("teensy_size:")]
    print("\n" + "\n".join(sizes))
    assert any(re.search(r"FLASH: code:\d+, data:\d+, headers:\d+", line) for line in sizes)
    assert pio_build.own_code_warnings(result.output) == []


def test_the_sih_image_has_no_motor_or_imu_driver(sih_build) -> None:
    result, build = sih_build
    assert result.returncode == 0
    elf = build / "teensy41_sih" / "firmware.elf"
    names = subprocess.run([TOOL_PREFIX + "nm", "-C", str(elf)], capture_output=True, text=True,
                           check=True).stdout
    assert "legswing::sih::SihDevice::tick" in names
    for forbidden in ("OdriveAscii", "Bno055", "Adafruit", "Serial1"):
        assert forbidden not in names, forbidden
