"""Razor against the Embree tracer at batch-render settings (paper Figure 7, Mental Ray's place).

The speedup is the Embree tracer's median whole-frame time over Razor's, per scene, from the
same run; the paper's Razor was 3.6x-7.3x faster than Mental Ray.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from .. import analysis, paper
from .base import FigureContext, plt, save

METRICS = ["time_total_s", "time_build_s", "time_trace_s", "time_shade_s", "rays_total",
           "built_memory_bytes"]
RAZOR = "full"


def table(df: pd.DataFrame) -> pd.DataFrame:
    med = analysis.medians(df, METRICS)
    # A key no row gives (spp where the quality preset sets it) would hold NaN, which never
    # equals itself: Razor's row would match nothing.
    keys = [c for c in ["scene", "scene_size", "width", "height", "quality", "threads", "spp"]
            if c in med and med[c].notna().all()]
    razor = med[med["variant"] == RAZOR].set_index(keys)["time_total_s"].to_dict()
    med["razor_speedup_over_this"] = [t / razor[k] if k in razor and razor[k] > 0 else float("nan")
                                      for k, t in zip(med.set_index(keys).index, med["time_total_s"])]
    cols = keys + ["variant", "time_total_s", "time_build_s", "time_trace_s", "time_shade_s",
                   "razor_speedup_over_this", "rays_total", "built_memory_bytes", "n"]
    return med[[c for c in cols if c in med]].reset_index(drop=True)


def plot(df: pd.DataFrame, ctx: FigureContext) -> list[Path]:
    tab = table(df)
    labels = [f"{r['scene']} {r['variant']}" for _, r in tab.iterrows()]
    fig, ax = plt.subplots(figsize=(7, 0.5 * len(tab) + 1.5))
    left = pd.Series(0.0, index=tab.index)
    for part in ["time_build_s", "time_trace_s", "time_shade_s"]:
        if part in tab:
            ax.barh(labels, tab[part], left=left, label=part.replace("time_", "").replace("_s", ""))
            left = left + tab[part].fillna(0)
    ax.set_xlabel("median whole-frame time (s)")
    ax.legend()
    ax.set_title("Razor vs the Embree tracer (Figure 7 setting, scaled)", fontsize=9)
    return save(fig, ctx)


def compare(df: pd.DataFrame) -> list[paper.Comparison]:
    tab = table(df)
    ref = paper.anchor("batch_speedup_vs_mental_ray")
    out = []
    for _, r in tab[tab["variant"] != RAZOR].iterrows():
        like = r["width"] == 1024 and r.get("quality") == "batch" and r["threads"] == 2
        out.append(paper.Comparison(
            quantity=f"Razor speedup over the {r['variant']} tracer, {r['scene']}",
            paper=ref["value"], ours=float(r["razor_speedup_over_this"]), unit="x", sense="higher",
            ours_conditions=f"{int(r['width'])}x{int(r['height'])}, {r.get('quality')} quality, "
            f"{int(r['threads'])} threads, vs Embree 3", paper_conditions=ref["conditions"],
            source=ref["source"], like_for_like=False, scale=analysis.scale_of(df, r),
            caveats=["The paper's baseline is Mental Ray (2007), ours is an Embree 3 tracer with "
                     "Razor's shading: a faster baseline than the paper's."]
            + ([] if like else ["Smaller image than the paper's 1024x1024."])))
    return out


def notes(df: pd.DataFrame) -> list[str]:
    return ["Both renderers at `batch` quality: 16 spp, 96 shadow rays per pixel per light (the "
            "paper's Figure 7 setting), two area lights, two threads."]
