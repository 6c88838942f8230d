"""What geometric accuracy costs in time: error against frame time, one point per micropolygon
size target, per scene; the Pareto front (no other setting both faster and more accurate) is
drawn as a line. Left: geometric error (mean distance of camera hits from the quarter-pixel
reference surface, in pixels); right: image error against the reference render (relative
RMSE)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from .. import analysis
from .base import FigureContext, plt, save

METRICS = ["time_total_s", "micropolygons", "geometric_error_mean_pixels", "geometric_error_p99_pixels",
           "geometric_error_silhouette_changes", "image_relative_rmse", "image_mean_flip"]
REFERENCE = "reference"


def _mp(setting: str) -> float:
    """mp8 -> 8.0; the reference's target is in its args."""
    return float(setting[2:]) if isinstance(setting, str) and setting.startswith("mp") else float("nan")


def table(df: pd.DataFrame) -> pd.DataFrame:
    med = analysis.medians(analysis.ok_rows(df), [m for m in METRICS if m in df.columns])
    if "setting" not in med:
        return med
    med = med.assign(micropolygon_pixels=med["setting"].map(_mp))
    keep = ["scene", "variant", "setting", "micropolygon_pixels", *[m for m in METRICS if m in med.columns], "n"]
    med = med[[c for c in keep if c in med.columns]]
    return med.sort_values(["scene", "variant", "time_total_s"]).reset_index(drop=True)


def plot(df: pd.DataFrame, ctx: FigureContext) -> list[Path]:
    tab = table(df)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    panels = [("geometric_error_mean_pixels", "geometric error (mean, pixels)"),
              ("image_relative_rmse", "image error (relative RMSE)")]
    for ax, (col, label) in zip(axes, panels):
        swept = tab[tab["setting"] != REFERENCE] if "setting" in tab else tab.iloc[0:0]
        if col in swept:
            swept = swept[swept[col] > 0]  # log axes; the reference itself has error 0
        if col not in tab or swept.empty:
            ax.text(0.5, 0.5, f"no positive {col} in the CSV", ha="center", va="center", transform=ax.transAxes)
            continue
        for (scene, variant), part in swept.groupby(["scene", "variant"]):
            name = scene if tab["variant"].nunique() == 1 else f"{scene} ({variant})"
            points = ax.scatter(part["time_total_s"], part[col], label=name)
            front = analysis.pareto_front(part, "time_total_s", col)
            if not front.empty:
                ax.plot(front["time_total_s"], front[col], color=points.get_facecolor()[0], linewidth=1)
            for _, row in part.iterrows():
                ax.annotate(f"{row['micropolygon_pixels']:g}px", (row["time_total_s"], row[col]), fontsize=7,
                            xytext=(3, 3), textcoords="offset points")
        ax.set_xlabel("frame time (s, median)")
        ax.set_ylabel(label)
        ax.set_yscale("log")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("Accuracy against time: the micropolygon size target (labels: edge in pixels)", fontsize=10)
    fig.tight_layout()
    return save(fig, ctx)


def compare(df: pd.DataFrame) -> list:
    return []  # the paper gives no accuracy numbers


def notes(df: pd.DataFrame) -> list[str]:
    """Per scene: how error and time change from the coarsest to the finest swept setting."""
    tab = table(df)
    lines = []
    if "geometric_error_mean_pixels" not in tab:
        return lines
    for scene, part in tab[tab["setting"] != REFERENCE].groupby("scene"):
        part = part.sort_values("micropolygon_pixels")
        fine, coarse = part.iloc[0], part.iloc[-1]
        lines.append(
            f"{scene}: from {coarse['micropolygon_pixels']:g} px to {fine['micropolygon_pixels']:g} px micropolygons "
            f"the geometric error falls {coarse['geometric_error_mean_pixels']:.3g} -> "
            f"{fine['geometric_error_mean_pixels']:.3g} px and the image error "
            f"{coarse.get('image_relative_rmse', float('nan')):.3g} -> {fine.get('image_relative_rmse', float('nan')):.3g}, "
            f"for {fine['time_total_s'] / coarse['time_total_s']:.2f}x the frame time and "
            f"{fine['micropolygons'] / coarse['micropolygons']:.1f}x the micropolygons.")
    return lines
