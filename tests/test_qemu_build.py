"""The Cortex-M7 cross-build: its flags come from platformio.ini, and the code
it generates has no fused multiply-add and no libm call.

Under CI=true a missing toolchain fails these tests; elsewhere they skip.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

from legswing.host.target import pio_config
from legswing.host.target.build import (
    INI,
    LEGACY_PLATFORM_FLAGS,
    PLATFORM_TEENSY41_FLAGS,
    TOOL_PREFIX,
    TargetBuild,
    TargetError,
    build_harness,
    build_key,
    target_flags,
)
from legswing.host.target.qemu import QEMU, run_harness
from tests.conftest import IN_CI

# Fused multiply-add mnemonics of FPv5 (ARMv7-M ARM A7.7: VFMA, VFMS, VFNMA,
# VFNMS). VMLA/VMLS are the unfused, twice-rounded forms and are allowed.
FUSED = re.compile(r"\tvfn?m[as]\.f(?:32|64)\b")
TOOLS = [TOOL_PREFIX + name for name in ("g++", "ar", "objdump", "nm", "size")] + [QEMU]


def require_harness(extra_flags: tuple[str, ...] = ()) -> TargetBuild:
    """The (cached) harness build; skip without the tools, but never in CI."""
    missing = [t for t in TOOLS if shutil.which(t) is None]
    if missing:
        message = f"Cortex-M7 toolchain missing: {', '.join(missing)}"
        if IN_CI:
            pytest.fail(message + " (CI must install it, see .ci/run)")
        pytest.skip(message)
    return build_harness(extra_flags)


def disassembly(elf: Path) -> str:
    done = subprocess.run([TOOL_PREFIX + "objdump", "-d", str(elf)], capture_output=True,
                          text=True, check=True)
    return done.stdout


def test_flags_are_platformio_teensy41_flags_plus_platform_cpu_flags() -> None:
    flags = target_flags()
    ini_flags = pio_config.flags(INI, "env:teensy41")
    # platformio.ini [env:teensy41] build_flags, in order, then the platform's.
    assert flags[: len(ini_flags)] == ini_flags
    for flag in PLATFORM_TEENSY41_FLAGS:
        assert flag in flags
    # The CPU of the Teensy 4.1 (platform-teensy boards/teensy41.json, arduino.py).
    for flag in ("-mcpu=cortex-m7", "-mfpu=fpv5-d16", "-mfloat-abi=hard", "-mthumb"):
        assert flag in flags
    contract = [f for f in flags if f.startswith("-ffp-contract=")]
    assert contract and contract[-1] == "-ffp-contract=off"  # platformio.ini [legswing] fp_flags
    for forbidden in ("-ffast-math", "-Ofast", *LEGACY_PLATFORM_FLAGS):
        assert forbidden not in flags


def test_flags_follow_an_edited_platformio_ini(tmp_path: Path) -> None:
    # The build reads platformio.ini, it does not keep a copy: change the file
    # and the flags (and the cache key) change with it.
    text = INI.read_text()
    edited_text, n_fp = re.subn(r"^(fp_flags\s*=.*)$", r"\1 -frounding-math", text, flags=re.M)
    edited_text, n_un = re.subn(r"^(build_unflags\s*=.*)$", r"\1 -fdata-sections", edited_text,
                                flags=re.M)
    assert n_fp == 1 and n_un == 1
    edited = tmp_path / "platformio.ini"
    edited.write_text(edited_text)
    flags = target_flags(edited)
    assert "-frounding-math" in flags
    assert "-fdata-sections" not in flags  # removed by build_unflags, as PlatformIO does
    assert "-frounding-math" not in target_flags()
    assert build_key(flags, "g++") != build_key(target_flags(), "g++")


def test_no_fused_multiply_add_in_target_code() -> None:
    build = require_harness()
    assert FUSED.findall(disassembly(build.elf)) == []
    # The grep can fail: the same sources built with contraction allowed
    # contain fused instructions.
    fast = require_harness(("-ffp-contract=fast",))
    assert len(FUSED.findall(disassembly(fast.elf))) > 0


def test_core_calls_no_library_math() -> None:
    # The core may call memcpy/memset (struct copies) and itself, nothing
    # else: no libm, no soft-float helpers (numeric.hpp's promise).
    build = require_harness()
    nm = TOOL_PREFIX + "nm"
    defined: set[str] = set()
    undefined: set[str] = set()
    for obj in build.core_objects:
        out = subprocess.run([nm, "--defined-only", "-g", str(obj)], capture_output=True,
                             text=True, check=True).stdout
        defined |= {line.split()[-1] for line in out.splitlines() if line.strip()}
        out = subprocess.run([nm, "-u", str(obj)], capture_output=True, text=True, check=True).stdout
        undefined |= {line.split()[-1] for line in out.splitlines() if line.strip()}
    assert undefined - defined <= {"memcpy", "memset"}


def test_missing_toolchain_is_a_one_line_error() -> None:
    with pytest.raises(TargetError) as err:
        build_harness(prefix="legswing-no-such-toolchain-")
    message = str(err.value)
    assert "\n" not in message
    assert "apt-get install" in message and "gcc-arm-none-eabi" in message


def test_missing_qemu_is_a_one_line_error(tmp_path: Path) -> None:
    build = TargetBuild(tmp_path, tmp_path / "harness.elf", (), (), ())
    with pytest.raises(TargetError) as err:
        run_harness(build, b"", 1.0, qemu="legswing-no-such-qemu")
    assert "\n" not in str(err.value) and "qemu-system-arm" in str(err.value)
