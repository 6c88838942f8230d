"""Split-phase against hit-point shading (paper 5.5): shader work per camera sample and frame
time per micropolygon size target, the two variants side by side."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from .. import analysis, paper
from .base import FigureContext, plt, save

METRICS = ["time_total_s", "time_shade_s", "phase_one_vertices", "shader_evaluations", "texture_lookups",
           "shaded_hits", "rays_camera", "micropolygons", "image_relative_rmse", "image_mean_flip"]


def table(df: pd.DataFrame) -> pd.DataFrame:
    med = analysis.medians(analysis.ok_rows(df), [m for m in METRICS if m in df.columns])
    if med.empty:
        return med
    # The shader's work, whichever variant: phase-one vertices (split) or evaluations (hit).
    med["shader_points"] = med.get("phase_one_vertices", 0) + med.get("shader_evaluations", 0)
    if "rays_camera" in med and "variant" in med:
        med["shader_points_per_camera_ray"] = med["shader_points"] / med["rays_camera"]
    keep = ["scene", "variant", "setting", "width", "height", *METRICS, "shader_points",
            "shader_points_per_camera_ray", "n"]
    return med[[c for c in keep if c in med.columns]].sort_values(["scene", "setting", "variant"]).reset_index(drop=True)


def plot(df: pd.DataFrame, ctx: FigureContext) -> list[Path]:
    tab = table(df)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    needed = {"variant", "setting", "shader_points_per_camera_ray", "time_total_s"}
    if needed <= set(tab.columns):
        for variant, part in tab.groupby("variant"):
            part = part.sort_values("setting")
            axes[0].plot(part["setting"], part["shader_points_per_camera_ray"], marker="o", label=variant)
            axes[1].plot(part["setting"], part["time_total_s"], marker="o", label=variant)
        if (tab["shader_points_per_camera_ray"] > 0).any():
            axes[0].set_yscale("log")
    axes[0].set_ylabel("shader points per camera sample")
    axes[1].set_ylabel("frame time (s, median)")
    for ax in axes:
        ax.set_xlabel("micropolygon edge target")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("Split-phase (full) vs hit-point shading (hit_shading)", fontsize=10)
    fig.tight_layout()
    return save(fig, ctx)


def compare(df: pd.DataFrame) -> list:
    tab = table(df)
    if tab.empty or not {"variant", "setting"} <= set(tab.columns):
        return []
    rows = tab[(tab["variant"] == "full") & (tab["setting"] == "mp1.41")]
    if rows.empty or "shader_points_per_camera_ray" not in rows:
        return []
    a = paper.anchor("forest_high_microvertices_per_camera_sample")
    row = rows.iloc[0]
    return [paper.Comparison(
        quantity="phase-one microvertices per camera sample at high quality",
        paper=a["value"], ours=float(row["shader_points_per_camera_ray"]), unit=a["unit"], sense="lower",
        ours_conditions=f"{row['scene']} {int(row['width'])}x{int(row['height'])}, 2-pixel micropolygons, 8 spp",
        paper_conditions=a["conditions"], source=a["source"], like_for_like=False,
        scale=analysis.scale_of(df, row),
        caveats=["Ours is the textured scene, not Forest, and counts coarse points of geomorph blends too."])]


def notes(df: pd.DataFrame) -> list[str]:
    tab = table(df)
    out = []
    if tab.empty or not {"variant", "setting", "time_total_s"} <= set(tab.columns):
        return out
    for setting, part in tab.groupby("setting"):
        v = part.set_index("variant")
        if {"full", "hit_shading"} <= set(v.index):
            s, h = v.loc["full"], v.loc["hit_shading"]
            out.append(f"{setting}: split shades {s['shader_points']:.0f} points vs hit-point "
                       f"{h['shader_points']:.0f} ({s['shader_points'] / max(h['shader_points'], 1):.2f}x); "
                       f"frame time {s['time_total_s']:.3f} s vs {h['time_total_s']:.3f} s "
                       f"({s['time_total_s'] / h['time_total_s']:.2f}x)")
    return out
