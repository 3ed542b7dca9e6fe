"""Fault probe of ``collect_counts``: masks, memory, endless episodes and labels of other kinds.

:func:`probe` runs random trials of four kinds, each in a worker subprocess (restarted after a
crash or a hang, ``_probe_files._run_trials``):

- ``masks``: a random FrozenLake map, its Q-table, and a policy that
  refills one array and returns it (bool, 0/1 integers, or a view of a larger buffer): the
  counts must equal those of the Q-table itself (the masks copied as they arrive);
- ``memory``: a run that cannot fit in a random budget (64 KiB … 1 MiB): 10⁹ episodes, an
  episode of 10⁷ steps, or a new float label at every step (the value tables).  It must be
  refused with a ``MemoryBudgetError`` and its peak allocation (``tracemalloc``) stay within
  4× the budget;
- ``endless``: an env that never terminates nor truncates (2–6 observations, no
  ``max_steps``): the episode must stop at ``MAX_EPISODE_STEPS`` with a ``RuntimeWarning``;
- ``labels``: a feature whose values are equal in Python but of other kinds (``True``, ``1``,
  ``1.0``, ``np.True_``, ``np.int64(1)``, ``0``, ``False``, …), in a random order and at a
  random state: refused (``TypeError`` for a bool, ``ValueError`` for an int beside a float),
  whichever comes first; values of one kind (``np.int64(1)`` and ``1``) are one label.

Columns: ``tried``; ``ok`` (the expected outcome); ``unclean`` (another exception, or the
expected one for another reason); ``hangs`` (no answer within 60 s, or the worker died);
``silent_wrong`` (it returned, but the counts differ, a run over the budget was accepted or
went past 4× it, an endless episode ran on, or labels of other kinds were counted).

    python benchmarks/_probe_collector.py [--trials 20] [--seed 0]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

KINDS = ("masks", "memory", "endless", "labels")
COLUMNS = ("tried", "ok", "unclean", "hangs", "silent_wrong")
TRIAL_TIMEOUT = 60.0
#: Values equal in Python (``True == 1 == 1.0``), by kind.
ONES = {"bool": ["True", "np.True_"], "int": ["1", "np.int64(1)", "np.int8(1)"],
        "float": ["1.0", "np.float64(1.0)"]}  # fmt: skip
ZEROS = {"bool": ["False", "np.False_"], "int": ["0", "np.int64(0)"], "float": ["0.0"]}


def _trials(n: int, rng: np.random.Generator) -> list[dict]:
    trials: list[dict] = []
    for _ in range(n):
        trials.append({"kind": "masks", "size": int(rng.integers(3, 7)),
                       "p": float(rng.uniform(0.6, 0.95)),
                       "map_seed": int(rng.integers(2**31)), "seed": int(rng.integers(2**31)),
                       "episodes": int(rng.integers(1, 6)),
                       "policy": str(rng.choice(["bool", "ints", "view"]))})  # fmt: skip
        trials.append({"kind": "memory", "budget": int(rng.choice([64, 256, 1024])) * 1024,
                       "how": str(rng.choice(["episodes", "steps", "floats"]))})  # fmt: skip
        trials.append({"kind": "labels", "pair": _pair(rng), "at": int(rng.integers(1, 6)),
                       "seed": int(rng.integers(2**31))})  # fmt: skip
    for _ in range(max(1, n // 4)):  # 10⁵ steps each: a second or two
        trials.append({"kind": "endless", "n": int(rng.integers(2, 7)),
                       "info": bool(rng.integers(2))})  # fmt: skip
    return trials


def _pair(rng: np.random.Generator) -> list[str]:
    table = ONES if rng.integers(2) else ZEROS
    kinds = list(table)
    if rng.uniform() < 0.2:  # one kind twice: one label, accepted
        kind = str(rng.choice([k for k in kinds if k != "bool"]))
        return [str(rng.choice(table[kind])), str(rng.choice(table[kind]))]
    first, then = rng.choice(len(kinds), 2, replace=False)
    return [str(rng.choice(table[kinds[first]])), str(rng.choice(table[kinds[then]]))]


def _kind(text: str) -> str:
    return next(k for table in (ONES, ZEROS) for k, vs in table.items() if text in vs)


# --------------------------------------------------------------------------- the trials
def _frozen(size: int, p: float, slippery: bool, seed: int):
    import gymnasium as gym
    from gymnasium.envs.toy_text.frozen_lake import generate_random_map

    desc = generate_random_map(size=size, p=p, seed=seed)
    return gym.make("FrozenLake-v1", desc=desc, is_slippery=slippery), desc


def _lake_features(width: int):
    def features(obs, info):
        r, c = divmod(int(obs), width)
        return {"row": r, "col": c}

    return features


def _masks(t: dict) -> dict:
    import xarray as xr

    from bayes_featsel.collect import collect_counts, tabular_q

    env, desc = _frozen(t["size"], t["p"], False, t["map_seed"])
    q = tabular_q(env)
    optimal = q >= q.max(axis=1, keepdims=True) - 1e-6
    buffer = {"bool": np.zeros(4, bool), "ints": np.zeros(4, np.int64),
              "view": np.zeros(12, bool)}[t["policy"]]  # fmt: skip
    out = buffer[4:8] if t["policy"] == "view" else buffer

    def refill(obs, info):
        out[:] = optimal[obs]
        return out

    features = _lake_features(len(desc[0]))
    fresh = collect_counts(env, features, [q], episodes=t["episodes"], seed=t["seed"])
    mine = collect_counts(env, features, [refill], episodes=t["episodes"], seed=t["seed"])
    try:
        xr.testing.assert_identical(mine, fresh)
    except AssertionError:
        return {"outcome": "silent_wrong", "detail": "counts differ from the Q-table's"}
    return {"outcome": "ok"}


def _forever(n: int, info: bool):
    import gymnasium as gym
    from gymnasium import spaces

    class Forever(gym.Env):
        observation_space = spaces.Discrete(n)
        action_space = spaces.Discrete(2)

        def reset(self, *, seed=None, options=None):
            super().reset(seed=seed)
            self.obs, self.t = 0, 0
            return self.obs, {"t": 0} if info else {}

        def step(self, action):
            self.obs, self.t = (self.obs + 1) % n, self.t + 1
            return self.obs, 0.0, False, False, {"t": self.t} if info else {}

    return Forever()


def _both(obs, info):
    return np.ones(2, bool)


def _memory(t: dict) -> dict:
    import tracemalloc

    import bayes_featsel as bfs
    from bayes_featsel.collect import collect_counts, tabular_q

    budget = t["budget"]
    if t["how"] == "episodes":
        env, desc = _frozen(4, 0.8, False, 0)
        args = (env, _lake_features(len(desc[0])), [tabular_q(env)])
        kwargs = {"episodes": 10**9}
    elif t["how"] == "steps":
        args, kwargs = (_forever(3, False), lambda o, i: {"x": int(o)}, [_both]), {}
        kwargs = {"episodes": 1, "max_steps": 10**7}
    else:  # a new float label at every step: the value tables grow
        args = (_forever(2, True), lambda o, i: {"x": float(i["t"]) / 7}, [_both])
        kwargs = {"episodes": 1, "max_steps": 10**7}
    tracemalloc.start()
    try:
        with bfs.memory.temporary_memory_budget(budget):
            try:
                collect_counts(*args, seed=0, **kwargs)
            except bfs.MemoryBudgetError:
                peak = tracemalloc.get_traced_memory()[1]
                if peak > 4 * budget:
                    return {"outcome": "silent_wrong", "detail": f"peak {peak} > 4 × {budget}"}
                return {"outcome": "ok"}
    finally:
        tracemalloc.stop()
    return {"outcome": "silent_wrong", "detail": "a run over the budget was accepted"}


def _endless(t: dict) -> dict:
    from bayes_featsel.collect import MAX_EPISODE_STEPS, collect_counts

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        counts = collect_counts(_forever(t["n"], t["info"]), lambda o, i: {"x": int(o)},
                                [_both], episodes=1, seed=0)  # fmt: skip
    warned = any(issubclass(w.category, RuntimeWarning) and "neither terminated" in
                 str(w.message) for w in caught)  # fmt: skip
    if counts.attrs["visits"] != MAX_EPISODE_STEPS or not warned:
        return {"outcome": "silent_wrong",
                "detail": f"{counts.attrs['visits']} visits, warned {warned}"}  # fmt: skip
    return {"outcome": "ok"}


def _labels(t: dict) -> dict:
    from bayes_featsel.collect import collect_counts, tabular_q

    env, desc = _frozen(4, 0.9, False, t["seed"])
    q = tabular_q(env)
    first, then = (eval(v, {"np": np}) for v in t["pair"])  # noqa: S307 - the probe's table
    kinds = [_kind(v) for v in t["pair"]]
    seen: list = []

    def features(obs, info):
        seen.append(obs)
        return {"row": int(obs) // 4, "x": first if len(seen) <= t["at"] else then}

    try:
        counts = collect_counts(env, features, [q], episodes=3, seed=t["seed"], max_steps=20)
    except TypeError as err:
        ok = "bool" in kinds and "is a bool" in str(err) and "feature 'x'" in str(err)
        return {"outcome": "ok" if ok else "unclean", "detail": str(err)[:300]}
    except ValueError as err:
        ok = "bool" not in kinds and kinds[0] != kinds[1] and "equal in Python" in str(err)
        return {"outcome": "ok" if ok else "unclean", "detail": str(err)[:300]}
    if len(seen) <= t["at"]:  # the episodes ended before the second value came
        return {"outcome": "ok", "detail": "never met the second value"}
    if kinds[0] == kinds[1] and counts.sizes["x"] == 1:
        return {"outcome": "ok"}
    return {"outcome": "silent_wrong", "detail": f"{t['pair']} counted as {counts['x'].values}"}


RUN = {"masks": _masks, "memory": _memory, "endless": _endless, "labels": _labels}


def _worker(work: Path, start: int) -> None:
    trials = json.loads((work / "trials.json").read_text())
    for i in range(start, len(trials)):
        print(json.dumps({"i": i}), flush=True)
        try:
            outcome = RUN[trials[i]["kind"]](trials[i])
        except Exception as err:  # not the library's expected error
            outcome = {"outcome": "unclean", "detail": f"{type(err).__name__}: {err}"[:300]}
        print(json.dumps({"i": i, **outcome}), flush=True)


# --------------------------------------------------------------------------- the parent
def probe(*, trials: int = 20, seed: int = 0, verbose: bool = False) -> list[dict]:
    """Run the probe; one row per kind (module docstring for the columns)."""
    import _probe_files

    specs = _trials(trials, np.random.default_rng(seed))
    with tempfile.TemporaryDirectory(prefix="bfs_probe_collector_") as tmp:
        outcomes = _probe_files._run_trials(specs, Path(tmp), script=__file__,
                                            timeout=TRIAL_TIMEOUT)  # fmt: skip
    rows = []
    for kind in KINDS:
        mine = [o for t, o in zip(specs, outcomes, strict=True) if t["kind"] == kind]
        row = {"kind": kind, **dict.fromkeys(COLUMNS, 0), "tried": len(mine)}
        for o in mine:
            row[o["outcome"]] += 1
        rows.append(row)
    if verbose:
        for t, o in zip(specs, outcomes, strict=True):
            if o["outcome"] != "ok":
                print(f"probe: {t} -> {o}", file=sys.stderr)
    return rows


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] == "--worker":
        _worker(Path(sys.argv[2]), int(sys.argv[3]))
        return
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--verbose", action="store_true")
    args = parser.parse_args()
    t0 = time.perf_counter()
    rows = probe(trials=args.trials, seed=args.seed, verbose=args.verbose)
    print(f"{'kind':10s}" + "".join(f"{c:>14s}" for c in COLUMNS))
    for row in rows:
        print(f"{row['kind']:10s}" + "".join(f"{row[c]:>14d}" for c in COLUMNS))
    print(f"({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
