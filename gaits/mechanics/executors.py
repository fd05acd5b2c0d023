"""Where independent model cells run: this process, local worker processes, or a Dask cluster.

Each is a ``concurrent.futures.Executor`` (``submit`` and futures), so a sweep has one code path
whichever runs it. Ending an executor early (``stop``: Ctrl-C or an error) drops the cells not
yet done at once: local workers are terminated, a cluster's tasks cancelled.
"""

from __future__ import annotations

import multiprocessing as mp
import signal
from concurrent.futures import Executor, Future, as_completed
from contextlib import contextmanager
from typing import Any, Callable, Hashable, Iterable, Iterator, Mapping, TypeVar

from gaitrun.errors import GaitrunError
from gaitrun.optional import distributed


class InlineExecutor(Executor):
    """Runs each submitted call at once, in this process (one job: no worker start-up)."""

    def submit(self, fn, /, *args, **kwargs) -> Future:
        future: Future = Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except Exception as err:  # noqa: BLE001 - handed to the caller through the future, as a pool would
            future.set_exception(err)
        return future


def _ignore_sigint() -> None:
    """A pool worker's set-up: Ctrl-C is the parent's to handle (it ends the pool), so workers
    ignore SIGINT instead of each printing a traceback."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class PoolExecutor(Executor):
    """Local worker processes (a forked ``multiprocessing`` pool where the platform has fork: the
    workers start without re-importing); ``shutdown(cancel_futures=True)`` terminates them now,
    which ``ProcessPoolExecutor`` cannot (it waits for the running calls)."""

    def __init__(self, jobs: int):
        ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else mp.get_context()
        self._pool = ctx.Pool(jobs, initializer=_ignore_sigint)

    def submit(self, fn, /, *args, **kwargs) -> Future:
        future: Future = Future()
        self._pool.apply_async(fn, args, kwargs, callback=future.set_result, error_callback=future.set_exception)
        return future

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        if cancel_futures:
            self._pool.terminate()
        else:
            self._pool.close()
        if wait or cancel_futures:
            self._pool.join()


class SchedulerError(GaitrunError):
    """No Dask scheduler answers at the address given (exit 2: the argument names nothing usable)."""

    exit_code = 2


class DaskExecutor(Executor):
    """The executor of a Dask distributed client connected to the scheduler at ``address`` (the
    ``cluster`` extra); shutting it down closes the client. Its workers need gaitrun installed.
    Dask's nanny starts workers with MALLOC_TRIM_THRESHOLD_=65536, which makes glibc return every
    freed solver work array to the OS; the sweeps' cells override it in the worker
    (``heap.keep_freed_memory``), so a worker's default environment costs them nothing extra
    (benchmarks/README.md: 15.4 s against 15.8 s with it unset, for a grid-11 map on one worker)."""

    def __init__(self, address: str, option: str = "--scheduler", timeout: float = 20.0):
        client_class = distributed(option).Client
        try:
            self._client = client_class(address, timeout=timeout)
        except (OSError, ValueError, TypeError) as err:
            reason = str(err).splitlines()[0] if str(err) else type(err).__name__
            raise SchedulerError(f"{option} {address}: no Dask scheduler answers there ({reason}); start one "
                                 f"(dask scheduler, then dask worker ADDRESS) or check the address") from None
        self._executor = self._client.get_executor()

    def submit(self, fn, /, *args, **kwargs) -> Future:
        return self._executor.submit(fn, *args, **kwargs)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        try:
            self._executor.shutdown(wait=wait and not cancel_futures)  # wait=False cancels the tasks left
        finally:
            self._client.close()


def cell_executor(jobs: int, scheduler: str | None = None) -> Executor:
    """The executor for a sweep: the Dask cluster at ``scheduler`` (needs the ``cluster`` extra),
    else ``jobs`` local processes, else (one job) this process."""
    if scheduler is not None:
        return DaskExecutor(scheduler)
    return PoolExecutor(jobs) if jobs > 1 else InlineExecutor()


def stop(executor: Executor) -> None:
    """End ``executor`` now: the cells not yet done are dropped (Ctrl-C, an error)."""
    executor.shutdown(wait=False, cancel_futures=True)


@contextmanager
def sweep_executor(jobs: int, scheduler: str | None = None) -> Iterator[Executor]:
    """``cell_executor(jobs, scheduler)`` for a ``with`` block: shut down at its end, stopped at once
    (``stop``) when Ctrl-C or an error ends it, so no worker computes on after the sweep is gone."""
    executor = cell_executor(jobs, scheduler)
    try:
        yield executor
    except BaseException:
        stop(executor)
        raise
    executor.shutdown()


def results(executor: Executor, fn: Callable, tasks: Iterable[tuple]) -> Iterator:
    """fn(*args) of every task, as each finishes: all submitted at once, or, in this process, each
    computed when the next is asked for (so progress shows cell by cell there too)."""
    if isinstance(executor, InlineExecutor):
        return (fn(*args) for args in tasks)
    futures = [executor.submit(fn, *args) for args in tasks]
    return (future.result() for future in as_completed(futures))


K = TypeVar("K", bound=Hashable)


def _keyed(fn: Callable, key: Hashable, *args) -> tuple[Hashable, Any]:
    """(key, fn(*args)): a cell's result with the key it is filed under (a top-level function: Dask ships it)."""
    return key, fn(*args)


def results_by_key(executor: Executor, fn: Callable, tasks: Mapping[K, tuple]) -> dict[K, Any]:
    """fn(*args) of every task {key: args}, in the order of ``tasks`` whatever order the cells finish
    in: a sweep's result is the same to the bit on any executor."""
    done = dict(results(executor, _keyed, ((fn, key, *args) for key, args in tasks.items())))
    return {key: done[key] for key in tasks}
