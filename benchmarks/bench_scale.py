"""Cost tables: count_actions + Algorithm 2 as the features and the observed visits grow.

Each row runs in a fresh subprocess that holds only its own data, on
``bayes_featsel.datasets.synthetic_policy`` visits (K_f cycling 3, 4, 5, 4 — about 4 —, 6
actions, the first three features relevant, 10 % ties), counted with ``sparse=True``:

- ``count``: ``count_actions(..., sparse=True)``;
- ``plug-in``: ``feature_importance(counts)`` (Algorithm 2, Eq. 5, one Δ_f per feature);
- ``posterior``: ``feature_importance(counts, method="posterior")`` (the coherent posterior of
  Δ_f, model (b), closed-form mean and sd).

Memory, two honest measures: ``traced`` is the tracemalloc peak during the timed calls
(numpy registers its buffers with tracemalloc; memory a numba kernel allocates itself is not
seen), and ``rss`` is the subprocess's peak resident set (``ru_maxrss``: interpreter, imports,
the data and everything the calls allocated).  Timed calls run after a warm-up of every
kernel on a tiny table (compilation excluded) and are timed once with tracemalloc off.

Where the dense tensor fits (``∏K_f·|A|`` ≤ 5·10⁷ cells) the same row is timed dense beside
it; the ratio printed is sparse / dense, and the two give the same Δ_f to a relative 1e-10
(checked).  The script ends with the growth exponent in visits: least squares of log time
against log visits at 26 features.

    python benchmarks/bench_scale.py            # 5 → 26 features, 10⁴ → 10⁶ visits
    python benchmarks/bench_scale.py --quick    # a short run (≤ 10⁵ visits)
    python benchmarks/bench_scale.py --taxi [--tasks 10 --episodes 500 --seeds 10]

``--taxi`` measures the collector goal instead: gymnasium's Taxi-v4 through
``collect_counts``, features = the four decoded state variables plus three fresh-noise sensors
(3, 4, 6 values, new at every visit), tasks = independent batches of episodes of the one
optimal policy; it prints, per seed, the visits, the collection and selection times and
whether ``select_features(rule="bayes")`` kept exactly the four real features.
"""

from __future__ import annotations

import argparse
import json
import math
import resource
import subprocess
import sys
import time
import tracemalloc

import numpy as np

DENSE_CELLS = 5 * 10**7
N_ACTIONS = 6
CYCLE = (3, 4, 5, 4)


def cardinalities(n_features: int) -> dict[str, int]:
    return {f"f{i:02d}": CYCLE[i % len(CYCLE)] for i in range(n_features)}


def timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def traced(fn):
    tracemalloc.start()
    try:
        fn()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def one_row(n_features: int, n_visits: int, dense: bool, posterior: bool) -> dict:
    """One row, in this process: times, memory and Δ_f of one form (sparse or dense)."""
    import bayes_featsel as bfs
    from bayes_featsel.datasets import synthetic_policy

    card = cardinalities(n_features)
    relevant = list(card)[:3]
    # warm-up: compile every kernel on a tiny table of the same features
    obs, opt = synthetic_policy(200, card, relevant, n_actions=N_ACTIONS, seed=1)
    small = bfs.count_actions(obs, opt, sparse=not dense)
    bfs.feature_importance(small)
    bfs.feature_importance(small, method="posterior")

    obs, opt = synthetic_policy(n_visits, card, relevant, n_actions=N_ACTIONS, seed=0)
    count = lambda: bfs.count_actions(obs, opt, sparse=not dense)  # noqa: E731
    t_count, counts = timed(count)
    t_plugin, plug = timed(lambda: bfs.feature_importance(counts))
    row = {
        "features": n_features, "visits": n_visits, "form": "dense" if dense else "sparse",
        "count_s": t_count, "plugin_s": t_plugin,
        "contexts": int(counts.n_observed) if not dense else int((counts.sum("action") > 0).sum()),
        "plugin_delta": plug["delta"].values.tolist(),
    }  # fmt: skip
    if posterior:
        t_post, post = timed(lambda: bfs.feature_importance(counts, method="posterior"))
        row["posterior_s"] = t_post
        row["posterior_delta"] = post["delta"].values.tolist()
        row["posterior_sd"] = post["delta_sd"].values.tolist()
    row["traced_count_plugin"] = traced(lambda: bfs.feature_importance(count()))
    if posterior:
        row["traced_posterior"] = traced(
            lambda: bfs.feature_importance(counts, method="posterior")
        )
    row["rss"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # Linux: KiB
    return row


def run_row(n_features: int, n_visits: int, dense: bool, posterior: bool) -> dict:
    """One row in a fresh subprocess (its own peak RSS)."""
    cmd = [sys.executable, __file__, "--row", str(n_features), str(n_visits)]
    cmd += ["--dense"] * dense + ["--posterior"] * posterior
    done = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if done.returncode:
        raise RuntimeError(f"row {n_features} features, {n_visits} visits failed:\n{done.stderr}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def mib(n: float) -> str:
    return f"{n / 2**20:7.0f} MiB"


def print_row(row: dict, dense: dict | None) -> None:
    total = row["count_s"] + row["plugin_s"]
    post = f"{row['posterior_s']:7.2f} s" if "posterior_s" in row else "      - "
    post_mem = mib(row["traced_posterior"]) if "traced_posterior" in row else "        -  "
    line = (
        f"{row['features']:4d} {row['visits']:>9,} {row['contexts']:>9,} {row['form']:6s} "
        f"{row['count_s']:7.3f} s {row['plugin_s']:7.3f} s {total:7.3f} s {post} "
        f"{mib(row['traced_count_plugin'])} {post_mem} {mib(row['rss'])}"
    )
    if dense is not None:
        d_total = dense["count_s"] + dense["plugin_s"]
        ratio = f"  sparse/dense {total / d_total:5.2f}x (count + plug-in)"
        if "posterior_s" in row and "posterior_s" in dense:
            ratio += f", {row['posterior_s'] / dense['posterior_s']:5.2f}x (posterior)"
        line += ratio
    print(line, flush=True)


def relative_gap(a: list, b: list) -> float:
    a, b = np.asarray(a), np.asarray(b)
    return float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-300)))


def taxi_goal(n_tasks: int, episodes: int, seeds: int) -> None:
    """Recovery of Taxi's state variables among fresh-noise sensors, at size."""
    import gymnasium as gym

    import bayes_featsel as bfs
    from bayes_featsel.collect import tabular_q

    env = gym.make("Taxi-v4")
    q = tabular_q(env)
    real = ["row", "col", "passenger", "destination"]
    print(f"Taxi-v4, {n_tasks} tasks x {episodes} episodes, 3 fresh-noise sensors (3, 4, 6)")
    exact = 0
    for seed in range(seeds):
        noise = np.random.default_rng(10_000 + seed)

        def features(obs, info, noise=noise):
            row, col, passenger, destination = env.unwrapped.decode(obs)
            return {
                "row": row, "col": col, "passenger": passenger, "destination": destination,
                "noise3": int(noise.integers(3)), "noise4": int(noise.integers(4)),
                "noise6": int(noise.integers(6)),
            }  # fmt: skip

        t_collect, counts = timed(
            lambda f=features, s=seed: bfs.collect_counts(
                env, f, [q] * n_tasks, episodes=episodes, seed=s
            )
        )
        t_select, kept = timed(lambda c=counts: bfs.select_features(c, rule="bayes"))
        exact += kept == real
        print(
            f"seed {seed}: {counts.attrs['visits']:>9,} visits, collect {t_collect:6.2f} s, "
            f"select {t_select:6.2f} s, kept {kept}"
        )
    print(f"exact recovery (all 4 real kept, all 3 noise dropped): {exact}/{seeds}")


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="a short run (≤ 10⁵ visits)")
    parser.add_argument("--no-posterior", action="store_true", help="skip method='posterior'")
    parser.add_argument("--taxi", action="store_true", help="the collector goal on Taxi-v4")
    parser.add_argument("--tasks", type=int, default=10, help="--taxi: tasks (batches)")
    parser.add_argument("--episodes", type=int, default=500, help="--taxi: episodes per task")
    parser.add_argument("--seeds", type=int, default=10, help="--taxi: seeds")
    parser.add_argument("--row", nargs=2, type=int, help=argparse.SUPPRESS)
    parser.add_argument("--dense", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--posterior", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.row:
        print(json.dumps(one_row(*args.row, args.dense, args.posterior)))
        return
    if args.taxi:
        taxi_goal(args.tasks, args.episodes, args.seeds)
        return

    posterior = not args.no_posterior
    if args.quick:
        by_features, at_visits = [5, 10, 26], 10**4
        visit_grid = [10**4, 3 * 10**4, 10**5]
    else:
        by_features, at_visits = [5, 8, 10, 15, 20, 26], 10**5
        visit_grid = [10**4, 3 * 10**4, 10**5, 3 * 10**5, 10**6]
    print(
        f"K_f cycling {CYCLE}, {N_ACTIONS} actions; times of one call after warm-up; "
        "traced = tracemalloc peaks of count + plug-in and of the posterior; rss = the row's "
        "process peak"
    )
    print(
        "   F    visits  contexts form     count     plug-in  count+plug  posterior"
        "      traced  traced post       rss"
    )
    gaps = []

    def row_pair(n_features, n_visits):
        row = run_row(n_features, n_visits, False, posterior)
        dense = None
        cells = math.prod(cardinalities(n_features).values()) * N_ACTIONS
        if cells <= DENSE_CELLS:
            dense = run_row(n_features, n_visits, True, posterior)
            print_row(dense, None)
            keys = ["plugin_delta"] + ["posterior_delta", "posterior_sd"] * posterior
            gaps.append(max(relative_gap(row[k], dense[k]) for k in keys))
        print_row(row, dense)
        return row

    print(f"-- features grow, {at_visits:,} visits")
    for n_features in by_features:
        row_pair(n_features, at_visits)
    print("-- visits grow, 26 features")
    rows = [row_pair(26, n) for n in visit_grid]

    visits = np.log([r["visits"] for r in rows])
    for name, key in [("count + plug-in", None), ("posterior", "posterior_s")]:
        if key is not None and not posterior:
            continue
        t = [r["count_s"] + r["plugin_s"] if key is None else r[key] for r in rows]
        slope = np.polyfit(visits, np.log(t), 1)[0]
        print(f"growth exponent in visits at 26 features, {name}: {slope:.3f}")
    if gaps:
        print(f"dense vs sparse, largest relative gap of Δ_f (and sd): {max(gaps):.2e}")
        assert max(gaps) <= 1e-10, "dense and sparse disagree"


if __name__ == "__main__":
    main()
