#!/usr/bin/env python3
"""Write paper_figures/REPORT.md: per experiment its figure, our numbers, the paper's.

  scripts/report.py [NAME ...] [--results results] [--out paper_figures]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from razorlab import report, spec  # noqa: E402


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("names", nargs="*", help="experiments (default: every CSV in --results)")
    p.add_argument("--results", type=Path, default=spec.REPO_ROOT / "results")
    p.add_argument("--out", type=Path, default=spec.REPO_ROOT / "paper_figures",
                   help="folder of the figures; REPORT.md is written there")
    p.add_argument("--experiments-dir", type=Path, default=spec.EXPERIMENTS_DIR)
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    path = report.write_report(args.results, args.out, args.names or None, args.experiments_dir,
                               report.paper_scale_beside(args.results))
    print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
