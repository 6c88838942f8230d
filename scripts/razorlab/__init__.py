"""razorlab: the experiment harness of Razor (run jobs, tidy CSVs, figures, report).

Modules, in the order data flows:
  spec      experiment declarations (experiments/*.py) and their expansion into jobs
  runner    one job -> rows: runs one renderer process and reads its stats JSON (pure)
  execute   many jobs: local (one at a time or a pool) or on a Dask cluster -> tidy CSV
  analysis  medians over repetitions, speedup and efficiency, the parallel speedup model,
            Pareto fronts: shared by figures and report
  plots/    one optional module per experiment: its figure, its table, its paper comparisons;
            plots/base.py is what they draw with (FigureContext, pyplot on Agg, save)
  paper     the paper's numbers (anchors) and the verdict logic of a comparison
  figures   draws every experiment's figure from its CSV alone (picks plots/<name>.py)
  report    writes paper_figures/REPORT.md from the CSVs
"""
