r"""Online feature selection (paper Algorithm 3, lines 6–8) as a scikit-learn-shaped selector.

:class:`OnlineFeatureSelector` holds the full count tensor θ_full (the Dirichlet counts α over
every feature of φ_full), adds one task's optimal-action mask per :meth:`partial_fit` call
(Eq. 1–2), re-selects the features φ^t by any rule of
:func:`~bayes_featsel.selection.select_features` (default: Algorithm 2 with the paper's
ω = mean Δ_f on the plug-in entropy), and gives the marginalised prior θ^t of the next task
(:meth:`~OnlineFeatureSelector.prior_table`).  It knows nothing of RL: it takes observations
and optimal masks, whatever produced them.  The loop that learns each task with the prior
of the one before (Algorithm 3, line 5) is :func:`bayes_featsel.online_loop.run_online`.

The selector's whole state (counts, history, parameters and random state) saves to one
netCDF file (:meth:`~OnlineFeatureSelector.save`), encoded in memory and written
atomically through :mod:`bayes_featsel.io`, behind a header with its SHA-256; loading it
verifies the checksum first and validates every group, variable and attribute as user
input (:meth:`~OnlineFeatureSelector.from_groups`).
"""

from __future__ import annotations

import json
import math
import warnings
from collections.abc import Hashable, Iterable, Mapping, Sequence
from typing import Any

import numpy as np
import xarray as xr

from bayes_featsel import io
from bayes_featsel._checks import check_choice, check_int, check_seed
from bayes_featsel._shared import MODELS
from bayes_featsel._validate import check_counts, feature_dims
from bayes_featsel.counts import count_actions, empty_counts, keep, prior_table
from bayes_featsel.selection import (
    feature_importance,
    resolve_rule,
    select_from_importance,
)

__all__ = ["NotFittedError", "OnlineFeatureSelector", "n_configurations"]

#: ``format`` attribute of a saved selector's group (and the format of a selector file).
FORMAT = "bayes_featsel.OnlineFeatureSelector"
#: Version written: 2, a checked file (the 512-byte header with the payload's SHA-256,
#: :mod:`bayes_featsel.io`) that may hold the optional groups of :data:`OPTIONAL_GROUPS`.
FORMAT_VERSION = 2
#: Versions read: 1 (no header; read with a :class:`~bayes_featsel.io.FormatWarning`) and 2.
READ_VERSIONS = (1, 2)
#: Formats of the files that hold a selector group: a selector file and a run checkpoint.
CONTAINERS = (FORMAT, "bayes_featsel.run_online")
#: Group of a netCDF file that holds a selector (its counts and history below it).
GROUP = "selector"

_PARAMS = ("rule", "method", "model", "prior", "draws", "hdi_prob", "base", "table_prior", "seed")


class NotFittedError(ValueError, AttributeError):
    """The selector has seen no task yet (as scikit-learn's ``NotFittedError``)."""


def n_configurations(
    counts: xr.DataArray, features: Hashable | Iterable[Hashable] | None = None
) -> int:
    r"""Number of observation configurations ∏_f K_f of a feature set (the paper's storage).

    Parameters
    ----------
    counts : xr.DataArray
        Count tensor α; K_f is the length of its dim ``f``.
    features : str or list of str, optional
        The kept features (default: every feature dim of ``counts``).  No feature gives 1
        (one context).

    Returns
    -------
    int
        :math:`\prod_{f} K_f`, e.g. 4⁹·3 = 786432 for the ten factory features and 4⁴ = 256
        for the four N/S/E/W neighbours (0.033 % of it, paper Section V-C).
    """
    if not isinstance(counts, xr.DataArray):
        raise TypeError(f"counts must be an xarray.DataArray, got {type(counts).__name__}")
    present = feature_dims(counts)
    if features is None:
        features = present
    elif isinstance(features, str) or not isinstance(features, Iterable):
        features = [features]
    features = list(features)
    unknown = [f for f in features if f not in present]
    if unknown:
        raise ValueError(f"features: unknown feature(s) {unknown}; counts has {present}")
    return math.prod(int(counts.sizes[f]) for f in features)



class OnlineFeatureSelector:
    r"""Select observation features online from many tasks' policies (Algorithm 3).

    Parameters are stored as given and validated in :meth:`partial_fit` (scikit-learn
    convention); everything learned ends in ``_``.

    Parameters
    ----------
    rule : {"mean", "evidence"} or float, default "mean"
        Selection rule of :func:`~bayes_featsel.selection.select_features` (Algorithm 2,
        line 7): ``"mean"`` keeps Δ_f ≥ ω with the paper's ω = mean of the Δ_f; a float is
        ω itself; ``"evidence"`` keeps log BF_f > 0.
    method : {"plugin", "posterior", "evidence"}, optional
        How Δ_f is computed (default: plug-in Eq. 5, or the evidence for that rule).
    model : {"context", "joint"}, default "context"
        Posterior model for ``method="posterior"``.
    prior : float or array_like, optional
        Hyperprior α⁰ of the importance (none for the plug-in, 0.5 per cell otherwise).
    draws : int, default 0
        Posterior draws of Δ_f per task (``method="posterior"``): they give ``delta_sd``
        for the joint model; the selection itself never depends on them.
    hdi_prob : float, default 0.94
        Passed to :func:`~bayes_featsel.selection.feature_importance`.
    base : float, default 2
        Logarithm base of Δ_f (bits by default).
    table_prior : float or array_like, default 0.0
        Hyperprior α⁰ added to the counts in the action prior θ of :meth:`prior_table`
        (θ_φ(a) ∝ α_φ(a) + α⁰(a); contexts with no mass get the normalised α⁰, uniform for
        a scalar).
    seed : int, np.random.Generator or None
        Randomness of the posterior draws; the generator ``rng_`` is made from it on the
        first :meth:`partial_fit` and saved with the selector.

    Attributes
    ----------
    counts_ : xr.DataArray
        θ_full: the counts α over every feature, dims ``(*features, "action")`` (Eq. 2
        summed over the tasks seen).
    selected_ : list
        φ^t, the features kept after the last task, in the order of the counts' dims.
    support_ : np.ndarray
        bool mask of ``selected_`` over ``feature_names_in_``.
    scores_ : np.ndarray
        Δ_f of every feature after the last task.
    feature_names_in_ : np.ndarray
        The features of φ_full, in order.
    n_tasks_ : int
        Tasks seen (t).
    history_ : xr.Dataset
        One row per task (dim ``task``, coords 1…t as in the paper) over ``feature``:
        ``selected`` (bool), ``delta`` (Δ_f), ``delta_sd`` (where the method gives one,
        NaN for tasks where it did not); per task ``omega`` (the threshold ω; 0 for the
        evidence rule), ``H_full`` (H(A|Φ_full), the fine log evidence for the evidence),
        ``n_configurations`` (∏ K_f over the kept features) and ``storage_fraction``
        (that over ∏ K_f of all features: 256 / 4⁹·3 ≈ 0.033 % in the paper).
    rng_ : np.random.Generator
        The generator of the posterior draws.

    Examples
    --------
    >>> import bayes_featsel as bfs
    >>> from bayes_featsel.datasets import synthetic_policy
    >>> sel = OnlineFeatureSelector()
    >>> for t in range(3):
    ...     obs, opt = synthetic_policy(500, relevant=["f0", "f1"], seed=t)
    ...     sel = sel.partial_fit(obs, opt)
    >>> sel.selected_
    ['f0', 'f1']
    """

    def __init__(
        self,
        rule: str | float = "mean",
        *,
        method: str | None = None,
        model: str = "context",
        prior: Any = None,
        draws: int = 0,
        hdi_prob: float = 0.94,
        base: float = 2,
        table_prior: Any = 0.0,
        seed: int | np.random.Generator | None = None,
    ):
        self.rule = rule
        self.method = method
        self.model = model
        self.prior = prior
        self.draws = draws
        self.hdi_prob = hdi_prob
        self.base = base
        self.table_prior = table_prior
        self.seed = seed

    # ----------------------------------------------------------------- parameters
    def get_params(self, deep: bool = True) -> dict[str, Any]:
        """The constructor parameters (scikit-learn convention)."""
        return {name: getattr(self, name) for name in _PARAMS}

    def set_params(self, **params: Any) -> OnlineFeatureSelector:
        """Set constructor parameters; they are validated at the next :meth:`partial_fit`."""
        unknown = sorted(set(params) - set(_PARAMS))
        if unknown:
            raise ValueError(f"unknown parameter(s) {unknown}; parameters are {list(_PARAMS)}")
        for name, value in params.items():
            setattr(self, name, value)
        return self

    def __repr__(self) -> str:
        defaults = OnlineFeatureSelector().get_params()
        changed = []
        for k, v in self.get_params().items():
            d = defaults[k]
            same = v is d or (
                type(v) is type(d) and not isinstance(v, np.ndarray | xr.DataArray) and v == d
            )
            if not same:
                changed.append(f"{k}={v!r}")
        return f"OnlineFeatureSelector({', '.join(changed)})"

    def _resolved_method(self) -> str:
        return resolve_rule(self.rule, self.method)[1]

    def _importance_options(self) -> dict[str, Any]:
        check_choice(self.model, "model", MODELS)
        return {"model": self.model, "prior": self.prior, "base": self.base}

    def _check_seed(self) -> None:
        check_seed(self.seed if self.seed is not None else 0, "seed")  # validates only

    # ----------------------------------------------------------------- learning
    @property
    def is_fitted(self) -> bool:
        """Whether at least one task has been seen."""
        return hasattr(self, "counts_")

    def _require_fitted(self, what: str) -> None:
        if not self.is_fitted:
            raise NotFittedError(
                f"{what}: this OnlineFeatureSelector has seen no task yet; call partial_fit first"
            )

    def partial_fit(
        self,
        observations: xr.DataArray,
        optimal: xr.DataArray | np.ndarray,
        *,
        values: Mapping[Hashable, Sequence] | None = None,
    ) -> OnlineFeatureSelector:
        r"""Add one task's policy to θ_full and re-select the features (Algorithm 3, 6–8).

        Line 6: every action of the optimal set of every state adds +1 to
        :math:`\alpha_{\phi(s)}(a)` (Eq. 1, by :func:`~bayes_featsel.counts.count_actions`);
        line 7: φ^t by :func:`~bayes_featsel.selection.select_features` on θ_full^t; line 8
        (the marginalised θ^t) is :meth:`prior_table`.  The first call creates the state.
        Nothing changes when the call fails.

        Parameters
        ----------
        observations : xr.DataArray
            (``state``, ``feature``) integer codes φ(s) of the task's states, with value
            labels in ``attrs["values"]``; the same features on every call.
        optimal : xr.DataArray or np.ndarray
            bool (``state``, ``action``): the arg-max set of π^t per state (all False at
            terminal or uncounted states).
        values : Mapping, optional
            Feature → value labels, as in ``count_actions`` (used on the first call; later
            calls use the labels of ``counts_``).

        Returns
        -------
        OnlineFeatureSelector
            ``self``.
        """
        method = self._resolved_method()
        options = self._importance_options()
        self._check_seed()
        fitted = self.is_fitted
        if not np.any(np.asarray(getattr(optimal, "values", optimal))):
            raise ValueError(
                "optimal: no action is optimal at any state of this task, so it adds nothing "
                "to θ_full (are all rows all False?)"
            )
        if fitted:
            counts = count_actions(observations, optimal, values=values, counts=self.counts_)
        else:
            counts = count_actions(observations, optimal, values=values)
        if fitted:
            rng = self.rng_
        else:
            seed = self.seed
            rng = check_seed(seed, "seed")
        state = rng.bit_generator.state
        try:
            imp = feature_importance(
                counts,
                method=method,
                draws=self.draws,
                hdi_prob=self.hdi_prob,
                seed=rng,
                **options,
            )
            selected = select_from_importance(imp, self.rule)  # Δ_f computed once
        except BaseException:
            rng.bit_generator.state = state  # leave the stream where it was
            raise
        t = self.n_tasks_ + 1 if fitted else 1
        row = self._history_row(counts, imp, selected, t)
        history = _append_row(self.history_, row) if fitted else row

        self.counts_ = counts
        self.rng_ = rng
        self._set_from_history(history)
        return self

    def _history_row(
        self, counts: xr.DataArray, imp: xr.Dataset, selected: list, t: int
    ) -> xr.Dataset:
        features = imp["feature"].values.tolist()
        delta = imp["delta"].values
        if self.rule == "mean":
            omega = float(delta.mean())
        elif self.rule == "evidence":
            omega = 0.0
        else:
            omega = float(self.rule)
        full = n_configurations(counts)
        kept = n_configurations(counts, selected)
        data: dict[str, Any] = {
            "selected": ("feature", np.array([f in selected for f in features], dtype=bool)),
            "delta": ("feature", delta.astype(np.float64)),
        }
        if "delta_sd" in imp:
            data["delta_sd"] = ("feature", imp["delta_sd"].values.astype(np.float64))
        data |= {
            "omega": ((), omega),
            "H_full": ((), float(imp.attrs["H_full"])),
            "n_configurations": ((), np.int64(kept)),
            "storage_fraction": ((), kept / full),
        }
        row = xr.Dataset(data, coords={"feature": features}).expand_dims(task=[t])
        for name in ("selected", "delta", "delta_sd", "omega", "H_full"):
            if name in row:
                row[name].attrs = dict(_VAR_ATTRS[name])
        row["delta"].attrs["units"] = imp.attrs["units"]
        row["n_configurations"].attrs = {
            "description": "observation configurations prod K_f over the kept features",
            "full": np.int64(full),
        }
        row["storage_fraction"].attrs = {
            "description": "n_configurations / prod K_f over all features"
        }
        row["task"].attrs = {"description": "task t = 1, 2, ... (Algorithm 3, line 4)"}
        row.attrs = {
            "rule": self.rule if isinstance(self.rule, str) else float(self.rule),
            "method": imp.attrs["method"],
            "model": imp.attrs["model"],
            "prior": imp.attrs["prior"],
            "units": imp.attrs["units"],
            "n_configurations_full": np.int64(full),
        }
        return row

    def _set_from_history(self, history: xr.Dataset) -> None:
        last = history.isel(task=-1)
        names = history["feature"].values.tolist()
        support = np.asarray(last["selected"].values, dtype=bool)
        self.history_ = history
        self.feature_names_in_ = np.array(names, dtype=object)
        self.support_ = support
        self.selected_ = [f for f, s in zip(names, support, strict=True) if s]
        self.scores_ = np.asarray(last["delta"].values, dtype=np.float64)
        self.n_tasks_ = int(history.sizes["task"])

    # ----------------------------------------------------------------- using
    def get_support(self, indices: bool = False) -> np.ndarray:
        """The selected features φ^t as a bool mask over ``feature_names_in_``, or indices.

        Parameters
        ----------
        indices : bool, default False
            Return the int positions of the selected features instead of a mask.

        Returns
        -------
        np.ndarray
        """
        self._require_fitted("get_support")
        if not isinstance(indices, bool | np.bool_):
            raise TypeError(f"indices must be a bool, got {type(indices).__name__}")
        return np.flatnonzero(self.support_) if indices else self.support_.copy()

    def marginal_counts(self, features: Iterable[Hashable] | None = None) -> xr.DataArray:
        """θ^t as counts: θ_full summed over the features not kept (Algorithm 3, line 8).

        Parameters
        ----------
        features : list of str, optional
            Features to keep (default ``selected_``).

        Returns
        -------
        xr.DataArray
            ``keep(counts_, features)``.
        """
        self._require_fitted("marginal_counts")
        return keep(self.counts_, self.selected_ if features is None else list(features))

    def prior_table(
        self,
        observations: xr.DataArray,
        *,
        features: Iterable[Hashable] | None = None,
        actions: int | Sequence | None = None,
    ) -> np.ndarray:
        r"""The action prior θ^t_φ(s) of every state of the next task (Algorithm 3, line 8).

        θ^t is θ_full marginalised over the features not in φ^t, with ``table_prior``
        added: ``bfs.prior_table(keep(counts_, selected_), observations,
        prior=table_prior)``.  Before any task (θ^0, Algorithm 3 lines 2–3) every row is
        the normalised ``table_prior`` (uniform for a scalar), over ``actions``.

        Parameters
        ----------
        observations : xr.DataArray
            (``state``, ``feature``) codes of the next task; it must hold the kept
            features (others are ignored).
        features : list of str, optional
            Keep these features instead of ``selected_`` (e.g. all of
            ``feature_names_in_`` for the full prior θ_full).
        actions : int or sequence, optional
            The actions (their number or labels): required before the first task; after
            it, checked against the counts.

        Returns
        -------
        np.ndarray
            float ``(n_states, n_actions)``, rows summing to 1, actions in the order of
            ``counts_.action``.
        """
        if not self.is_fitted:
            if actions is None:
                raise ValueError(
                    "actions: before the first task the selector knows no actions; pass "
                    "actions= (their number or labels) for the uniform prior θ^0"
                )
            if features is not None and list(features):
                raise NotFittedError("features: no counts yet to keep features of")
            return prior_table(
                empty_counts({}, _action_labels(actions)), observations, prior=self.table_prior
            )
        if actions is not None:
            labels = self.counts_["action"].values.tolist()
            given = _action_labels(actions)
            if len(given) != len(labels) or (
                not isinstance(actions, int | np.integer) and given != labels
            ):
                raise ValueError(f"actions {given} differ from the counts' actions {labels}")
        return prior_table(self.marginal_counts(features), observations, prior=self.table_prior)

    # ----------------------------------------------------------------- persistence
    def to_groups(self, group: str = GROUP) -> dict[str, xr.Dataset]:
        """The whole state as netCDF groups: ``group`` (parameters, rng), its counts, history.

        Parameters
        ----------
        group : str, default "selector"
            Group path of the selector in the file.

        Returns
        -------
        dict[str, xr.Dataset]
            For :func:`bayes_featsel.io.save_groups`: ``group`` (attributes ``format``,
            ``format_version``, ``params``, ``n_tasks``, ``rng_state``), ``group/counts``
            and ``group/history`` once fitted, and ``group/task_counts`` when the selector
            keeps per-task counts (``task_counts_``).
        """
        attrs: dict[str, Any] = {
            "format": FORMAT,
            "format_version": FORMAT_VERSION,
            "params": json.dumps(io.params_to_json(self.get_params())),
            "n_tasks": np.int64(self.n_tasks_ if self.is_fitted else 0),
        }
        if self.is_fitted:
            attrs["rng_state"] = io.generator_state(self.rng_)
        groups = {group: xr.Dataset(attrs=attrs)}
        if self.is_fitted:
            groups[f"{group}/counts"] = self.counts_.to_dataset(name="counts")
            groups[f"{group}/history"] = self.history_
            task_counts = getattr(self, "task_counts_", None)
            if task_counts is not None:
                groups[f"{group}/task_counts"] = task_counts.to_dataset(name="counts")
        return groups

    @classmethod
    def from_groups(
        cls,
        groups: Mapping[str, xr.Dataset],
        group: str = GROUP,
        *,
        version: int | None = None,
    ) -> OnlineFeatureSelector:
        """Rebuild a selector from :meth:`to_groups`, validating everything as user input.

        Checked: the group's attributes (an allow-list: ``format``, ``format_version`` an
        integer of ``READ_VERSIONS`` or equal to ``version``, ``params`` every constructor
        parameter and of its type, ``n_tasks``, ``rng_state`` exactly the state numpy
        expects); the groups below it (``counts`` and ``history`` once fitted, none before;
        from version 2 the optional groups of ``OPTIONAL_GROUPS``, such as per-task counts;
        nothing else); the counts (dims ``(*features, "action")``, float64, finite, >= 0,
        unique value labels, ``n_policies`` = ``n_tasks``); the history (its variables,
        dims, dtypes and attributes; tasks 1..n_tasks; the counts' features; finite values;
        ``n_configurations`` and ``storage_fraction`` consistent with the features
        selected).  The parameters are checked for their types only: as for any selector,
        their values are validated when they are used (:meth:`partial_fit`).

        Parameters
        ----------
        groups : Mapping[str, xr.Dataset]
            Group path → Dataset, as :meth:`to_groups` gives them or as
            :func:`bayes_featsel.io.load_checked` reads them (CF decoding off).
        group : str, default "selector"
            Group path of the selector.
        version : int, optional
            The file's format version, which the group's ``format_version`` must equal
            (default: any of ``READ_VERSIONS``).

        Returns
        -------
        OnlineFeatureSelector

        Raises
        ------
        ValueError, TypeError
            What fails a check (:meth:`load` turns them into an
            :class:`~bayes_featsel.io.InvalidFileError` naming the file).
        """
        return _read_selector(cls, groups, group, version)

    def save(self, path: io.PathLike) -> Any:
        """Save the whole state to one file, atomically (encoded in memory, then renamed).

        The file holds the counts θ_full (labels as coords), ``history_``, the constructor
        parameters (JSON) and the state of ``rng_`` (JSON, PCG64's 128-bit integers do not
        fit netCDF integers): group ``selector`` holds the parameters and the rng state as
        attributes, ``selector/counts`` the counts, ``selector/history`` the history (e.g.
        ``xr.open_dataset(path, group="selector/counts", engine="h5netcdf")``).  It is a
        checked file of format ``bayes_featsel.OnlineFeatureSelector``, version 2: a
        512-byte header with the SHA-256 of the rest comes first (:mod:`bayes_featsel.io`).

        Parameters
        ----------
        path : str or os.PathLike
            Destination (replaced as a whole).

        Returns
        -------
        pathlib.Path

        Raises
        ------
        OSError
            The write failed (e.g. a full disk); it names the file, which is left as it was.
        """
        return io.save_groups(
            path, self.to_groups(), format_name=FORMAT, format_version=FORMAT_VERSION
        )

    @classmethod
    def load(cls, path: io.PathLike) -> OnlineFeatureSelector:
        """Load a selector saved by :meth:`save` (or the one in a run checkpoint).

        The header's checksum is verified before the file is parsed, and every group,
        variable and attribute is validated (:meth:`from_groups`).  A format_version 1 file
        (no header) loads, validated, with a :class:`~bayes_featsel.io.FormatWarning`.

        Parameters
        ----------
        path : str or os.PathLike
            A file written by :meth:`save` or ``run_online(checkpoint=...)``.

        Returns
        -------
        OnlineFeatureSelector
            Equal state: counts, history, parameters, and ``rng_`` continuing the same
            stream.

        Raises
        ------
        bayes_featsel.io.InvalidFileError
            The file is corrupt, edited, or not a selector (a ``ValueError``; it names it).
        FileNotFoundError, OSError
            The file cannot be read.
        """
        path = io.check_path(path)
        checked = io.load_checked(path, {fmt: (FORMAT_VERSION,) for fmt in CONTAINERS})
        with io.invalid_file(path):
            if _container(checked) == FORMAT:
                _check_selector_file(checked.groups)
            selector = cls.from_groups(checked.groups, version=_version(checked))
        if checked.header is None:
            warn_legacy(path, stacklevel=2)
        return selector


_VAR_ATTRS: dict[str, dict[str, str]] = {
    "selected": {"description": "feature kept in phi^t after task t (Algorithm 3, line 7)"},
    "delta": {"description": "importance Delta_f = H(A|Phi-f) - H(A|Phi) (Algorithm 2)"},
    "delta_sd": {"description": "posterior sd of Delta_f"},
    "omega": {"description": "selection threshold omega"},
    "H_full": {"description": "H(A|Phi_full) (the fine log evidence for method='evidence')"},
}


def _action_labels(actions: Any) -> list:
    if isinstance(actions, bool):
        raise TypeError(f"actions must be a number of actions or labels, got {actions!r}")
    if isinstance(actions, int | np.integer):
        return list(range(check_int(actions, "actions", 1)))
    if isinstance(actions, str) or not isinstance(actions, Iterable):
        raise TypeError(f"actions must be a number of actions or labels, got {actions!r}")
    return list(actions)


def _append_row(history: xr.Dataset, row: xr.Dataset) -> xr.Dataset:
    """Concatenate a task's row to the history; a variable one side lacks is NaN there."""
    history, row = history.copy(), row.copy()
    for name in set(history.data_vars) ^ set(row.data_vars):
        side = row if name in history else history
        other = history if name in history else row
        template = other[name].isel(task=0, drop=True)
        filler = xr.full_like(template, np.nan, dtype=np.float64)
        side[name] = filler.expand_dims(task=side["task"].values)
    out = xr.concat([history, row], dim="task", data_vars="all", combine_attrs="override")
    out.attrs = dict(row.attrs)
    return out


# --------------------------------------------------------------------------- reading files
def warn_legacy(path: Any, stacklevel: int = 2) -> None:
    """Warn that ``path`` is a format_version 1 file (no checksum header)."""
    warnings.warn(
        f"{str(path)!r} is a format_version 1 file: it was validated, but it has no checksum, "
        "so a corrupted byte in it may go unnoticed; save it again to write format_version 2",
        io.FormatWarning,
        stacklevel=stacklevel + 1,
    )


def _container(checked: io.CheckedFile) -> str:
    """The format of the file that holds the selector (from its header, else its root)."""
    if checked.header is not None:
        return checked.header.format
    root = checked.groups.get("/")
    fmt = None if root is None else root.attrs.get("format")
    return fmt if fmt in CONTAINERS else FORMAT


def _version(checked: io.CheckedFile) -> int:
    return 1 if checked.header is None else checked.header.format_version


def _check_selector_file(groups: Mapping[str, xr.Dataset]) -> None:
    """A selector file holds an empty root group and the selector's groups, nothing else."""
    key = "/" + GROUP
    other = sorted(k for k in groups if k != "/" and k != key and not k.startswith(key + "/"))
    if other:
        raise ValueError(f"group(s) {other} are not allowed in a selector file")
    root = groups.get("/")
    if root is not None and (root.attrs or root.variables):
        raise ValueError(
            f"the root group of a selector file holds nothing; it has attributes "
            f"{sorted(root.attrs)} and variables {sorted(map(str, root.variables))}"
        )


def _is_real(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _real_or_list(value: Any) -> bool:
    if isinstance(value, list):
        return bool(value) and all(_is_real(v) for v in value)
    return _is_real(value)


def _tagged(value: Any, tag: str) -> bool:
    return isinstance(value, dict) and set(value) == {tag}


#: What each constructor parameter may be in a file (JSON types; tagged values are rebuilt
#: by io.params_from_json, which checks them).
_PARAM_TYPES: dict[str, tuple[str, Any]] = {
    "rule": ("a string or a number", lambda v: isinstance(v, str) or _is_real(v)),
    "method": ("null or a string", lambda v: v is None or isinstance(v, str)),
    "model": ("a string", lambda v: isinstance(v, str)),
    "prior": (
        "null, a number, a list of numbers or a DataArray",
        lambda v: v is None or _real_or_list(v) or _tagged(v, "__dataarray__"),
    ),
    "draws": ("an integer", lambda v: isinstance(v, int) and not isinstance(v, bool)),
    "hdi_prob": ("a number", _is_real),
    "base": ("a number", _is_real),
    "table_prior": (
        "a number, a list of numbers or a DataArray",
        lambda v: _real_or_list(v) or _tagged(v, "__dataarray__"),
    ),
    "seed": (
        "null, an integer or a generator",
        lambda v: v is None
        or (isinstance(v, int) and not isinstance(v, bool))
        or _tagged(v, "__generator__"),
    ),
}


def _params_record(record: Any, where: str) -> dict[str, Any]:
    """The constructor parameters from their JSON record: every one, each of its type."""
    if not isinstance(record, dict):
        raise TypeError(f"{where} must be a JSON object, got {type(record).__name__}")
    if set(record) != set(_PARAMS):
        raise ValueError(
            f"{where} must name exactly the parameters {list(_PARAMS)}; got {sorted(record)}"
        )
    for name, (kind, ok) in _PARAM_TYPES.items():
        if not ok(record[name]):
            raise TypeError(f"{where}: parameter {name!r} must be {kind}, got {record[name]!r}")
    return io.params_from_json(record)


def _history_prior(value: Any, where: str) -> Any:
    if value == "none" or _real_or_list(value):
        return value
    raise TypeError(f"{where} must be 'none', a number or a list of numbers, got {value!r}")


def _history_rule(value: Any, where: str) -> Any:
    value = io._scalar(value)
    if isinstance(value, str) or (_is_real(value) or isinstance(value, np.floating)):
        return value if isinstance(value, str) else float(value)
    raise TypeError(f"{where} must be a rule name or a number, got {value!r}")


def _label_kinds(var: xr.Variable, where: str) -> list:
    labels = var.values.tolist()
    if var.dtype.kind == "f" and not np.isfinite(var.values).all():
        raise ValueError(f"{where}: value labels must be finite")
    if len(set(labels)) != len(labels):
        raise ValueError(f"{where}: value labels repeat ({labels})")
    return labels


def _desc() -> dict[str, Any]:
    return {"description": io.attr_str()}


def _read_counts(ds: xr.Dataset, where: str, *, lead: tuple[str, ...] = ()) -> xr.DataArray:
    """A count tensor group (variable ``counts`` and its coords), validated as user input."""
    if "counts" not in ds.variables:
        raise ValueError(f"{where}: no variable 'counts'")
    dims = tuple(str(d) for d in ds.variables["counts"].dims)
    features = dims[len(lead) : -1]
    if dims[: len(lead)] != lead or not dims or dims[-1] != "action" or "action" in features:
        raise ValueError(
            f"{where}: counts must have dims ({', '.join(lead + ('*features',))}, 'action'), "
            f"got {dims}"
        )
    spec: dict[str, io.Var] = {
        "counts": io.Var(dims, "f", {"n_policies": io.attr_int(0)}),
        **{d: io.Var((d,), "Uiufb", itemsize=None) for d in dims},
    }
    if lead == ("task",):
        spec["task"] = io.Var(("task",), "i")
        spec["counts"] = io.Var(dims, "f", _desc())
    if ds.attrs:
        raise ValueError(f"{where}: attribute(s) {sorted(ds.attrs)} are not allowed")
    variables = io.check_variables(ds, spec, where)
    coords = {d: (d, _label_kinds(variables[d], f"{where}, coord {d!r}")) for d in dims}
    counts = variables["counts"]
    out = xr.DataArray(counts.values, dims=dims, coords=coords, attrs=dict(counts.attrs))
    out.coords["action"].attrs = dict(variables["action"].attrs)
    return check_counts(out, f"{where}, variable 'counts'")


def _read_history(ds: xr.Dataset, counts: xr.DataArray, n_tasks: int, where: str) -> xr.Dataset:
    """The history group, its values consistent with the counts and with ``n_tasks``."""
    desc = _desc()
    full = n_configurations(counts)
    spec = {
        "task": io.Var(("task",), "i", desc),
        "feature": io.Var(("feature",), "U", itemsize=None),
        "selected": io.Var(("task", "feature"), "b", desc, itemsize=None),
        "delta": io.Var(("task", "feature"), "f", {**desc, "units": io.attr_str(max_len=100)}),
        "delta_sd": io.Var(("task", "feature"), "f", desc, optional=True),
        "omega": io.Var(("task",), "f", desc),
        "H_full": io.Var(("task",), "f", desc),
        "n_configurations": io.Var(("task",), "i", {**desc, "full": io.attr_int(full, full)}),
        "storage_fraction": io.Var(("task",), "f", desc),
    }
    attrs = io.check_attrs(
        ds.attrs,
        {
            "rule": _history_rule,
            "method": io.attr_str(max_len=100),
            "model": io.attr_str(max_len=100),
            "prior": _history_prior,
            "units": io.attr_str(max_len=100),
            "n_configurations_full": io.attr_int(full, full),
        },
        where,
    )
    v = io.check_variables(ds, spec, where)
    tasks = v["task"].values
    if not np.array_equal(tasks, np.arange(1, n_tasks + 1)):
        raise ValueError(f"{where}: the tasks must be 1..{n_tasks}, got {tasks.tolist()}")
    names = feature_dims(counts)
    if v["feature"].values.tolist() != [str(f) for f in names]:
        raise ValueError(
            f"{where}: the features {v['feature'].values.tolist()} are not the counts' {names}"
        )
    for name in ("delta", "omega", "H_full", "storage_fraction"):
        if not np.isfinite(v[name].values).all():
            raise ValueError(f"{where}, variable {name!r}: values must be finite")
    if "delta_sd" in v:
        sd = v["delta_sd"].values
        if np.isinf(sd).any() or (sd < 0).any():
            raise ValueError(f"{where}, variable 'delta_sd': values must be >= 0 (or NaN)")
    if "units" in v["delta"].attrs and v["delta"].attrs["units"] != attrs["units"]:
        raise ValueError(f"{where}: the units of delta differ from the history's")
    sizes = np.array([counts.sizes[f] for f in names], dtype=object)
    expect = [math.prod(sizes[row].tolist()) for row in v["selected"].values]
    if v["n_configurations"].values.tolist() != expect:
        raise ValueError(f"{where}: n_configurations disagrees with the features selected")
    if not np.allclose(v["storage_fraction"].values, np.array(expect) / full, rtol=1e-12, atol=0):
        raise ValueError(f"{where}: storage_fraction disagrees with n_configurations")
    coords = {"task": v.pop("task"), "feature": v.pop("feature")}
    return xr.Dataset(v, coords=coords, attrs=attrs)


def _read_task_counts(
    ds: xr.Dataset, selector: OnlineFeatureSelector, where: str
) -> xr.DataArray:
    """Per-task counts (dims ``("task", *features, "action")``) as ``task_counts_``.

    Their feature and action labels are the counts' own, their tasks a strictly increasing
    subset of 1..n_tasks_, every value finite and >= 0; when every task is there, they sum
    to the counts.
    """
    per_task = _read_counts(ds, where, lead=("task",))
    counts = selector.counts_
    if per_task.dims[1:] != counts.dims or any(
        per_task[d].values.tolist() != counts[d].values.tolist() for d in counts.dims
    ):
        raise ValueError(f"{where}: its features and labels are not those of the counts")
    tasks = per_task["task"].values
    n = selector.n_tasks_
    if tasks.size and (tasks[0] < 1 or tasks[-1] > n or (np.diff(tasks) <= 0).any()):
        raise ValueError(f"{where}: the tasks must increase within 1..{n}, got {tasks.tolist()}")
    if tasks.size == n and not np.allclose(
        per_task.values.sum(axis=0), counts.values, rtol=1e-12, atol=0
    ):
        raise ValueError(f"{where}: the per-task counts do not sum to the counts")
    return per_task


#: Optional groups below the selector's group (format_version 2 and later), each read by
#: its validator into an attribute of the selector: a new kind of state is one function
#: and one line here, never free-form content.
OPTIONAL_GROUPS: dict[str, tuple[str, Any]] = {
    "task_counts": ("task_counts_", _read_task_counts),
}


def _read_selector(
    cls: type[OnlineFeatureSelector],
    groups: Mapping[str, xr.Dataset],
    group: str,
    version: int | None,
) -> OnlineFeatureSelector:
    """Validate a selector's groups and rebuild it (see ``from_groups`` for the checks)."""
    if not isinstance(groups, Mapping):
        raise TypeError(f"groups must map group paths to Datasets, got {type(groups).__name__}")
    if not isinstance(group, str):
        raise TypeError(f"group must be a str, got {type(group).__name__}")
    key = "/" + group.strip("/")
    groups = {("/" + str(k).strip("/")): v for k, v in groups.items()}
    if key not in groups:
        raise ValueError(f"no selector group {key!r} in the file; groups: {sorted(groups)}")
    known = READ_VERSIONS if version is None else (version,)
    where = f"group {key!r}"
    ds = groups[key]
    if ds.variables:
        raise ValueError(f"{where} holds no variables, got {sorted(map(str, ds.variables))}")
    attrs = io.check_attrs(
        ds.attrs,
        {
            "format": io.attr_str(choices=(FORMAT,)),
            "format_version": lambda value, at: io.check_version(value, known, at),
            "params": io.attr_json(_params_record),
            "n_tasks": io.attr_int(0),
            "rng_state": lambda value, at: io.generator_from_state(io._scalar(value)),
        },
        where,
        optional=("rng_state",),
    )
    n_tasks = int(attrs["n_tasks"])
    below = {k[len(key) + 1 :] for k in groups if k.startswith(key + "/")}
    optional = set(OPTIONAL_GROUPS) if attrs["format_version"] >= 2 else set()
    required = {"counts", "history"} if n_tasks else set()
    unknown = sorted(below - required - (optional if n_tasks else set()))
    if unknown:
        raise ValueError(f"{where}: group(s) {unknown} are not allowed below it")
    missing = sorted(required - below)
    if missing:
        raise ValueError(f"{where}: group(s) {missing} are missing (n_tasks={n_tasks})")
    if n_tasks and "rng_state" not in attrs:
        raise ValueError(f"{where}: attribute 'rng_state' is missing (n_tasks={n_tasks})")
    if not n_tasks and "rng_state" in attrs:
        raise ValueError(f"{where}: an unfitted selector has no 'rng_state'")
    selector = cls(**attrs["params"])
    if not n_tasks:
        return selector
    counts = _read_counts(groups[f"{key}/counts"], f"group {key + '/counts'!r}")
    if int(counts.attrs.get("n_policies", -1)) != n_tasks:
        raise ValueError(
            f"group {key + '/counts'!r}: n_policies {counts.attrs.get('n_policies')} is not "
            f"n_tasks {n_tasks}"
        )
    history = _read_history(
        groups[f"{key}/history"], counts, n_tasks, f"group {key + '/history'!r}"
    )
    selector.counts_ = counts
    selector.rng_ = attrs["rng_state"]
    selector._set_from_history(history)
    for name in sorted(below & optional):
        attribute, read = OPTIONAL_GROUPS[name]
        value = read(groups[f"{key}/{name}"], selector, f"group {key + '/' + name!r}")
        setattr(selector, attribute, value)
    return selector
