"""Cross-build the SIH firmware image for QEMU's Cortex-M7 (firmware/qemu/sih/).

The image is the firmware's App with the simulated plant and IMU
(firmware/lib/legswing_sih) behind its interfaces, the replay harness's
startup code, and ``sih_main.cpp``'s UART wiring. Compile flags are the
Teensy 4.1 build's own (:func:`legswing.host.target.build.target_flags`).
Each firmware library becomes its own archive so that the linker script
(``sih_an500.ld``) can place each library's code in its own section; the
bench splits instructions per tick by those bounds. Cached like the replay
harness, under ``<cache>/sih-<key>``.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

from legswing.host.target import build as m7
from legswing.host.target.source import has_source, missing_source_message

ROOT = m7.ROOT
LIB = ROOT / "firmware" / "lib"
QEMU_DIR = ROOT / "firmware" / "qemu"
SIH_DIR = QEMU_DIR / "sih"
LINKER_SCRIPT = SIH_DIR / "sih_an500.ld"
# archive name -> firmware library (the names the linker script uses)
LIBRARIES = {
    "libplant.a": "legswing_plant",
    "libsih.a": "legswing_sih",
    "libcore.a": "legswing_core",
    "libapp.a": "legswing_app",
    "libproto.a": "legswing_proto",
}
SECTIONS = ("plant", "core", "app", "proto")  # __<name>_text_start/_end in the ELF
IDENTITY_PREFIX = "SIH qemu mps2-an500: "

_BUILD_FORMAT = "legswing-m7-sih-2"


@dataclass(frozen=True)
class SihBuild:
    directory: Path
    elf: Path
    flags: tuple[str, ...]


def _lib_src(name: str) -> Path:
    return LIB / name / "src"


def _sources() -> list[Path]:
    hashed = {LINKER_SCRIPT, QEMU_DIR / "startup.cpp", QEMU_DIR / "harness.hpp",
              QEMU_DIR / "semihosting.hpp", *SIH_DIR.glob("*.[ch]pp")}
    for lib in LIBRARIES.values():
        hashed.update(_lib_src(lib).rglob("*.[ch]pp"))
    return sorted(hashed)


def _key(flags: list[str], gxx: str) -> str:
    h = hashlib.sha256()
    for part in (_BUILD_FORMAT, m7._compiler_version(gxx), *flags, _identity_define(flags),
                 *m7.LINK_FLAGS, *m7.LINK_LIBS):
        h.update(part.encode() + b"\0")
    for path in _sources():
        h.update(str(path.relative_to(ROOT)).encode() + b"\0")
        h.update(path.read_bytes() + b"\0")
    return h.hexdigest()[:20]


_IDENTITY_MACRO = "-DLEGSWING_BUILD_FLAGS="


def _without_identity(flags: list[str]) -> list[str]:
    """The Teensy build's own Identity -D (from [env:teensy41] build_flags) is not the image's."""
    return [f for f in flags if not f.startswith(_IDENTITY_MACRO)]


def _identity_define(flags: list[str]) -> str:
    shown = [f for f in _without_identity(flags) if f not in m7.ANALYSIS_FLAGS]
    return _IDENTITY_MACRO + '"' + (IDENTITY_PREFIX + " ".join(shown)).replace('"', "") + '"'


def _build_into(out: Path, flags: list[str], prefix: str) -> Path:
    gxx, ar = m7.tool("g++", prefix), m7.tool("ar", prefix)
    inc = [f"-I{_lib_src(lib)}" for lib in LIBRARIES.values()]
    jobs: list[tuple[Path, Path, list[str]]] = []
    archives: dict[str, list[Path]] = {}
    for archive, lib in LIBRARIES.items():
        (out / lib).mkdir()
        for src in sorted(_lib_src(lib).rglob("*.cpp")):
            obj = out / lib / (src.stem + ".o")
            jobs.append((src, obj, [*flags, *inc]))
            archives.setdefault(archive, []).append(obj)
    (out / "image").mkdir()
    image = [(QEMU_DIR / "startup.cpp", out / "image" / "startup.o"),
             (SIH_DIR / "sih_main.cpp", out / "image" / "sih_main.o")]
    image_flags = [*_without_identity(flags), *inc, f"-I{QEMU_DIR}", _identity_define(flags)]
    jobs += [(src, obj, image_flags) for src, obj in image]
    m7._compile_all(jobs, gxx, out)
    for archive, objs in archives.items():
        m7._run([ar, "rcs", str(out / archive), *map(str, objs)], out)
    elf = out / "sih.elf"
    # The archives twice: sih needs app and plant, app needs core and proto.
    libs = [str(out / a) for a in LIBRARIES]
    m7._run([gxx, *flags, *m7.LINK_FLAGS, "-T", str(LINKER_SCRIPT), *(str(o) for _, o in image),
             "-Wl,--start-group", *libs, *m7.LINK_LIBS, "-Wl,--end-group",
             f"-Wl,-Map={out / 'sih.map'}", "-o", str(elf)], out)
    (out / "flags.txt").write_text("\n".join(flags) + "\n")
    return elf


def build_sih(*, prefix: str = m7.TOOL_PREFIX, cache: Path | None = None) -> SihBuild:
    """The SIH image ELF for the Teensy 4.1 flags, built once and then reused."""
    if not has_source(ROOT):
        raise m7.TargetError(missing_source_message("the SIH image"))
    flags = m7.target_flags()
    gxx = m7.tool("g++", prefix)
    m7.tool("ar", prefix)
    root = cache if cache is not None else m7.cache_root()
    root.mkdir(parents=True, exist_ok=True)
    final = root / ("sih-" + _key(flags, gxx))
    result = SihBuild(final, final / "sih.elf", tuple(flags))
    m7.cached_build(root, final, result.elf, lambda out: _build_into(out, flags, prefix))
    return result
