"""The executor: where runs go, and how many threads each spawned process starts."""

from __future__ import annotations

import os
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
    executor = Executor("processes", workers=2, store=tmp_path / "runs", timeout=8.0)
    start = time.perf_counter()
    with pytest.raises(RunsLost, match=r"no run finished in 8 s.*3 of 4 runs finished, kept"):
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
@pytest.fixture
def cluster(tmp_path):
    """A real ``dask scheduler`` and one ``dask worker`` process (two worker processes)."""
    pytest.importorskip("distributed")
    import json
    import shutil
    import subprocess
    import sys

    dask = shutil.which("dask") or str(Path(sys.executable).with_name("dask"))
    info = tmp_path / "scheduler.json"
    env = {**os.environ, "DASK_TEMPORARY_DIRECTORY": str(tmp_path)}
    common = {"cwd": tmp_path, "env": env, "stdout": subprocess.DEVNULL,
              "stderr": subprocess.DEVNULL}  # fmt: skip
    scheduler = subprocess.Popen(
        [dask, "scheduler", "--scheduler-file", str(info), "--port", "0", "--no-dashboard"],
        **common,
    )
    worker = None
    try:
        deadline = time.monotonic() + 60
        while not info.exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        address = json.loads(info.read_text(encoding="utf-8"))["address"]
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
