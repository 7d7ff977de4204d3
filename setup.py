"""Build legswing: one import package, and the native core binding ``legswing._native``.

The folders ``host/`` and ``sim/`` are the subpackages ``legswing.host`` and
``legswing.sim`` (``package_dir``); ``legswing/`` holds the top of the package.
Every source of the portable firmware (``firmware/lib/*/src``) is compiled
into one pybind11 extension with the floating-point flags read from
platformio.ini's ``[legswing] fp_flags`` (``-ffp-contract=off`` and no
fast-math), so the native build and the Teensy build share one definition.
"""

from __future__ import annotations

import importlib.util
import shutil
import sys
from pathlib import Path

from pybind11.setup_helpers import Pybind11Extension, build_ext
from setuptools import setup

ROOT = Path(__file__).resolve().parent


def _load_pio_config():  # type: ignore[no-untyped-def]
    spec = importlib.util.spec_from_file_location("_pio_config", ROOT / "host" / "target" / "pio_config.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


class BuildWithCompilerCheck(build_ext):
    """Fail with one clear sentence when there is no C++ compiler."""

    def build_extensions(self) -> None:
        compiler = self.compiler.compiler_cxx[0] if self.compiler.compiler_cxx else "c++"
        if shutil.which(compiler) is None:
            sys.exit(
                f"legswing: no C++ compiler found ('{compiler}' is not on PATH). "
                "The native core needs one: on Debian/Ubuntu run "
                "'apt-get install g++', on macOS 'xcode-select --install', "
                "then reinstall."
            )
        super().build_extensions()


def _packages() -> list[str]:
    """legswing, and every folder with an __init__.py under host/ and sim/."""
    found = ["legswing"]
    for folder in ("host", "sim"):
        for init in sorted((ROOT / folder).rglob("__init__.py")):
            rel = init.parent.relative_to(ROOT / folder).parts
            found.append(".".join(("legswing", folder, *rel)))
    return found


fp_flags = _load_pio_config().flags(ROOT / "platformio.ini", "legswing", "fp_flags")
lib_src = sorted((ROOT / "firmware" / "lib").glob("*/src"))
sources = [str(p.relative_to(ROOT)) for d in lib_src for p in sorted(d.rglob("*.cpp"))]
sources += [str(p.relative_to(ROOT)) for p in sorted((ROOT / "bindings").glob("*.cpp"))]

setup(
    package_dir={"legswing": "legswing", "legswing.host": "host", "legswing.sim": "sim"},
    packages=_packages(),
    ext_modules=[
        Pybind11Extension(
            "legswing._native",
            sources=sources,
            include_dirs=[str(d.relative_to(ROOT)) for d in lib_src],
            cxx_std=17,
            extra_compile_args=[*fp_flags, "-O2"],
        )
    ],
    cmdclass={"build_ext": BuildWithCompilerCheck},
)
