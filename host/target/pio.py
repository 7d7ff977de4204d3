"""The real firmware build: PlatformIO against an offline package set.

tests/test_pio.py and bench/bench_firmware.py run ``pio run -e teensy41`` and
``pio test -e native`` with the packages tools/pio_offline.py lays out from
the vendor tarball. The set is prepared once per tarball and script version
under ``$XDG_CACHE_HOME/legswing/pio-offline/<key>`` and reused after that.
"""

from __future__ import annotations

import fcntl
import hashlib
import importlib.util
import os
import shutil
import subprocess
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

ROOT = Path(__file__).resolve().parents[2]
TOOLS = ROOT / "tools"
# In CI and in a checkout beside the shared folder: ../shared/vendor.
DEFAULT_TARBALL = ROOT.parent / "shared" / "vendor" / "teensy41-offline-1.58.tar.gz"
TARBALL_ENV = "LEGSWING_PIO_TARBALL"
PIO_VERSION = "6.2.0"  # the PlatformIO .ci/run installs


class PioError(RuntimeError):
    """PlatformIO or the offline tarball is missing; the message says what to do."""


@dataclass(frozen=True)
class PioResult:
    returncode: int
    output: str  # stdout and stderr, interleaved as PlatformIO printed them


def _offline_module() -> ModuleType:
    """tools/pio_offline.py (a stand-alone script, not part of the package)."""
    spec = importlib.util.spec_from_file_location("_pio_offline", TOOLS / "pio_offline.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def tarball() -> Path:
    path = Path(os.environ.get(TARBALL_ENV) or DEFAULT_TARBALL)
    if not path.is_file():
        raise PioError(f"offline PlatformIO tarball not found at {path} (set {TARBALL_ENV})")
    return path


def pio_executable() -> str:
    beside = Path(sys.executable).parent / "pio"
    found = str(beside) if beside.is_file() else shutil.which("pio")
    if found is None:
        raise PioError(f"PlatformIO not installed (pip install platformio=={PIO_VERSION})")
    return found


def _cache_root() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "legswing" / "pio-offline"


def offline_environment() -> dict[str, str]:
    """The PLATFORMIO_* variables of a prepared set, preparing it the first time."""
    source = tarball()
    h = hashlib.sha256()
    for part in (source, TOOLS / "pio_offline.py", TOOLS / "teensy_size.py"):
        h.update(part.read_bytes())
    h.update(sys.executable.encode())  # teensy_size's #! line
    root = _cache_root()
    root.mkdir(parents=True, exist_ok=True)
    dest = root / h.hexdigest()[:16]
    offline = _offline_module()
    with (root / ".lock").open("w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not (dest / "core").is_dir():
            try:
                offline.prepare(source, dest)
            except offline.OfflineError as exc:
                raise PioError(str(exc)) from exc
    return offline.environment(dest)


def run_pio(args: Sequence[str], build_dir: Path, extra_env: Mapping[str, str] | None = None,
            timeout: float = 600) -> PioResult:
    """``pio ARGS`` in the repository, offline, building into ``build_dir``."""
    env = {**os.environ, **offline_environment(), "PLATFORMIO_BUILD_DIR": str(build_dir),
           **(extra_env or {})}
    done = subprocess.run([pio_executable(), *args], cwd=ROOT, env=env, stdout=subprocess.PIPE,
                          stderr=subprocess.STDOUT, text=True, timeout=timeout, check=False)
    return PioResult(done.returncode, done.stdout)


def own_code_warnings(output: str) -> list[str]:
    """Compiler warnings located in the project's own files (firmware/...)."""
    own = ("firmware/", str(ROOT / "firmware") + "/")
    return [line for line in output.splitlines()
            if "warning:" in line and line.startswith(own)]
