"""The Dask fan-out of every stage, written once: threads by default, or a running ``distributed`` scheduler.

The configuration key ``dask.scheduler`` picks where a stage's tasks run:

``"threads"`` (the default)
    Dask's threaded scheduler inside the job, with the job's Snakemake
    ``threads`` as workers (the heavy parts, FFTs and the segment drives,
    release the GIL); with one thread, the calls one after the other in the
    job's own thread, as Dask's synchronous scheduler would run them.
``"tcp://host:port"`` (any ``distributed`` address)
    The tasks are sent to that scheduler's workers through a
    :class:`distributed.Client` opened for the call and closed after it. On
    an HPC system the scheduler is typically started once with
    ``dask_jobqueue.SLURMCluster`` (see the README); every job of the
    workflow then uses its workers.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Any

from tropobound.config import check_scheduler
from tropobound.errors import ConfigError

__all__ = ["THREADS", "check_scheduler", "fan_out"]

THREADS = "threads"

#: The environment variable that overrides ``dask.scheduler`` (e.g. set by a cluster profile).
SCHEDULER_ENV = "TROPOBOUND_DASK_SCHEDULER"


#: How long a job waits for the configured Dask scheduler before it says none answers, s.
CONNECT_TIMEOUT_S = 10.0


@contextlib.contextmanager
def _client(address: str) -> Iterator[Any]:
    from distributed import Client

    try:
        client = Client(address, set_as_default=False, timeout=CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError) as exc:
        raise ConfigError(
            "dask.scheduler",
            f"no Dask scheduler answers at {address} within {CONNECT_TIMEOUT_S:g} s ({type(exc).__name__}): start "
            "one there (dask_jobqueue or `dask scheduler`), or set dask.scheduler: threads",
        ) from None
    try:
        yield client
    finally:
        client.close()


def fan_out(
    fn: Callable[..., Any],
    items: Iterable[Any] | Sequence[Any],
    threads: int | None = 1,
    scheduler: str | None = None,
    *,
    processes: bool = False,
) -> list[Any]:
    """``[fn(x) for x in items]``, the calls run as Dask tasks on the configured scheduler, results in order.

    Parameters
    ----------
    fn : callable
        Called once per item; with a ``distributed`` scheduler it must be
        picklable (a module-level function, or a closure over picklable data).
    items : iterable
    threads : int or None
        Workers of the threaded scheduler (ignored by ``distributed``); with ``processes``, the processes (None:
        as many as the CPUs this process may run on, ``os.sched_getaffinity``: a cluster job's allocation).
    scheduler : str, optional
        ``"threads"`` or a ``distributed`` address; default the environment
        variable ``TROPOBOUND_DASK_SCHEDULER``, else ``"threads"``.
    processes : bool
        Run the calls in forked processes (Dask's multiprocessing scheduler, ``fork`` context) instead: for work
        that may not share a process, such as matplotlib's figures; the workers inherit the parent's module state.
    """
    if processes:
        return _forked(fn, list(items), threads)
    scheduler = check_scheduler(scheduler or os.environ.get(SCHEDULER_ENV, THREADS))
    if scheduler == THREADS and int(threads) <= 1:
        return [fn(x) for x in items]  # Dask's synchronous scheduler, without Dask's import (0.16 s a job)
    import dask
    import dask.threaded

    tasks = [dask.delayed(fn)(x) for x in items]
    if not tasks:
        return []
    if scheduler == THREADS:
        # the scheduler itself, not its name: a name makes Dask import distributed (0.5 s a job)
        return list(dask.compute(*tasks, scheduler=dask.threaded.get, num_workers=int(threads)))
    with _client(scheduler) as client:
        return list(dask.compute(*tasks, scheduler=client))


def _forked(fn: Callable[..., Any], items: list[Any], processes: int | None) -> list[Any]:
    n = min(len(os.sched_getaffinity(0)) if processes is None else int(processes), len(items))
    if n <= 1:
        return [fn(x) for x in items]
    import dask
    import dask.multiprocessing

    with dask.config.set({"multiprocessing.context": "fork"}):
        tasks = [dask.delayed(fn)(x) for x in items]
        return list(dask.compute(*tasks, scheduler=dask.multiprocessing.get, num_workers=n))
