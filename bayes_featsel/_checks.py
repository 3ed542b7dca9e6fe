"""Argument checks with one error format, usable from every floor (numpy only).

Constraints are declared once, as objects (after scikit-learn's
``utils/_param_validation.py``: ``Interval``, ``StrOptions``), and every check raises with
the same wording: ``TypeError("<name> must be <kind>, got <type>")`` when the kind is wrong and
``ValueError("<name> must be <constraint>, got <value>")`` when the value is out of range.
The command line turns the same constraints into argparse ``type=`` converters
(:func:`bayes_featsel.cli`), so a flag and its function argument fail alike.

This module imports nothing from the package: ``domains/`` and ``rl/`` use it without pulling
in the entropy kernels.  Checks of labelled inputs (counts, observations, priors, features)
live in :mod:`bayes_featsel._validate`.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = [
    "Interval",
    "Options",
    "SeedLike",
    "check_choice",
    "check_int",
    "check_real",
    "check_seed",
]

SeedLike = int | np.random.Generator | None

_CLOSED = ("both", "left", "right", "neither")


@dataclass(frozen=True)
class Interval:
    """A range of ints or reals, as in scikit-learn's ``Interval``.

    Parameters
    ----------
    kind : {"int", "real"}
        ``"int"`` accepts integers only (``bool`` excluded, numpy integers included);
        ``"real"`` accepts any real number (ints included, ``bool`` excluded) that is finite.
    low, high : float, optional
        Bounds; None leaves that side open-ended.
    closed : {"both", "left", "right", "neither"}
        Which bounds belong to the interval.
    """

    kind: str
    low: float | None = None
    high: float | None = None
    closed: str = "both"

    def __post_init__(self) -> None:
        if self.kind not in ("int", "real"):
            raise ValueError(f"kind must be 'int' or 'real', got {self.kind!r}")
        if self.closed not in _CLOSED:
            raise ValueError(f"closed must be one of {list(_CLOSED)}, got {self.closed!r}")

    def kind_ok(self, value: Any) -> bool:
        """Whether ``value`` is of the right kind (bounds aside)."""
        if isinstance(value, bool | np.bool_):
            return False
        if self.kind == "int":
            return isinstance(value, numbers.Integral)
        return isinstance(value, numbers.Real)

    def contains(self, value: Any) -> bool:
        """Whether ``value`` (of the right kind) lies in the interval."""
        if self.kind == "real" and not math.isfinite(value):
            return False
        low_ok = self.low is None or (
            value >= self.low if self.closed in ("both", "left") else value > self.low
        )
        high_ok = self.high is None or (
            value <= self.high if self.closed in ("both", "right") else value < self.high
        )
        return bool(low_ok and high_ok)

    @property
    def kind_name(self) -> str:
        """``"an int"`` or ``"a number"``."""
        return "an int" if self.kind == "int" else "a number"

    def __str__(self) -> str:
        lo_in = self.closed in ("both", "left")
        hi_in = self.closed in ("both", "right")
        finite = "" if self.kind == "int" else "finite and "
        if self.low is None and self.high is None:
            return f"{finite}real" if self.kind == "real" else "an int"
        if self.high is None:
            return f"{finite}{'>=' if lo_in else '>'} {_fmt(self.low)}"
        if self.low is None:
            return f"{finite}{'<=' if hi_in else '<'} {_fmt(self.high)}"
        return (
            f"in {'[' if lo_in else '('}{_fmt(self.low)}, {_fmt(self.high)}{']' if hi_in else ')'}"
        )

    def check(self, value: Any, name: str) -> int | float:
        """Return ``value`` as int or float, or raise ``TypeError`` / ``ValueError``."""
        if not self.kind_ok(value):
            raise TypeError(f"{name} must be {self.kind_name}, got {type(value).__name__}")
        if not self.contains(value):
            raise ValueError(f"{name} must be {self}, got {value!r}")
        return int(value) if self.kind == "int" else float(value)


@dataclass(frozen=True)
class Options:
    """A fixed set of allowed values (scikit-learn's ``StrOptions``)."""

    options: tuple

    def __init__(self, options: Sequence):
        object.__setattr__(self, "options", tuple(options))

    def __str__(self) -> str:
        return f"one of {list(self.options)}"

    def check(self, value: Any, name: str) -> Any:
        """Return ``value``, or raise ``ValueError`` naming the allowed values."""
        try:
            ok = value in self.options
        except TypeError:  # unhashable or incomparable
            ok = False
        if not ok or isinstance(value, bool | np.bool_):
            raise ValueError(f"{name} must be {self}, got {value!r}")
        return value


def _fmt(x: float) -> str:
    return f"{x:g}" if isinstance(x, float) else str(x)


def check_int(value: Any, name: str, low: int | None = 0, high: int | None = None) -> int:
    """Check an integer argument (``bool`` is not an int here) against ``[low, high]``.

    Parameters
    ----------
    value : Any
        The argument.
    name : str
        Its name, for the error message.
    low, high : int, optional
        Inclusive bounds (default ``>= 0``); None leaves a side open.

    Returns
    -------
    int
    """
    return int(Interval("int", low, high).check(value, name))


def check_real(
    value: Any,
    name: str,
    low: float | None = None,
    high: float | None = None,
    *,
    closed: str = "both",
) -> float:
    """Check a finite real argument against an interval.

    Parameters
    ----------
    value : Any
        The argument (ints and numpy scalars accepted, ``bool`` refused).
    name : str
        Its name, for the error message.
    low, high : float, optional
        Bounds; None leaves a side open.
    closed : {"both", "left", "right", "neither"}
        Which bounds are included.

    Returns
    -------
    float
    """
    return float(Interval("real", low, high, closed).check(value, name))


def check_choice(value: Any, name: str, choices: Sequence) -> Any:
    """Check that ``value`` is one of ``choices`` and return it."""
    return Options(choices).check(value, name)


def check_seed(seed: SeedLike, name: str = "seed") -> np.random.Generator:
    """Return a Generator for ``seed``: an int seeds a new one, a Generator is used as is.

    Parameters
    ----------
    seed : int, np.random.Generator or None
        ``None`` draws fresh entropy from the operating system; an int must be >= 0.
    name : str
        Argument name used in error messages.

    Returns
    -------
    np.random.Generator
    """
    if isinstance(seed, np.random.Generator):
        return seed
    if seed is None:
        return np.random.default_rng()
    if isinstance(seed, bool | np.bool_) or not isinstance(seed, numbers.Integral):
        raise TypeError(
            f"{name} must be an int, a numpy.random.Generator or None, got {type(seed).__name__}"
        )
    return np.random.default_rng(check_int(seed, name, 0))
