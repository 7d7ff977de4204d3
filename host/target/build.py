"""Cross-build the control core and the QEMU replay harness for the Cortex-M7.

The compile flags are the Teensy 4.1 build's own: the ``[env:teensy41]``
``build_flags`` of platformio.ini (read through :mod:`legswing.host.target.pio_config`, with
``build_unflags`` applied as PlatformIO does) plus the flags PlatformIO's
teensy platform adds for ``board = teensy41``. Nothing here restates the
floating-point flags; change them in platformio.ini and this build follows.

Builds are cached under ``$XDG_CACHE_HOME/legswing/m7`` (default
``~/.cache/legswing/m7``), keyed by a hash of every source file, the flags
and the compiler's version, so a test run rebuilds only after a change.
"""

from __future__ import annotations

import fcntl
import hashlib
import os
import shutil
import subprocess
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from legswing.host.target import pio_config
from legswing.host.target.source import has_source, missing_source_message, source_root

ROOT = source_root()
INI = ROOT / "platformio.ini"
ENV_SECTION = "env:teensy41"
CORE_SRC = ROOT / "firmware" / "lib" / "legswing_core" / "src"
HARNESS_SRC = ROOT / "firmware" / "qemu"
LINKER_SCRIPT = HARNESS_SRC / "mps2_an500.ld"

TOOL_PREFIX = "arm-none-eabi-"
APT_PACKAGES = (
    "gcc-arm-none-eabi",
    "libnewlib-arm-none-eabi",
    "libstdc++-arm-none-eabi-newlib",
    "qemu-system-arm",
)
INSTALL_HINT = "apt-get install --no-install-recommends " + " ".join(APT_PACKAGES)

# What PlatformIO's teensy platform adds to every compile for board =
# teensy41 (platformio/platform-teensy, builder/frameworks/arduino.py:
# CCFLAGS -mthumb -mcpu=$build.cpu, with build.cpu = cortex-m7 in
# boards/teensy41.json, and -mfloat-abi=hard -mfpu=fpv5-d16 for the
# "teensy4*" boards; CXXFLAGS -fno-exceptions -fno-rtti
# -fno-threadsafe-statics -felide-constructors). Only flags that shape the
# generated code are listed; warnings, -fpermissive and -std (which
# platformio.ini unflags and sets itself) are not. The default optimisation
# (TEENSY_OPT_FASTER, -O2) also comes from platformio.ini's build_flags.
PLATFORM_TEENSY41_FLAGS: tuple[str, ...] = (
    "-mthumb",
    "-mcpu=cortex-m7",
    "-mfloat-abi=hard",
    "-mfpu=fpv5-d16",
    "-ffunction-sections",
    "-fdata-sections",
    "-fno-exceptions",
    "-fno-rtti",
    "-fno-threadsafe-statics",
    "-felide-constructors",
)

# Releases of platform-teensy before its PR #96 (Oct 2022, issue #95) also
# passed this to Teensy 4 builds; it turns every unsuffixed double constant
# of the core (1e-6, 0.5, ...) into a float. bench/bench_target.py builds it
# as a negative control. platformio.ini must never let it through.
LEGACY_PLATFORM_FLAGS: tuple[str, ...] = ("-fsingle-precision-constant",)

# Harness-only additions that do not change the generated code: per-function
# stack use (.su) and call graphs (.ci) for bench/bench_target.py.
ANALYSIS_FLAGS: tuple[str, ...] = ("-fstack-usage", "-fcallgraph-info=su")

LINK_FLAGS: tuple[str, ...] = ("-nostartfiles", "-nostdlib", "-Wl,--gc-sections")
LINK_LIBS: tuple[str, ...] = ("-lc", "-lgcc")  # newlib for memcpy/memset only

_BUILD_FORMAT = "legswing-m7-build-1"


class TargetError(RuntimeError):
    """The cross toolchain or QEMU is missing or failed; the message says what to do."""


@dataclass(frozen=True)
class TargetBuild:
    directory: Path
    elf: Path
    flags: tuple[str, ...]
    core_objects: tuple[Path, ...]
    harness_objects: tuple[Path, ...]


def _option(path: Path, option: str) -> list[str]:
    """``option`` of [env:teensy41], falling back to [env] as PlatformIO does."""
    for section in (ENV_SECTION, "env"):
        try:
            return pio_config.flags(path, section, option)
        except pio_config.PioConfigError as exc:
            if "no option" not in str(exc):
                raise
    return []


def target_flags(ini: Path = INI, extra: Sequence[str] = ()) -> list[str]:
    """Compile flags of the Teensy 4.1 build, then ``extra`` (which win)."""
    build_flags = pio_config.flags(ini, ENV_SECTION)
    # C++-only flags (firmware/pio_cxx_flags.py appends them to CXXFLAGS).
    cxx_flags = pio_config.flags(ini, "legswing", "cxx_flags")
    unflags = set(_option(ini, "build_unflags"))
    # PlatformIO applies build_flags, then the framework's flags, then
    # removes build_unflags from the result.
    flags = [f for f in (*build_flags, *cxx_flags, *PLATFORM_TEENSY41_FLAGS) if f not in unflags]
    return [*flags, *ANALYSIS_FLAGS, *extra]


def tool(name: str, prefix: str = TOOL_PREFIX) -> str:
    path = shutil.which(prefix + name)
    if path is None:
        raise TargetError(
            f"{prefix}{name} not found on PATH: the Cortex-M7 build needs the Arm "
            f"cross toolchain ({INSTALL_HINT})"
        )
    return path


def cache_root() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "legswing" / "m7"


def _sources() -> tuple[list[Path], list[Path], list[Path]]:
    core = sorted(CORE_SRC.rglob("*.cpp"))
    harness = sorted(HARNESS_SRC.glob("*.cpp"))
    hashed = sorted({*CORE_SRC.rglob("*.[ch]pp"), *HARNESS_SRC.glob("*.[ch]pp"), LINKER_SCRIPT})
    return core, harness, hashed


def _compiler_version(gxx: str) -> str:
    out = subprocess.run([gxx, "--version"], capture_output=True, text=True, check=False)
    return out.stdout.splitlines()[0] if out.stdout else "unknown"


def build_key(flags: Sequence[str], gxx: str) -> str:
    _, _, hashed = _sources()
    h = hashlib.sha256()
    for part in (_BUILD_FORMAT, _compiler_version(gxx), *flags, *LINK_FLAGS, *LINK_LIBS):
        h.update(part.encode() + b"\0")
    for path in hashed:
        h.update(str(path.relative_to(ROOT)).encode() + b"\0")
        h.update(path.read_bytes() + b"\0")
    return h.hexdigest()[:20]


def _run(cmd: Sequence[str], cwd: Path) -> None:
    done = subprocess.run(list(cmd), cwd=cwd, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        first = next((ln for ln in done.stderr.splitlines() if "error" in ln), done.stderr.strip())
        raise TargetError(f"Cortex-M7 build failed ({Path(cmd[0]).name}): {first[:300]}")


def _compile_all(jobs: list[tuple[Path, Path, list[str]]], gxx: str, cwd: Path) -> None:
    """Compile (source, object, include flags) jobs, a few at a time."""
    width = max(1, os.cpu_count() or 1)
    for start in range(0, len(jobs), width):
        batch = [
            (src, subprocess.Popen([gxx, *inc, "-c", str(src), "-o", str(obj)], cwd=cwd,
                                   stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))
            for src, obj, inc in jobs[start:start + width]
        ]
        for src, proc in batch:
            _, err = proc.communicate()
            if proc.returncode != 0:
                first = next((ln for ln in err.splitlines() if "error" in ln), err.strip())
                raise TargetError(f"Cortex-M7 build of {src.name} failed: {first[:300]}")


def _build_into(out: Path, flags: list[str], prefix: str) -> TargetBuild:
    gxx, ar = tool("g++", prefix), tool("ar", prefix)
    core, harness, _ = _sources()
    (out / "core").mkdir()
    (out / "harness").mkdir()
    core_inc = [f"-I{CORE_SRC}"]
    jobs = [(src, out / "core" / (src.stem + ".o"), [*flags, *core_inc]) for src in core]
    jobs += [(src, out / "harness" / (src.stem + ".o"), [*flags, *core_inc, f"-I{HARNESS_SRC}"])
             for src in harness]
    _compile_all(jobs, gxx, out)
    core_objs = tuple(obj for _, obj, _ in jobs[: len(core)])
    harness_objs = tuple(obj for _, obj, _ in jobs[len(core):])
    _run([ar, "rcs", str(out / "libcore.a"), *map(str, core_objs)], out)
    elf = out / "harness.elf"
    _run([gxx, *flags, *LINK_FLAGS, "-T", str(LINKER_SCRIPT), *map(str, harness_objs),
          str(out / "libcore.a"), *LINK_LIBS, f"-Wl,-Map={out / 'harness.map'}", "-o", str(elf)], out)
    (out / "flags.txt").write_text("\n".join(flags) + "\n")
    return TargetBuild(out, elf, tuple(flags), core_objs, harness_objs)


def build_harness(
    extra_flags: Sequence[str] = (),
    *,
    ini: Path = INI,
    prefix: str = TOOL_PREFIX,
    cache: Path | None = None,
) -> TargetBuild:
    """The harness ELF for these flags, built once and then reused."""
    if not has_source(ROOT):
        raise TargetError(missing_source_message("the Cortex-M7 build"))
    flags = target_flags(ini, extra_flags)
    gxx = tool("g++", prefix)
    tool("ar", prefix)
    root = cache if cache is not None else cache_root()
    root.mkdir(parents=True, exist_ok=True)
    final = root / build_key(flags, gxx)
    core, harness, _ = _sources()
    result = TargetBuild(
        final, final / "harness.elf", tuple(flags),
        tuple(final / "core" / (s.stem + ".o") for s in core),
        tuple(final / "harness" / (s.stem + ".o") for s in harness),
    )
    cached_build(root, final, result.elf, lambda out: _build_into(out, flags, prefix))
    return result


def cached_build(root: Path, final: Path, elf: Path, build: Callable[[Path], object]) -> None:
    """Make ``final`` (holding ``elf``) once under the cache ``root``, then reuse it.

    ``build(folder)`` fills a private temporary folder that is renamed into
    place, so a reader never sees half a build; one builder at a time per
    cache, the others wait and reuse its result.
    """
    if elf.is_file():
        os.utime(final)  # most recently used: kept by _prune
        return
    with (root / ".lock").open("w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if elf.is_file():
            return
        tmp = Path(tempfile.mkdtemp(prefix=".build-", dir=root))
        try:
            build(tmp)
            os.replace(tmp, final)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
        _prune(root, keep=final)


def _prune(root: Path, keep: Path, limit: int = 12) -> None:
    """Drop the least recently used builds beyond ``limit`` (each under 200 KB)."""
    builds = sorted((d for d in root.iterdir() if d.is_dir() and not d.name.startswith(".")),
                    key=lambda d: d.stat().st_mtime, reverse=True)
    for old in builds[limit:]:
        if old != keep:
            shutil.rmtree(old, ignore_errors=True)
