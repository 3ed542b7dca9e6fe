"""The memory guard: budget from the machine, the environment or a setting; clear refusals."""

from __future__ import annotations

import os
import resource

import pytest

import bayes_featsel as bfs
from bayes_featsel import memory


def test_available_memory_is_the_smallest_limit():
    physical = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    available = memory.available_memory()
    assert 0 < available <= physical
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft not in (resource.RLIM_INFINITY, -1):
        assert available <= soft


def test_default_budget_is_a_fraction_of_what_is_available(monkeypatch):
    monkeypatch.delenv(memory.ENV_VAR, raising=False)
    assert bfs.memory_budget() == int(memory.DEFAULT_FRACTION * memory.available_memory())


@pytest.mark.parametrize(
    ("text", "expected"),
    [("1000", 1000), ("2K", 2048), ("1.5M", 1_572_864), ("3G", 3 * 1024**3), ("1GB", 1024**3)],
)
def test_budget_from_the_environment(monkeypatch, text, expected):
    monkeypatch.setenv(memory.ENV_VAR, text)
    assert bfs.memory_budget() == expected


@pytest.mark.parametrize("text", ["lots", "-5", "0", "nan", "inf", "5X"])
def test_bad_environment_budget_is_a_clear_error(monkeypatch, text):
    monkeypatch.setenv(memory.ENV_VAR, text)
    with pytest.raises(ValueError, match=memory.ENV_VAR):
        bfs.memory_budget()


def test_setting_wins_and_can_be_undone(monkeypatch):
    monkeypatch.setenv(memory.ENV_VAR, "1G")
    with memory.temporary_memory_budget(4096):
        assert bfs.memory_budget() == 4096
        bfs.set_memory_budget(8192)
        assert bfs.memory_budget() == 8192
    assert bfs.memory_budget() == 1024**3  # restored to the environment's
    for bad in (0, -1, 1.5, True, "1G"):
        with pytest.raises(ValueError, match="nbytes must be a positive int"):
            bfs.set_memory_budget(bad)


def test_check_allocation_refuses_with_size_and_remedy():
    with memory.temporary_memory_budget(1024**2):
        memory.check_allocation(1024**2, "a table", "use less")  # exactly the budget: fine
        with pytest.raises(bfs.MemoryBudgetError) as info:
            memory.check_allocation(3 * 1024**3, "dense counts (8, 8, 6) float64", "use less")
    message = str(info.value)
    assert "dense counts (8, 8, 6) float64 would take 3.0 GiB" in message
    assert "budget of 1.0 MiB" in message and message.endswith("use less")
    assert isinstance(info.value, MemoryError) and isinstance(info.value, ValueError)
