"""Gallery: a contact sheet of every scene's image, captioned with its time and base patches.

Compared with the paper: Courtyard64's base patches (605K) and micropolygons (24M at
1024x1024, Figure 6), when our run rendered courtyard at size 64.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib.image as mpimg
import pandas as pd

from .. import analysis, paper
from .base import FigureContext, plt, save

METRICS = ["time_total_s", "base_patches", "micropolygons", "rays_total"]
COLUMNS_PER_ROW = 4


def table(df: pd.DataFrame) -> pd.DataFrame:
    """Per scene: resolution, threads, median time, base patches, micropolygons, rays/s."""
    med = analysis.medians(df, METRICS)
    if {"rays_total", "time_total_s"} <= set(med.columns):
        med["rays_per_s"] = med["rays_total"] / med["time_total_s"]
    keep = ["scene", "scene_size", "quality", "width", "height", "threads", "time_total_s",
            "base_patches", "micropolygons", "rays_per_s", "n"]
    return med[[c for c in keep if c in med.columns]]


def _caption(row: pd.Series) -> str:
    """scene (size), then time and base patches: what each image costs."""
    size = f" size {int(row['scene_size'])}" if pd.notna(row.get("scene_size")) else ""
    patches = row.get("base_patches")
    patches_text = f"{int(patches):,} base patches" if pd.notna(patches) else "base patches n/a"
    return f"{row['scene']}{size}\n{row['time_total_s']:.2f} s, {patches_text}"


def _image_rows(df: pd.DataFrame) -> pd.DataFrame:
    """One row per configuration that kept an image (the first repetition, first frame)."""
    rows = analysis.ok_rows(df)
    if "image_png" not in rows:
        return rows.iloc[0:0]
    rows = rows[rows["image_png"].notna()]
    keys = analysis.config_columns(rows)
    return rows.sort_values(["job_index", "frame"]).groupby(keys, dropna=False).head(1)


def plot(df: pd.DataFrame, ctx: FigureContext) -> list[Path]:
    """The contact sheet: images on a grid, a caption under each."""
    rows = _image_rows(df)
    n = max(len(rows), 1)
    cols = min(COLUMNS_PER_ROW, n)
    nrows = math.ceil(n / cols)
    fig, axes = plt.subplots(nrows, cols, figsize=(3.2 * cols, 3.6 * nrows), squeeze=False)
    for ax in axes.flat:
        ax.axis("off")
    for ax, (_, row) in zip(axes.flat, rows.iterrows()):
        path = ctx.results_dir / row["image_png"]
        if path.exists():
            ax.imshow(mpimg.imread(path))
        else:
            ax.text(0.5, 0.5, "image missing", ha="center", va="center", transform=ax.transAxes)
        ax.set_title(_caption(row), fontsize=9, y=-0.02, va="top")
    if rows.empty:
        axes.flat[0].text(0.5, 0.5, "no images in the CSV", ha="center", va="center")
    fig.suptitle("Razor gallery (balanced quality)")
    fig.tight_layout()
    return save(fig, ctx)


def compare(df: pd.DataFrame) -> list[paper.Comparison]:
    """Courtyard64's scene statistics against Figure 6, when we rendered courtyard size 64."""
    tab = table(df)
    if "scene_size" not in tab:
        return []
    court = tab[(tab["scene"] == "courtyard") & (tab["scene_size"] == 64)]
    if court.empty:
        return []
    row = court.iloc[0]
    out = []
    patches = paper.anchor("courtyard64_base_patches")
    out.append(paper.Comparison(
        quantity="Courtyard64 base patches", paper=patches["value"],
        ours=float(row.get("base_patches", math.nan)), unit=patches["unit"], sense="match",
        ours_conditions="our courtyard generator at size 64",
        paper_conditions=patches["conditions"], source=patches["source"],
        scale=analysis.scale_of(df, row), caveats=["Our courtyard is a procedural stand-in for the paper's model, so its patch "
                 "count agrees only as far as the generator was designed to."]))
    micro = paper.anchor("courtyard64_micropolygons")
    res_ok = int(row["width"]) == 1024 and int(row["height"]) == 1024
    one_core = int(row["threads"]) == 1
    caveats = []
    if not one_core:
        caveats.append(f"Ours was counted with {int(row['threads'])} threads, where some "
                       "micropolygons are made twice (the paper counts on one core).")
    if not res_ok:
        caveats.append(f"Ours is at {int(row['width'])}x{int(row['height'])}, the paper's at "
                       "1024x1024; tessellation follows the screen, so the counts differ.")
    out.append(paper.Comparison(
        quantity="Courtyard64 micropolygons", paper=micro["value"],
        ours=float(row.get("micropolygons", math.nan)), unit=micro["unit"], sense="match",
        ours_conditions=f"{int(row['width'])}x{int(row['height'])}, {row['quality']}, "
                        f"{int(row['threads'])} threads",
        paper_conditions=micro["conditions"], source=micro["source"],
        like_for_like=res_ok and one_core, caveats=caveats, scale=analysis.scale_of(df, row)))
    return out
