"""Command line: ``bayes-featsel demo`` and ``bayes-featsel reproduce ...`` (floor 5)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path


def build_parser() -> argparse.ArgumentParser:
    """Build the argument parser of ``bayes-featsel``."""
    parser = argparse.ArgumentParser(
        prog="bayes-featsel",
        description="Feature selection for action priors (Rosman), with uncertainty.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="rank features with uncertainty on synthetic counts")
    demo.add_argument("--states", type=int, default=800, help="synthetic states (default 800)")
    demo.add_argument("--draws", type=int, default=500, help="posterior draws (default 500)")
    demo.add_argument("--seed", type=int, default=0)

    rep = sub.add_parser(
        "reproduce",
        help="run the paper's experiments (Figures 2-5) or the sensitivity study",
        description="Writes figN.nc, figN.png and summary.md (the paper's claims beside this "
        "run's measurements) into --out.",
    )
    rep.add_argument("what", choices=["fig2", "fig3", "fig4", "fig5", "all", "sensitivity"])
    rep.add_argument(
        "--scale",
        choices=["quick", "paper"],
        default="quick",
        help="default sizes: quick (about a minute) or the paper's (default quick)",
    )
    rep.add_argument("--runs", type=int, help="independent runs (paper 10)")
    rep.add_argument("--training-policies", type=int, help="Figs 2-3 training policies (paper 80)")
    rep.add_argument("--tasks", type=int, help="Figs 4-5 successive tasks (paper 30)")
    rep.add_argument("--episodes", type=int, help="Fig 2 episodes per learning curve")
    rep.add_argument("--seed", type=int, default=0, help="root seed (default 0)")
    rep.add_argument("--out", default="results", help="output folder (default ./results)")
    rep.add_argument("--workers", type=int, help="local processes (default: all cores; 1: serial)")
    rep.add_argument("--scheduler", help="address of a dask.distributed scheduler")
    rep.add_argument("--no-progress", action="store_true", help="no progress bars")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    args = build_parser().parse_args(argv)
    if args.command == "demo":
        from bayes_featsel.demo import run_demo

        print(run_demo(n_states=args.states, draws=args.draws, seed=args.seed))
    elif args.command == "reproduce":
        import time

        from bayes_featsel.experiments.reproduce import reproduce

        t0 = time.perf_counter()
        reproduce(
            args.what, scale=args.scale, runs=args.runs,
            training_policies=args.training_policies, tasks=args.tasks,
            episodes=args.episodes, seed=args.seed, out=args.out, workers=args.workers,
            scheduler=args.scheduler, progress=not args.no_progress,
        )  # fmt: skip
        target = "sensitivity.md" if args.what == "sensitivity" else "summary.md"
        print(f"wrote {args.out}/{target} in {time.perf_counter() - t0:.1f} s")
        print(Path(args.out, target).read_text(encoding="utf-8"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
