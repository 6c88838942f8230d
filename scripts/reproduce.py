#!/usr/bin/env python3
"""Reproduce everything: run every experiment (or one), draw the figures, write the report.

  scripts/reproduce.py                          # quick preset of every experiment
  scripts/reproduce.py --preset full            # the paper-sized runs
  scripts/reproduce.py --experiment gallery
  scripts/reproduce.py --preset full --resume   # go on where an interrupted run stopped

The quick preset of all experiments together is designed to finish within about 20 minutes
on a 2-core machine; each experiment's file documents its own expected time and budget, and
the summary printed at the end sets the measured time beside that budget.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from razorlab import execute, figures, report, spec  # noqa: E402


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--preset", default="quick", choices=spec.PRESET_NAMES)
    p.add_argument("--experiment", action="append", metavar="NAME",
                   help="run only this experiment (repeatable; default: all)")
    p.add_argument("--bin-dir", type=Path, default=spec.REPO_ROOT / "build")
    p.add_argument("--results", type=Path, default=spec.REPO_ROOT / "results")
    p.add_argument("--out", type=Path, default=spec.REPO_ROOT / "paper_figures")
    p.add_argument("--jobs", type=int, default=1,
                   help="parallel renderer processes for non-timing experiments (default 1)")
    p.add_argument("--cluster", metavar="ADDRESS", help="Dask scheduler address")
    p.add_argument("--experiments-dir", type=Path, default=spec.EXPERIMENTS_DIR)
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--resume", action="store_true",
                   help="keep the jobs each CSV already holds as finished; run only the rest")
    return p.parse_args(argv)


def budget_note(exp: spec.Experiment, preset: str, wall_s: float) -> str:
    """The measured time beside the experiment's declared budget."""
    budget = exp.preset(preset).budget_s
    if budget is None:
        return ""
    flag = "within" if wall_s <= budget else "OVER"
    return f" ({flag} budget of {budget:.0f} s)"


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    t0 = time.perf_counter()
    known = spec.discover(args.experiments_dir)
    names = args.experiment or sorted(known)
    missing = [n for n in names if n not in known]
    if missing:
        print(f"reproduce: unknown experiments {missing} (known: {sorted(known)})",
              file=sys.stderr)
        return 2
    # What is left and how long it should take, before anything runs.
    estimates = [execute.estimate(known[n], args.preset, args.results, args.resume) for n in names]
    print(f"== plan: preset {args.preset} ==")
    for e in estimates:
        print(f"  {e.text()}")
    left = sum(e.seconds for e in estimates)
    print(f"  estimate: about {left:.0f} s ({left / 60:.1f} min) from measured times of earlier "
          f"runs where there are any, else the declared budgets", flush=True)
    summaries = []
    for name in names:
        exp = known[name]
        parallel = 1 if exp.timing else args.jobs
        summary = execute.run_experiment(exp, args.preset, args.bin_dir, args.results,
                                         parallel, args.cluster,
                                         progress=not args.no_progress, resume=args.resume)
        print(summary.text(budget_note(exp, args.preset, summary.wall_s)), flush=True)
        summaries.append(summary)
    drawn = []
    for name in names:
        drawn += figures.make_figure(name, args.results, args.out)
    # The report covers every experiment whose CSV the results folder holds, not only those run
    # now (`--experiment` reruns one section and keeps the others), and sets its verdicts beside
    # paper scale's where those results are in their usual place, <results>/full (FULL=1).
    beside = report.paper_scale_beside(args.results)
    report_path = report.write_report(args.results, args.out, None, args.experiments_dir, beside)
    total = time.perf_counter() - t0
    ok = all(s.ok for s in summaries)
    print("\n== reproduce summary ==")
    for s in summaries:
        print(f"  {s.experiment:20s} {s.jobs - len(s.failed):4d}/{s.jobs:<4d} jobs ok "
              f"{s.wall_s:8.1f} s")
    print(f"  figures: {len(drawn)} files in {args.out}")
    print(f"  report:  {report_path}")
    print(f"  total:   {total:.1f} s ({total / 60:.1f} min), preset {args.preset}, "
          f"{'all jobs ok' if ok else 'SOME JOBS FAILED'}")
    if set(names) == set(known):
        # The whole preset against its promise (spec.PRESET_BUDGET_S: an idle 2-core machine).
        budget = spec.PRESET_BUDGET_S[args.preset]
        kept = sum(s.resumed for s in summaries)
        if kept:
            print(f"  budget:  not judged: {kept} jobs were kept from an earlier run")
        else:
            print(f"  budget:  {'within' if total <= budget else 'OVER'} the {args.preset} preset's "
                  f"{budget / 60:.0f} min")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
