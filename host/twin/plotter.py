"""Fig. 7-8 of a twin run, drawn by a forked process beside verify."""

from __future__ import annotations

import contextlib
import signal
from collections.abc import Callable
from pathlib import Path
from typing import Any

from legswing.sim.fork_signals import release_in_child, stop_signals_held


class Plotter:
    """Fig. 7-8 drawn by a forked process, forked before the pty opens (so it
    holds none of its ends); told when the tick loop ends, it imports
    matplotlib while the logger stops; given the run folder, it reads the run
    and draws while verify runs here, on the other core. Waits are on the
    pipe (no polling). Without fork it draws in-process."""

    def __init__(self) -> None:
        import multiprocessing as mp

        self._child: Any = None
        try:
            ctx = mp.get_context("fork")
        except ValueError:
            return
        self._recv, send = ctx.Pipe(duplex=False)
        child_end, self._to_child = ctx.Pipe(duplex=False)  # (receive, send) ends
        self._child = ctx.Process(target=_plot_child, args=(child_end, send, self._to_child),
                                  daemon=True)
        try:
            with stop_signals_held():  # a Ctrl-C during the fork is raised here, not lost
                self._child.start()
        finally:
            send.close()
            child_end.close()

    def warm(self) -> None:
        """Let the child import matplotlib now (the tick loop is over: a core is free)."""
        if self._child is not None:
            self._to_child.send(_WARM)

    def draw(self, run: Path) -> Callable[[], list[Path]]:
        """Start drawing ``run``; the returned call waits for the PNG paths."""
        if self._child is None:
            from legswing.host.analysis.plot import plot_runs

            figures = plot_runs([run])
            return lambda: figures
        self._to_child.send(str(run))

        def wait() -> list[Path]:
            try:
                kind, payload = self._recv.recv()
            except EOFError:
                kind, payload = "error", "the plotting process ended without a result"
            self.close()
            if kind != "ok":
                from legswing.host.analysis.swings import PlotError

                raise PlotError(payload)
            return [Path(p) for p in payload]

        return wait

    def close(self, abandon: bool = False) -> None:
        """End the child: it sees EOF and returns; ``abandon`` ends it even mid-drawing."""
        if self._child is not None:
            self._to_child.close()  # the child sees EOF and ends
            self._recv.close()
            if abandon:
                self._child.terminate()
            self._child.join()
            self._child = None


_WARM = "\0warm"  # the plotting child's order to import matplotlib (never a path)


def _plot_child(orders: Any, results: Any, parents_end: Any) -> None:
    # The twin decides when this process ends: a terminal's Ctrl-C reaches the
    # whole process group, and the twin's own SIGTERM handler is not for here.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    release_in_child()  # forked with them blocked (sim/fork_signals.py)
    # Without the twin's copy of the sending end, the twin's death (any
    # death, kill -9 included) reads as EOF here: no orphan waits for ever.
    parents_end.close()
    try:
        order = orders.recv()
        if order == _WARM:
            # matplotlib only after the trial's tick loop: imported beside it,
            # it slowed the tick loop and the logger more than it saved (on
            # 2 cores); after it, it overlaps the stop and the read.
            import legswing.host.analysis.plot  # noqa: F401

            order = orders.recv()
        run = Path(order)
    except EOFError:  # the trial failed: nothing to draw
        return
    try:
        from legswing.host.analysis.plot import plot_runs

        outcome: tuple[str, Any] = ("ok", [str(p) for p in plot_runs([run])])
    except Exception as exc:  # reported to the parent, which raises it
        outcome = ("error", str(exc))
    with contextlib.suppress(OSError):  # the twin may be gone meanwhile
        results.send(outcome)
