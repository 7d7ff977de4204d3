"""A process pool that Ctrl-C stops at once.

``ProcessPoolExecutor`` on its own waits, on Ctrl-C, for every running task
to finish (a native sweep block can take tens of seconds), and its workers
each print a KeyboardInterrupt traceback. Here the workers ignore SIGINT
(the parent decides), and a parent interrupted by Ctrl-C, or by any error,
terminates them and cancels what is queued before re-raising.

The workers are forked at once, with a Ctrl-C meanwhile only noted and
raised after the forks: one that came during a fork would otherwise run its
handler in an at-fork hook, which prints and drops the KeyboardInterrupt
(sim/fork_signals.py).
"""

from __future__ import annotations

import signal
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager

from legswing.sim.fork_signals import stop_handlers_deferred


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)


@contextmanager
def process_pool(max_workers: int) -> Iterator[ProcessPoolExecutor]:
    pool = ProcessPoolExecutor(max_workers=max_workers, initializer=_ignore_sigint)
    try:
        with stop_handlers_deferred():
            # Under "fork" the first submit forks every worker; other start methods
            # fork no Python of this process (no at-fork hooks run here).
            pool.submit(int)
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
