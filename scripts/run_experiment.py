#!/usr/bin/env python3
"""Run one experiment (experiments/NAME.py) and write results/NAME.csv.

Each job is one renderer process; its stats JSON becomes one CSV row per frame, with every
job parameter, every stats figure (flattened), the binary's switches (from --version) and the
machine's facts. Timing experiments run one job at a time: --jobs N (N > 1) is for non-timing
experiments only and is refused for timing ones unless --force-parallel. A failed job is
recorded with status=failed and the run goes on; the exit status is then 1.

  scripts/run_experiment.py parallel_speedup --preset quick
  scripts/run_experiment.py gallery --preset full --jobs 2
  scripts/run_experiment.py gallery --cluster tcp://scheduler:8786   # workers on a shared FS
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from razorlab import execute, spec  # noqa: E402


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("name", help="experiment name (a file experiments/NAME.py)")
    p.add_argument("--preset", default="quick", choices=spec.PRESET_NAMES)
    p.add_argument("--bin-dir", type=Path, default=spec.REPO_ROOT / "build",
                   help="folder holding razor and razor-<variant> (default: build/)")
    p.add_argument("--out", type=Path, default=spec.REPO_ROOT / "results",
                   help="results folder (default: results/)")
    p.add_argument("--jobs", type=int, default=1,
                   help="renderer processes at once, non-timing experiments only (default 1)")
    p.add_argument("--cluster", metavar="ADDRESS",
                   help="Dask scheduler address, e.g. tcp://host:8786 (default: run locally)")
    p.add_argument("--force-parallel", action="store_true",
                   help="allow --jobs > 1 for a timing experiment (its timings will suffer)")
    p.add_argument("--nproc", type=int,
                   help="resolve thread lists as if this machine had NPROC cores")
    p.add_argument("--experiments-dir", type=Path, default=spec.EXPERIMENTS_DIR)
    p.add_argument("--dry-run", action="store_true", help="list the jobs and exit")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--resume", action="store_true",
                   help="keep the jobs the CSV already holds as finished; run only the rest")
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        exp = spec.load(args.name, args.experiments_dir)
        if args.dry_run:
            for job in spec.expand(exp, args.preset, args.nproc):
                print(f"{job['job_index']:4d} rep {job['repetition']} {job['job_id']}")
            return 0
        print(execute.estimate(exp, args.preset, args.out, args.resume, args.nproc).text(),
              file=sys.stderr)
        summary = execute.run_experiment(
            exp, args.preset, args.bin_dir, args.out, args.jobs, args.cluster, args.nproc,
            args.force_parallel, progress=not args.no_progress, resume=args.resume)
    except (KeyError, ValueError) as err:
        print(f"run_experiment: {err}", file=sys.stderr)
        return 2
    print(summary.text())
    return 0 if summary.ok else 1


if __name__ == "__main__":
    sys.exit(main())
