"""Command line: ``bayes-featsel demo`` and ``bayes-featsel reproduce ...`` (floor 6).

Every flag value is checked before any work starts, by argparse ``type=`` converters built
from the same constraints as the library's own checks (:mod:`bayes_featsel._checks`), so a
bad value is one line naming the flag and exit status 2, never a traceback.  The output
folder is created and probed for writing, and a ``--scheduler`` is connected to, before the
first run is computed.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from bayes_featsel._checks import Interval

#: Sizes and seeds as the library bounds them (a C integer, an array length).
POSITIVE = Interval("int", 1, 2**31 - 1)
NON_NEGATIVE = Interval("int", 0, 2**63 - 1)
SECONDS = Interval("real", 0.0, None, closed="neither")


class _Parser(argparse.ArgumentParser):
    """argparse, but a bad value is one line: ``prog: error: message (see prog --help)``."""

    def error(self, message: str):  # noqa: D102 - argparse's own
        self.exit(2, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def _number(constraint: Interval) -> Callable[[str], int | float]:
    """An argparse ``type=`` converter that parses and checks a number against ``constraint``."""

    def convert(text: str) -> int | float:
        try:
            value = int(text) if constraint.kind == "int" else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"must be {constraint.kind_name} {constraint}, got {text!r}"
            ) from None
        if not constraint.contains(value):
            raise argparse.ArgumentTypeError(f"must be {constraint}, got {text}")
        return value

    convert.__name__ = constraint.kind_name  # argparse names the type in some messages
    return convert


def _draws(text: str) -> int:
    """Posterior draws: 0 (none) or at least 2 (an sd and an HDI need two)."""
    value = _number(NON_NEGATIVE)(text)
    if value == 1:
        raise argparse.ArgumentTypeError("must be 0 (no draws) or >= 2 (an HDI needs two)")
    return int(value)


def _tasks(text: str) -> int:
    """Successive tasks of Figs. 4-5: at least ``MIN_TASKS`` (Fig. 4 starts at the second)."""
    from bayes_featsel.experiments.common import MIN_TASKS

    value = _number(POSITIVE)(text)
    if value < MIN_TASKS:
        raise argparse.ArgumentTypeError(
            f"must be at least {MIN_TASKS}, got {value}: the first task has no prior for any "
            "learner, so Fig. 4 compares the priors from the second task on"
        )
    return int(value)


def build_parser() -> argparse.ArgumentParser:
    """Build the argument parser of ``bayes-featsel``."""
    from bayes_featsel import __version__
    from bayes_featsel.domains.registry import specs
    from bayes_featsel.experiments.common import MIN_TASKS, SCALES
    from bayes_featsel.experiments.reproduce import FIGURES, STUDIES, TARGETS
    from bayes_featsel.plots import BANDS

    parser = _Parser(
        prog="bayes-featsel",
        description="Feature selection for action priors (Rosman), with uncertainty.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="rank features with uncertainty on synthetic counts")
    demo.add_argument(
        "--states", type=_number(POSITIVE), default=800, help="synthetic states (default 800)"
    )
    demo.add_argument(
        "--draws", type=_draws, default=500, help="posterior draws, 0 or >= 2 (default 500)"
    )
    demo.add_argument(
        "--seed", type=_number(NON_NEGATIVE), default=0,
        help="seed of the synthetic data and the draws (default 0)",
    )  # fmt: skip

    rep = sub.add_parser(
        "reproduce",
        help="run the paper's experiments (Figures 2-5) or the sensitivity study",
        description="Writes figN.nc, figN.png and summary.md (the paper's claims beside the "
        "measurements of every figN.nc in --out) into --out.",
    )
    rep.add_argument(
        "what", choices=TARGETS, metavar="what",
        help=f"one of {', '.join(TARGETS)}: one figure ({', '.join(FIGURES)}), all of them "
        f"(figures that share a run compute it once), or a study ({', '.join(STUDIES)}: "
        "sensitivity.md, calibration.md)",
    )  # fmt: skip
    rep.add_argument(
        "--scale",
        choices=list(SCALES),
        default="quick",
        help="default sizes: quick (about a minute) or the paper's (default quick)",
    )
    domains = specs()
    judged = " and ".join(name for name, spec in domains.items() if spec.claims is not None)
    rep.add_argument(
        "--domain", choices=list(domains), default="factory",
        help="the domain: " + " or ".join(
            f"{name} ({spec.help}" + (", default)" if spec.default else ")")
            for name, spec in domains.items()
        ) + f"; the paper's claims are judged on {judged or 'none'} only",
    )  # fmt: skip
    feature_sets = sorted({s for spec in domains.values() for s in spec.full_sets})
    rep.add_argument(
        "--feature-set", choices=feature_sets, metavar="NAME",
        help="the domain's full feature set (default its first): " + "; ".join(
            f"for {name} {' or '.join(spec.full_sets)}" for name, spec in domains.items()
        ),
    )  # fmt: skip
    presets = {name: spec for name, spec in domains.items() if spec.presets}
    rep.add_argument(
        "--preset", choices=sorted({p for spec in presets.values() for p in spec.presets}),
        metavar="NAME",
        help="the domain's configuration: " + "; ".join(
            f"for {name} {', '.join(sorted(spec.presets))} (default {spec.default_preset})"
            for name, spec in presets.items()
        ) + " (data/layouts/README.md describes each)",
    )  # fmt: skip
    rep.add_argument(
        "--quick", action="store_true",
        help="calibrate: the study's quick form (its smallest sizes, for a look at the report) "
        "instead of its default size",
    )  # fmt: skip
    rep.add_argument(
        "--training-policy", choices=("optimal", "qlearning"), default="optimal",
        help="the policies counted: optimal (value iteration, default) or qlearning (the "
        "paper's learner: Figs 2-3's training tasks Q-learned for --policy-episodes, Figs 4-5 "
        "count the adaptive learner's own policy)",
    )  # fmt: skip
    rep.add_argument(
        "--policy-episodes", type=_number(POSITIVE), default=100,
        help="Q-learning episodes per training task with --training-policy qlearning "
        "(default 100)",
    )  # fmt: skip
    rep.add_argument("--runs", type=_number(POSITIVE), help="independent runs (paper 10)")
    rep.add_argument(
        "--training-policies", type=_number(POSITIVE), help="Figs 2-3 training policies (paper 80)"
    )
    rep.add_argument(
        "--tasks", type=_tasks,
        help=f"Figs 4-5 successive tasks, at least {MIN_TASKS} (Fig. 4 compares the priors "
        "from the second task on; paper 30)",
    )  # fmt: skip
    rep.add_argument(
        "--episodes", type=_number(POSITIVE), help="Fig 2 episodes per learning curve"
    )
    rep.add_argument(
        "--seed", type=_number(NON_NEGATIVE), default=0, help="root seed (default 0)"
    )
    rep.add_argument("--out", default="results", help="output folder (default ./results)")
    rep.add_argument(
        "--band", choices=BANDS, default="ci",
        help="band of Figs 2 and 4: ci = 95%% bootstrap interval of the mean over runs "
        "(default), quantile = 10-90%% of the runs, sd = the paper's mean +- 1 sd",
    )  # fmt: skip
    rep.add_argument(
        "--workers", type=_number(POSITIVE), help="local processes (default: all cores; 1: serial)"
    )
    rep.add_argument("--scheduler", help="address of a dask.distributed scheduler")
    rep.add_argument(
        "--scheduler-timeout", type=_number(SECONDS), default=10.0, metavar="SECONDS",
        help="how long to try to reach --scheduler (default 10)",
    )  # fmt: skip
    rep.add_argument(
        "--run-timeout", type=_number(SECONDS), default=None, metavar="SECONDS",
        help="stop when the worker processes (local, or --scheduler's) finish no run for this "
        "long (a stopped or hung worker); the finished runs are kept in OUT/runs and the same "
        "command resumes them (default: wait)",
    )  # fmt: skip
    rep.add_argument("--no-progress", action="store_true", help="no progress bars")
    rep.set_defaults(subparser=rep)  # main() reports late checks through rep.error
    return parser


def _prepare_out(out: str) -> str | None:
    """Create the output folder and check that it takes files; the error text, or None."""
    path = Path(out)
    if path.exists() and not path.is_dir():
        return f"{out!r} exists and is not a folder"
    try:
        path.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=path, prefix=".write-test-")
        os.close(fd)
        os.unlink(probe)
    except OSError as err:
        return f"cannot write to {out!r}: {err.strerror or err}"
    return None


def _connect(address: str, timeout: float) -> tuple[Any, str | None]:
    """A dask.distributed Client for ``address``, or the one-line error text."""
    try:
        from distributed import Client
    except ImportError:
        return None, "needs dask.distributed: pip install 'bayes_featsel[dask]'"
    try:
        return Client(address, timeout=timeout), None
    except (OSError, TimeoutError) as err:
        reason = str(err).splitlines()[0] if str(err) else type(err).__name__
        return None, f"cannot reach the scheduler at {address!r} within {timeout:g} s ({reason})"
    except (TypeError, ValueError) as err:
        return None, f"{address!r} is not a scheduler address ({err})"


def _emit(text: str) -> int:
    """Print ``text``; the exit status (1 when the reader closed the pipe, as ``| head`` does).

    The work is done and saved by then, so a closed pipe is not an error worth a traceback:
    the rest of the output goes to ``os.devnull`` (so that the flush at exit does not raise
    again), as the Python documentation recommends for SIGPIPE.
    """
    try:
        print(text)
        sys.stdout.flush()
    except BrokenPipeError:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command == "demo":
        from bayes_featsel.experiments.demo import run_demo

        return _emit(run_demo(n_states=args.states, draws=args.draws, seed=args.seed))

    rep = args.subparser
    from bayes_featsel.domains import get_spec
    from bayes_featsel.experiments.presets import configured
    from bayes_featsel.experiments.reproduce import STUDIES, studied

    spec = get_spec(args.domain)
    offered = spec.full_sets
    if args.feature_set is not None and args.feature_set not in offered:
        rep.error(
            f"argument --feature-set: {args.feature_set!r} is not a feature set of domain "
            f"{args.domain!r} (choose from {', '.join(offered)})"
        )
    if args.what in STUDIES:
        on = studied(args.what)
        if (spec.name, args.feature_set or offered[0]) not in on:
            where = " or ".join(f"{name}'s ({fs})" for name, fs in on) or "no domain's"
            study = {"calibrate": "calibration"}.get(args.what, args.what)
            rep.error(f"argument --domain: the {study} study is the {where} only")
        if args.preset is not None:
            rep.error(f"argument --preset: {args.what} varies the {spec.name}'s configuration "
                      "itself")  # fmt: skip
    if args.preset is not None and args.preset not in spec.presets:
        if not spec.presets:
            rep.error(f"argument --preset: the presets configure the {configured()}, not "
                      f"{args.domain!r}")  # fmt: skip
        rep.error(f"argument --preset: {args.preset!r} is not a preset of domain "
                  f"{args.domain!r} (choose from {', '.join(sorted(spec.presets))})")  # fmt: skip
    if args.quick and args.what != "calibrate":
        rep.error("argument --quick: only for 'calibrate'")
    if Path(args.out).exists() and not Path(args.out).is_dir():
        rep.error(f"argument --out: {args.out!r} exists and is not a folder")
    client = None
    if args.scheduler is not None:  # before the folder is made: a failure leaves nothing
        client, problem = _connect(args.scheduler, args.scheduler_timeout)
        if problem:
            rep.error(f"argument --scheduler: {problem}")
    problem = _prepare_out(args.out)
    if problem:
        if client is not None:
            client.close()
        rep.error(f"argument --out: {problem}")
    import time

    from bayes_featsel.experiments.reproduce import reproduce
    from bayes_featsel.experiments.runner import RunsLost
    from bayes_featsel.io import LockedError

    t0 = time.perf_counter()
    try:
        reproduce(
            args.what, scale=args.scale, runs=args.runs,
            training_policies=args.training_policies, tasks=args.tasks,
            episodes=args.episodes, seed=args.seed, out=args.out, workers=args.workers,
            scheduler=client, progress=not args.no_progress, band=args.band,
            domain=args.domain, feature_set=args.feature_set, preset=args.preset,
            quick=args.quick, training_policy=args.training_policy,
            policy_episodes=args.policy_episodes, run_timeout=args.run_timeout,
        )  # fmt: skip
    except RunsLost as err:  # a dead or stopped worker: one line, the finished runs kept
        print(f"bayes-featsel reproduce: error: {err}", file=sys.stderr)
        return 1
    except LockedError as err:  # another study holds the folder: one line, nothing computed
        rep.error(f"argument --out: {err.strerror}")
    finally:
        if client is not None:
            client.close()
    target = {"sensitivity": "sensitivity.md", "calibrate": "calibration.md"}.get(
        args.what, "summary.md"
    )
    return _emit(f"wrote {args.out}/{target} in {time.perf_counter() - t0:.1f} s\n"
                 + Path(args.out, target).read_text(encoding="utf-8"))


if __name__ == "__main__":
    sys.exit(main())
