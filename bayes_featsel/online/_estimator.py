"""scikit-learn's estimator conventions, without depending on scikit-learn.

:class:`ParamsMixin` is what ``sklearn.base.BaseEstimator`` gives an estimator (parameters
read from the ``__init__`` signature, ``get_params`` / ``set_params``, a repr of the changed
ones); :class:`SelectorMixin` is ``sklearn.feature_selection.SelectorMixin``: a selector
writes only ``_get_support_mask`` (and has ``feature_names_in_``), and ``get_support``,
``transform`` and ``get_feature_names_out`` come from the mixin.  ``__sklearn_is_fitted__``
answers :func:`check_is_fitted`, as it answers scikit-learn's.
"""

from __future__ import annotations

import inspect
from typing import Any

import numpy as np
import xarray as xr

from bayes_featsel._validate import check_observations, feature_names

__all__ = ["NotFittedError", "ParamsMixin", "SelectorMixin", "check_is_fitted"]


class NotFittedError(ValueError, AttributeError):
    """The selector has seen no task yet (as scikit-learn's ``NotFittedError``)."""


def check_is_fitted(estimator: Any, what: str) -> None:
    """Raise :class:`NotFittedError` for ``what`` unless ``estimator`` is fitted.

    Parameters
    ----------
    estimator : object
        Answers ``__sklearn_is_fitted__()``.
    what : str
        The method or attribute asked for, which the message names.
    """
    if not estimator.__sklearn_is_fitted__():
        raise NotFittedError(
            f"{what}: this {type(estimator).__name__} has seen no task yet; call partial_fit first"
        )


class ParamsMixin:
    """Constructor parameters read from the ``__init__`` signature (scikit-learn convention).

    ``__init__`` stores each parameter as given under its own name, and validates nothing;
    a new parameter is one more argument of ``__init__``, with no list to keep.
    """

    @classmethod
    def _get_param_names(cls) -> list[str]:
        """The parameters of ``__init__``, in the order of its signature."""
        params = inspect.signature(cls.__init__).parameters.values()
        names = []
        for p in params:
            if p.name == "self":
                continue
            if p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
                raise RuntimeError(
                    f"{cls.__name__}.__init__ takes *{p.name}: an estimator's parameters "
                    "are explicit (scikit-learn convention)"
                )
            names.append(p.name)
        return names

    @classmethod
    def _param_defaults(cls) -> dict[str, Any]:
        params = inspect.signature(cls.__init__).parameters
        return {name: params[name].default for name in cls._get_param_names()}

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        """The constructor parameters (scikit-learn convention).

        Parameters
        ----------
        deep : bool, default True
            Accepted for scikit-learn's signature (no parameter is an estimator here).

        Returns
        -------
        dict
            Parameter name → value, in the order of the ``__init__`` signature.
        """
        return {name: getattr(self, name) for name in self._get_param_names()}

    def set_params(self, **params: Any) -> Any:
        """Set constructor parameters; they are validated when next used (``partial_fit``).

        Parameters
        ----------
        **params
            Parameter name → new value.

        Returns
        -------
        self
        """
        names = self._get_param_names()
        unknown = sorted(set(params) - set(names))
        if unknown:
            raise ValueError(f"unknown parameter(s) {unknown}; parameters are {names}")
        for name, value in params.items():
            setattr(self, name, value)
        return self

    def __repr__(self) -> str:
        defaults = self._param_defaults()
        changed = []
        for k, v in self.get_params().items():
            d = defaults[k]
            same = v is d or (
                type(v) is type(d) and not isinstance(v, np.ndarray | xr.DataArray) and v == d
            )
            if not same:
                changed.append(f"{k}={v!r}")
        return f"{type(self).__name__}({', '.join(changed)})"


class SelectorMixin:
    """``get_support``, ``transform`` and ``get_feature_names_out`` from ``_get_support_mask``.

    A subclass writes ``_get_support_mask()`` (the bool mask over ``feature_names_in_``)
    and ``__sklearn_is_fitted__()``.
    """

    def _get_support_mask(self) -> np.ndarray:  # pragma: no cover - the subclass's
        raise NotImplementedError

    def get_support(self, indices: bool = False) -> np.ndarray:
        """The selected features as a bool mask over ``feature_names_in_``, or indices.

        Parameters
        ----------
        indices : bool, default False
            Return the int positions of the selected features instead of a mask.

        Returns
        -------
        np.ndarray
        """
        check_is_fitted(self, "get_support")
        if not isinstance(indices, bool | np.bool_):
            raise TypeError(f"indices must be a bool, got {type(indices).__name__}")
        mask = np.array(self._get_support_mask(), dtype=bool)  # a copy
        return np.flatnonzero(mask) if indices else mask

    def get_feature_names_out(self, input_features: Any = None) -> np.ndarray:
        """The names of the selected features, in the order of ``feature_names_in_``.

        Parameters
        ----------
        input_features : array_like, optional
            Must equal ``feature_names_in_`` when given (scikit-learn convention).

        Returns
        -------
        np.ndarray
            object array of the selected feature names.
        """
        check_is_fitted(self, "get_feature_names_out")
        names = np.asarray(self.feature_names_in_, dtype=object)
        if input_features is not None:
            given = list(np.asarray(input_features, dtype=object).tolist())
            if given != names.tolist():
                raise ValueError(
                    f"input_features {given} are not the features seen in partial_fit "
                    f"{names.tolist()}"
                )
        return names[self.get_support()]

    def transform(self, observations: xr.DataArray) -> xr.DataArray:
        """Keep the selected features' columns of an observations array.

        Parameters
        ----------
        observations : xr.DataArray
            (``state``, ``feature``) integer codes over the features seen in ``partial_fit``,
            in their order (``feature_names_in_``), value labels in ``attrs["values"]``.

        Returns
        -------
        xr.DataArray
            (``state``, ``feature``) over the selected features only, in the same order;
            ``attrs["values"]`` holds their labels only, other attrs are kept.
        """
        check_is_fitted(self, "transform")
        mask = self.get_support()
        observations = check_observations(observations)
        names = feature_names(observations)
        expected = np.asarray(self.feature_names_in_, dtype=object).tolist()
        if names != expected:
            raise ValueError(
                f"observations: features {names} are not the features seen in partial_fit "
                f"{expected} (in that order)"
            )
        out = observations.isel(feature=np.flatnonzero(mask))
        out.attrs = dict(observations.attrs)
        values = observations.attrs.get("values")
        if values is not None:
            kept = [f for f, k in zip(names, mask, strict=True) if k]
            out.attrs["values"] = {f: values[f] for f in kept if f in values}
        return out
