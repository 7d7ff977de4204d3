"""Spread a sweep over blocks of plants: this process, local processes, or Dask.

Every executor runs the same blocks (contiguous plant ranges) with the same
function (legswing.sim.sweep_engines.run_block) and puts them back in plant order, so
the table does not depend on where a block ran: bench/bench_sweep.py and
tests/test_sweep_dask.py check it.

- default: a ProcessPoolExecutor on ``workers`` processes (all cores);
- ``workers=1``: in this process;
- ``scheduler="local"``: a Dask LocalCluster on 127.0.0.1 of ``workers``
  single-threaded worker processes, closed at the end;
- ``scheduler=ADDRESS``: an existing Dask scheduler (``tcp://host:8786``);
  its workers need legswing installed.

The SIH engine ("sih": each run a trial on the twin's stack) lives on the
host side (legswing.host.twin.sweep_sih.run_block_sih); its caller hands
that function in as ``block_runner``, and it runs on the same executors.

Dask is the optional extra ``pip install 'legswing[dask]'``.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Callable, Iterator
from concurrent.futures import as_completed
from contextlib import contextmanager
from typing import Any

from legswing.sim.pool import process_pool
from legswing.sim.sweep_engines import ENGINES, run_block
from legswing.sim.sweep_grid import SweepSpec, SweepTable, concat_tables

# Plants per block, by each engine's cost a plant (docs/lab/2026-12-21-code-comment-figures.md).
# sih: a plant's runs take seconds; one plant a block, so the bar moves per plant.
DEFAULT_BLOCK = {"native": 200, "scipy": 1, "sih": 1}
SIH_ENGINE = "sih"
BlockRunner = Callable[[SweepSpec], SweepTable]


class DaskMissing(RuntimeError):
    """--scheduler asked for Dask, which is not installed."""


def blocks(n_plants: int, size: int) -> list[tuple[int, int]]:
    if size < 1:
        raise ValueError("block size must be at least 1")
    return [(lo, min(lo + size, n_plants)) for lo in range(0, n_plants, size)]


def run_sweep_spec(
    spec: SweepSpec,
    engine: str = "native",
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool = False,
    block_plants: int | None = None,
    block_runner: BlockRunner | None = None,
) -> SweepTable:
    """Run every block of ``spec`` and return the whole table, plant-ordered.

    ``engine`` "sih" needs ``block_runner`` (a picklable top-level function).
    """
    if engine == SIH_ENGINE:
        if block_runner is None:
            raise ValueError("the sih engine runs legswing.host.twin.sweep_sih.run_block_sih: "
                             "pass it as block_runner")
        run: BlockRunner = block_runner
    elif engine in ENGINES:
        run = functools.partial(run_block, engine=engine)
    else:
        raise ValueError(f"unknown engine {engine!r}; choose from {', '.join((*ENGINES, SIH_ENGINE))}")
    size = block_plants or DEFAULT_BLOCK[engine]
    ranges = blocks(len(spec.plants), size)
    n_workers = (os.cpu_count() or 1) if workers is None else workers
    parts: dict[int, SweepTable] = {}
    bar = _progress_bar(len(spec.plants), progress)
    try:
        def done(index: int, table: SweepTable) -> None:
            parts[index] = table
            lo, hi = ranges[index]
            bar.update(hi - lo)

        if scheduler is not None:
            _run_dask(spec, run, ranges, scheduler, n_workers, done)
        elif n_workers <= 1 or len(ranges) == 1:
            for index, (lo, hi) in enumerate(ranges):
                done(index, run(spec.block(lo, hi)))
        else:
            with process_pool(min(n_workers, len(ranges))) as pool:
                futures = {pool.submit(run, spec.block(lo, hi)): i
                           for i, (lo, hi) in enumerate(ranges)}
                for fut in as_completed(futures):
                    done(futures[fut], fut.result())
    finally:
        bar.close()
    table = concat_tables(spec, [parts[i] for i in range(len(ranges))])
    table.engine = engine
    return table


def _run_dask(spec: SweepSpec, run: BlockRunner, ranges: list[tuple[int, int]], scheduler: str,
              n_workers: int, done: Callable[[int, SweepTable], None]) -> None:
    try:
        from distributed import as_completed as dask_completed
    except ImportError:
        raise DaskMissing(
            "--scheduler needs Dask: pip install 'legswing[dask]'"
        ) from None
    with _dask_client(scheduler, n_workers) as client:
        futures = [client.submit(run, spec.block(lo, hi), pure=False)
                   for lo, hi in ranges]
        index = {f.key: i for i, f in enumerate(futures)}
        for fut in dask_completed(futures):
            done(index[fut.key], fut.result())


@contextmanager
def _dask_client(scheduler: str, n_workers: int) -> Iterator[Any]:
    from distributed import Client, LocalCluster

    if scheduler == "local":
        # Loopback only, no dashboard; worker processes so a block holds no GIL.
        with LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                          host="127.0.0.1", dashboard_address=None) as cluster, \
                Client(cluster) as client:
            yield client
    else:
        with Client(scheduler, timeout="20s") as client:
            yield client


class _NoBar:
    def update(self, n: int) -> None:
        pass

    def close(self) -> None:
        pass


def _progress_bar(total: int, enabled: bool) -> Any:
    if not enabled:
        return _NoBar()
    from tqdm import tqdm

    return tqdm(total=total, unit="plant", desc="sweep")
