"""The executor: where runs go, and how many threads each spawned process starts."""

from __future__ import annotations

import os
import re
import signal
import time
from pathlib import Path

import numba
import numpy as np
import pytest
import xarray as xr

from bayes_featsel.experiments.run_store import RunStore
from bayes_featsel.experiments.runner import THREAD_VARIABLES, Executor, RunsLost, worker_threads


def slow_pid() -> int:
    """This process's id, after a pause that keeps a worker busy while others start."""
    time.sleep(0.3)
    return os.getpid()


def barrier(path: str, n: int) -> int:
    """Log this process's id in ``path`` and wait until ``n`` processes have (60 s at most):
    ``n`` jobs on ``n`` workers, each started and this module imported."""
    with open(path, "a", encoding="utf-8") as f:
        f.write(f"{os.getpid()}\n")
    deadline = time.monotonic() + 60
    while len(set(Path(path).read_text(encoding="utf-8").split())) < n:
        if time.monotonic() > deadline:
            raise TimeoutError(f"barrier: fewer than {n} processes came")
        time.sleep(0.02)
    return os.getpid()


@pytest.fixture
def unset_thread_variables(monkeypatch):
    for name in THREAD_VARIABLES:
        monkeypatch.delenv(name, raising=False)


def test_each_spawned_process_gets_its_share_of_the_cpus(unset_thread_variables):
    share = max(1, (os.cpu_count() or 1) // 2)
    threads = Executor("processes", workers=2).map(numba.get_num_threads, [{}, {}])
    assert threads == [share, share]
    values = Executor("processes", workers=2).map(
        os.getenv, [{"key": name} for name in THREAD_VARIABLES]
    )
    assert values == [str(share)] * len(THREAD_VARIABLES)
    # this process's environment is as it was
    assert all(name not in os.environ for name in THREAD_VARIABLES)


def test_a_thread_variable_the_user_set_is_kept(monkeypatch, unset_thread_variables):
    monkeypatch.setenv("OMP_NUM_THREADS", "3")
    with worker_threads(64) as threads:
        assert threads == 1
        assert os.environ["OMP_NUM_THREADS"] == "3"
        assert os.environ["NUMBA_NUM_THREADS"] == "1"
    assert os.environ["OMP_NUM_THREADS"] == "3" and "NUMBA_NUM_THREADS" not in os.environ


def test_the_share_is_at_least_one_thread(unset_thread_variables):
    with worker_threads(10**6) as threads:
        assert threads == 1
    with worker_threads(1) as threads:
        assert threads == (os.cpu_count() or 1)


def test_maps_inside_a_with_block_share_the_processes(unset_thread_variables):
    with Executor("processes", workers=2) as executor:
        first = executor.map(slow_pid, [{}] * 4)
        second = executor.map(slow_pid, [{}] * 4)
    shared = set(first)
    assert len(shared) == 2 and os.getpid() not in shared
    assert set(second) <= shared  # the second map ran in the first map's processes
    for pid in shared:  # stopped on leaving the block
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)
    again = Executor("processes", workers=2).map(os.getpid, [{}, {}])
    assert not set(again) & shared  # outside a block, each map starts its own


# ------------------------------------------------------------------ finished runs kept
def small_run(seed: int, log: str, die: str | None = None, stop: bool = False) -> xr.Dataset:
    """A run that logs its seed; with ``die``, seed 3 kills its process once (a dead
    worker), with ``stop`` it stops its process (a stopped worker)."""
    with open(log, "a", encoding="utf-8") as f:
        f.write(f"{seed}\n")
    if seed == 3 and die is not None and not Path(die).exists():
        time.sleep(1.0)  # the other runs finish first
        Path(die).touch()
        os._exit(1)
    if seed == 3 and stop:
        os.kill(os.getpid(), signal.SIGSTOP)
    values = np.random.default_rng(seed).random(4)
    return xr.Dataset({"x": ("i", values)}, coords={"i": np.arange(4)}, attrs={"seed": seed})


def logged(log: Path) -> list[int]:
    return sorted(int(x) for x in log.read_text(encoding="utf-8").split()) if log.exists() else []


def test_a_store_keeps_each_run_and_a_rerun_reuses_it(tmp_path):
    log = tmp_path / "log"
    jobs = [{"seed": s, "log": str(log)} for s in range(4)]
    store = RunStore(tmp_path / "runs")
    first = Executor("serial", store=store).map(small_run, jobs)
    assert store.count() == 4 and logged(log) == [0, 1, 2, 3]
    again = Executor("serial", store=store).map(small_run, jobs)
    assert logged(log) == [0, 1, 2, 3]  # nothing ran again
    for a, b in zip(first, again, strict=True):
        xr.testing.assert_identical(a, b)
    # a damaged file, and another run's file under this run's name, are computed again
    files = sorted((tmp_path / "runs").glob("run-*.nc"))
    files[0].write_bytes(files[0].read_bytes()[:100])
    files[2].write_bytes(files[1].read_bytes())
    redone = Executor("serial", store=store).map(small_run, jobs)
    assert len(logged(log)) == 6
    for a, b in zip(first, redone, strict=True):
        xr.testing.assert_identical(a, b)
    store.clear()
    assert not (tmp_path / "runs").exists()


def test_a_dead_worker_loses_no_finished_run(tmp_path):
    log, die = tmp_path / "log", tmp_path / "died"
    jobs = [{"seed": s, "log": str(log), "die": str(die)} for s in range(4)]
    executor = Executor("processes", workers=2, store=tmp_path / "runs")
    with pytest.raises(RunsLost, match=r"a worker process died; 3 of 4 runs finished, kept in"):
        executor.map(small_run, jobs)
    assert logged(log) == [0, 1, 2, 3]
    resumed = executor.map(small_run, jobs)  # the same call resumes: only seed 3 runs
    assert logged(log) == [0, 1, 2, 3, 3]
    expected = Executor("serial").map(small_run, [{**kw, "die": None} for kw in jobs])
    for a, b in zip(expected, resumed, strict=True):
        xr.testing.assert_identical(a, b)


def test_a_stopped_worker_is_stopped_by_the_timeout(tmp_path):
    log = tmp_path / "log"
    jobs = [{"seed": s, "log": str(log), "stop": True} for s in range(4)]
    with Executor("processes", workers=2, store=tmp_path / "runs") as executor:
        # the processes start and import this module first: the clock measures runs only
        warm = str(tmp_path / "warm")
        assert len(set(executor.map(barrier, [{"path": warm, "n": 2}] * 2))) == 2
        executor.timeout = 8.0
        start = time.perf_counter()
        with pytest.raises(RunsLost, match=r"no run finished in 8 s.*3 of 4 runs finished"):
            executor.map(small_run, jobs)
        assert time.perf_counter() - start < 30
    with pytest.raises(ValueError, match="timeout"):
        Executor("processes", timeout=0)


def test_without_a_store_the_error_says_the_runs_are_lost(tmp_path):
    log, die = tmp_path / "log", tmp_path / "died"
    jobs = [{"seed": s, "log": str(log), "die": str(die)} for s in range(4)]
    with pytest.raises(RunsLost, match="lost"):
        Executor("processes", workers=2).map(small_run, jobs)


# ------------------------------------------------------------------ the cluster route
#: Deaths of a run's worker the test cluster's scheduler retries (dask's default is 3).
ALLOWED_FAILURES = 1


def poll(condition, what: str, seconds: float = 60.0):
    """Wait for ``condition()`` to be truthy (checked every 50 ms); fail after ``seconds``."""
    deadline = time.monotonic() + seconds
    while not (value := condition()):
        if time.monotonic() > deadline:
            pytest.fail(f"timed out after {seconds:g} s waiting for {what}")
        time.sleep(0.05)
    return value


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """A real ``dask scheduler`` and one ``dask worker`` process (two worker processes, each
    restarted by the worker's nanny when it dies); this module is importable on them."""
    pytest.importorskip("distributed")
    import shutil
    import subprocess
    import sys

    tmp_path = tmp_path_factory.mktemp("cluster")
    dask = shutil.which("dask") or str(Path(sys.executable).with_name("dask"))
    info = tmp_path / "scheduler.json"
    path = os.pathsep.join(p for p in (str(Path(__file__).parent),
                                       os.environ.get("PYTHONPATH")) if p)  # fmt: skip
    env = {**os.environ, "DASK_TEMPORARY_DIRECTORY": str(tmp_path), "PYTHONPATH": path,
           "DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES": str(ALLOWED_FAILURES),
           # one run per worker thread at a time: a death counts against its own run only
           "DASK_DISTRIBUTED__SCHEDULER__WORKER_SATURATION": "1.0"}
    common = {"cwd": tmp_path, "env": env, "stdout": subprocess.DEVNULL,
              "stderr": subprocess.DEVNULL}  # fmt: skip
    scheduler = subprocess.Popen(
        [dask, "scheduler", "--scheduler-file", str(info), "--port", "0", "--no-dashboard"],
        **common,
    )
    worker = None
    try:
        address = _scheduler_address(info, scheduler, timeout=60)
        worker = subprocess.Popen(
            [dask, "worker", address, "--nworkers", "2", "--nthreads", "1", "--no-dashboard"],
            **common,
        )
        yield address
    finally:
        for process in (worker, scheduler):
            if process is not None:
                process.terminate()
                process.wait(timeout=60)


def _scheduler_address(info: Path, scheduler, *, timeout: float) -> str:
    """The address in the scheduler's file, once it is there *and* whole: the scheduler
    creates the file before it writes it, so an empty or partial file is waited on."""
    import json

    deadline = time.monotonic() + timeout
    while True:
        try:
            return json.loads(info.read_text(encoding="utf-8"))["address"]
        except (FileNotFoundError, json.JSONDecodeError, KeyError):
            if scheduler.poll() is not None:
                raise RuntimeError(f"dask scheduler exited ({scheduler.returncode})") from None
            if time.monotonic() > deadline:
                raise TimeoutError(f"no scheduler address in {info} after {timeout} s") from None
            time.sleep(0.2)


def test_the_scheduler_address_waits_for_a_whole_file(tmp_path):
    """A file that exists but is empty, then partial, is waited on; a dead scheduler or
    the deadline ends the wait with an error."""
    import threading

    class Alive:
        returncode = None

        def poll(self):
            return None

    info = tmp_path / "scheduler.json"
    info.write_text("", encoding="utf-8")

    def write_later():
        time.sleep(0.3)
        info.write_text('{"addr', encoding="utf-8")
        time.sleep(0.3)
        info.write_text('{"address": "tcp://127.0.0.1:1"}', encoding="utf-8")

    thread = threading.Thread(target=write_later)
    thread.start()
    try:
        assert _scheduler_address(info, Alive(), timeout=10) == "tcp://127.0.0.1:1"
    finally:
        thread.join()

    class Dead(Alive):
        returncode = 1

        def poll(self):
            return 1

    info.write_text("", encoding="utf-8")
    with pytest.raises(RuntimeError, match="scheduler exited"):
        _scheduler_address(info, Dead(), timeout=10)
    with pytest.raises(TimeoutError, match="no scheduler address"):
        _scheduler_address(info, Alive(), timeout=0.3)


def test_the_cluster_route_writes_the_local_run_s_bytes(cluster, tmp_path):
    from bayes_featsel.cli import main

    sizes = ["--runs", "2", "--training-policies", "2", "--tasks", "2", "--episodes", "2",
             "--no-progress"]  # fmt: skip
    local, remote = tmp_path / "local", tmp_path / "remote"
    assert main(["reproduce", "fig2", "--out", str(local), "--workers", "1", *sizes]) == 0
    assert main(["reproduce", "fig2", "--out", str(remote), "--scheduler", cluster,
                 "--scheduler-timeout", "60", *sizes]) == 0  # fmt: skip
    assert (remote / "fig2.nc").read_bytes() == (local / "fig2.nc").read_bytes()
    assert not (remote / "runs").exists()


def cluster_run(seed: int, log: str, hold: str | None = None, deadly: str | None = None):
    """A run that logs ``seed pid`` as it starts.  With ``hold``, seed 2 waits on its first
    try until its process is killed (a run in flight); with ``deadly``, seed 3 kills its
    own process while that file exists (a run whose worker dies on every try)."""
    with open(log, "a", encoding="utf-8") as f:
        f.write(f"{seed} {os.getpid()}\n")
    if seed == 2 and hold is not None and not Path(hold).exists():
        Path(hold).touch()
        time.sleep(120)  # killed long before
    if seed == 3 and deadly is not None and Path(deadly).exists():
        os.kill(os.getpid(), signal.SIGKILL)
    values = np.random.default_rng(seed).random(4)
    return xr.Dataset({"x": ("i", values)}, coords={"i": np.arange(4)}, attrs={"seed": seed})


def starts(log: Path) -> list[tuple[int, int]]:
    text = log.read_text(encoding="utf-8") if log.exists() else ""
    return [tuple(map(int, line.split())) for line in text.splitlines()]


def in_thread(fn):
    """Run ``fn()`` in a thread; return the thread and a dict that receives its result or
    exception (``"result"`` / ``"error"``)."""
    import threading

    box: dict = {}

    def target():
        try:
            box["result"] = fn()
        except BaseException as err:  # noqa: BLE001 - handed to the test
            box["error"] = err

    thread = threading.Thread(target=target, daemon=True)
    thread.start()
    return thread, box


def test_a_cluster_worker_killed_mid_run_is_retried_and_no_run_is_lost(cluster, tmp_path):
    log, hold = tmp_path / "log", tmp_path / "hold"
    jobs = [{"seed": s, "log": str(log), "hold": str(hold)} for s in range(4)]
    store = RunStore(tmp_path / "runs")
    executor = Executor("dask", scheduler=cluster, store=store, timeout=120)
    thread, box = in_thread(lambda: executor.map(cluster_run, jobs))
    # a run is kept, and seed 2 is in flight: kill its worker process
    pid = poll(lambda: "error" in box or (store.count() >= 1 and hold.exists() and next(
        (p for s, p in starts(log) if s == 2), None)), "a kept run and seed 2 in flight")
    assert "error" not in box, box["error"]
    os.kill(pid, signal.SIGKILL)
    thread.join(120)
    assert not thread.is_alive() and "error" not in box, box.get("error")
    assert [s for s, _ in starts(log)].count(2) == 2  # dask ran it again, elsewhere
    assert store.count() == 4
    expected = Executor("serial").map(cluster_run, jobs)
    for a, b in zip(expected, box["result"], strict=True):
        xr.testing.assert_identical(a, b)


def test_a_run_whose_cluster_workers_always_die_is_reported_and_the_rest_kept(
    cluster, tmp_path
):
    log, deadly = tmp_path / "log", tmp_path / "deadly"
    deadly.touch()
    jobs = [{"seed": s, "log": str(log), "deadly": str(deadly)} for s in range(4)]
    executor = Executor("dask", scheduler=cluster, store=tmp_path / "runs", timeout=120)
    tries = ALLOWED_FAILURES + 1
    with pytest.raises(RunsLost, match=rf"^runs: a dask worker died on every try of run\(s\) "
                       rf"4 of 4 \({tries} tries each.*; 3 of 4 runs finished, kept in "
                       rf".*runs \(the same command resumes from them\)$"):  # fmt: skip
        executor.map(cluster_run, jobs)
    before = starts(log)  # a run whose result died with its worker was computed again
    assert [s for s, _ in before].count(3) == tries
    deadly.unlink()
    resumed = executor.map(cluster_run, jobs)  # the same call resumes: only seed 3 runs
    assert [s for s, _ in starts(log)[len(before):]] == [3]
    expected = Executor("serial").map(cluster_run, jobs)
    for a, b in zip(expected, resumed, strict=True):
        xr.testing.assert_identical(a, b)


def test_a_stopped_cluster_worker_is_stopped_by_the_timeout(cluster, tmp_path):
    from distributed import Client

    with Client(cluster) as client:  # every worker imports this module before the clock runs
        client.wait_for_workers(2, timeout=60)
        client.run(__import__, __name__)
    log, hold = tmp_path / "log", tmp_path / "hold"
    jobs = [{"seed": s, "log": str(log), "hold": str(hold)} for s in range(4)]
    executor = Executor("dask", scheduler=cluster, store=tmp_path / "runs", timeout=5.0)
    thread, box = in_thread(lambda: executor.map(cluster_run, jobs))
    pid = poll(lambda: "error" in box or (hold.exists() and next(
        (p for s, p in starts(log) if s == 2), None)), "seed 2 in flight")  # fmt: skip
    assert "error" not in box, box["error"]
    os.kill(pid, signal.SIGSTOP)
    try:
        thread.join(60)
        assert not thread.is_alive()
    finally:
        os.kill(pid, signal.SIGKILL)  # its nanny starts another
    assert isinstance(box.get("error"), RunsLost), box
    # the runs whose results could be fetched are kept (a result held by the stopped
    # worker cannot be: the timeout bounds that wait too), and the line says how many
    found = re.search(r"no run finished in 5 s .*; (\d) of 4 runs finished, kept in",
                      str(box["error"]))  # fmt: skip
    assert found and int(found[1]) == RunStore(tmp_path / "runs").count() <= 3
