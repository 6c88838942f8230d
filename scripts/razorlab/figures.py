"""Draw each experiment's figure from its CSV alone (PNG for the report, PDF for print).

An experiment may bring its own module razorlab/plots/<name>.py with plot(), table() and
compare(); the others get the generic module. Keeping figures a function of the CSV means
anyone can redraw them from results/ without the renderer. What the plots modules draw with
(FigureContext, pyplot, save) lives in plots/base.py, so that they never import this module back.
"""

from __future__ import annotations

import importlib
from pathlib import Path
from types import ModuleType

from . import analysis
from .plots.base import FigureContext, plt, save


def plot_module(name: str) -> ModuleType:
    """The experiment's own plots module, or the generic one when it has none."""
    try:
        return importlib.import_module(f"razorlab.plots.{name}")
    except ModuleNotFoundError as err:
        if err.name != f"razorlab.plots.{name}":
            raise
        return importlib.import_module("razorlab.plots.generic")


def results_csvs(results_dir: Path) -> dict[str, Path]:
    """Every experiment CSV in a results folder, by experiment name."""
    return {p.stem: p for p in sorted(Path(results_dir).glob("*.csv"))}


def make_figure(name: str, results_dir: Path, out_dir: Path) -> list[Path]:
    """Draw one experiment's figure from results/<name>.csv."""
    csv = Path(results_dir) / f"{name}.csv"
    if not csv.exists():
        raise FileNotFoundError(f"no results for {name!r}: {csv} does not exist")
    df = analysis.load(csv)
    ctx = FigureContext(name=name, results_dir=Path(results_dir), out_dir=Path(out_dir))
    if analysis.ok_rows(df).empty:
        return [_no_data_figure(ctx, df)]
    return plot_module(name).plot(df, ctx)


def _no_data_figure(ctx: FigureContext, df) -> Path:
    """A placeholder that says why there is no figure (every job failed)."""
    fig, ax = plt.subplots(figsize=(6, 2))
    ax.axis("off")
    ax.text(0.5, 0.5, f"{ctx.name}: no successful job ({len(df)} failed rows)",
            ha="center", va="center")
    return save(fig, ctx)[0]
