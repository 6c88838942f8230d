"""What every plots module draws with: the figure context, pyplot on a display-less backend,
save() and the busy-machine note.

Why a module of its own: figures.py picks a plots module by name, so plots modules must not
import figures.py back; they and figures.py both import this one, and the arrows go one way
(figures -> plots/<name> -> plots/base).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # no display on build machines; must precede pyplot
import matplotlib.pyplot as plt  # noqa: E402

from .. import analysis  # noqa: E402

__all__ = ["FigureContext", "busy_note", "plt", "save"]


@dataclass(frozen=True)
class FigureContext:
    """Where a plot reads images from and writes its files to."""

    name: str
    results_dir: Path
    out_dir: Path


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
