"""Shared test helpers: the bit comparison, a count of compared ticks, acting as another
user, and loading a script of tools/."""

from __future__ import annotations

import importlib
import os
import struct
import sys
import tty
from collections import Counter
from collections.abc import Callable, Iterator
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING

import numpy as np
import pytest

# How many ticks each equivalence test compared bit for bit; printed at the
# end of the run so CI shows the figure.
COMPARED_TICKS: Counter[str] = Counter()

IN_CI = os.environ.get("CI", "").lower() == "true"

if TYPE_CHECKING:
    from legswing.host.device.port import Link

NOBODY = 65534  # the uid (and gid) a test drops to when it acts as another local account


def need_root() -> None:
    """Tests that act as another user need root: a failure under CI (which runs
    as root), a skip on a developer's machine."""
    if os.getuid() != 0:
        if IN_CI:
            pytest.fail("these tests act as another user and need root (CI runs as root)")
        pytest.skip("needs root to act as another user")


TOOLS = Path(__file__).resolve().parent.parent / "tools"


@pytest.fixture
def pty_link() -> Iterator[tuple[Link, int]]:
    """A logger's Link open on a raw pty: (the link, the pty master's fd, non-blocking)."""
    from legswing.host.device.port import Link

    master, slave = os.openpty()
    tty.setraw(slave)
    os.set_blocking(master, False)
    link = Link(os.ttyname(slave))
    link.open()
    try:
        yield link, master
    finally:
        link.close()
        os.close(master)
        os.close(slave)


def require_pio() -> None:
    """PlatformIO and the vendor tarball: a failure under CI (.ci/run installs them), else a skip."""
    from legswing.host.target import pio as pio_build

    try:
        pio_build.pio_executable()
        pio_build.tarball()
    except pio_build.PioError as exc:
        if IN_CI:
            pytest.fail(f"{exc} (.ci/run installs it)")
        pytest.skip(str(exc))


def load_tool(name: str) -> ModuleType:
    """The script tools/NAME.py as a module (tools/ is not a package): its sibling imports work."""
    sys.path.insert(0, str(TOOLS))
    try:
        return importlib.import_module(name)
    finally:
        sys.path.remove(str(TOOLS))


def become_nobody() -> None:
    """In a forked child of root: drop root's groups, then take NOBODY's gid and uid."""
    os.setgroups([])
    os.setgid(NOBODY)  # before setuid: changing the gid needs root
    os.setuid(NOBODY)


def fork_as_nobody(fn: Callable[[], bytes]) -> tuple[int, int]:
    """Run ``fn`` in a forked child that became NOBODY: (its pid, the read end of its answer).

    The answer is what ``fn`` returned, or ``error <exception>``; the child
    never returns into pytest. The caller reads the answer and reaps the pid.
    """
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:
        out = b"error"
        try:
            os.close(r)
            become_nobody()
            out = fn()
        except BaseException as exc:  # noqa: BLE001 - reported to the parent
            out = f"error {exc!r}".encode()
        finally:
            os.write(w, out)
            os._exit(0)
    os.close(w)
    return pid, r


def run_as_nobody(fn: Callable[[], bytes]) -> bytes:
    """:func:`fork_as_nobody`, then its whole answer, once the child has ended."""
    pid, r = fork_as_nobody(fn)
    with os.fdopen(r, "rb") as f:
        answer = f.read()
    os.waitpid(pid, 0)
    return answer


def bits(x: float) -> int:
    return struct.unpack("<Q", struct.pack("<d", x))[0]


def same_bits(a: object, b: object) -> bool:
    """Equal IEEE-754 bits for floats, equal values for ints; tuples elementwise."""
    if isinstance(a, tuple) and isinstance(b, tuple):
        return len(a) == len(b) and all(same_bits(x, y) for x, y in zip(a, b))
    if isinstance(a, float) or isinstance(b, float):
        return isinstance(a, float) and isinstance(b, float) and bits(a) == bits(b)
    return int(a) == int(b)  # type: ignore[call-overload]


def first_column_mismatch(x: dict[str, np.ndarray], y: dict[str, np.ndarray]) -> str | None:
    for name in x:
        a, b = x[name], y[name]
        if a.dtype != b.dtype or a.shape != b.shape:
            return f"{name}: dtype/shape {a.dtype}{a.shape} vs {b.dtype}{b.shape}"
        if a.tobytes() != b.tobytes():
            width = a.dtype.itemsize
            va = np.frombuffer(a.tobytes(), dtype=f"u{width}")
            vb = np.frombuffer(b.tobytes(), dtype=f"u{width}")
            i = int(np.flatnonzero(va != vb)[0])
            return f"{name}[{i}]: {a[i]!r} vs {b[i]!r}"
    return None


def pytest_terminal_summary(terminalreporter: pytest.TerminalReporter) -> None:
    if COMPARED_TICKS:
        terminalreporter.section("bit-for-bit comparison")
        for name, n in sorted(COMPARED_TICKS.items()):
            terminalreporter.write_line(f"{name}: {n} ticks compared, 0 mismatches")
        terminalreporter.write_line(f"total: {sum(COMPARED_TICKS.values())} ticks compared")
