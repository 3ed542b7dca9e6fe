"""A memory guard: refuse an allocation that cannot fit, before it is attempted (numpy only).

Dense count tensors grow as ``∏K_f·|A|`` and factory tables as ``3^components``, so a small
change of input can ask for more memory than the machine has; the operating system then kills
the process rather than raising.  Every large allocation of the library is first sized and checked
here against a budget:

- by default, :data:`DEFAULT_FRACTION` of the memory actually available to this process: the
  smallest of the physical memory, the address-space limit (``RLIMIT_AS``) and the cgroup
  memory limit;
- or ``BAYES_FEATSEL_MEMORY_BUDGET`` (bytes, with an optional ``K``/``M``/``G``/``T`` suffix,
  powers of 1024) in the environment;
- or what :func:`set_memory_budget` set (it wins over the environment).

The budget only refuses; it never changes a result.  The switch from dense to sparse counts
is a separate, fixed cell count, so results do not depend on the machine.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = [
    "DEFAULT_FRACTION",
    "ENV_VAR",
    "MemoryBudgetError",
    "available_memory",
    "check_allocation",
    "memory_budget",
    "set_memory_budget",
    "temporary_memory_budget",
]

#: Share of the available memory one allocation may take by default.
DEFAULT_FRACTION = 0.5
#: Environment variable that sets the budget in bytes.
ENV_VAR = "BAYES_FEATSEL_MEMORY_BUDGET"

_override: int | None = None
_SUFFIXES = {"K": 1024, "M": 1024**2, "G": 1024**3, "T": 1024**4}


class MemoryBudgetError(MemoryError, ValueError):
    """An allocation was refused because it exceeds the memory budget.

    A ``MemoryError`` (it is about memory) and a ``ValueError`` (the input asked for it).
    """


@functools.cache
def _cgroup_limit() -> int | None:
    """The cgroup memory limit, read once per process (a file read costs ~60 µs)."""
    for path in ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"):
        try:
            with open(path, encoding="ascii") as fh:
                text = fh.read().strip()
        except OSError:
            continue
        if text.isdigit():
            return int(text)
    return None


def available_memory() -> int:
    """Bytes of memory this process can have: min(physical, ``RLIMIT_AS``, cgroup limit)."""
    limits = []
    try:
        limits.append(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover - non-POSIX
        pass
    try:
        import resource

        soft, _ = resource.getrlimit(resource.RLIMIT_AS)
        if soft not in (resource.RLIM_INFINITY, -1) and soft > 0:
            limits.append(int(soft))
    except (ImportError, OSError, ValueError):  # pragma: no cover - non-POSIX
        pass
    cgroup = _cgroup_limit()
    if cgroup:
        limits.append(cgroup)
    return min(limits) if limits else 8 * 1024**3


def _parse_bytes(text: str) -> int:
    raw = text.strip().upper().removesuffix("B")
    factor = 1
    if raw and raw[-1] in _SUFFIXES:
        factor, raw = _SUFFIXES[raw[-1]], raw[:-1]
    try:
        value = float(raw)
    except ValueError:
        raise ValueError(
            f"{ENV_VAR} must be a number of bytes (optionally with K, M, G or T), got {text!r}"
        ) from None
    if not value > 0 or value != value or value == float("inf"):
        raise ValueError(f"{ENV_VAR} must be a positive number of bytes, got {text!r}")
    return int(value * factor)


def memory_budget() -> int:
    """The largest allocation, in bytes, that :func:`check_allocation` lets through."""
    if _override is not None:
        return _override
    env = os.environ.get(ENV_VAR)
    if env:
        return _parse_bytes(env)
    return int(DEFAULT_FRACTION * available_memory())


def set_memory_budget(nbytes: int | None) -> None:
    """Set the budget in bytes (``None``: back to the environment or the default)."""
    global _override
    if nbytes is None:
        _override = None
        return
    if isinstance(nbytes, bool) or not isinstance(nbytes, int) or nbytes <= 0:
        raise ValueError(f"nbytes must be a positive int or None, got {nbytes!r}")
    _override = int(nbytes)


@contextmanager
def temporary_memory_budget(nbytes: int | None) -> Iterator[None]:
    """Set the budget inside a ``with`` block only (tests, one-off large jobs)."""
    global _override
    saved = _override
    set_memory_budget(nbytes)
    try:
        yield
    finally:
        _override = saved


def _fmt(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if n < 1024 or unit == "PiB":
            return f"{n:.1f} {unit}" if unit != "B" else f"{int(n)} B"
        n /= 1024
    return f"{n:.1f} EiB"  # pragma: no cover


def check_allocation(nbytes: int | float, what: str, remedy: str) -> None:
    """Raise :class:`MemoryBudgetError` if ``nbytes`` exceeds the budget.

    Parameters
    ----------
    nbytes : int or float
        Size of the allocation (compute it with Python ints or floats, which do not
        overflow: ``math.prod(shape) * itemsize``).
    what : str
        What would be allocated, e.g. ``"dense counts (4, 4, …, 6) float64"``.
    remedy : str
        What to do instead, e.g. ``"use the sparse form"``.
    """
    budget = memory_budget()
    if nbytes > budget:
        raise MemoryBudgetError(
            f"{what} would take {_fmt(float(nbytes))}, over the memory budget of "
            f"{_fmt(float(budget))} ({DEFAULT_FRACTION:.0%} of the {_fmt(available_memory())} "
            f"available, or {ENV_VAR} / bayes_featsel.set_memory_budget); {remedy}"
        )
