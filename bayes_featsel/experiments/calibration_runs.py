"""The calibration's saved evaluations: checked files, validated before a resume reuses them.

Each evaluation of :func:`~bayes_featsel.experiments.calibrate.calibrate` (one
configuration, one seed) is saved under ``<out>/calibration_runs/`` as a checked file
(format :data:`FORMAT`, :data:`FORMAT_VERSION`; ``docs/file_format.md``): the 512-byte
header with the payload's SHA-256, then one root group holding ``margin`` and ``holds`` over
``claim`` and the attribute ``evaluation``, the JSON record of what was evaluated
(:func:`evaluation_record`: the study size, every choice's level, the task and learner
options they give, the seed, the sizes, and the version of the claims list).

A resumed study reuses a file only if it reads cleanly (header, checksum, structure), its
record equals the one wanted, and its values are valid (:func:`check_values`: exactly the
study's :data:`CLAIMS`, finite margins within their ranges, each verdict on the side of its
margin).  Any other file is recomputed and overwritten atomically, with a
:class:`RecomputedWarning` naming it and the reason (:func:`reuse_or_evaluate`).  The study
holds the lock of its folder from start to end (:func:`study_lock`), so a second study on
the same folder fails at once.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import warnings
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from bayes_featsel import io
from bayes_featsel.domains import ClaimChecks, get_spec
from bayes_featsel.io import schema

__all__ = [
    "CLAIMS",
    "CLAIMS_VERSION",
    "FORMAT",
    "FORMAT_VERSION",
    "MAX_MARGIN",
    "RecomputedWarning",
    "check_values",
    "evaluation_record",
    "read_evaluation",
    "reuse_or_evaluate",
    "save_evaluation",
    "study_lock",
]

#: ``format`` of a saved evaluation (its header's and its root group's attribute).
FORMAT = "bayes_featsel.calibration_evaluation"
#: The version written and read: a checked file recording its evaluation (version 1: a
#: plain netCDF file, without the header or the record, which is computed again).
FORMAT_VERSION = 2

#: What the claims of the default domain's figures must hold to be trusted again
#: (:class:`~bayes_featsel.domains.ClaimChecks` of its spec).
_CHECKS = get_spec().claim_checks or ClaimChecks(claims=())
#: The claims an evaluation judges, in order: the default domain's claims on its figures, as
#: :func:`~bayes_featsel.experiments.summary.claims` gives them.
CLAIMS: tuple[str, ...] = _CHECKS.claims
#: The version of :data:`CLAIMS` a record names (the first 16 hex digits of the SHA-256 of
#: the claims, one a line): a file judged on another list of claims is not reused.
CLAIMS_VERSION = hashlib.sha256("\n".join(CLAIMS).encode()).hexdigest()[:16]

#: The largest ``|margin|`` reused.  A margin is a gap scaled by what it compares (the
#: uniform learner's return, ω = the mean Δ_f, a share of runs), so it is of the order of
#: one: at most 1.35 in the default study, 8.2 in the quick one.  A margin beyond it is
#: taken for a corrupt file; should a computed one ever exceed it, it is used, with a
#: :class:`RecomputedWarning` that a resume will compute it again.
MAX_MARGIN = 50.0

#: The range of the margins whose definition bounds them (claim index → (low, high)).
_RANGES = _CHECKS.ranges
#: Pairs (i, j) whose margins their definitions order, margin i ≤ margin j.
_ORDERED = _CHECKS.ordered

_SPEC = {
    "claim": schema.Var(("claim",), "U", itemsize=None),
    "margin": schema.Var(("claim",), "f"),
    "holds": schema.Var(("claim",), "b", itemsize=None),
}


class RecomputedWarning(UserWarning):
    """A saved evaluation of the calibration was not reused: it is computed again."""


def evaluation_record(
    *,
    size: str,
    config: Sequence[tuple[str, int]],
    task_options: Mapping[str, Any],
    q_options: Mapping[str, Any],
    seed: int,
    sizes: Mapping[str, int],
) -> dict[str, Any]:
    """The plain-JSON record of one evaluation, which its file stores and a resume matches.

    Parameters
    ----------
    size : str
        The study size (``"default"``, ``"quick"``).
    config : sequence of (str, int)
        The choices off the ``segments`` preset, as (choice, level index).
    task_options, q_options : Mapping
        The options the configuration gives ``sample_task`` and ``q_learning``.
    seed : int
        The evaluation's root seed.
    sizes : Mapping[str, int]
        Its runs, training policies, tasks and episodes.

    Returns
    -------
    dict
        Also holds ``"claims"``: :data:`CLAIMS_VERSION`.
    """
    record = {
        "study": "calibration",
        "size": str(size),
        "config": [[str(name), int(i)] for name, i in config],
        "task_options": dict(task_options),
        "q_options": dict(q_options),
        "seed": int(seed),
        "sizes": {str(k): int(v) for k, v in sizes.items()},
        "claims": CLAIMS_VERSION,
    }
    return json.loads(json.dumps(record, sort_keys=True))  # tuples as lists, as read back


def check_values(claims: Sequence[str], margin: np.ndarray, holds: np.ndarray) -> None:
    """Raise ``ValueError`` unless an evaluation's values are valid.

    Valid: the claims are exactly :data:`CLAIMS`, in order; every margin is finite, within
    ±:data:`MAX_MARGIN` and the range its definition gives; the ordered pairs of margins
    are in order; and each verdict is on the side of its margin (a claim holding has a
    margin ≥ 0, one not holding a margin ≤ 0; at 0, the boundary, either is possible).

    Parameters
    ----------
    claims : sequence of str
        The claims' texts.
    margin : np.ndarray
        Their signed margins (float).
    holds : np.ndarray
        Whether each holds (bool).
    """
    claims = [str(c) for c in claims]
    unknown = [c for c in claims if c not in CLAIMS]
    if unknown:
        raise ValueError(f"claim(s) {unknown} are not claims of this study")
    if claims != list(CLAIMS):
        raise ValueError(
            f"the claims must be this study's {len(CLAIMS)} claims in order; got "
            f"{len(claims)}, missing {[c for c in CLAIMS if c not in claims]}"
        )
    margin = np.asarray(margin)
    holds = np.asarray(holds)
    if margin.shape != (len(CLAIMS),) or margin.dtype.kind != "f":
        raise ValueError(f"margin must be {len(CLAIMS)} floats, got {margin.dtype} {margin.shape}")
    if holds.shape != (len(CLAIMS),) or holds.dtype.kind != "b":
        raise ValueError(f"holds must be {len(CLAIMS)} bools, got {holds.dtype} {holds.shape}")
    for i, (claim, m, h) in enumerate(zip(CLAIMS, margin.tolist(), holds.tolist(), strict=True)):
        low, high = _RANGES.get(i, (-MAX_MARGIN, MAX_MARGIN))
        low, high = max(low, -MAX_MARGIN), min(high, MAX_MARGIN)
        if not np.isfinite(m):
            raise ValueError(f"claim {claim!r}: margin {m} is not finite")
        if not low <= m <= high:
            raise ValueError(f"claim {claim!r}: margin {m:g} is outside [{low:g}, {high:g}]")
        if (h and m < 0) or (not h and m > 0):
            raise ValueError(
                f"claim {claim!r}: holds is {h} with margin {m:g} (a claim holds when its "
                "margin is >= 0)"
            )
    for i, j in _ORDERED:
        if margin[i] > margin[j]:
            raise ValueError(
                f"claim {CLAIMS[i]!r}: margin {margin[i]:g} exceeds the margin {margin[j]:g} "
                f"of {CLAIMS[j]!r}, which bounds it by definition"
            )


def save_evaluation(ds: xr.Dataset, path: io.PathLike, record: Mapping[str, Any]) -> Path:
    """Write an evaluation (``margin``, ``holds`` over ``claim``) as a checked file, atomically.

    Parameters
    ----------
    ds : xr.Dataset
        As :func:`~bayes_featsel.experiments.calibrate.evaluate` returns it.
    path : str or os.PathLike
        The file (replaced as a whole).
    record : Mapping
        Its :func:`evaluation_record`.

    Returns
    -------
    Path
        ``path``.
    """
    out = xr.Dataset(
        {"margin": ds["margin"].variable, "holds": ds["holds"].variable},
        coords={"claim": ds["claim"].values},
        attrs={
            "format": FORMAT,
            "format_version": np.int64(FORMAT_VERSION),
            "evaluation": json.dumps(dict(record), sort_keys=True),
        },
    )
    return io.save_groups(path, {"/": out}, format_name=FORMAT, format_version=FORMAT_VERSION)


def _record(value: Any, where: str) -> dict:
    if not isinstance(value, dict):
        raise TypeError(f"{where} must be a JSON object, got {type(value).__name__}")
    return value


def read_evaluation(path: io.PathLike, record: Mapping[str, Any]) -> xr.Dataset:
    """Read a saved evaluation, checked whole: its file, its record and its values.

    Parameters
    ----------
    path : str or os.PathLike
        A file written by :func:`save_evaluation`.
    record : Mapping
        The :func:`evaluation_record` of the evaluation wanted; the file's must equal it.

    Returns
    -------
    xr.Dataset
        ``margin`` and ``holds`` over ``claim``, as the evaluation returned them.

    Raises
    ------
    InvalidFileError
        Unreadable, corrupt, truncated, of another format, or holding another evaluation or
        invalid values (:func:`check_values`); the message names the file and the reason.
    OSError
        The file cannot be read (naming it).
    """
    path = io.check_path(path)
    checked = io.load_checked(path, {FORMAT: FORMAT_VERSION})
    with io.netcdf.invalid_file(path):
        root = checked.root("a calibration evaluation file")
        attrs = schema.check_attrs(
            root.attrs,
            {
                "format": schema.attr_str(choices=(FORMAT,)),
                "format_version": schema.attr_int(FORMAT_VERSION, FORMAT_VERSION),
                "evaluation": schema.attr_json(_record),
            },
            "the root group",
        )
        wanted = json.loads(json.dumps(dict(record), sort_keys=True))
        found = attrs["evaluation"]
        if found != wanted:
            keys = sorted(k for k in set(found) | set(wanted) if found.get(k) != wanted.get(k))
            raise ValueError(
                f"it holds another evaluation (its record differs in {keys}: "
                + "; ".join(f"{k} {found.get(k)!r}, wanted {wanted.get(k)!r}" for k in keys)
                + ")"
            )
        variables = schema.check_variables(root, _SPEC, "the root group")
        claims = variables["claim"].values.tolist()
        margin, holds = variables["margin"].values, variables["holds"].values
        check_values(claims, margin, holds)
    return xr.Dataset(
        {"margin": ("claim", margin.astype(np.float64)), "holds": ("claim", holds.astype(bool))},
        coords={"claim": np.array(claims, dtype=str)},
    )


def reuse_or_evaluate(
    path: Path, record: Mapping[str, Any], evaluate: Callable[[], xr.Dataset]
) -> xr.Dataset:
    """The saved evaluation at ``path`` if it is valid for ``record``, else computed and saved.

    A file that fails any check of :func:`read_evaluation` is computed again and
    overwritten atomically, with a :class:`RecomputedWarning` naming it and the reason.
    Orphaned temporary files of killed writes of ``path`` are removed first (call it under
    :func:`study_lock`).

    Parameters
    ----------
    path : Path
        The evaluation's file.
    record : Mapping
        Its :func:`evaluation_record`.
    evaluate : callable
        Computes it (no arguments).

    Returns
    -------
    xr.Dataset
    """
    io.atomic.remove_orphans(path)
    if path.exists() or path.is_symlink():
        try:
            return read_evaluation(path, record)
        except (OSError, ValueError, TypeError) as err:  # InvalidFileError is a ValueError
            reason = err.reason if isinstance(err, io.InvalidFileError) else str(err)
            warnings.warn(
                f"calibration: recomputing {str(path)!r}, which cannot be reused: {reason}",
                RecomputedWarning,
                stacklevel=3,
            )
    ds = evaluate()
    try:
        check_values(ds["claim"].values.tolist(), ds["margin"].values, ds["holds"].values)
    except ValueError as err:
        warnings.warn(
            f"calibration: the evaluation saved as {str(path)!r} is used, but a resume will "
            f"compute it again: {err}",
            RecomputedWarning,
            stacklevel=3,
        )
    save_evaluation(ds, path, record)
    return ds


@contextlib.contextmanager
def study_lock(out: io.PathLike, cache: Path) -> Iterator[Path]:
    """Hold the lock of a calibration's folder for the block, or fail at once.

    The lock is :func:`bayes_featsel.io.lock` on ``<cache>/calibration`` (the sidecar
    ``<cache>/calibration.lock``).

    Parameters
    ----------
    out : str or os.PathLike
        The study's output folder (named in the error).
    cache : Path
        Its folder of saved evaluations (it must exist).

    Yields
    ------
    Path
        The lock file.

    Raises
    ------
    LockedError
        Another calibration holds it; the message names ``out`` and the holder's pid.
    """
    stack = contextlib.ExitStack()
    try:
        sidecar = stack.enter_context(io.lock(cache / "calibration"))
    except io.LockedError as err:
        who = f"process {err.pid}" if err.pid is not None else "another process"
        busy = io.LockedError(
            errno.EWOULDBLOCK,
            f"another calibration is running on {str(out)!r}: {who} holds its lock "
            f"{err.lock_path!r} (one study at a time per folder; wait for it to finish, or "
            "use another output folder)",
            str(out),
        )
        busy.pid, busy.lock_path = err.pid, err.lock_path
        raise busy from None
    with stack:
        yield sidecar
