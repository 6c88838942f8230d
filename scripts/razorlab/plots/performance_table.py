"""The paper's Figure 6 table: per scene, quality and resolution, frame time, base patches,
micropolygons, microvertices shaded, rays per pixel and rays per second (medians)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from .. import analysis, paper
from .base import FigureContext, plt, save

METRICS = ["time_total_s", "base_patches", "micropolygons", "grid_vertices", "phase_one_vertices", "rays_total",
           "rays_per_second"]


def table(df: pd.DataFrame) -> pd.DataFrame:
    med = analysis.medians(analysis.ok_rows(df), [m for m in METRICS if m in df.columns])
    if med.empty:
        return med
    if {"rays_total", "width", "height"} <= set(med.columns):
        med["rays_per_pixel"] = med["rays_total"] / (med["width"] * med["height"])
    keep = ["scene", "quality", "width", "height", *METRICS, "rays_per_pixel", "n"]
    return med[[c for c in keep if c in med.columns]].sort_values(["scene", "width", "quality"]).reset_index(drop=True)


def plot(df: pd.DataFrame, ctx: FigureContext) -> list[Path]:
    tab = table(df)
    fig, ax = plt.subplots(figsize=(8, 0.3 * len(tab) + 1.5))
    labels = [f"{r.scene} {r.quality} {int(r.width)}^2" for r in tab.itertuples()]
    if "time_total_s" in tab:
        ax.barh(labels, tab["time_total_s"])
    ax.set_xlabel("frame time (s, median)")
    ax.invert_yaxis()
    fig.tight_layout()
    return save(fig, ctx)


def compare(df: pd.DataFrame) -> list:
    tab = table(df)
    if tab.empty:
        return []
    out = []
    forest = tab[(tab["scene"].astype(str).str.startswith("forest")) & (tab["quality"] == "high")]
    if not forest.empty and "grid_vertices" in forest:
        row = forest.sort_values("width").iloc[-1]
        a = paper.anchor("forest_high_microvertices_shaded")
        out.append(paper.Comparison(
            quantity="Forest microvertices (made; phase one shades none without textures)",
            paper=a["value"], ours=float(row["grid_vertices"]), unit=a["unit"], sense="match",
            ours_conditions=f"{int(row['width'])}x{int(row['height'])}, high", paper_conditions=a["conditions"],
            source=a["source"], like_for_like=False, scale=analysis.scale_of(df, row),
            caveats=["Our Forest has no texture maps, so phase one has nothing to shade; lattice vertices made "
                     "stand in for the paper's microvertices shaded."]))
    out += per_pixel_comparisons(df, tab)
    return out


def per_pixel_comparisons(df: pd.DataFrame, tab: pd.DataFrame) -> list:
    """Each scene and quality measured at both 512x512 and 1024x1024: the larger image's frame
    time per pixel over the smaller's (the paper: "significantly less time per pixel")."""
    a = paper.anchor("time_per_pixel_1024_over_512")
    out = []
    if not {"scene", "quality", "width", "height", "time_total_s"} <= set(tab.columns):
        return out
    per_pixel = tab.assign(per_pixel=tab["time_total_s"] / (tab["width"] * tab["height"]))
    for (scene, quality), rows in per_pixel.groupby(["scene", "quality"], sort=True):
        by_width = rows.set_index("width")
        if not {512, 1024} <= set(by_width.index):
            continue
        ratio = float(by_width.loc[1024, "per_pixel"] / by_width.loc[512, "per_pixel"])
        large = rows[rows["width"] == 1024].iloc[0]
        out.append(paper.Comparison(
            quantity=f"Frame time per pixel, 1024x1024 over 512x512, {scene}, {quality}",
            paper=a["value"], ours=ratio, unit=a["unit"], sense="lower",
            ours_conditions=f"{quality}, frame time per pixel", paper_conditions=a["conditions"],
            source=a["source"], like_for_like=False, scale=analysis.scale_of(df, large)))
    return out


def notes(df: pd.DataFrame) -> list[str]:
    return []
