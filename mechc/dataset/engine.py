"""Where the chunks run: in this process (one worker), on a pool of local worker processes
(the default: one a core), or on an existing dask cluster (``--scheduler tcp://HOST:PORT``).
An ``Engine`` submits calls and hands back results as they finish; which worker computes a
chunk never changes what it computes.

The local pool's workers are *forked* from this process (on Linux, where ``fork`` is the
platform's own start): they start in milliseconds with mechc, numpy, zarr and the compiled,
planned topologies already in memory, where a ``distributed.LocalCluster`` took about 7 s to
start (each worker process importing mechc, scipy and zarr, then compiling the file). A worker
dies with this process (``PR_SET_PDEATHSIG``), so a kill -9 of mechc leaves no worker writing
into OUT while the same command resumes it. Where ``fork`` is not available the pool is a
LocalCluster, as before.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Iterator
from typing import Any

__all__ = ["Engine", "EngineError", "WorkerDied", "default_workers"]


#: how long a --scheduler has to answer
CONNECT_SECONDS = 5


class EngineError(Exception):
    """The scheduler cannot be reached (or the cluster cannot start): the reason."""


class WorkerDied(Exception):
    """A local worker process ended in the middle of a chunk (killed, out of memory): the
    chunks finished before are in the store, the others are written by the same command."""


def _forking() -> bool:
    import multiprocessing as mp
    import sys

    return sys.platform.startswith("linux") and "fork" in mp.get_all_start_methods()


def _child(parent: int) -> None:
    """A pool worker's start: it dies with its parent, and leaves Ctrl-C to it (the parent
    stops the pool; a worker's own KeyboardInterrupt would only add tracebacks)."""
    import ctypes
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # (PR_SET_PDEATHSIG)
    if os.getppid() != parent:  # (the parent died before prctl took effect)
        os._exit(1)


def default_workers() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # (not on Linux)
        return max(1, os.cpu_count() or 1)


class Engine:
    """``with Engine(workers, scheduler) as e: h = e.submit(f, *args) … for h, result in
    e.finished(): …``"""

    def __init__(self, workers: int, scheduler: str | None = None):
        self.workers, self.scheduler = workers, scheduler
        self.client: Any = None
        self.cluster: Any = None
        self._pending: Any = None
        self.pool: Any = None
        self._futures: dict[Any, int] = {}
        self._inline: list[tuple[int, Any]] = []
        self._next = 0

    @property
    def inline(self) -> bool:
        return self.scheduler is None and self.workers == 1

    def __enter__(self) -> Engine:
        if self.inline:
            return self
        if self.scheduler is None and _forking():
            import multiprocessing as mp
            from concurrent.futures import ProcessPoolExecutor

            self.pool = ProcessPoolExecutor(self.workers, mp_context=mp.get_context("fork"),
                                            initializer=_child, initargs=(os.getpid(),))
            self.pool.submit(os.getpid).result()  # (every worker forked now, not mid-run)
            return self
        import logging

        import dask
        from distributed import Client, LocalCluster, as_completed

        # (a chunk's numpy work holds the GIL for seconds: no "event loop blocked" noise)
        dask.config.set({"distributed.admin.tick.limit": "60s"})
        for name in ("distributed", "distributed.scheduler", "distributed.nanny",
                     "distributed.worker", "distributed.core"):
            logging.getLogger(name).setLevel(logging.ERROR)
        try:
            if self.scheduler is not None:
                self.client = Client(self.scheduler, timeout=f"{CONNECT_SECONDS}s")
                self.workers = max(1, len(self.client.scheduler_info().get("workers", {})))
            else:
                self.cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1,
                                            processes=True, host="127.0.0.1",
                                            dashboard_address="127.0.0.1:0",
                                            worker_dashboard_address="127.0.0.1:0",
                                            silence_logs=logging.ERROR)
                self.client = Client(self.cluster)
        except (OSError, TimeoutError) as exc:
            self.close()
            text = str(exc) or type(exc).__name__
            raise EngineError(f"no answer within {CONNECT_SECONDS} s" if "Timed out" in text
                              else text) from None
        self._pending = as_completed([], with_results=False)
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        pool, self.pool = self.pool, None
        if pool is not None:
            # (after an error or an interrupt, chunks still running are not waited for: a
            # chunk is whole or missing, and the same command writes the missing ones)
            processes = list((getattr(pool, "_processes", None) or {}).values())
            pool.shutdown(wait=not self._futures, cancel_futures=True)
            for proc in processes if self._futures else ():
                with contextlib.suppress(Exception):
                    proc.kill()
                    proc.join(5)
            self._futures.clear()
        client, cluster, self.client, self.cluster = self.client, self.cluster, None, None
        # (closing after an error: that error is the news, not one of closing)
        if client is not None:
            with contextlib.suppress(Exception):
                client.close(timeout=5)
        if cluster is not None:
            with contextlib.suppress(Exception):
                cluster.close(timeout=5)

    def submit(self, fn: Callable, *args: Any) -> int:
        """Start ``fn(*args)``; its handle (an int)."""
        h = self._next
        self._next += 1
        if self.inline:
            self._inline.append((h, (fn, args)))
        elif self.pool is not None:
            self._futures[self.pool.submit(fn, *args)] = h
        else:
            fut = self.client.submit(fn, *args, pure=False, key=f"mechc-sample-{h}-{os.getpid()}")
            fut.mechc_handle = h
            self._pending.add(fut)
        return h

    def busy(self) -> int:
        """How many calls are submitted and not yet handed back."""
        if self.inline:
            return len(self._inline)
        return len(self._futures) if self.pool is not None else self._pending.count()

    def finished(self) -> Iterator[tuple[int, Any]]:
        """(handle, result) of each call as it finishes, until none is pending (calls
        submitted meanwhile are waited for too). A call's exception is raised here."""
        if self.inline:
            while self._inline:
                h, (fn, args) = self._inline.pop(0)
                yield h, fn(*args)
            return
        if self.pool is not None:
            yield from self._pool_finished()
            return
        while self._pending.count():
            fut = next(self._pending)
            yield fut.mechc_handle, fut.result()

    def _pool_finished(self) -> Iterator[tuple[int, Any]]:
        from concurrent.futures import FIRST_COMPLETED, wait
        from concurrent.futures.process import BrokenProcessPool

        while self._futures:
            done, _ = wait(list(self._futures), return_when=FIRST_COMPLETED)
            for fut in sorted(done, key=self._futures.__getitem__):
                try:
                    result = fut.result()
                except BrokenProcessPool:
                    raise WorkerDied("a worker process ended in the middle of a chunk") \
                        from None
                yield self._futures.pop(fut), result
