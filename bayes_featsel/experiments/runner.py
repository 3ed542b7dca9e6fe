"""One executor interface for independent runs: serial, local processes, or dask.distributed.

Every run is a top-level function called with keyword arguments that include its own seed
(a ``np.random.SeedSequence`` child), so the results are the same whichever executor ran
them and in whatever order.  With a store (:class:`~bayes_featsel.experiments.run_store.
RunStore`) each finished run is saved as it finishes and reused by a rerun, so a dead or
stopped worker loses no finished run: the map stops with :class:`RunsLost`, one line that
says what was kept.  On a dask.distributed cluster, a run whose worker dies is run again on
another worker by dask (up to the scheduler's ``distributed.scheduler.allowed-failures``
deaths, 3 by default); a run that kills its workers more often than that, a lost scheduler
or a timeout stops the map with :class:`RunsLost` the same way.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from multiprocessing import get_context
from pathlib import Path
from typing import Any

from bayes_featsel._checks import check_choice, check_int, check_real
from bayes_featsel.experiments.run_store import RunStore

__all__ = [
    "KINDS",
    "RunsLost",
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


class RunsLost(RuntimeError):
    """A map stopped before its runs finished (a worker died, or none finished in time).

    The message is one line: what happened, how many runs finished and where they are kept
    (the same call resumes from them), or that they are lost when the executor has no store.
    """


class _ClusterLost(Exception):
    """The dask route cannot finish its runs: what happened, in words (for RunsLost)."""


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
    store : str, Path or RunStore, optional
        Keep each finished run (an ``xr.Dataset``) in this folder as it finishes, and reuse
        a kept run instead of computing it again: a map that stops resumes from there.
    timeout : float, optional
        Seconds the workers (local processes, or a dask cluster's) may go without finishing
        a run before the map stops (a stopped or hung worker); None waits for ever.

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
        store: str | Path | RunStore | None = None,
        timeout: float | None = None,
    ):
        check_choice(kind, "kind", KINDS)
        if timeout is not None:
            timeout = check_real(timeout, "timeout", 0.0, None, closed="neither")
        if workers is not None:
            workers = check_int(workers, "workers", 1)
        if kind == "dask" and scheduler is None:
            raise ValueError("scheduler: the dask executor needs a scheduler address or Client")
        self.kind = kind
        self.workers = workers
        self.scheduler = scheduler
        self.progress = progress
        self.store = store if store is None or isinstance(store, RunStore) else RunStore(store)
        self.timeout = timeout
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

    def _stop(self) -> None:
        """Stop the processes at once, a stopped or hung one included."""
        pool, self._pool = self._pool, None
        if pool is None:
            return
        # a stopped process never exits by itself: the executor would wait on it for ever
        for process in list((getattr(pool, "_processes", None) or {}).values()):
            process.kill()
        pool.shutdown(wait=True, cancel_futures=True)

    def map(
        self, fn: Callable[..., Any], kwargs: Iterable[dict], *, desc: str = "runs"
    ) -> list[Any]:
        """Call ``fn(**kw)`` for every ``kw``; results come back in the order given.

        Raises
        ------
        RunsLost
            When a local worker process dies, a dask run's workers die more often than the
            scheduler retries it, the dask scheduler is lost, or no run finishes within
            ``timeout``.
        """
        jobs: Sequence[dict] = list(kwargs)
        results: list[Any] = [None] * len(jobs)
        todo = []
        for i, kw in enumerate(jobs):
            kept = None if self.store is None else self.store.load(fn, kw)
            if kept is None:
                todo.append(i)
            else:
                results[i] = kept
        finished = len(jobs) - len(todo)
        try:
            for i, result in self._finished(fn, jobs, todo, desc):
                results[i] = result
                finished += 1
                if self.store is not None:
                    self.store.save(fn, jobs[i], result)
        except (BrokenProcessPool, TimeoutError, _ClusterLost) as err:
            self._stop()
            what = ("a worker process died" if isinstance(err, BrokenProcessPool) else
                    str(err) if isinstance(err, _ClusterLost) else
                    f"no run finished in {self.timeout:g} s (a stopped or hung worker?)")
            kept = (f"kept in {self.store.folder} (the same command resumes from them)"
                    if self.store is not None else "lost (the executor keeps no store)")
            raise RunsLost(
                f"{desc}: {what}; {finished} of {len(jobs)} runs finished, {kept}"
            ) from None
        return results

    def _finished(
        self, fn: Callable, jobs: Sequence[dict], todo: list[int], desc: str
    ) -> Iterator[tuple[int, Any]]:
        """``(index, result)`` of the runs in ``todo``, each as it finishes."""
        if not todo:
            return
        if self.kind == "serial" or (self.kind == "processes" and self._n_workers(todo) == 1):
            for i in self._bar(todo, desc):
                yield i, fn(**jobs[i])
            return
        if self.kind == "dask":
            yield from self._dask_finished(fn, jobs, todo, desc)
            return
        n = max(1, self.workers or os.cpu_count() or 1) if self._shared else self._n_workers(todo)
        if self._pool is None:
            self._pool = _process_pool(n)
        try:
            # a process starts at a submit: its threads are sized as it starts
            with worker_threads(n):
                futures = {self._pool.submit(fn, **jobs[i]): i for i in todo}
            pending = set(futures)
            ticks = iter(self._bar(range(len(todo)), desc))
            while pending:
                done, pending = wait(pending, timeout=self.timeout, return_when=FIRST_COMPLETED)
                if not done:
                    raise TimeoutError
                for future in done:
                    next(ticks, None)
                    yield futures[future], future.result()
        except BaseException:
            self._stop()  # the others' runs go too: a failed map is rerun from its store
            raise
        if not self._shared:
            self.close()

    def _n_workers(self, jobs: Sequence) -> int:
        return max(1, min(self.workers or os.cpu_count() or 1, len(jobs)))

    def _bar(self, items: Sequence, desc: str):
        if not self.progress:
            return items
        from tqdm.auto import tqdm

        # disable=None: no bar when stderr is not a terminal (logs, CI, pipes)
        return tqdm(items, desc=desc, leave=False, disable=None)

    def _dask_finished(
        self, fn: Callable, jobs: Sequence[dict], todo: list[int], desc: str
    ) -> Iterator[tuple[int, Any]]:
        try:
            from distributed import CancelledError, Client, wait
            from distributed.comm import CommClosedError
            from distributed.scheduler import KilledWorker
        except ImportError as err:  # pragma: no cover - depends on the install
            raise ImportError(
                "the dask executor needs dask.distributed: pip install 'bayes_featsel[dask]'"
            ) from err
        own = not isinstance(self.scheduler, Client)
        client = Client(self.scheduler) if own else self.scheduler
        futures: dict = {}
        killed: list[tuple[int, int]] = []  # (run, tries) of the runs whose workers all died
        try:
            futures = {client.submit(fn, pure=False, **jobs[i]): i for i in todo}
            pending = set(futures)
            ticks = iter(self._bar(range(len(todo)), desc))
            while pending:  # dask runs again a run whose worker died
                try:
                    done, pending = wait(pending, timeout=self.timeout,
                                         return_when="FIRST_COMPLETED")  # fmt: skip
                except TimeoutError:  # distributed.TimeoutError is the builtin one
                    raise TimeoutError from None
                for future in sorted(done, key=futures.__getitem__):
                    next(ticks, None)
                    try:  # its result may sit on a stopped worker: the timeout bounds that too
                        result = future.result(timeout=self.timeout)
                    except KilledWorker as err:  # the others go on: each finished one is kept
                        killed.append((futures[future], err.allowed_failures + 1))
                        continue
                    except CancelledError:
                        raise _ClusterLost(
                            "a run was cancelled on the dask cluster (its scheduler lost?)"
                        ) from None
                    yield futures[future], result
        except CommClosedError as err:  # the connection to the scheduler
            raise _ClusterLost(f"the dask scheduler was lost ({err})".splitlines()[0]) from None
        finally:
            if own:
                client.close()
            elif futures:
                client.cancel([f for f in futures if not f.done()])
        if killed:
            runs = ", ".join(str(i + 1) for i, _ in sorted(killed))
            tries = max(n for _, n in killed)
            raise _ClusterLost(
                f"a dask worker died on every try of run(s) {runs} of {len(jobs)} ({tries} "
                "tries each: the scheduler's allowed-failures + 1)"
            )

    def __repr__(self) -> str:
        return (
            f"Executor(kind={self.kind!r}, workers={self.workers}, scheduler={self.scheduler!r})"
        )


def _process_pool(n: int) -> ProcessPoolExecutor:
    """``n`` local processes, spawned: numba's thread pools do not survive a fork safely."""
    return ProcessPoolExecutor(n, mp_context=get_context("spawn"))


def make_executor(
    workers: int | None = None,
    scheduler: Any = None,
    *,
    progress: bool = False,
    store: str | Path | RunStore | None = None,
    timeout: float | None = None,
) -> Executor:
    """The executor the CLI asks for: dask when ``scheduler`` is given, else local processes.

    ``workers=1`` runs serially in this process; ``store`` and ``timeout`` as
    :class:`Executor` takes them.
    """
    kept = {"progress": progress, "store": store, "timeout": timeout}
    if scheduler is not None:
        return Executor("dask", scheduler=scheduler, **kept)
    if workers == 1:
        return Executor("serial", **kept)
    return Executor("processes", workers=workers, **kept)
