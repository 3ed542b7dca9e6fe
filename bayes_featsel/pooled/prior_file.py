r"""Saving and loading a :class:`~bayes_featsel.PooledPrior`: its netCDF groups, validated.

A prior saves to groups below :data:`GROUP` (``PooledPrior.to_groups``); a file
(``PooledPrior.to_netcdf``) is a checked file of :mod:`bayes_featsel.io` (format
``bayes_featsel.PooledPrior``, :data:`FORMAT_VERSION`: the 512-byte header with the
payload's SHA-256, verified before any byte is parsed, CF decoding off), whose root group
holds nothing.  Reading (``from_groups``, ``load``) checks every group, variable and
attribute as user input:

- ``GROUP``: attributes ``format``, ``format_version``, ``fit`` (one of
  :data:`~bayes_featsel.pooled.model.FITS`), ``chain`` (JSON: lists of feature names, the
  root ``[]`` first, each level a strict subset of the next) and ``provenance`` (JSON
  object: ``PooledPrior.attrs``); variables ``kappa`` (``level`` 1…K: finite, > 0) and
  ``m`` (``action``: on the simplex), coords ``level`` and ``action``;
- ``GROUP/level_ℓ/counts`` and ``GROUP/level_ℓ/theta`` for ℓ = 1…K, nothing else (each a
  :meth:`~bayes_featsel.SparseCounts.to_dataset` layout without a ``task`` dim, read by
  :func:`~bayes_featsel.counts._file.read_sparse`): the level's features as the chain
  says; every feature's labels and the actions those of the finest level and of ``m``;
  each level's counts the finest level's counts summed onto its features; θ over the same
  contexts as the counts, every row on the simplex; and θ the posterior mean of its
  counts and parent (module :mod:`bayes_featsel.pooled.model`):
  θ̄_c = (n_c + κ_ℓ θ̄_{p(c)}) / (N_c + κ_ℓ) for the scipy fits; for the pymc fits, whose
  κ draws are not saved, θ̄_c on the segment between θ̄_{p(c)} and n_c / N_c.

What cannot be checked: the labels of a feature renamed or reordered alike in every group
(such a file is a consistent prior over other labels; only the checksum tells it from the
saved one), κ or m changed with every θ recomputed to match, and the provenance beyond its
being a JSON object.  The specification is ``docs/file_format.md``.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

import numpy as np
import xarray as xr

from bayes_featsel import io
from bayes_featsel.counts._file import LABEL_KINDS, read_labels, read_sparse
from bayes_featsel.counts._sparse import SparseCounts
from bayes_featsel.io import schema
from bayes_featsel.io.json import record_json
from bayes_featsel.pooled.model import FITS

__all__ = ["FORMAT", "FORMAT_VERSION", "GROUP", "load", "read_prior", "save", "to_groups"]

#: ``format`` of a saved prior's group and of a prior file.
FORMAT = "bayes_featsel.PooledPrior"
#: The version written and read: a checked file (version 1 had no header).
FORMAT_VERSION = 2
#: The group that holds a prior, its levels below it.
GROUP = "pooled"
#: Tolerance of a sum to 1 and of a recomputed θ̄.
TOLERANCE = 1e-9

#: Fits whose θ̄ is the posterior mean at the point κ saved.
_POINT_FITS = ("empirical_bayes", "predictive")
_HEADERLESS = (
    "a plain netCDF file, such as PooledPrior.to_netcdf wrote before its files had the "
    "header (format_version 1): fit the prior again with pooled_prior"
)


# --------------------------------------------------------------------------- writing
def to_groups(prior: Any, group: str = GROUP) -> dict[str, xr.Dataset]:
    """The prior as netCDF groups under ``group`` (``PooledPrior.to_groups``)."""
    root = xr.Dataset({"kappa": ("level", prior.kappa.values), "m": prior.m.variable},
                      coords={"action": prior.actions,
                              "level": prior.kappa["level"].values})  # fmt: skip
    root.attrs = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "fit": prior.fit,
        "chain": json.dumps([[str(f) for f in lv] for lv in prior.chain]),
        "provenance": record_json(prior.attrs, "attrs", default=str),
    }
    out = {group: root}
    for ell in range(1, len(prior.chain)):
        out[f"{group}/level_{ell}/counts"] = prior.counts(ell).to_dataset()
        out[f"{group}/level_{ell}/theta"] = prior._theta[ell - 1].to_dataset()
    return out


def save(prior: Any, path: io.PathLike) -> Any:
    """Write the prior as a checked file (``PooledPrior.to_netcdf``)."""
    return io.save_groups(
        path, {"/": xr.Dataset(), **to_groups(prior)}, format_name=FORMAT,
        format_version=FORMAT_VERSION,
    )  # fmt: skip


# --------------------------------------------------------------------------- reading
def load(cls: type, path: io.PathLike) -> Any:
    """Read a prior file (``PooledPrior.load``), every part checked as user input."""
    path = io.check_path(path)
    checked = io.load_checked(path, {FORMAT: FORMAT_VERSION}, headerless=_HEADERLESS)
    with io.netcdf.invalid_file(path):
        groups = checked.groups
        key = "/" + GROUP
        other = sorted(k for k in groups if k not in ("/", key) and not k.startswith(key + "/"))
        if other:
            raise ValueError(f"group(s) {other} are not allowed in a PooledPrior file")
        root = groups.get("/")
        if root is not None and (root.attrs or root.variables):
            raise ValueError(
                f"the root group of a PooledPrior file holds nothing; it has attributes "
                f"{sorted(root.attrs)} and variables {sorted(map(str, root.variables))}"
            )
        return read_prior(cls, groups, GROUP)


def _chain(value: Any, where: str) -> list[list[str]]:
    """A chain as saved: lists of feature names, ``[]`` first, each in the next, strictly."""
    if not isinstance(value, list) or len(value) < 2:
        raise ValueError(f"{where} must list the root [] and at least one level, got {value!r}")
    for ell, level in enumerate(value):
        if not isinstance(level, list) or not all(isinstance(f, str) for f in level):
            raise TypeError(f"{where}: level {ell} must be a list of feature names")
        if len(set(level)) != len(level):
            raise ValueError(f"{where}: level {ell} repeats a feature: {level}")
    if value[0]:
        raise ValueError(f"{where}: the first level is the root [], got {value[0]}")
    for ell in range(1, len(value)):
        coarse, fine = value[ell - 1], value[ell]
        if not set(coarse) < set(fine):
            raise ValueError(
                f"{where} is not nested coarse to fine: level {ell - 1} {coarse} is not a strict "
                f"subset of level {ell} {fine}"
            )
    return value


def _object(value: Any, where: str) -> dict:
    if not isinstance(value, dict):
        raise TypeError(f"{where} must be a JSON object, got {type(value).__name__}")
    return value


def _simplex(rows: np.ndarray, where: str) -> None:
    """Every row finite, >= 0 and summing to 1 (within TOLERANCE)."""
    rows = np.atleast_2d(rows)
    if not np.isfinite(rows).all():
        raise ValueError(f"{where} must be finite (probabilities), got NaN or infinity")
    if rows.size and rows.min() < 0:
        raise ValueError(f"{where} must be >= 0 (probabilities), got {rows.min():g}")
    sums = rows.sum(axis=1)
    bad = np.flatnonzero(np.abs(sums - 1.0) > TOLERANCE)
    if bad.size:
        raise ValueError(
            f"{where} must sum to 1 (probabilities): row {int(bad[0])} sums to "
            f"{sums[bad[0]]:.17g}"
        )


def _check_theta(
    theta: np.ndarray, n: np.ndarray, above: np.ndarray, kappa: float, fit: str, where: str
) -> None:
    """θ̄ of each context is its posterior mean given its counts ``n`` and parent ``above``."""
    totals = n.sum(axis=1)
    if fit in _POINT_FITS:
        expected = (n + kappa * above) / (totals + kappa)[:, None]
        wrong = np.abs(theta - expected).max(axis=1) > TOLERANCE
    else:  # on the segment from the parent's θ̄ to n_c / N_c
        seen = totals > 0
        share = np.divide(n, totals[:, None], out=above.copy(), where=seen[:, None])
        d, t = share - above, theta - above
        dd = (d * d).sum(axis=1)
        s = np.divide((t * d).sum(axis=1), dd, out=np.zeros_like(dd), where=dd > 0)
        off = np.abs(t - s[:, None] * d).max(axis=1) > TOLERANCE
        wrong = off | (s < -TOLERANCE) | (s > 1 + TOLERANCE)
    if wrong.any():
        c = int(np.flatnonzero(wrong)[0])
        raise ValueError(
            f"{where}: θ of context {c} is not the posterior mean of its counts and parent "
            f"under fit={fit!r} and κ={kappa:.17g} (θ {theta[c].tolist()})"
        )


def _same_counts(level: SparseCounts, marginal: SparseCounts, where: str) -> None:
    """A level's counts are the finest level's summed onto its features."""
    same = level.keys.shape == marginal.keys.shape and np.array_equal(level.keys, marginal.keys)
    if same:
        scale = np.maximum(1.0, marginal.rows.sum(axis=1, keepdims=True))
        same = bool((np.abs(level.rows - marginal.rows) <= TOLERANCE * scale).all())
    if not same:
        raise ValueError(
            f"{where}: the counts are not the finest level's counts summed onto the level's "
            "features"
        )


def read_prior(cls: type, groups: Mapping[str, xr.Dataset], group: str = GROUP) -> Any:
    """Validate a prior's groups and rebuild it (``PooledPrior.from_groups``)."""
    if not isinstance(groups, Mapping):
        raise TypeError(f"groups must map group paths to Datasets, got {type(groups).__name__}")
    if not isinstance(group, str):
        raise TypeError(f"group must be a str, got {type(group).__name__}")
    key = "/" + group.strip("/")
    groups = {("/" + str(k).strip("/")): v for k, v in groups.items()}
    if key not in groups:
        raise ValueError(f"no group {key!r} holds a PooledPrior; groups: {sorted(groups)}")
    where = f"group {key!r}"
    root = groups[key]
    attrs = schema.check_attrs(
        root.attrs,
        {
            "format": schema.attr_str(choices=(FORMAT,)),
            "format_version": lambda value, at: schema.check_version(value, FORMAT_VERSION, at),
            "fit": schema.attr_str(choices=FITS),
            "chain": schema.attr_json(_chain),
            "provenance": schema.attr_json(_object),
        },
        where,
    )
    chain, fit = attrs["chain"], attrs["fit"]
    n_levels = len(chain) - 1
    below = {k[len(key) + 1 :] for k in groups if k.startswith(key + "/")}
    levels = {f"level_{ell}" for ell in range(1, n_levels + 1)}
    required = {f"{lv}/{part}" for lv in levels for part in ("counts", "theta")}
    unknown = sorted(below - required - levels)
    if unknown:
        raise ValueError(f"{where}: group(s) {unknown} are not allowed below it ({n_levels} "
                         f"levels, chain {chain})")  # fmt: skip
    missing = sorted(required - below)
    if missing:
        raise ValueError(
            f"{where}: group(s) {[f'{key}/{m}' for m in missing]} are missing (the chain "
            f"{chain} has {n_levels} levels, each with its counts and theta)"
        )
    for lv in sorted(levels & below):  # the parents of counts and theta hold nothing
        ds = groups[f"{key}/{lv}"]
        if ds.attrs or ds.variables:
            raise ValueError(f"group {key + '/' + lv!r} holds nothing but its two groups")
    spec = {
        "kappa": schema.Var(("level",), "f"),
        "m": schema.Var(("action",), "f"),
        "action": schema.Var(("action",), LABEL_KINDS, itemsize=None),
        "level": schema.Var(("level",), "i"),
    }
    v = schema.check_variables(root, spec, where)
    level = v["level"].values.tolist()
    if level != list(range(1, n_levels + 1)):
        raise ValueError(f"{where}: the levels must be 1..{n_levels} (the chain's), got {level}")
    kappa = v["kappa"].values
    if not (np.isfinite(kappa).all() and (kappa > 0).all()):
        raise ValueError(
            f"{where}, variable 'kappa': κ must be finite and > 0, got {kappa.tolist()}"
        )
    actions = read_labels(v["action"], f"{where}, coord 'action'")
    m = v["m"].values
    _simplex(m, f"{where}, variable 'm'")

    def part(ell: int, name: str) -> tuple[xr.Dataset, str]:
        path = f"{key}/level_{ell}/{name}"
        return groups[path], f"group {path!r}"

    counts = [
        read_sparse(*part(ell, "counts"), attrs={}, names=chain[ell], task=False)
        for ell in range(1, n_levels + 1)
    ]
    finest = counts[-1]
    labels = {f: finest.coords[f] for f in chain[-1]}
    thetas: list[SparseCounts] = []
    for ell, c in enumerate(counts, start=1):
        cw = part(ell, "counts")[1]
        for f in chain[ell]:
            if c.coords[f] != labels[f]:
                raise ValueError(
                    f"{cw}: the labels of {f!r} are not the finest level's {labels[f]}"
                )
        if c.coords["action"] != actions:
            raise ValueError(f"{cw}: the actions are not those of 'm' ({actions})")
        removed = [f for f in chain[-1] if f not in chain[ell]]
        if removed:
            _same_counts(c, finest.sum(removed).transpose(*chain[ell]), cw)
        ds, tw = part(ell, "theta")
        theta = read_sparse(ds, tw, attrs={}, names=chain[ell], task=False)
        if theta.coords != c.coords or not np.array_equal(theta.keys, c.keys):
            raise ValueError(f"{tw}: θ is not over the contexts and labels of the counts")
        _simplex(theta.rows, f"{tw}, variable 'rows'")
        if ell == 1:
            parent = np.repeat(np.asarray(m, np.float64)[None, :], c.n_observed, axis=0)
        else:
            codes = c.codes()[:, [chain[ell].index(f) for f in chain[ell - 1]]]
            parent = thetas[-1].lookup(codes)
            if (parent.sum(axis=1) == 0).any():
                raise ValueError(f"{cw}: a context has no parent among level {ell - 1}'s")
        _check_theta(theta.rows, c.rows, parent, float(kappa[ell - 1]), fit, tw)
        thetas.append(theta)
    return cls(
        chain, counts, [t.rows for t in thetas], kappa, m, fit, attrs=attrs["provenance"]
    )
