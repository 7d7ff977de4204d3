"""A process pool that Ctrl-C stops at once.

``ProcessPoolExecutor`` on its own waits, on Ctrl-C, for every running task
to finish (a native sweep block can take tens of seconds), and its workers
each print a KeyboardInterrupt traceback. Here the workers ignore SIGINT
(the parent decides), and a parent interrupted by Ctrl-C, or by any error,
terminates them and cancels what is queued before re-raising.
"""

from __future__ import annotations

import signal
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)


@contextmanager
def process_pool(max_workers: int) -> Iterator[ProcessPoolExecutor]:
    pool = ProcessPoolExecutor(max_workers=max_workers, initializer=_ignore_sigint)
    try:
        yield pool
    except BaseException:
        processes = list((getattr(pool, "_processes", None) or {}).values())
        for proc in processes:
            proc.terminate()
        pool.shutdown(wait=False, cancel_futures=True)
        for proc in processes:
            proc.join(timeout=1.0)
        raise
    pool.shutdown(wait=True)
