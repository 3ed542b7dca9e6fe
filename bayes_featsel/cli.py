"""Command line: ``bayes-featsel demo`` and ``bayes-featsel reproduce ...`` (floor 5)."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence


def build_parser() -> argparse.ArgumentParser:
    """Build the argument parser of ``bayes-featsel``."""
    parser = argparse.ArgumentParser(
        prog="bayes-featsel",
        description="Feature selection for action priors (Rosman), with uncertainty.",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="rank features with uncertainty on synthetic counts")
    demo.add_argument("--states", type=int, default=1500, help="synthetic states (default 1500)")
    demo.add_argument("--draws", type=int, default=500, help="posterior draws (default 500)")
    demo.add_argument("--seed", type=int, default=0)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    args = build_parser().parse_args(argv)
    if args.command == "demo":
        from bayes_featsel.demo import run_demo

        print(run_demo(n_states=args.states, draws=args.draws, seed=args.seed))
    return 0


if __name__ == "__main__":
    sys.exit(main())
