"""The real firmware build: ``pio run`` (default env teensy41) and
``pio test -e native``, offline, against the Teensy core 1.58 and the pinned
libraries from the vendor tarball (tools/pio_offline.py).

Under CI=true a missing PlatformIO or tarball fails; elsewhere it skips.
"""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

from legswing.host.target import pio as pio_build
from legswing.host.target.pio_config import flags
from tests.conftest import require_pio

INI = pio_build.ROOT / "platformio.ini"


@pytest.fixture(scope="module")
def teensy_build(tmp_path_factory) -> tuple[pio_build.PioResult, Path]:
    require_pio()
    build = tmp_path_factory.mktemp("pio-build")
    return pio_build.run_pio(["run", "-v"], build), build  # bare `pio run`: default_envs


def _compile_lines(output: str, compiler: str) -> list[list[str]]:
    """The argument lists of the verbose log's C and C++ compile commands
    (assembler sources excluded)."""
    commands = [shlex.split(line) for line in output.splitlines()
                if line.startswith(compiler + " ") and " -c " in line]
    return [args for args in commands if args[-1].endswith((".c", ".cpp"))]


def test_teensy41_firmware_builds_and_fits(teensy_build) -> None:
    result, _ = teensy_build
    assert result.returncode == 0, result.output[-4000:]
    assert "Processing teensy41" in result.output and "Processing native" not in result.output
    sizes = [line for line in result.output.splitlines() if line.startswith("teensy_size:")]
    print("\n" + "\n".join(sizes))
    assert any("Memory Usage on Teensy 4.1" in line for line in sizes)
    assert any(re.search(r"FLASH: code:\d+, data:\d+, headers:\d+", line) for line in sizes)
    assert any("RAM1: code:" in line for line in sizes) and any("RAM2:" in line for line in sizes)


def test_no_warnings_in_the_projects_own_code(teensy_build) -> None:
    result, _ = teensy_build
    assert result.returncode == 0
    assert pio_build.own_code_warnings(result.output) == []


def test_every_compile_has_the_fp_flags_and_c_gets_no_cxx_flags(teensy_build) -> None:
    result, _ = teensy_build
    cxx = _compile_lines(result.output, "arm-none-eabi-g++")
    cc = _compile_lines(result.output, "arm-none-eabi-gcc")
    assert len(cxx) > 20 and len(cc) > 5  # the core's .c files and everything C++
    for args in cxx + cc:
        contract = [a for a in args if a.startswith("-ffp-contract=")]
        assert contract[-1:] == ["-ffp-contract=off"], args[-1]
        assert "-ffast-math" not in args and "-fsingle-precision-constant" not in args
    for args in cc:
        assert not {"-fno-rtti", "-fno-exceptions", "-std=gnu++17"} & set(args), args[-1]
    for args in cxx:
        assert "-fno-rtti" in args and "-fno-exceptions" in args


def test_identity_reports_the_flags_the_build_used(teensy_build) -> None:
    # main.cpp's kBuildFlags is platformio.ini's -DLEGSWING_BUILD_FLAGS: read
    # it back from the linked image.
    result, build = teensy_build
    assert result.returncode == 0
    elf = build / "teensy41" / "firmware.elf"
    reported = flags(INI, "legswing", "flags") + flags(INI, "legswing", "cxx_flags")
    text = " ".join(reported)
    assert text.encode() in elf.read_bytes()
    main_o = build / "teensy41" / "src" / "main.cpp.o"
    assert text.encode() in main_o.read_bytes()


def test_native_unity_tests_pass(tmp_path) -> None:
    require_pio()
    result = pio_build.run_pio(["test", "-e", "native"], tmp_path)
    assert result.returncode == 0, result.output[-4000:]
    for suite in ("test_app", "test_proto", "test_fuzz"):
        assert re.search(rf"native\s+{suite}\s+PASSED", result.output), suite
    assert "FAILED" not in result.output
    assert "firmware/src/" not in result.output  # test_build_src = no: main.cpp is not built
    assert pio_build.own_code_warnings(result.output) == []
