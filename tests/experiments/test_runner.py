"""The executor: where runs go, and how many threads each spawned process starts."""

from __future__ import annotations

import os

import numba
import pytest

from bayes_featsel.experiments.runner import THREAD_VARIABLES, Executor, worker_threads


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
        first = executor.map(os.getpid, [{}, {}, {}, {}])
        second = executor.map(os.getpid, [{}, {}, {}])
    assert set(second) <= set(first) and len(set(first)) <= 2
    assert os.getpid() not in first
    for pid in set(first):  # stopped on leaving the block
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)
    again = Executor("processes", workers=2).map(os.getpid, [{}, {}])
    assert not set(again) & set(first)  # outside a block, each map starts its own
