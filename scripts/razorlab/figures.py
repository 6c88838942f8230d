"""Draw each experiment's figure from its CSV alone (PNG for the report, PDF for print).

An experiment may bring its own module razorlab/plots/<name>.py with plot(), table() and
compare(); the others get the generic module. Keeping figures a function of the CSV means
anyone can redraw them from results/ without the renderer.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType

import matplotlib

matplotlib.use("Agg")  # no display on build machines; must precede pyplot
import matplotlib.pyplot as plt  # noqa: E402

from . import analysis  # noqa: E402


@dataclass(frozen=True)
class FigureContext:
    """Where a plot reads images from and writes its files to."""

    name: str
    results_dir: Path
    out_dir: Path


def plot_module(name: str) -> ModuleType:
    """The experiment's own plots module, or the generic one when it has none."""
    try:
        return importlib.import_module(f"razorlab.plots.{name}")
    except ModuleNotFoundError as err:
        if err.name != f"razorlab.plots.{name}":
            raise
        return importlib.import_module("razorlab.plots.generic")


def save(fig: "plt.Figure", ctx: FigureContext, stem: str | None = None) -> list[Path]:
    """Save a figure as PNG and PDF under out_dir and close it; return the paths."""
    ctx.out_dir.mkdir(parents=True, exist_ok=True)
    stem = stem or ctx.name
    paths = [ctx.out_dir / f"{stem}.png", ctx.out_dir / f"{stem}.pdf"]
    fig.savefig(paths[0], dpi=150, bbox_inches="tight")
    fig.savefig(paths[1], bbox_inches="tight")
    plt.close(fig)
    return paths


def busy_note(df) -> str:
    """A title line saying the machine was busy during a timing run (empty when it was not)."""
    load = analysis.other_load(df)
    if load is None or load[0] < analysis.BUSY_CORES:
        return ""
    return f"\nMACHINE BUSY: other processes kept a median {load[0]:.2f} cores busy, timings disturbed"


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
