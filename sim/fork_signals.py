"""Ctrl-C and SIGTERM held back while a process forks, so that neither is lost.

Python runs a signal's handler at the next bytecode. A signal that arrives
during ``fork()`` (a slow system call in a large process on a loaded
machine) runs it in the first Python code after the fork: an at-fork hook
(logging's lock release, in the parent), where a KeyboardInterrupt is
printed as "Exception ignored in: <function _releaseLock ...>" and dropped,
and the twin went on running after the user's Ctrl-C. Blocked meanwhile,
the signal stays pending and its handler runs once the fork has returned,
in the caller's own code.

Only the calling thread's mask changes: the processes that fork here (the
twin) fork from their only thread; :func:`stop_handlers_deferred` is for a
process with other threads (the sweep's pool). The child inherits the mask, through
``exec`` too, and must call :func:`release_in_child`.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from typing import Any

STOP_SIGNALS = frozenset({signal.SIGINT, signal.SIGTERM})


@contextlib.contextmanager
def stop_signals_held() -> Iterator[None]:
    """SIGINT and SIGTERM blocked inside the block, delivered (if they came) as it ends."""
    old = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def release_in_child() -> None:
    """In a child forked inside :func:`stop_signals_held`: the signals unblocked again."""
    signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)


@contextlib.contextmanager
def stop_handlers_deferred() -> Iterator[None]:
    """SIGINT and SIGTERM's Python handlers only note the signal inside the block; run as it ends.

    For a process with other threads (the sweep's progress bar has a monitor
    thread), where :func:`stop_signals_held` holds nothing: the kernel hands
    the signal to a thread that does not block it, and the main thread still
    runs the handler at its next bytecode, maybe in an at-fork hook. Signals
    left to the kernel (SIG_DFL, SIG_IGN) run no Python code and are left as
    they are. A child forked inside inherits the noting handler: it must set
    its own (the pool's workers ignore SIGINT).
    """
    if threading.current_thread() is not threading.main_thread():
        yield  # handlers run in the main thread only: this thread's forks cannot lose one
        return
    came: list[int] = []

    def note(signum: int, _frame: Any) -> None:
        came.append(signum)

    old = {s: h for s in STOP_SIGNALS if callable(h := signal.getsignal(s))}
    for s in old:
        signal.signal(s, note)
    try:
        yield
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)
        for signum in dict.fromkeys(came):
            signal.raise_signal(signum)
