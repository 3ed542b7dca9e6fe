"""One executor interface for independent runs: serial, local processes, or dask.distributed.

Every run is a top-level function called with keyword arguments that include its own seed
(a ``np.random.SeedSequence`` child), so the results are the same whichever executor ran
them and in whatever order.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager
from multiprocessing import get_context
from typing import Any

from bayes_featsel._checks import check_choice, check_int

__all__ = [
    "KINDS",
    "THREAD_VARIABLES",
    "Executor",
    "make_executor",
    "spawn_seeds",
    "worker_threads",
]

#: Where an executor's runs go.
KINDS = ("serial", "processes", "dask")

#: The environment variables that size the thread pools of numba, OpenBLAS, MKL and OpenMP.
THREAD_VARIABLES = ("NUMBA_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                    "OMP_NUM_THREADS")  # fmt: skip


@contextmanager
def worker_threads(workers: int) -> Iterator[int]:
    """Size the thread pools of processes spawned inside the block to share the CPUs.

    Each of ``workers`` processes gets ``cpu_count // workers`` threads (at least one), so
    that the numba and BLAS pools of the processes together do not ask for more threads
    than there are CPUs: on two cores, two processes that each start two numba threads
    spend their time contending.  A variable the user has set is left as it is.  The
    variables are read when a spawned process imports numba and numpy, so this sizes the
    children only, and this process's environment is restored on exit.

    Yields
    ------
    int
        The threads per process.
    """
    threads = max(1, (os.cpu_count() or 1) // workers)
    saved = {name: os.environ.get(name) for name in THREAD_VARIABLES}
    for name, value in saved.items():
        if value is None:
            os.environ[name] = str(threads)
    try:
        yield threads
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)


def spawn_seeds(seed: int | None, n: int) -> list[int]:
    """``n`` independent integer seeds derived from ``seed`` (``SeedSequence.spawn``)."""
    import numpy as np

    children = np.random.SeedSequence(seed).spawn(n)
    return [int(c.generate_state(1, dtype=np.uint64)[0] >> 1) for c in children]


class Executor:
    """Map a function over keyword-argument sets, in order.

    Parameters
    ----------
    kind : {"serial", "processes", "dask"}
        Where the runs go.
    workers : int, optional
        Number of local processes (default: the CPU count) for ``"processes"``.
    scheduler : str, optional
        Address of a dask.distributed scheduler for ``"dask"``; a ``distributed.Client`` is
        accepted too.
    progress : bool
        Show a tqdm progress bar over runs (only when stderr is a terminal).

    Notes
    -----
    Used as a context manager, a ``"processes"`` executor starts its processes once and
    every :meth:`map` inside the block shares them (each process imports the package
    once); otherwise each :meth:`map` starts and stops its own.
    """

    def __init__(
        self,
        kind: str = "processes",
        *,
        workers: int | None = None,
        scheduler: Any = None,
        progress: bool = False,
    ):
        check_choice(kind, "kind", KINDS)
        if workers is not None:
            workers = check_int(workers, "workers", 1)
        if kind == "dask" and scheduler is None:
            raise ValueError("scheduler: the dask executor needs a scheduler address or Client")
        self.kind = kind
        self.workers = workers
        self.scheduler = scheduler
        self.progress = progress
        self._shared = False
        self._pool: ProcessPoolExecutor | None = None

    def __enter__(self) -> Executor:
        self._shared = True
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Stop the processes that the ``with`` block shared (cancelling runs not started)."""
        self._shared = False
        if self._pool is not None:
            pool, self._pool = self._pool, None
            pool.shutdown(wait=True, cancel_futures=True)

    def map(
        self, fn: Callable[..., Any], kwargs: Iterable[dict], *, desc: str = "runs"
    ) -> list[Any]:
        """Call ``fn(**kw)`` for every ``kw``; results come back in the order given."""
        jobs: Sequence[dict] = list(kwargs)
        if self.kind == "serial" or (self.kind == "processes" and self._n_workers(jobs) == 1):
            return [fn(**kw) for kw in self._bar(jobs, desc)]
        if self.kind == "processes" and self._shared:
            n = max(1, self.workers or os.cpu_count() or 1)
            if self._pool is None:
                self._pool = _process_pool(n)
            return self._pool_map(self._pool, n, fn, jobs, desc)
        if self.kind == "processes":
            n = self._n_workers(jobs)
            with _process_pool(n) as pool:
                return self._pool_map(pool, n, fn, jobs, desc)
        return self._dask_map(fn, jobs, desc)

    def _pool_map(
        self, pool: ProcessPoolExecutor, n: int, fn: Callable, jobs: Sequence[dict], desc: str
    ) -> list:
        # a process starts at a submit: its threads are sized as it starts
        with worker_threads(n):
            futures = [pool.submit(fn, **kw) for kw in jobs]
        return [f.result() for f in self._bar(futures, desc)]

    def _n_workers(self, jobs: Sequence) -> int:
        return max(1, min(self.workers or os.cpu_count() or 1, len(jobs)))

    def _bar(self, items: Sequence, desc: str):
        if not self.progress:
            return items
        from tqdm.auto import tqdm

        # disable=None: no bar when stderr is not a terminal (logs, CI, pipes)
        return tqdm(items, desc=desc, leave=False, disable=None)

    def _dask_map(self, fn: Callable, jobs: Sequence[dict], desc: str) -> list:
        try:
            from distributed import Client
        except ImportError as err:  # pragma: no cover - depends on the install
            raise ImportError(
                "the dask executor needs dask.distributed: pip install 'bayes_featsel[dask]'"
            ) from err
        own = not isinstance(self.scheduler, Client)
        client = Client(self.scheduler) if own else self.scheduler
        try:
            futures = [client.submit(fn, pure=False, **kw) for kw in jobs]
            return [f.result() for f in self._bar(futures, desc)]
        finally:
            if own:
                client.close()

    def __repr__(self) -> str:
        return (
            f"Executor(kind={self.kind!r}, workers={self.workers}, scheduler={self.scheduler!r})"
        )


def _process_pool(n: int) -> ProcessPoolExecutor:
    """``n`` local processes, spawned: numba's thread pools do not survive a fork safely."""
    return ProcessPoolExecutor(n, mp_context=get_context("spawn"))


def make_executor(
    workers: int | None = None, scheduler: Any = None, *, progress: bool = False
) -> Executor:
    """The executor the CLI asks for: dask when ``scheduler`` is given, else local processes.

    ``workers=1`` runs serially in this process.
    """
    if scheduler is not None:
        return Executor("dask", scheduler=scheduler, progress=progress)
    if workers == 1:
        return Executor("serial", progress=progress)
    return Executor("processes", workers=workers, progress=progress)
