#!/usr/bin/env python3
"""Lay out a PlatformIO package set from an offline source tarball.

Rig PCs in labs are often offline; PlatformIO then cannot fetch the Teensy
platform, its toolchain, the Teensy core or the project's libraries. Given
the vendor tarball (upstream sources at the versions platformio.ini pins,
e.g. teensy41-offline-1.58.tar.gz) and the scons wheel, this writes a core
directory and a libdeps directory that ``pio run -e teensy41`` and
``pio test -e native`` accept without a network, and prints the environment
variables that point PlatformIO at them. platformio.ini is not touched: it
stays the file a user with internet uses.

    python tools/pio_offline.py --tarball teensy41-offline-1.58.tar.gz --dest .pio-offline
    eval "$(python tools/pio_offline.py ... --quiet)"   # export the variables in a shell

Standard library only (it runs before legswing is installed). The arm
toolchain is Debian's (apt-get install gcc-arm-none-eabi
libnewlib-arm-none-eabi libstdc++-arm-none-eabi-newlib); the scons wheel comes
from PyPI (``pip download scons==4.11.1 --no-deps``, done here unless
--scons-wheel names a copy carried to the PC).
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import shutil
import subprocess
import sys
import tarfile
import tempfile
import zipfile
from pathlib import Path

SCONS_VERSION = "4.11.1"
# PlatformIO's registry version numbers for what we lay out (major.minor
# packed as 1.MMMmmm for the toolchain, 1.158.0 = Teensyduino 1.58).
TOOLCHAIN_VERSION = "1.110301.0"
FRAMEWORK_VERSION = "1.158.0"
TOOL_TEENSY_VERSION = "1.158.0"
SCONS_PACKAGE_VERSION = "4.41101.0"
PLATFORMS = {"platform-teensy": "teensy", "platform-native": "native"}
# Tarball tree -> (registry owner, registry name); the name must be the
# registry's exactly: BNO055's `depends=` finds its dependencies by it.
LIBRARIES = {
    "Adafruit_BNO055": ("adafruit", "Adafruit BNO055"),
    "Adafruit_Sensor": ("adafruit", "Adafruit Unified Sensor"),
    "Adafruit_BusIO": ("adafruit", "Adafruit BusIO"),
}
UNITY = ("throwtheswitch", "Unity")
# test_dir is set under [platformio], so every env installs the test framework.
ENVS = ("teensy41", "teensy41_sih", "native")  # teensy41_sih: the SIH image, no libraries
EMPTY_AR = b"!<arch>\n"
HERE = Path(__file__).resolve().parent


class OfflineError(RuntimeError):
    """A missing input; the message says what to provide."""


def _piopm(kind: str, owner: str, name: str, version: str) -> str:
    spec = {"owner": owner, "id": None, "name": name, "requirements": None, "uri": None}
    return json.dumps({"type": kind, "name": name, "version": version, "spec": spec})


def _package(dest: Path, kind: str, owner: str, name: str, version: str,
             manifest: bool = True) -> Path:
    """An empty package folder with the two files PlatformIO checks."""
    dest.mkdir(parents=True, exist_ok=True)
    if manifest:
        (dest / "package.json").write_text(json.dumps({"name": name, "version": version}) + "\n")
    (dest / ".piopm").write_text(_piopm(kind, owner, name, version))
    return dest


def _pins(src: Path) -> dict[str, str]:
    """Tree -> upstream tag from the tarball's PINS file (`tree tag commit` lines)."""
    pins = src / "PINS"
    if not pins.is_file():
        return {}
    rows = (line.split() for line in pins.read_text().splitlines())
    return {row[0]: row[1].removeprefix("v") for row in rows if len(row) >= 2}


def _version_of(tree: Path, pins: dict[str, str]) -> str:
    """A library's version: its upstream tag (Unity v2.6.1 still says 2.6.0 in
    its library.json, and PlatformIO asks for ^2.6.1), else its manifest."""
    if tree.name in pins:
        return pins[tree.name]
    props = tree / "library.properties"
    if props.is_file():
        for line in props.read_text(errors="replace").splitlines():
            if line.startswith("version="):
                return line.split("=", 1)[1].strip()
    manifest = tree / "library.json"
    if manifest.is_file():
        return str(json.loads(manifest.read_text())["version"])
    raise OfflineError(f"{tree.name}: no library.properties or library.json version")


def _scons(packages: Path, wheel: Path | None, work: Path) -> None:
    if wheel is None:
        cmd = [sys.executable, "-m", "pip", "download", "--quiet", "--no-deps",
               "--only-binary=:all:", f"scons=={SCONS_VERSION}", "-d", str(work)]
        if subprocess.run(cmd, check=False).returncode != 0:
            raise OfflineError(f"could not download scons=={SCONS_VERSION}; pass --scons-wheel "
                               "with a copy of the wheel")
        wheel = next(work.glob("scons-*.whl"))
    dest = _package(packages / "tool-scons", "tool", "platformio", "tool-scons",
                    SCONS_PACKAGE_VERSION)
    with zipfile.ZipFile(wheel) as zf:
        members = [m for m in zf.namelist() if m.startswith("SCons/")]
        if not members:
            raise OfflineError(f"{wheel}: no SCons/ package inside")
        zf.extractall(dest, members)
    # PlatformIO runs <package>/scons.py with its own Python.
    (dest / "scons.py").write_text(
        "import os, sys\n"
        "sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))\n"
        "from SCons.Script import main\n"
        "main()\n")


def _toolchain(packages: Path, prefix: str) -> None:
    gcc = shutil.which(prefix + "gcc")
    if gcc is None:
        raise OfflineError(f"{prefix}gcc not on PATH: apt-get install gcc-arm-none-eabi "
                           "libnewlib-arm-none-eabi libstdc++-arm-none-eabi-newlib")
    dest = _package(packages / "toolchain-gccarmnoneeabi-teensy", "toolchain", "platformio",
                    "toolchain-gccarmnoneeabi-teensy", TOOLCHAIN_VERSION)
    bindir = dest / "bin"
    bindir.mkdir()
    for tool in sorted(Path(gcc).parent.glob(prefix + "*")):
        (bindir / tool.name).symlink_to(tool)


def _framework(packages: Path, src: Path) -> None:
    dest = _package(packages / "framework-arduinoteensy", "framework", "platformio",
                    "framework-arduinoteensy", FRAMEWORK_VERSION)
    shutil.copytree(src / "cores", dest / "cores")
    for lib in ("Wire", "SPI"):
        shutil.copytree(src / lib, dest / "libraries" / lib)
    # PJRC's prebuilt CMSIS-DSP archive is not in the cores repository; the
    # platform links it, the firmware calls nothing from it.
    (dest / "cores" / "teensy4" / "libarm_cortexM7lfsp_math.a").write_bytes(EMPTY_AR)


def _tool_teensy(packages: Path) -> None:
    dest = _package(packages / "tool-teensy", "uploader", "platformio", "tool-teensy",
                    TOOL_TEENSY_VERSION)
    size = dest / "teensy_size"
    # Our teensy_size (tools/teensy_size.py), run by the Python that made the set.
    size.write_text(f"#!{sys.executable}\n" + (HERE / "teensy_size.py").read_text())
    size.chmod(0o755)


def _platforms(platforms: Path, src: Path) -> None:
    for tree, name in PLATFORMS.items():
        manifest = json.loads((src / tree / "platform.json").read_text())
        dest = platforms / name
        shutil.copytree(src / tree, dest)
        (dest / ".piopm").write_text(_piopm("platform", "platformio", name, manifest["version"]))


def _libdeps(libdeps: Path, src: Path) -> None:
    pins = _pins(src)
    for env in ENVS:
        wanted = dict(LIBRARIES) if env == "teensy41" else {}
        wanted["Unity"] = UNITY
        for tree, (owner, name) in wanted.items():
            dest = libdeps / env / name
            shutil.copytree(src / tree, dest)
            (dest / ".piopm").write_text(_piopm("library", owner, name, _version_of(src / tree, pins)))


def prepare(tarball: Path, dest: Path, scons_wheel: Path | None = None,
            prefix: str = "arm-none-eabi-") -> dict[str, str]:
    """Build the package set under ``dest`` (replacing it); the variables to export."""
    if not tarball.is_file():
        raise OfflineError(f"{tarball}: no such tarball")
    dest = dest.resolve()
    tmp = Path(tempfile.mkdtemp(prefix=".pio-offline-", dir=dest.parent))
    try:
        src = tmp / "src"
        with tarfile.open(tarball) as tf:
            tf.extractall(src, filter="data")
        core = tmp / "core"
        _scons(core / "packages", scons_wheel, tmp)
        _toolchain(core / "packages", prefix)
        _framework(core / "packages", src)
        _tool_teensy(core / "packages")
        _platforms(core / "platforms", src)
        _libdeps(tmp / "libdeps", src)
        shutil.rmtree(src)
        for wheel in tmp.glob("*.whl"):
            wheel.unlink()
        if dest.exists():
            shutil.rmtree(dest)
        os.replace(tmp, dest)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return environment(dest)


def environment(dest: Path) -> dict[str, str]:
    """What points PlatformIO at a prepared set (and keeps it off the network)."""
    return {
        "PLATFORMIO_CORE_DIR": str(dest / "core"),
        "PLATFORMIO_LIBDEPS_DIR": str(dest / "libdeps"),
        "PLATFORMIO_SETTING_ENABLE_TELEMETRY": "No",
        "PLATFORMIO_SETTING_CHECK_PLATFORMIO_INTERVAL": "36500",
        "PLATFORMIO_SETTING_CHECK_PRUNE_SYSTEM_THRESHOLD": "0",
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--tarball", type=Path, required=True, help="offline source tarball")
    parser.add_argument("--dest", type=Path, required=True, help="folder to create (replaced)")
    parser.add_argument("--scons-wheel", type=Path, help=f"scons-{SCONS_VERSION} wheel "
                        "(default: pip download it)")
    parser.add_argument("--quiet", action="store_true", help="print only the export lines")
    args = parser.parse_args(argv)
    try:
        env = prepare(args.tarball, args.dest, args.scons_wheel)
    except (OfflineError, OSError, tarfile.TarError, zipfile.BadZipFile) as exc:
        print(f"pio_offline: {exc}", file=sys.stderr)
        return 2
    if not args.quiet:
        print(f"# PlatformIO package set in {args.dest}; in this shell:", file=sys.stderr)
    for key, value in env.items():
        print(f"export {key}={shlex.quote(value)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
