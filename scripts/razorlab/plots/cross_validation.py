"""Cross-validation of Razor and the Embree tracer: image error of each against Razor's image."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from .. import accuracy
from .base import FigureContext, plt, save

REFERENCE = {"setting": "converged", "variant": "full"}
RESULTS_DIR = Path(__file__).resolve().parents[3] / "results"

BOUND_RELATIVE_RMSE = 0.05
BOUND_FLIP = 0.05


def with_errors(df: pd.DataFrame, results_dir: Path = RESULTS_DIR) -> pd.DataFrame:
    """df with image_relative_rmse / image_mean_flip against Razor's image (NaN where unreadable)."""
    if "image_relative_rmse" in df:
        return df
    try:
        return accuracy.add_image_errors(df, results_dir, REFERENCE)
    except Exception as err:  # an unreadable image: no numbers rather than no report
        out = df.copy()
        for col in accuracy.ERROR_COLUMNS:
            out[col] = float("nan")
        out["image_error_note"] = str(err)
        return out


def table(df: pd.DataFrame, results_dir: Path = RESULTS_DIR) -> pd.DataFrame:
    df = with_errors(df, results_dir)
    ok = df[df.get("status", "ok") == "ok"] if "status" in df else df
    cols = [c for c in ["scene", "scene_size", "variant", "width", "height", "spp", "image_relative_rmse",
                        "image_mean_flip", "image_rmse", "time_total_s"] if c in ok]
    tab = ok[cols].drop_duplicates(subset=[c for c in ["scene", "scene_size", "variant"] if c in ok])
    if "image_relative_rmse" in tab:
        tab = tab.assign(within_bound=(tab["image_relative_rmse"] <= BOUND_RELATIVE_RMSE)
                         & (tab["image_mean_flip"] <= BOUND_FLIP))
    return tab.sort_values([c for c in ["scene", "variant"] if c in tab]).reset_index(drop=True)


def plot(df: pd.DataFrame, ctx: FigureContext) -> list[Path]:
    tab = table(df, ctx.results_dir)
    tab = tab[tab["variant"] != "full"] if "variant" in tab else tab
    labels = [f"{r['scene']} {r['variant']}" for _, r in tab.iterrows()]
    fig, ax = plt.subplots(figsize=(7, 0.45 * len(tab) + 1.5))
    y = range(len(tab))
    ax.barh([i + 0.2 for i in y], tab.get("image_relative_rmse", 0), height=0.4, label="relative RMSE")
    ax.barh([i - 0.2 for i in y], tab.get("image_mean_flip", 0), height=0.4, label="mean FLIP")
    ax.axvline(BOUND_RELATIVE_RMSE, color="k", linestyle="--", linewidth=1, label="bound (0.05)")
    ax.set_yticks(list(y))
    ax.set_yticklabels(labels)
    ax.set_xlabel("error against Razor's image")
    ax.legend(fontsize=8)
    ax.set_title("Cross-validation: Embree tracer vs Razor", fontsize=9)
    return save(fig, ctx)


def compare(df: pd.DataFrame) -> list:
    return []


def notes(df: pd.DataFrame) -> list[str]:
    return [f"Bound: relative RMSE <= {BOUND_RELATIVE_RMSE} and mean FLIP <= {BOUND_FLIP} against "
            "Razor's image with the same sample seed (the pre-tessellated `embree` variant; "
            "`embree_subdiv` intersects Embree's own tessellation of the limit surface)."]
