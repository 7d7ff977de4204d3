"""legswing: event-based, intermittent, discrete adaptive speed control of an artificial leg.

One import package. Its rooms, each with one job:

- :mod:`legswing.sim` — the paper's pendulum, its linearisation, the closed
  loops and the Python reference of the firmware core (``legswing.sim.reference``);
- :mod:`legswing.host` — the host tools (wire protocol, device, recording,
  run folders, analysis, target builds, the twin, the command line);
- ``legswing._native`` — the firmware's portable C++ compiled for this machine.

``legswing.load_run(path)`` reads a run folder into pandas DataFrames
(:mod:`legswing.host.run.load`).
"""

from __future__ import annotations

from typing import Any

__all__ = ["__version__", "load_run"]


def __getattr__(name: str) -> Any:
    # importlib.metadata (~30 ms) only when the version is asked for, not by
    # every command's start-up
    if name == "__version__":
        from importlib.metadata import PackageNotFoundError, version

        try:
            return version("legswing")
        except PackageNotFoundError:  # imported from a checkout that was never installed
            return "0+unknown"
    # pandas is imported only by whoever loads a run, not by every command
    if name == "load_run":
        from legswing.host.run.load import load_run

        return load_run
    raise AttributeError(f"module 'legswing' has no attribute {name!r}")
