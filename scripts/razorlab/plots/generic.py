"""The figure, table and (empty) comparisons of an experiment without its own module."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from .. import analysis
from .base import FigureContext, plt, save

METRICS = ["time_total_s", "rays_total", "base_patches", "micropolygons"]


def config_label(row: pd.Series, columns: list[str]) -> str:
    """A compact label of the columns that vary in a table."""
    return " ".join(f"{row[c]}" for c in columns)


def varying(df: pd.DataFrame, columns: list[str]) -> list[str]:
    """The columns whose value is not the same in every row (the ones worth a label)."""
    return [c for c in columns if c in df.columns and df[c].nunique(dropna=False) > 1]


def table(df: pd.DataFrame) -> pd.DataFrame:
    """Median time and rays/s per configuration."""
    med = analysis.medians(df, METRICS)
    if "rays_total" in med and "time_total_s" in med:
        med["rays_per_s"] = med["rays_total"] / med["time_total_s"]
    return med


def plot(df: pd.DataFrame, ctx: FigureContext) -> list[Path]:
    """A horizontal bar per configuration: median total time."""
    tab = table(df)
    labels_from = varying(tab, analysis.config_columns(tab)) or ["scene"]
    labels = [config_label(r, labels_from) for _, r in tab.iterrows()]
    fig, ax = plt.subplots(figsize=(7, 0.4 * len(tab) + 1.5))
    ax.barh(labels, tab["time_total_s"])
    ax.set_xlabel("median total time per run (s)")
    ax.set_title(ctx.name)
    return save(fig, ctx)


def compare(df: pd.DataFrame) -> list:
    """No paper numbers for an experiment without its own module."""
    return []
