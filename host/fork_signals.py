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
twin) fork from their only thread. The child inherits the mask, through
``exec`` too, and must call :func:`release_in_child`.
"""

from __future__ import annotations

import contextlib
import signal
from collections.abc import Iterator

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
