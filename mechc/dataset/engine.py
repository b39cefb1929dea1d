"""Where the chunks run: in this process (one worker), on an embedded ``distributed``
LocalCluster of local processes (the default: one a core), or on an existing dask cluster
(``--scheduler tcp://HOST:PORT``). An ``Engine`` submits calls and hands back results as
they finish; which worker computes a chunk never changes what it computes.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Iterator
from typing import Any

__all__ = ["Engine", "EngineError", "default_workers"]


#: how long a --scheduler has to answer
CONNECT_SECONDS = 5


class EngineError(Exception):
    """The scheduler cannot be reached (or the cluster cannot start): the reason."""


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
        self._inline: list[tuple[int, Any]] = []
        self._next = 0

    @property
    def inline(self) -> bool:
        return self.scheduler is None and self.workers == 1

    def __enter__(self) -> Engine:
        if self.inline:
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
        else:
            fut = self.client.submit(fn, *args, pure=False, key=f"mechc-sample-{h}-{os.getpid()}")
            fut.mechc_handle = h
            self._pending.add(fut)
        return h

    def busy(self) -> int:
        """How many calls are submitted and not yet handed back."""
        return len(self._inline) if self.inline else self._pending.count()

    def finished(self) -> Iterator[tuple[int, Any]]:
        """(handle, result) of each call as it finishes, until none is pending (calls
        submitted meanwhile are waited for too). A call's exception is raised here."""
        if self.inline:
            while self._inline:
                h, (fn, args) = self._inline.pop(0)
                yield h, fn(*args)
            return
        while self._pending.count():
            fut = next(self._pending)
            yield fut.mechc_handle, fut.result()
