"""Speed of the factory domain and the RL layer (issue 3 targets).

Run: ``python benchmarks/bench_rl.py [--episodes 100] [--repeats 40] [--seed 0]``

Prints absolute times and the ratio of compiled Q-learning against a plain gymnasium-env +
Python-loop ε-greedy learner on the same 15×15 task in the same process:

- baseline "plain": ``gym.make("bayes_featsel/Factory-v0")`` (with gymnasium's wrappers), a
  numpy Q-table, a ``np.random.Generator`` — the textbook learner, the judged baseline;
- baseline "lean": the unwrapped env and Python's ``random`` module — the fastest Python loop
  we could write, shown for honesty;
- compiled: ``bayes_featsel.rl.q_learning`` (numba), plain ε-greedy and ε-QPAP with a φ2 prior
  from 10 other tasks' optimal policies.

Every learner runs the paper's settings (ε = 0.9, α^Q = 0.5, γ = 0.99, both annealed × 0.99 per
episode, step cap 5000) for the same number of episodes; throughput is steps per second.
"""

from __future__ import annotations

import argparse
import os
import random
import subprocess
import sys
import tempfile
import time

import gymnasium as gym
import numpy as np

import bayes_featsel.domains.factory as dom
from bayes_featsel.multitask import policy_counts, task_prior
from bayes_featsel.rl import q_learning, value_iteration

TARGETS = {"plain": 200.0, "qpap": 150.0, "build_ms": 20.0, "vi_s": 0.1}


def python_q_learning(env, episodes, *, seed, lean=False, eps=0.9, lr=0.5, gamma=0.99,
                      decay=0.99, max_steps=5000):  # fmt: skip
    """ε-greedy Q-learning in a Python loop over a gymnasium env; returns total steps."""
    n_actions = env.action_space.n
    Q = np.zeros((env.observation_space.n, n_actions))
    env.reset(seed=seed)
    if lean:
        rnd = random.Random(seed)
        draw, pick = rnd.random, (lambda: rnd.randrange(n_actions))
    else:
        rng = np.random.default_rng(seed)
        draw, pick = rng.random, (lambda: int(rng.integers(n_actions)))
    total = 0
    for _ in range(episodes):
        s, _ = env.reset()
        t = 0
        for t in range(max_steps):  # noqa: B007 - t is read after the loop
            a = pick() if draw() < eps else int(np.argmax(Q[s]))
            s2, r, terminated, truncated, _ = env.step(a)
            target = r if terminated else r + gamma * np.max(Q[s2])
            Q[s, a] += lr * (target - Q[s, a])
            s = s2
            if terminated or truncated:
                break
        total += t + 1
        eps *= decay
        lr *= decay
    return total


def timed(fn, repeats):
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return np.array(out)


def fresh_process_first_call(cache_dir: str) -> float:
    """Seconds for the first q_learning + value_iteration call in a new interpreter."""
    code = (
        "import time; t0 = time.perf_counter();"
        "import bayes_featsel.domains.factory as d; from bayes_featsel.rl import q_learning,"
        " value_iteration; task = d.sample_task(0, shape=(7, 7), n_types=2, n_components=1);"
        "t1 = time.perf_counter(); q_learning(task, 2, seed=0); value_iteration(task);"
        "print(time.perf_counter() - t1)"
    )
    env = {**os.environ, "NUMBA_CACHE_DIR": cache_dir}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env=env)  # fmt: skip
    return float(out.stdout.strip())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--repeats", type=int, default=40)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    print(f"python {sys.version.split()[0]}, numpy {np.__version__}, gymnasium {gym.__version__}")
    t0 = time.perf_counter()
    tiny = dom.sample_task(0, shape=(7, 7), n_types=2, n_components=1)
    q_learning(tiny, 2, seed=0)
    q_learning(tiny, 2, seed=0, theta=np.full((tiny.n_states, 6), 1 / 6))
    value_iteration(tiny)
    first = time.perf_counter() - t0
    print(f"first calls in this process (compile or cache load): {first:.2f} s")
    with tempfile.TemporaryDirectory() as cache_dir:
        cold = fresh_process_first_call(cache_dir)
        warm = fresh_process_first_call(cache_dir)
    print(f"first calls in a new process, empty numba cache:     {cold:.2f} s (compile)")
    print(f"first calls in a second process, same cache:         {warm:.2f} s (cache=True)")

    env = gym.make(dom.ENV_ID, seed=args.seed)
    task = env.unwrapped.domain
    print(f"\ntask: {task}")

    build = timed(lambda: dom.FactoryDomain(task.layout, task.components), 50)
    sample = timed(lambda: dom.sample_task(args.seed), 50)
    print(f"table build (FactoryDomain)          median {1e3 * np.median(build):7.2f} ms "
          f"(target <= {TARGETS['build_ms']:.0f} ms)")  # fmt: skip
    print(f"new random layout + tables           median {1e3 * np.median(sample):7.2f} ms")
    vi = timed(lambda: value_iteration(task), 5)
    sweeps = value_iteration(task).attrs["sweeps"]
    print(f"value iteration 15x15 ({sweeps} sweeps)       median {np.median(vi):7.4f} s "
          f"(target <= {TARGETS['vi_s']} s)")  # fmt: skip

    counts = policy_counts(dom.sample_tasks(10, args.seed + 1), "phi2")
    theta = task_prior(counts, task)

    rates = {}
    for name, lean in (("plain", False), ("lean", True)):
        e = env if not lean else env.unwrapped
        runs = []
        for _ in range(2):  # the faster of two runs: the conservative baseline
            t = time.perf_counter()
            steps = python_q_learning(e, args.episodes, seed=args.seed, lean=lean)
            runs.append((steps, time.perf_counter() - t))
        rates[f"python-{name}"] = min(runs, key=lambda run: run[1])
    for name, prior in (("plain", None), ("qpap", theta)):
        total_steps, total_time = 0, 0.0
        for r in range(args.repeats):
            t = time.perf_counter()
            res = q_learning(task, args.episodes, theta=prior, seed=args.seed + r)
            total_time += time.perf_counter() - t
            total_steps += int(res.steps.sum())
        rates[f"numba-{name}"] = (total_steps, total_time)

    base = rates["python-plain"][0] / rates["python-plain"][1]
    lean = rates["python-lean"][0] / rates["python-lean"][1]
    print(f"\nQ-learning, {args.episodes} episodes per run (Python: faster of 2 runs; "
          f"compiled: {args.repeats} runs)")  # fmt: skip
    print(f"{'learner':<38}{'steps':>11}{'seconds':>10}{'steps/s':>12}{'x plain':>9}{'x lean':>8}")
    labels = {
        "python-plain": "Python loop, gym.make env + numpy rng",
        "python-lean": "Python loop, unwrapped env + random",
        "numba-plain": "numba epsilon-greedy",
        "numba-qpap": "numba epsilon-QPAP (phi2 prior)",
    }
    for key, (steps, secs) in rates.items():
        rate = steps / secs
        print(f"{labels[key]:<38}{steps:>11d}{secs:>10.3f}{rate:>12.3g}{rate / base:>9.1f}"
              f"{rate / lean:>8.1f}")  # fmt: skip
    speed = {k: steps / secs for k, (steps, secs) in rates.items()}
    checks = {
        "epsilon-greedy >= 200x plain Python": speed["numba-plain"] / base >= TARGETS["plain"],
        "epsilon-QPAP >= 150x plain Python": speed["numba-qpap"] / base >= TARGETS["qpap"],
        "table build <= 20 ms": np.median(build) * 1e3 <= TARGETS["build_ms"],
        "value iteration <= 0.1 s": np.median(vi) <= TARGETS["vi_s"],
    }
    print()
    for what, ok in checks.items():
        print(f"{'PASS' if ok else 'FAIL'}  {what}")


if __name__ == "__main__":
    main()
