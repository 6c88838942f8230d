#!/usr/bin/env python3
"""Draw each experiment's figure (PNG and PDF) from its CSV in results/ alone.

  scripts/make_figures.py                      # every results/*.csv
  scripts/make_figures.py parallel_speedup --results results --out paper_figures
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from razorlab import figures, spec  # noqa: E402


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("names", nargs="*", help="experiments (default: every CSV in --results)")
    p.add_argument("--results", type=Path, default=spec.REPO_ROOT / "results")
    p.add_argument("--out", type=Path, default=spec.REPO_ROOT / "paper_figures")
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    names = args.names or sorted(figures.results_csvs(args.results))
    if not names:
        print(f"make_figures: no CSV in {args.results}", file=sys.stderr)
        return 1
    status = 0
    for name in names:
        try:
            for path in figures.make_figure(name, args.results, args.out):
                print(path)
        except FileNotFoundError as err:
            print(f"make_figures: {err}", file=sys.stderr)
            status = 1
    return status


if __name__ == "__main__":
    sys.exit(main())
