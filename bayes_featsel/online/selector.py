r"""Online feature selection (paper Algorithm 3, lines 6–8) as a scikit-learn-shaped selector.

:class:`OnlineFeatureSelector` holds the full count tensor θ_full (the Dirichlet counts α over
every feature of φ_full), adds one task's optimal-action mask per :meth:`partial_fit` call
(Eq. 1–2), re-selects the features φ^t by any rule of
:func:`~bayes_featsel.select_features` (default: Algorithm 2 with the paper's
ω = mean Δ_f on the plug-in entropy), and gives the marginalised prior θ^t of the next task
(:meth:`~OnlineFeatureSelector.prior_table`).  It knows nothing of RL: it takes observations
and optimal masks, whatever produced them.  The loop that learns each task with the prior
of the one before (Algorithm 3, line 5) is :func:`bayes_featsel.run_online`.

It is shaped as scikit-learn's selectors are: its parameters come from the ``__init__``
signature (``get_params`` / ``set_params``), and ``get_support``, ``transform`` and
``get_feature_names_out`` from its support mask (the estimator mixins).
The history's rows are built in :mod:`bayes_featsel.online.history`.

With ``rule="bayes"`` it selects by the task-level predictive of the per-task counts it
keeps (``task_counts_``, one task per :meth:`~OnlineFeatureSelector.partial_fit` call, over
observed contexts), from the second task on; after the first task, which has no other task
to predict it, by the state-level fNML (:func:`bayes_featsel.selection.rules.bayes_criterion`).

The selector's whole state (counts, history, parameters and random state) saves to one
netCDF file (:meth:`~OnlineFeatureSelector.save`), encoded in memory and written
atomically through :mod:`bayes_featsel.io`, behind a header with its SHA-256; loading it
verifies the checksum first and validates every group, variable and attribute as user
input (:meth:`~OnlineFeatureSelector.from_groups`); both live in
:mod:`bayes_featsel.online.checkpoint`.
"""

from __future__ import annotations

from collections.abc import Hashable, Iterable, Mapping, Sequence
from typing import Any

import numpy as np
import xarray as xr

from bayes_featsel import io
from bayes_featsel._checks import check_choice, check_seed
from bayes_featsel._validate import check_features, check_prior, feature_dims
from bayes_featsel.counts._count import (
    count_actions,
    count_checked,
    empty_counts,
    keep,
    labels_of,
)
from bayes_featsel.counts._sparse import SparseCounts
from bayes_featsel.counts._table import MODELS, ContextTable, as_table, check_prior_use
from bayes_featsel.online import checkpoint as online_io
from bayes_featsel.online._estimator import (
    NotFittedError,
    ParamsMixin,
    SelectorMixin,
    check_is_fitted,
)
from bayes_featsel.online.checkpoint import GROUP
from bayes_featsel.online.history import (
    NO_CRITERION,
    Criterion,
    append_row,
    history_row,
    n_configurations,
)
from bayes_featsel.pooled.model import PooledPrior
from bayes_featsel.pooled.model import pooled_prior as fit_pooled
from bayes_featsel.priors import action_labels, check_theta_prior, prior_table, state_theta
from bayes_featsel.selection.importance import feature_importance
from bayes_featsel.selection.methods import default_prior
from bayes_featsel.selection.select import apply_rule, resolve_rule

__all__ = ["NotFittedError", "OnlineFeatureSelector", "n_configurations"]


class OnlineFeatureSelector(ParamsMixin, SelectorMixin):
    r"""Select observation features online from many tasks' policies (Algorithm 3).

    Parameters are stored as given and validated in :meth:`partial_fit` (scikit-learn
    convention); everything learned ends in ``_``.  As scikit-learn's selectors,
    ``get_params`` / ``set_params`` read the parameters from the ``__init__`` signature
    (``ParamsMixin``), and ``get_support(indices=False)``, ``transform(observations)`` and
    ``get_feature_names_out()`` work from the support mask (``SelectorMixin``);
    ``__sklearn_is_fitted__()`` is true after the first :meth:`partial_fit`.

    Parameters
    ----------
    rule : {"mean", "evidence", "bayes"} or float, default "mean"
        Selection rule of :func:`~bayes_featsel.select_features` (Algorithm 2,
        line 7): ``"mean"`` keeps Δ_f ≥ ω with the paper's ω = mean of the Δ_f; a float is
        ω itself; ``"evidence"`` keeps log BF_f > 0; ``"bayes"`` (threshold-free) is a
        subset search on ``task_counts_``: by the task-level predictive (leave one task out)
        from task 2 on, by the state-level fNML after task 1 (its score at the stop and
        inclusion probabilities are the history's ``criterion`` and ``inclusion``).
    method : {"plugin", "posterior", "evidence"}, optional
        How Δ_f is computed (default: plug-in Eq. 5, or the evidence for that rule).
    model : {"context", "joint"}, default "context"
        Posterior model for ``method="posterior"``.
    prior : float or array_like, optional
        Hyperprior α⁰ of the importance (none for the plug-in — giving one with it is a
        ``ValueError`` in :meth:`partial_fit` — 0.5 per cell otherwise).  A θ table, a count
        tensor or a fitted prior is a ``TypeError`` there.
    draws : int, default 0
        Posterior draws of Δ_f per task (``method="posterior"``): they give ``delta_sd``
        for the joint model; the selection itself never depends on them.
    hdi_prob : float, default 0.94
        Passed to :func:`~bayes_featsel.feature_importance`.
    base : float, default 2
        Logarithm base of Δ_f (bits by default).
    theta_prior : float, array_like or "pooled", default 0.0
        Hyperprior α⁰ added to the counts in the action prior θ of :meth:`prior_table`
        (θ_φ(a) ∝ α_φ(a) + α⁰(a); contexts with no mass get the normalised α⁰, uniform for
        a scalar).  ``"pooled"``: θ is the pooled prior of :meth:`pooled_prior` instead,
        which pools all the features under the selected set (uniform before any task).
        Checked in :meth:`partial_fit` and :meth:`prior_table`: a θ table, a count tensor or
        a fitted prior is a ``TypeError``, another string or a bad α⁰ a ``ValueError``.
    seed : int, np.random.Generator or None
        Randomness of the posterior draws; the generator ``rng_`` is made from it on the
        first :meth:`partial_fit` and saved with the selector.

    Attributes
    ----------
    counts_ : xr.DataArray or SparseCounts
        θ_full: the counts α over every feature, dims ``(*features, "action")`` (Eq. 2
        summed over the tasks seen); a :class:`~bayes_featsel.SparseCounts` over the
        observed contexts when the dense tensor would pass :data:`DENSE_MAX_CELLS` cells
        (e.g. the factory's 26-feature 5×5 neighbourhood), with the same results.
    selected_ : list
        φ^t, the features kept after the last task, in the order of the counts' dims.
    support_ : np.ndarray
        bool mask of ``selected_`` over ``feature_names_in_``.
    scores_ : np.ndarray
        Δ_f of every feature after the last task.
    feature_names_in_ : np.ndarray
        The features of φ_full, in order.
    task_counts_ : SparseCounts or None
        The counts of each task over its observed contexts, dims ``("task", *features,
        "action")`` with tasks 1…t; they sum to ``counts_``.  Kept for every rule (a few
        rows per observed context and task, far below the dense ``counts_``), so that the
        task-level criterion can be asked of any run; None before the first task.
    n_tasks_ : int
        Tasks seen (t).
    history_ : xr.Dataset
        One row per task (dim ``task``, coords 1…t as in the paper) over ``feature``:
        ``selected`` (bool), ``delta`` (Δ_f), ``delta_sd`` (where the method gives one,
        NaN for tasks where it did not); per task ``omega`` (the threshold ω; 0 for the
        evidence rule), ``H_full`` (H(A|Φ_full), the fine log evidence for the evidence),
        ``n_configurations`` (∏ K_f over the kept features), ``storage_fraction``
        (that over ∏ K_f of all features: 256 / 4⁹·3 ≈ 0.033 % in the paper), and what
        ``rule="bayes"`` selected by: ``criterion`` (nats; the search's score at its stop:
        the mean leave-one-task-out log predictive of the selected set, or with one task its
        state-level fNML), ``criterion_se`` (its standard error over tasks, predictive
        only), ``criterion_name`` (``"predictive"``, ``"fnml"``; ``"none"``
        and NaN for the other rules) and per feature ``inclusion``, its search's posterior
        inclusion probabilities (NaN for the other rules).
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
        theta_prior: Any = 0.0,
        seed: int | np.random.Generator | None = None,
    ):
        self.rule = rule
        self.method = method
        self.model = model
        self.prior = prior
        self.draws = draws
        self.hdi_prob = hdi_prob
        self.base = base
        self.theta_prior = theta_prior
        self.seed = seed

    # ----------------------------------------------------------------- fitted state
    def __sklearn_is_fitted__(self) -> bool:
        """Whether at least one task has been seen (scikit-learn's ``check_is_fitted``)."""
        return hasattr(self, "counts_")

    @property
    def is_fitted(self) -> bool:
        """Whether at least one task has been seen."""
        return self.__sklearn_is_fitted__()

    def _get_support_mask(self) -> np.ndarray:
        return self.support_

    def _set_state(
        self,
        counts: xr.DataArray,
        history: xr.Dataset,
        rng: np.random.Generator,
        task_counts: SparseCounts | None,
    ) -> None:
        last = history.isel(task=-1)
        names = history["feature"].values.tolist()
        support = np.asarray(last["selected"].values, dtype=bool)
        self.counts_ = counts
        self.task_counts_ = task_counts
        self.rng_ = rng
        self.history_ = history
        self.feature_names_in_ = np.array(names, dtype=object)
        self.support_ = support
        self.selected_ = [f for f, s in zip(names, support, strict=True) if s]
        self.scores_ = np.asarray(last["delta"].values, dtype=np.float64)
        self.n_tasks_ = int(history.sizes["task"])

    # ----------------------------------------------------------------- learning
    def partial_fit(
        self,
        observations: xr.DataArray,
        optimal: xr.DataArray | np.ndarray,
        *,
        values: Mapping[Hashable, Sequence] | None = None,
    ) -> OnlineFeatureSelector:
        r"""Add one task's policy to θ_full and re-select the features (Algorithm 3, 6–8).

        Line 6: every action of the optimal set of every state adds +1 to
        :math:`\alpha_{\phi(s)}(a)` (Eq. 1, by :func:`~bayes_featsel.count_actions`);
        line 7: φ^t by :func:`~bayes_featsel.select_features` on θ_full^t (for
        ``rule="bayes"``, on the per-task counts ``task_counts_``, this task's added as task
        t); line 8 (the marginalised θ^t) is :meth:`prior_table`.  The first call creates
        the state.  Nothing changes when the call fails.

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
        method = self._check_params()
        options = {"model": self.model, "prior": self.prior, "base": self.base}
        check_seed(self.seed if self.seed is not None else 0, "seed")  # validates only
        fitted = self.is_fitted
        if not np.any(np.asarray(getattr(optimal, "values", optimal))):
            raise ValueError(
                "optimal: no action is optimal at any state of this task, so it adds nothing "
                "to θ_full (are all rows all False?)"
            )
        bayes = self.rule == "bayes"
        t = self.n_tasks_ + 1 if fitted else 1
        if fitted:
            counts = count_checked(observations, optimal, values=values, counts=self.counts_)
        else:
            counts = _first_counts(observations, optimal, values)
        if not isinstance(self.theta_prior, str):  # "pooled" (checked above) has no α⁰
            check_prior(self.theta_prior, counts, "theta_prior")
        task_counts = self._task_counts(observations, optimal, counts, t)
        table = (
            self._context_table().add_task(counts, task_counts, t)
            if fitted
            else as_table(counts, checked=True)
        )
        rng = self.rng_ if fitted else check_seed(self.seed, "seed")
        state = rng.bit_generator.state
        try:
            imp = feature_importance(
                table, method=method, draws=self.draws, hdi_prob=self.hdi_prob, seed=rng,
                **options,
            )  # fmt: skip
            given = task_counts if bayes else counts
            selection = apply_rule(imp, self.rule, counts=given, options=options)
            # rule="bayes" selected by a score: its verdict carries it (no second search)
            criterion = (
                Criterion(selection.criterion, selection.score, selection.score_se)
                if bayes
                else None
            )
        except BaseException:
            rng.bit_generator.state = state  # leave the stream where it was
            raise
        row = history_row(counts, imp, selection, self.rule, t, criterion or NO_CRITERION)
        history = append_row(self.history_, row) if fitted else row
        self._set_state(counts, history, rng, task_counts)
        self._table_of_counts = (counts, table)
        return self

    def _check_params(self) -> str:
        """Check the parameters that need no counts; return the importance method.

        The rule and method (:func:`~bayes_featsel.selection.select.resolve_rule`), the model, the
        kind of ``theta_prior`` (:func:`_check_theta_prior`) and of ``prior``, and that the
        method uses a prior when one is given (the plug-in does not:
        :func:`~bayes_featsel.counts._table.check_prior_use`).
        """
        method = resolve_rule(self.rule, self.method)[1]
        check_choice(self.model, "model", MODELS)
        check_theta_prior(self.theta_prior)
        check_prior_use(self.prior, method, default=default_prior(method))
        return method

    def _task_counts(
        self, observations: xr.DataArray, optimal: Any, counts: xr.DataArray, t: int
    ) -> SparseCounts:
        """``task_counts_`` with this task's counts added as task ``t``."""
        if not self.is_fitted:  # the labels the counts resolved, so none is guessed twice
            labels = {f: labels_of(counts, f) for f in feature_dims(counts)}
            return count_actions(observations, optimal, values=labels, sparse=True, task=t)
        return count_actions(observations, optimal, counts=self.task_counts_, task=t)

    # ----------------------------------------------------------------- using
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
        check_is_fitted(self, "marginal_counts")
        return keep(self.counts_, self.selected_ if features is None else list(features))

    def prior_table(
        self,
        observations: xr.DataArray,
        *,
        features: Iterable[Hashable] | None = None,
        actions: int | Sequence | None = None,
    ) -> np.ndarray:
        r"""The action prior θ^t_φ(s) of every state of the next task (Algorithm 3, line 8).

        θ^t is θ_full marginalised over the features not in φ^t, with ``theta_prior``
        added: ``bfs.prior_table(keep(counts_, selected_), observations,
        prior=theta_prior)``.  Before any task (θ^0, Algorithm 3 lines 2–3) every row is
        the normalised ``theta_prior`` (uniform for a scalar), over ``actions``.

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
        pooled = check_theta_prior(self.theta_prior)
        alpha0 = 0.0 if pooled else self.theta_prior
        if not self.is_fitted:
            if actions is None:
                raise ValueError(
                    "actions: before the first task the selector knows no actions; pass "
                    "actions= (their number or labels) for the uniform prior θ^0"
                )
            if features is not None and list(features):
                raise NotFittedError("features: no counts yet to keep features of")
            empty = empty_counts({}, action_labels(actions))
            check_prior(alpha0, empty, "theta_prior")
            return prior_table(empty, observations, prior=alpha0)
        if actions is not None:
            labels = labels_of(self.counts_, "action")
            given = action_labels(actions)
            if len(given) != len(labels) or (
                not isinstance(actions, int | np.integer) and given != labels
            ):
                raise ValueError(f"actions {given} differ from the counts' actions {labels}")
        if pooled:
            return self.pooled_prior(features).table(observations)
        check_prior(alpha0, self.counts_, "theta_prior")
        kept = self.selected_ if features is None else check_features(self.counts_, features)
        return state_theta(self._context_table().keep(kept), observations, alpha0)

    def table(self, observations: xr.DataArray) -> np.ndarray:
        """θ^t of every state (:meth:`prior_table`): the method of a fitted prior.

        A fitted selector is then a θ source as a :class:`~bayes_featsel.PooledPrior` is:
        ``bfs.prior_table(selector, observations)`` returns this table.

        Parameters
        ----------
        observations : xr.DataArray
            (``state``, ``feature``) codes of the states, holding the selected features.

        Returns
        -------
        np.ndarray
            float ``(n_states, n_actions)``, rows summing to 1.
        """
        check_is_fitted(self, "table")
        return self.prior_table(observations)

    def _context_table(self) -> ContextTable:
        """The table of ``counts_`` (validated when counted or loaded), once per state."""
        cached = getattr(self, "_table_of_counts", (None, None))
        if cached[0] is not self.counts_:
            cached = self._table_of_counts = (self.counts_, as_table(self.counts_, checked=True))
        return cached[1]

    def pooled_prior(self, features: Iterable[Hashable] | None = None) -> PooledPrior:
        r"""The pooled action prior of ``theta_prior="pooled"``: all features under φ^t.

        :func:`~bayes_featsel.pooled_prior` over the chain ``[[], φ^t, φ_full]`` (``[[],
        φ_full]`` when φ^t is empty or everything): a context of all the features that the
        tasks so far saw rarely falls back towards its context of the selected features.
        κ is fitted by the leave-one-task-out predictive once two tasks' counts are kept
        (``task_counts_``), else by empirical Bayes.  Cached until the next task.

        Parameters
        ----------
        features : list of str, optional
            The coarser set instead of ``selected_`` (all of ``feature_names_in_`` gives
            the two-level chain).

        Returns
        -------
        PooledPrior
        """
        check_is_fitted(self, "pooled_prior")
        every = self.feature_names_in_.tolist()
        coarse = list(self.selected_ if features is None else features)
        unknown = [f for f in coarse if f not in every]
        if unknown:
            raise ValueError(f"features {unknown} are not features of the selector ({every})")
        coarse = [f for f in every if f in set(coarse)]
        chain = [[], every] if coarse in ([], every) else [[], coarse, every]
        key = (self.n_tasks_, tuple(map(str, coarse)))
        cached = getattr(self, "_pooled_cache", None)
        if cached is not None and cached[0] == key:
            return cached[1]
        tasks = self.task_counts_
        if tasks is not None and tasks.sizes["task"] >= 2:
            fitted = fit_pooled(tasks, chain=chain, fit="predictive")
        else:
            fitted = fit_pooled(self.counts_, chain=chain, fit="empirical_bayes")
        self._pooled_cache = (key, fitted)
        return fitted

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
        return online_io.to_groups(self, group)

    @classmethod
    def from_groups(
        cls, groups: Mapping[str, xr.Dataset], group: str = GROUP, *, version: int | None = None
    ) -> OnlineFeatureSelector:
        """Rebuild a selector from :meth:`to_groups`, validating everything as user input.

        Checked: the group's attributes (an allow-list: ``format``, ``format_version`` the
        integer ``FORMAT_VERSION`` of :mod:`bayes_featsel.online.checkpoint`, ``params``
        every constructor parameter and of its type, ``n_tasks``, ``rng_state`` exactly the
        state numpy expects); the groups below it (``counts``, ``history`` and the per-task
        counts ``task_counts`` once fitted, none before; nothing else); the counts (dims
        ``(*features, "action")``, float64, finite, >= 0, unique value labels,
        ``n_policies`` = ``n_tasks``); the history (its variables, dims, dtypes and
        attributes; tasks 1..n_tasks; the counts' features; finite values;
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
            The file's format version, which must be ``FORMAT_VERSION`` (default: the
            group's own, checked against ``FORMAT_VERSION``).

        Returns
        -------
        OnlineFeatureSelector

        Raises
        ------
        ValueError, TypeError
            What fails a check (:meth:`load` turns them into an
            :class:`~bayes_featsel.io.InvalidFileError` naming the file).
        """
        return online_io.read_selector(cls, groups, group, version)

    def save(self, path: io.PathLike) -> Any:
        """Save the whole state to one file, atomically (encoded in memory, then renamed).

        The file holds the counts θ_full (labels as coords), ``history_``, the constructor
        parameters (JSON) and the state of ``rng_`` (JSON, PCG64's 128-bit integers do not
        fit netCDF integers): group ``selector`` holds the parameters and the rng state as
        attributes, ``selector/counts`` the counts, ``selector/history`` the history (e.g.
        ``xr.open_dataset(path, group="selector/counts", engine="h5netcdf")``).  It is a
        checked file of format ``bayes_featsel.OnlineFeatureSelector``, version 3: a
        512-byte header with the SHA-256 of the rest comes first (:mod:`bayes_featsel.io`);
        ``selector/task_counts`` holds ``task_counts_`` (:mod:`bayes_featsel.online.checkpoint`).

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
        return online_io.save(self, path)

    @classmethod
    def load(cls, path: io.PathLike) -> OnlineFeatureSelector:
        """Load a selector saved by :meth:`save` (or the one in a run checkpoint).

        The header's checksum is verified before the file is parsed, and every group,
        variable and attribute is validated (:meth:`from_groups`).  Only the current
        format version is read (``docs/file_format.md``); a file of another version is an
        :class:`~bayes_featsel.io.InvalidFileError` naming the version found and the one read.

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
        return online_io.load(cls, path)


#: Most cells (∏K_f · |A|) for which ``counts_`` is a dense tensor; past it the selector
#: keeps its counts over the observed contexts only (:class:`~bayes_featsel.SparseCounts`).
#: The factory's φ4 (4⁹·3·6 ≈ 4.7 M cells) stays dense; its 5×5 neighbourhood is sparse.
DENSE_MAX_CELLS = 2**24


def _first_counts(observations: xr.DataArray, optimal: Any, values: Any) -> Any:
    """The first task's counts: dense up to :data:`DENSE_MAX_CELLS` cells, else sparse."""
    sparse = count_actions(observations, optimal, values=values, sparse=True)
    if sparse.n_contexts * sparse.sizes["action"] > DENSE_MAX_CELLS:
        return sparse
    # the dense path as before (bit for bit), with the labels the sparse count resolved
    labels = {f: sparse.coords[f] for f in sparse.features}
    return count_actions(observations, optimal, values=labels)
