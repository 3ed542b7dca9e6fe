"""Fuzz of count tensors (issue 10, items 4 and 7): inputs that cannot mislead.

Every public function that reads counts is called on a random count tensor (1–4 feature dims,
any int/uint/float dtype, values that include 0, huge ones up to 1e308 and inf, NaN, negative
ones and subnormals; labels with duplicates, ``None``, bools, NaN and mixed kinds; integer
feature names, a missing ``feature`` coord; random priors, observations and feature subsets).
Each call must either return finite numbers that obey the bounds every entropy obeys, or raise
a ``ValueError``/``TypeError`` whose message names an argument.  An oracle written apart from
the library (:func:`faults`) says which inputs must be refused; one that was accepted is a
silent wrong result.

The generator draws its choices through a :class:`Chooser`, so the same code runs on a numpy
``Generator`` (:func:`probe`, the full-size run of ``benchmarks/fault_probe.py``) and under
hypothesis (``tests/test_faults_inputs.py``, which imports this module and shrinks failures).

    python benchmarks/_probe_inputs.py [--tensors 1000] [--seed 0]
"""

from __future__ import annotations

import argparse
import math
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import xarray as xr

import bayes_featsel as bfs

#: Argument names a refusal may name (one of them must appear in its message).
ARGUMENTS = (
    "counts",
    "prior",
    "observations",
    "features",
    "values",
    "actions",
    "optimal",
    "alpha",
    "draws",
    "task",
)
#: Dim names a feature may not use (DESIGN §2).
RESERVED = {"state", "feature", "action", "task", "chain", "draw", "hdi"}
BOUND = 2**53
DTYPES = (
    "int8", "int16", "int32", "int64", "uint8", "uint16", "uint32", "uint64",
    "float16", "float32", "float64",
)  # fmt: skip
#: Cell values of a float tensor: mostly small counts, and every kind of hostile value.
CLEAN_CELLS = (0.0, 0.0, 0.0, 1.0, 2.0, 3.0, 7.0, 20.0, 0.5, 0.25)
HOSTILE_CELLS = (
    1e200, 1e305, 1e308, 1.7e308, np.inf, -np.inf, np.nan, -1.0, -0.5,
    5e-324, 1e-310, 2.2e-308, 1e-300, 2.0**52, 2.0**53, 3e15,
)  # fmt: skip
PRIORS = (0.0, 5e-324, 1e-300, 1e-3, 0.5, 1.0, 1e10, 1e15, 1e300, 1e308, np.inf, np.nan, -1.0)


# ------------------------------------------------------------------------------ choosers


class Chooser:
    """The random choices of :func:`random_case`, from numpy or from hypothesis."""

    def pick(self, options: Sequence) -> Any:
        """One of ``options``."""
        raise NotImplementedError

    def integer(self, low: int, high: int) -> int:
        """An int in ``[low, high]``."""
        raise NotImplementedError

    def chance(self, p: float) -> bool:
        """True with probability ``p`` (hypothesis: either, shrinking to False)."""
        raise NotImplementedError

    def cells(self, options: Sequence[float], shape: tuple[int, ...]) -> np.ndarray:
        """A float64 array of ``shape`` whose cells are drawn from ``options``."""
        raise NotImplementedError

    def hostile(self) -> float:
        """A hostile float: one of :data:`HOSTILE_CELLS`, or any float64 at all."""
        raise NotImplementedError


class NumpyChooser(Chooser):
    """Choices from a ``numpy.random.Generator``."""

    def __init__(self, rng: np.random.Generator):
        self.rng = rng

    def pick(self, options: Sequence) -> Any:
        return options[int(self.rng.integers(len(options)))]

    def integer(self, low: int, high: int) -> int:
        return int(self.rng.integers(low, high + 1))

    def chance(self, p: float) -> bool:
        return bool(self.rng.random() < p)

    def cells(self, options: Sequence[float], shape: tuple[int, ...]) -> np.ndarray:
        return np.asarray(options, dtype=np.float64)[self.rng.integers(len(options), size=shape)]

    def hostile(self) -> float:
        if self.rng.random() < 0.8:
            return float(self.pick(HOSTILE_CELLS))
        # random bits: any float64, NaN payloads and subnormals included
        return float(self.rng.integers(0, 2**64, dtype=np.uint64, endpoint=False).view(np.float64))


# ------------------------------------------------------------------------------ cases


@dataclass
class Case:
    """One fuzzed input: a count tensor and what the functions that read it are given."""

    counts: xr.DataArray
    prior: Any = None  # None: each method's default
    observations: xr.DataArray | None = None
    keep: list = field(default_factory=list)
    draws: int = 0
    seed: int = 0


def _labels(ch: Chooser, n: int, kind: str) -> list | None:
    """Value labels of one dim: ``None`` (no coord) or a list, perhaps spoiled."""
    if kind == "none":
        return None
    if kind == "str":
        labels: list = [f"v{k}" for k in range(n)]
    elif kind == "int":
        labels = [k * 3 - 2 for k in range(n)]
    elif kind == "float":
        labels = [k + 0.5 for k in range(n)]
    else:  # numpy scalars count as numbers
        labels = [np.int64(k) for k in range(n)]
    if n and ch.chance(0.06):
        spoil = ch.pick(("dup", "equal", "none", "bool", "nan", "mixed", "nul"))
        j = ch.integer(0, n - 1)
        if spoil == "dup" and n >= 2:
            labels[(j + 1) % n] = labels[j]
        elif spoil == "equal" and n >= 2:
            labels[:2] = [0, 0.0] if kind != "str" else ["x", "x"]
        elif spoil == "none":
            labels[j] = None
        elif spoil == "bool":
            labels[j] = True
        elif spoil == "nan":
            labels[j] = float("nan")
        elif spoil == "mixed":
            labels[j] = str(labels[j]) if kind != "str" else j
        elif spoil == "nul" and n >= 2 and kind == "str":
            labels[:2] = ["a", "a\x00"]  # equal once stored by numpy
    return labels


def _array(values: np.ndarray, dims: list, coords: dict) -> xr.DataArray:
    """A DataArray that may carry what the library must refuse (duplicates, None, ints).

    A str dim gets an indexed coord (pandas takes duplicates and None), any other dim a plain
    coord: xarray indexes only dims named by a string.
    """
    out = xr.DataArray(values, dims=dims)
    for d, v in coords.items():
        if v is None:
            continue
        data = np.asarray(v, dtype=object) if _odd(v) else v
        if isinstance(d, str):
            out = out.assign_coords({d: data})
        else:
            out = out.assign_coords(xr.Coordinates({d: xr.Variable((d,), data)}, indexes={}))
    return out


def _odd(labels: list) -> bool:
    return (
        any(x is None or isinstance(x, bool) for x in labels)
        or len({isinstance(x, str) for x in labels}) > 1
    )


def _cast(values: np.ndarray, dtype: str, ch: Chooser) -> np.ndarray:
    """Cast float64 cells to ``dtype``; int dtypes get their extremes instead of inf/NaN."""
    kind = np.dtype(dtype).kind
    if kind == "f":
        with np.errstate(over="ignore", invalid="ignore"):
            return values.astype(dtype)
    info = np.iinfo(dtype)
    finite = np.where(np.isfinite(values), values, 0.0)
    out = np.clip(np.round(finite), max(info.min, -(2.0**62)), min(info.max, 2.0**62))
    out = out.astype(dtype)
    if out.size and ch.chance(0.3):  # the dtype's own extremes
        flat = out.reshape(-1)
        flat[ch.integer(0, flat.size - 1)] = ch.pick((info.max, info.min, info.max // 2))
    return out


def random_case(ch: Chooser) -> Case:
    """Draw one fuzzed :class:`Case`."""
    n_features = ch.integer(1, 4)
    sides = [ch.integer(1, 4 if n_features <= 2 else 3) for _ in range(n_features)]
    n_actions = ch.integer(1, 5)
    if ch.chance(0.03):
        sides[ch.integer(0, n_features - 1)] = 0
    if ch.chance(0.03):
        n_actions = 0
    n_tasks = ch.integer(1, 2) if ch.chance(0.1) else 0
    shape = (*([n_tasks] if n_tasks else []), *sides, n_actions)

    values = ch.cells(CLEAN_CELLS, shape)
    if values.size and ch.chance(0.4):
        flat = values.reshape(-1)
        for _ in range(ch.integer(1, 3)):
            flat[ch.integer(0, flat.size - 1)] = ch.hostile()
    values = _cast(values, ch.pick(DTYPES), ch)

    name_kind = ch.pick(("str", "str", "str", "int", "spoiled"))
    if name_kind == "str":
        names: list = [f"f{i}" for i in range(n_features)]
    elif name_kind == "int":
        names = list(range(n_features))
    else:
        names = [f"f{i}" for i in range(n_features)]
        names[ch.integer(0, n_features - 1)] = ch.pick(("state", 7, 1.5, "hdi"))
    dims = [*(["task"] if n_tasks else []), *names, "action"]
    coords = {}
    for d, n in zip(dims, shape, strict=True):
        kind = ch.pick(("none", "str", "str", "int", "float", "numpy"))
        coords[d] = _labels(ch, n, kind) if d != "task" else [f"t{k}" for k in range(n)]
    counts = _array(values, dims, coords)

    prior: Any = None
    if ch.chance(0.4):
        prior = ch.pick(PRIORS)
        if ch.chance(0.2):
            prior = [prior] * max(n_actions - ch.integer(0, 1), 0)  # per action, or one short
        elif ch.chance(0.15) and coords["action"] is not None:
            # pseudo-counts over labelled actions, in another order, perhaps relabelled
            labels = list(reversed(coords["action"]))
            if ch.chance(0.3):
                labels = [str(x) if not isinstance(x, str) else x + "?" for x in labels]
            pseudo = np.linspace(0.5, 1.5, n_actions) * (1.0 if prior != prior else prior)
            prior = _array(pseudo, ["action"], {"action": labels})

    observations = _observations(ch, names, sides, coords)
    keep = [names[j] for j in range(n_features) if ch.chance(0.5)]
    if ch.chance(0.05):
        keep.append("nope")
    draws = ch.integer(2, 5) if ch.chance(0.15) else 0
    return Case(counts, prior, observations, keep, draws, ch.integer(0, 2**31))


def _observations(ch: Chooser, names: list, sides: list, coords: dict) -> xr.DataArray:
    n_states = ch.integer(0, 8)
    dtype = ch.pick(("int8", "uint8", "int32", "int64", "uint64"))
    codes = np.zeros((n_states, len(names)), dtype=np.int64)
    for j, k in enumerate(sides):
        for s in range(n_states):
            codes[s, j] = ch.integer(0, max(k - 1, 0))
    codes = codes.astype(dtype)
    if n_states and ch.chance(0.15):
        j, s = ch.integer(0, len(names) - 1), ch.integer(0, n_states - 1)
        top = np.iinfo(dtype).max
        codes[s, j] = ch.pick((sides[j], top, top // 2 + 1))  # out of range; wraps as int64
    with_coord = not all(isinstance(f, int) for f in names) or ch.chance(0.5)
    obs = xr.DataArray(
        codes,
        dims=("state", "feature"),
        coords={"feature": np.asarray(names, dtype=object)} if with_coord else {},
    )
    labelled = {f: coords[f] for f in names if coords[f] is not None}
    if labelled:
        obs.attrs["values"] = labelled
    return obs


# ------------------------------------------------------------------------------ oracle


def label_fault(labels: Sequence) -> str | None:
    """Why these labels of one dim must be refused, or None (written apart from the library)."""
    py = []
    for x in labels:
        x = x.item() if isinstance(x, np.generic) else x
        if x is None or isinstance(x, bool):
            return f"label {x!r}"
        if isinstance(x, float) and math.isnan(x):
            return "NaN label"
        if isinstance(x, int) and not -(2**63) <= x < 2**63:
            return "label past int64"
        if not isinstance(x, str | int | float):
            return f"label of type {type(x).__name__}"
        py.append(x)
    if len({isinstance(x, str) for x in py}) > 1:
        return "mixed strings and numbers"
    if len(set(py)) < len(py) or (py and np.unique(np.asarray(py)).size < len(py)):
        return "repeated labels"
    return None


def counts_fault(counts: xr.DataArray) -> str | None:
    """Why a count tensor must be refused by every function, or None."""
    if "action" not in counts.dims:
        return "no action dim"
    features = [d for d in counts.dims if d not in ("action", "task")]
    if any(isinstance(f, str) and f in RESERVED for f in features):
        return "reserved feature name"
    if (fault := label_fault(features)) is not None:
        return f"feature names: {fault}"
    if counts.sizes["action"] == 0:
        return "no actions"
    if any(counts.sizes[f] == 0 for f in features):
        return "a feature without values"
    for d in counts.dims:
        if d in counts.coords and (fault := label_fault(counts.coords[d].values.tolist())):
            return f"labels of {d!r}: {fault}"
    if counts.dtype.kind not in "biuf":
        return "not numbers"
    cells = counts.values.astype(np.float64).ravel()
    if not np.isfinite(cells).all():
        return "non-finite counts"
    if (cells < 0).any():
        return "negative counts"
    if total(counts) >= BOUND:
        return "total not below 2**53"
    return None


def total(counts: xr.DataArray) -> float:
    """The exact-rounded total count (inf when it overflows)."""
    return _fsum(counts.values.astype(np.float64).ravel().tolist())


def _fsum(values: list[float]) -> float:
    try:
        return math.fsum(values)
    except OverflowError:
        return math.inf


def prior_fault(case: Case, *, positive: bool, joint_mass: bool) -> str | None:
    """Why ``case.prior`` must be refused by a method that takes one, or None."""
    prior = 0.5 if case.prior is None else case.prior
    n_actions = case.counts.sizes["action"]
    if isinstance(prior, xr.DataArray) and "action" in case.counts.coords:
        theirs = prior.coords["action"].values.tolist()
        if (fault := label_fault(theirs)) is not None:
            return f"prior's action labels: {fault}"
        ours = case.counts.coords["action"].values.tolist()
        if any(a not in theirs for a in ours):
            return "prior lacks an action of counts"
        prior = prior.values[[theirs.index(a) for a in ours]]
    elif isinstance(prior, xr.DataArray):
        prior = prior.values
    arr = np.asarray(prior, dtype=np.float64)
    if arr.ndim and arr.shape != (n_actions,):
        return "prior of the wrong length"
    arr = np.broadcast_to(arr, (n_actions,))
    if not np.isfinite(arr).all() or (arr < 0).any():
        return "prior not finite or negative"
    if positive and (arr <= 0).any():
        return "prior not positive"
    if ((arr > 0) & (arr < np.finfo(np.float64).tiny)).any():
        return "subnormal prior"
    if not _fsum(arr.tolist()) < BOUND:
        return "prior mass not below 2**53"
    if joint_mass:
        contexts = math.prod(
            n for d, n in case.counts.sizes.items() if d not in ("action", "task")
        )
        if total(case.counts) + contexts * _fsum(arr.tolist()) >= BOUND:
            return "counts plus prior not below 2**53"
    return None


def observations_fault(case: Case) -> str | None:
    """Why ``case.observations`` must be refused by :func:`bfs.prior_table`, or None."""
    obs = case.observations
    for f, labels in obs.attrs.get("values", {}).items():
        if (fault := label_fault(labels)) is not None:
            return f"observations' labels of {f!r}: {fault}"
    names = obs.coords["feature"].values.tolist() if "feature" in obs.coords else None
    names = list(range(obs.sizes["feature"])) if names is None else names
    features = [d for d in case.counts.dims if d not in ("action", "task")]
    if any(f not in names for f in features):
        return "observations lack a feature of counts"
    for j, f in enumerate(names):
        k = case.counts.sizes[f]
        if obs.sizes["state"] and int(obs.values[:, j].max()) >= k:
            return f"code out of range for {f!r}"
    return None


# ------------------------------------------------------------------------------ calls


def _prior(case: Case, default: Any = None) -> dict:
    return {"prior": default if case.prior is None else case.prior}


#: name → (call, refusal conditions: prior rules or None, needs valid observations, keep)
CALLS: dict[str, tuple[Callable[[Case], Any], dict]] = {
    "importance/plugin": (lambda c: bfs.feature_importance(c.counts), {"mass": "data"}),
    "importance/posterior": (
        lambda c: bfs.feature_importance(
            c.counts, method="posterior", draws=c.draws, seed=c.seed, **_prior(c)
        ),
        {"prior": {"positive": False, "joint_mass": True}, "mass": "data"},
    ),
    "importance/joint": (
        lambda c: bfs.feature_importance(
            c.counts, method="posterior", model="joint", draws=c.draws, seed=c.seed, **_prior(c)
        ),
        {"prior": {"positive": False, "joint_mass": True}, "mass": "joint"},
    ),
    "importance/evidence": (
        lambda c: bfs.feature_importance(c.counts, method="evidence", **_prior(c)),
        {"prior": {"positive": True, "joint_mass": True}},
    ),
    "conditional_entropy/plugin": (
        lambda c: bfs.conditional_entropy(c.counts),
        {"mass": "data"},
    ),
    "conditional_entropy/posterior": (
        lambda c: bfs.conditional_entropy(c.counts, method="posterior", **_prior(c)),
        {"prior": {"positive": False, "joint_mass": True}, "mass": "data"},
    ),
    "conditional_entropy/joint": (
        lambda c: bfs.conditional_entropy(
            c.counts, method="posterior", model="joint", **_prior(c)
        ),
        {"prior": {"positive": False, "joint_mass": True}, "mass": "joint"},
    ),
    "posterior_entropy/context": (
        lambda c: bfs.posterior_entropy(c.counts, draws=c.draws, seed=c.seed, **_prior(c)),
        {"prior": {"positive": False, "joint_mass": True}, "mass": "data"},
    ),
    "posterior_entropy/joint": (
        lambda c: bfs.posterior_entropy(
            c.counts, model="joint", draws=c.draws, seed=c.seed, **_prior(c)
        ),
        {"prior": {"positive": False, "joint_mass": True}, "mass": "joint"},
    ),
    "entropy_moments": (lambda c: bfs.entropy_moments(c.counts), {}),
    "select_features/mean": (lambda c: bfs.select_features(c.counts), {"mass": "data"}),
    "select_features/evidence": (
        lambda c: bfs.select_features(c.counts, rule="evidence", **_prior(c)),
        {"prior": {"positive": True, "joint_mass": True}},
    ),
    "action_prior": (
        lambda c: bfs.action_prior(c.counts, **_prior(c, 0.0)),
        {"prior": {"positive": False, "joint_mass": False}, "default": 0.0},
    ),
    "prior_table": (
        lambda c: bfs.prior_table(c.counts, c.observations, **_prior(c, 0.0)),
        {"prior": {"positive": False, "joint_mass": False}, "default": 0.0, "obs": True},
    ),
    "keep": (lambda c: bfs.keep(c.counts, c.keep), {"keep": True}),
}


def expected_fault(name: str, case: Case) -> str | None:
    """Why call ``name`` must refuse ``case`` (None: it may answer)."""
    _, rules = CALLS[name]
    if (fault := counts_fault(case.counts)) is not None:
        return fault
    if "prior" in rules:
        if "default" in rules and case.prior is None:
            pass
        elif (fault := prior_fault(case, **rules["prior"])) is not None:
            return fault
    if rules.get("obs") and (fault := observations_fault(case)) is not None:
        return fault
    if rules.get("keep") and "nope" in case.keep:
        return "unknown feature"
    mass = rules.get("mass")
    if mass == "data" and total(case.counts) == 0:
        return "no mass"
    if mass == "joint" and total(case.counts) == 0:
        prior = 0.5 if case.prior is None else np.asarray(case.prior, dtype=np.float64)
        if float(np.sum(np.broadcast_to(prior, (case.counts.sizes["action"],)))) == 0:
            return "no mass and no prior"
    return None


@dataclass
class Outcome:
    """What one call did, with a detail.

    ``ok``; ``named`` (refused as the oracle expects, naming an argument); ``refused_valid``
    (refused, naming an argument, though the oracle would accept); ``unnamed`` (refused
    without naming one); ``crash`` (another exception); ``wrong`` (a silent wrong result).
    """

    call: str
    status: str
    detail: str = ""


def run_case(case: Case) -> list[Outcome]:
    """Call every public function on ``case`` and judge each result."""
    out = []
    for name, (call, _) in CALLS.items():
        expected = expected_fault(name, case)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("error")
                warnings.filterwarnings("ignore", category=FutureWarning, module="arviz")
                result = call(case)
        except (ValueError, TypeError) as err:
            message = str(err)
            named = any(arg in message for arg in ARGUMENTS)
            status = "unnamed" if not named else "named" if expected else "refused_valid"
            out.append(Outcome(name, status, message[:300]))
            continue
        except Exception as err:  # noqa: BLE001 - a crash is what the probe counts
            out.append(Outcome(name, "crash", f"{type(err).__name__}: {str(err)[:300]}"))
            continue
        if expected is not None:
            out.append(Outcome(name, "wrong", f"accepted although {expected}"))
            continue
        problem = judge(name, result, case)
        out.append(Outcome(name, "wrong" if problem else "ok", problem or ""))
    return out


def judge(name: str, result: Any, case: Case) -> str | None:
    """What is wrong with a returned result (NaN, inf, or a bound every entropy obeys)."""
    counts = case.counts
    top = math.log2(counts.sizes["action"])  # entropies in bits: H ∈ [0, log2 |A|]
    tol = 1e-9 * (1.0 + top)

    def within(x: Any, low: float, high: float, what: str) -> str | None:
        arr = np.asarray(x, dtype=np.float64)
        if not np.isfinite(arr).all():
            return f"{what} not finite: {arr.ravel()[:6].tolist()}"
        if arr.size and (arr.min() < low - tol or arr.max() > high + tol):
            return f"{what} outside [{low:g}, {high:g}]: {arr.min():g} .. {arr.max():g}"
        return None

    if name.startswith("importance/"):
        if name == "importance/evidence":
            checks = [within(result["delta"], -math.inf, math.inf, "log BF")]
            checks.append(within(result.attrs["H_full"], -math.inf, math.inf, "log evidence"))
        else:
            low = 0.0 if name == "importance/plugin" else -top
            checks = [within(result["delta"], low, top, "delta")]
            checks.append(within(result.attrs["H_full"], 0.0, top, "H_full"))
        for var in ("delta_sd", "delta_hdi", "delta_draws"):
            if var in result:
                low = 0.0 if var == "delta_sd" else -top
                checks.append(within(result[var], low, top, var))
        return next((c for c in checks if c), None)
    if name.startswith("conditional_entropy/"):
        return within(result, 0.0, top, "H")
    if name.startswith("posterior_entropy/") or name == "entropy_moments":
        checks = [
            within(result["mean"], 0.0, top, "mean"),
            within(result["var"], 0.0, top * top / 4, "var"),
        ]
        if "draws" in result:
            checks.append(within(result["draws"], 0.0, top, "draws"))
        return next((c for c in checks if c), None)
    if name.startswith("select_features/"):
        features = [d for d in counts.dims if d not in ("action", "task")]
        extra = [f for f in result if f not in features]
        return f"selected unknown features {extra}" if extra else None
    if name in ("action_prior", "prior_table"):
        theta = np.asarray(result.values if hasattr(result, "values") else result)
        bad = within(theta, 0.0, 1.0, "theta")
        if bad:
            return bad
        if name == "prior_table":
            if theta.shape != (case.observations.sizes["state"], counts.sizes["action"]):
                return f"prior_table shape {theta.shape}"
            sums = theta.sum(axis=1)
        else:
            sums = result.sum("action").values
        return None if np.allclose(sums, 1.0, rtol=0, atol=1e-9) else "theta rows do not sum to 1"
    if name == "keep":
        kept = [d for d in result.dims if d not in ("action", "task")]
        if kept != [f for f in counts.dims if f in case.keep]:
            return f"keep gave features {kept}"
        if not math.isclose(float(result.sum()), total(counts), rel_tol=1e-12, abs_tol=1e-300):
            return "keep changed the total count"
        return within(result, 0.0, math.inf, "kept counts")
    return None  # pragma: no cover


# ------------------------------------------------------------------------------ probe


def probe(*, tensors: int = 1000, seed: int = 0) -> list[dict]:
    """Run the fuzz over ``tensors`` random count tensors; one row of the fault table.

    Returns
    -------
    list of dict
        One row: ``kind`` ("count tensors"), ``tried`` (tensors), ``calls``, ``crashes``
        (exceptions other than ``ValueError``/``TypeError``, and refusals that name no
        argument, also counted in ``errors_unnamed``), ``silent_wrong`` (NaN, inf or an
        impossible value returned, or an input the oracle refuses accepted),
        ``errors_naming_argument`` (refusals that name an argument), ``refused_valid`` (those
        of them the oracle did not expect: over-cautious, not wrong), ``refused_tensors``
        (tensors the oracle refuses), and ``examples`` (a few faults, for reading).
    """
    ch = NumpyChooser(np.random.default_rng(seed))
    row = {"kind": "count tensors", "tried": 0, "calls": 0, "crashes": 0, "silent_wrong": 0,
           "errors_naming_argument": 0, "errors_unnamed": 0, "refused_valid": 0,
           "refused_tensors": 0,
           "examples": []}  # fmt: skip
    for _ in range(tensors):
        case = random_case(ch)
        row["tried"] += 1
        row["refused_tensors"] += counts_fault(case.counts) is not None
        for outcome in run_case(case):
            row["calls"] += 1
            if outcome.status in ("named", "refused_valid"):
                row["errors_naming_argument"] += 1
                row["refused_valid"] += outcome.status == "refused_valid"
            elif outcome.status in ("crash", "unnamed"):
                row["crashes"] += 1
                row["errors_unnamed"] += outcome.status == "unnamed"
            elif outcome.status == "wrong":
                row["silent_wrong"] += 1
            if outcome.status not in ("ok", "named") and len(row["examples"]) < 10:
                row["examples"].append(f"{outcome.call}: {outcome.status}: {outcome.detail}")
    return [row]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tensors", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    t0 = time.perf_counter()
    (row,) = probe(tensors=args.tensors, seed=args.seed)
    for key, value in row.items():
        if key != "examples":
            print(f"{key}: {value}")
    for line in row["examples"]:
        print("  ", line)
    print(f"{time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
