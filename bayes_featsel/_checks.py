"""Argument checks with one error format, usable from every floor (numpy only).

Constraints are declared once, as objects (after scikit-learn's
``utils/_param_validation.py``: ``Interval``, ``StrOptions``), and every check raises with
the same wording: ``TypeError("<name> must be <kind>, got <type>")`` when the kind is wrong and
``ValueError("<name> must be <constraint>, got <value>")`` when the value is out of range.
The command line turns the same constraints into argparse ``type=`` converters
(:func:`bayes_featsel.cli`), so a flag and its function argument fail alike.

The two kinds of prior-like argument are told apart here too, so that every function refuses
the other kind with one wording: the hyperprior α⁰ (``prior`` of the entropy, selection and
count functions: a scalar or pseudo-counts over ``action``) and a θ table (``prior`` of
:func:`~bayes_featsel.q_learning` and :func:`~bayes_featsel.solve_task`: float
``(n_states, n_actions)``, rows on the simplex) — :func:`check_alpha0_kind`,
:func:`check_theta_kind` — and an argument that would have no effect is refused, not dropped
(:func:`refuse_unused`).

This module imports nothing from the package but :mod:`bayes_featsel._docstrings` (the
standard library only): ``domains/`` and ``rl/`` use it without pulling in the entropy
kernels.  Checks of labelled inputs (counts, observations, the values of α⁰, features) live
in :mod:`bayes_featsel._validate`.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from bayes_featsel._docstrings import fill_doc

__all__ = [
    "ALPHA0_KIND",
    "THETA_KIND",
    "Interval",
    "Options",
    "SeedLike",
    "check_alpha0_kind",
    "check_choice",
    "check_int",
    "check_real",
    "check_seed",
    "check_theta_kind",
    "describe",
    "refuse_unused",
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


#: The ``value`` and ``name`` entries of a check's docstring.
_VALUE_NAME = """\
value : Any
    The argument.
name : str
    Its name, for the error message."""


def _fmt(x: float) -> str:
    return f"{x:g}" if isinstance(x, float) else str(x)


@fill_doc(value_name=_VALUE_NAME)
def check_int(value: Any, name: str, low: int | None = 0, high: int | None = None) -> int:
    """Check an integer argument (``bool`` is not an int here) against ``[low, high]``.

    Parameters
    ----------
    {value_name}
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


# ------------------------------------------------------------------------------ prior kinds

#: What the hyperprior α⁰ is, in error messages.
ALPHA0_KIND = "the hyperprior α⁰ (a scalar or pseudo-counts over 'action')"

#: What a θ table is, in error messages.
THETA_KIND = "a θ table (float (n_states, n_actions), each row on the simplex)"

#: Where each kind goes, in error messages.
_THETA_GOES = "pass a θ table to q_learning(theta=...) (or solve_task(theta=...)) instead"
_ALPHA0_GOES = (
    "α⁰ goes to prior_table(counts, observations, prior=...), task_prior(counts, domain, "
    "prior=...) or learn_task(domain, episodes, counts=..., prior=...), which turn counts "
    "into the θ table"
)
_COUNTS_GOES = (
    "a count tensor becomes a θ table through prior_table(counts, domain.observations) or "
    "task_prior(counts, domain), or learn_task(domain, episodes, counts=counts) uses it"
)
_COUNTS_ARE = (
    "a count tensor is the counts argument (action_prior(counts), prior_table(counts, "
    "observations), task_prior(counts, domain)), not α⁰"
)
#: A fitted prior, where one is accepted beside α⁰ (``check_alpha0_kind(fitted_ok=True)``).
_FITTED_KIND = "a fitted prior with a table(observations) method (a PooledPrior)"
_FITTED_INSTEAD = (
    "a θ table holds θ of one task's states, and this function builds θ for the states it "
    "scores: pass the fitted prior itself (prior=pooled), or counts as the counts argument "
    "and α⁰ as prior"
)
_FITTED_GOES = (
    "pass its table, prior_table(fitted, domain.observations), or learn_task(domain, "
    "episodes, counts=fitted)"
)


def _ndim(value: Any) -> int | None:
    """The number of dims of an array-like value; None for anything else (or ragged)."""
    if isinstance(value, bool | str | bytes) or value is None:
        return None
    if isinstance(value, numbers.Number):
        return 0
    if not hasattr(value, "shape") and not isinstance(value, list | tuple):
        return None
    try:
        return int(np.ndim(value))
    except (TypeError, ValueError):  # a ragged sequence
        return None


def _is_fitted_prior(value: Any) -> bool:
    """A fitted prior object (duck-typed on ``table``, e.g. a PooledPrior)."""
    return not hasattr(value, "shape") and callable(getattr(value, "table", None))


def describe(value: Any) -> str:
    """Say what a value is, for error messages: its type, and its shape for an array.

    Parameters
    ----------
    value : Any
        The argument.

    Returns
    -------
    str
        E.g. ``"the scalar 0.5"``, ``"a 2-D array of shape (9, 6)"``, ``"a 1-D
        xarray.DataArray of shape (6,) with dims ('action',)"``, ``"a fitted prior
        (PooledPrior)"``, ``"None"``.
    """
    if value is None:
        return "None"
    if isinstance(value, bool | np.bool_ | str | bytes):
        return f"the {type(value).__name__} {value!r}"
    if isinstance(value, numbers.Number):
        return f"the scalar {value!r}"
    if _is_fitted_prior(value):
        return f"a fitted prior ({type(value).__name__})"
    ndim = _ndim(value)
    if ndim is None:
        return f"a {type(value).__name__}"
    dims = getattr(value, "dims", None)
    if dims is not None:
        kind = "xarray.DataArray"
    elif isinstance(value, np.ndarray):
        kind = "array"
    else:
        kind = type(value).__name__
    where = "" if dims is None else f" with dims {tuple(dims)}"
    return f"a {ndim}-D {kind} of shape {tuple(np.shape(value))}{where}"


@fill_doc(value_name=_VALUE_NAME)
def check_alpha0_kind(value: Any, name: str = "prior", *, fitted_ok: bool = False) -> None:
    """Refuse a θ table, a count tensor or a fitted prior where α⁰ belongs.

    Only the kind is checked (the values, and the length against the actions, are
    :func:`bayes_featsel._validate.check_prior`'s); None passes (each caller decides what it
    means).

    Parameters
    ----------
    {value_name}
    fitted_ok : bool, default False
        A fitted prior is accepted too (the caller handles it: ``task_predictive``), so it
        passes, and the message of a refused array says to pass the fitted prior itself.

    Raises
    ------
    TypeError
        For an array of two dims or more (a θ table, a count tensor), or a fitted prior
        unless ``fitted_ok``.
    """
    if value is None:
        return
    if fitted_ok:
        if _is_fitted_prior(value):
            return
        if (_ndim(value) or 0) >= 2:
            raise TypeError(
                f"{name} is {ALPHA0_KIND} or {_FITTED_KIND}; got {describe(value)} — "
                f"{_FITTED_INSTEAD}"
            )
        return
    if _is_fitted_prior(value):
        raise TypeError(
            f"{name} is {ALPHA0_KIND}; got {describe(value)}, which is a source of θ, not "
            "α⁰ — a fitted prior takes the place of the counts (prior_table(fitted, "
            "observations), task_prior(fitted, domain))"
        )
    ndim = _ndim(value)
    if ndim is not None and ndim >= 2:
        dims = tuple(getattr(value, "dims", ()))
        counts = "action" in dims and "state" not in dims
        raise TypeError(
            f"{name} is {ALPHA0_KIND}; got {describe(value)} — "
            + (_COUNTS_ARE if counts else _THETA_GOES)
        )


@fill_doc(value_name=_VALUE_NAME)
def check_theta_kind(value: Any, name: str = "prior") -> None:
    """Refuse α⁰, a count tensor or a fitted prior where a θ table belongs.

    Only the kind is checked (a two-dim array); its shape against the task and its rows are
    the learner's to check.  None passes (uniform exploration).

    Parameters
    ----------
    {value_name}

    Raises
    ------
    TypeError
        For anything but None or an array of exactly two dims.
    """
    if value is None:
        return
    ndim = _ndim(value)
    if ndim == 2:
        return
    if _is_fitted_prior(value):
        hint = _FITTED_GOES
    elif ndim in (0, 1):
        hint = _ALPHA0_GOES
    elif ndim is not None:
        hint = _COUNTS_GOES
    else:
        hint = "build one with prior_table(counts, domain.observations)"
    raise TypeError(f"{name} is {THETA_KIND}; got {describe(value)} — {hint}")


def _is_zero(value: Any) -> bool:
    """A real scalar (numpy 0-d arrays included; bool excluded) equal to 0."""
    if isinstance(value, bool | np.bool_) or _ndim(value) != 0:
        return False
    arr = np.asarray(value)
    return arr.dtype.kind in "fiu" and bool(arr == 0)


def refuse_unused(value: Any, name: str, why: str, remedy: str, *, zero_ok: bool = False) -> None:
    """Refuse an argument that would have no effect, rather than drop it silently.

    Parameters
    ----------
    value : Any
        The argument; None (not given) passes.
    name : str
        Its name, for the error message.
    why : str
        Why it would have no effect (e.g. ``"the plug-in method uses no prior"``).
    remedy : str
        What to do instead (e.g. ``"pass prior=None or choose method='posterior'"``).
    zero_ok : bool, default False
        Let a real scalar 0 pass too (an α⁰ of 0 adds nothing, so it drops nothing).

    Raises
    ------
    ValueError
        ``"<name>: <why>, so it would have no effect; got <value>; <remedy>"``.
    """
    if value is None or (zero_ok and _is_zero(value)):
        return
    raise ValueError(f"{name}: {why}, so it would have no effect; got {describe(value)}; {remedy}")
