"""Rays/s per core of Razor and of the Embree tracer (paper 5.1, issue 6), side by side.

Trace only: rays_total / time_trace_s; with build: rays_total / time_total_s; both divided by
the thread count. Traversal only: rays_total / (time_trace_s - time_lazy_build_s), the trace
without what a lazy engine builds inside its queries (an eager tracer's trace holds no build:
this is the column that compares traversal with traversal). Razor's ratio to each Embree variant
is computed row by row from the same run's medians (the issue's target: Razor's trace-only rays/s
at least 0.5x Embree's).
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from .. import analysis, paper
from .base import FigureContext, plt, save

METRICS = ["time_total_s", "time_trace_s", "time_lazy_build_s", "time_build_s", "rays_total", "micropolygons",
           "built_memory_bytes"]
RATES = ["trace_rays_per_s_per_core", "traversal_rays_per_s_per_core", "rays_per_s_per_core_with_build"]
RAZOR = "full"


def table(df: pd.DataFrame) -> pd.DataFrame:
    med = analysis.medians(df, METRICS)
    med["trace_rays_per_s_per_core"] = med["rays_total"] / med["time_trace_s"] / med["threads"]
    med["rays_per_s_per_core_with_build"] = med["rays_total"] / med["time_total_s"] / med["threads"]
    # Runs older than the column (results made before it) have no traversal-only rate.
    lazy = med["time_lazy_build_s"] if "time_lazy_build_s" in med else float("nan")
    med["traversal_rays_per_s_per_core"] = med["rays_total"] / (med["time_trace_s"] - lazy) / med["threads"]
    keys = [c for c in ["scene", "scene_size", "width", "height", "quality", "threads"] if c in med]
    razor = med[med["variant"] == RAZOR].set_index(keys)
    for col in RATES:
        ref = med.set_index(keys).index.map(razor[col].to_dict().get) if len(razor) else None
        med[f"razor_over_this_{col}"] = (pd.Series(list(ref), index=med.index, dtype=float) / med[col]
                                          if ref is not None else float("nan"))
    cols = keys + ["variant", *RATES, *[f"razor_over_this_{c}" for c in RATES], "time_build_s",
                   "time_lazy_build_s", "time_total_s", "micropolygons", "built_memory_bytes", "n"]
    return med[[c for c in cols if c in med]].reset_index(drop=True)


def plot(df: pd.DataFrame, ctx: FigureContext) -> list[Path]:
    tab = table(df)
    labels = [f"{r['scene']} {r['variant']}" for _, r in tab.iterrows()]
    fig, ax = plt.subplots(figsize=(7, 0.5 * len(tab) + 1.5))
    y = range(len(tab))
    ax.barh([i + 0.2 for i in y], tab["trace_rays_per_s_per_core"] / 1e6, height=0.4, label="trace only")
    ax.barh([i - 0.2 for i in y], tab["rays_per_s_per_core_with_build"] / 1e6, height=0.4, label="with build")
    ax.set_yticks(list(y))
    ax.set_yticklabels(labels)
    ax.set_xlabel("Mrays/s per core (median of repetitions)")
    ax.legend()
    cpu = analysis.machine_summary(df)
    ax.set_title(f"Razor vs the Embree tracer, rays/s per core ({cpu['cpu']})", fontsize=9)
    return save(fig, ctx)


def compare(df: pd.DataFrame) -> list[paper.Comparison]:
    tab = table(df)
    ref = paper.anchor("rays_per_s_1_core_courtyard64")
    out = []
    for _, r in tab[tab["variant"] == RAZOR].iterrows():
        like = r["scene"] == "courtyard" and r.get("scene_size") == 64 and r["width"] == 1024
        out.append(paper.Comparison(
            quantity=f"Razor rays/s per core with build, {r['scene']} size {r.get('scene_size')}",
            paper=ref["value"], ours=float(r["rays_per_s_per_core_with_build"]), unit="rays/s",
            sense="higher", ours_conditions=f"{int(r['width'])}x{int(r['height'])}, {r['quality']}, "
            f"{int(r['threads'])} thread(s)", paper_conditions=ref["conditions"], source=ref["source"],
            like_for_like=bool(like), scale=analysis.scale_of(df, r),
            caveats=[] if like else ["Smaller scene and image than the paper's Courtyard64 at 1024x1024."]))
    target = paper.anchor("issue6_razor_over_embree_trace_rays")
    for _, r in tab[tab["variant"].str.startswith("embree")].iterrows():
        out.append(paper.Comparison(
            quantity=f"Razor / {r['variant']} trace-only rays/s, {r['scene']}",
            paper=target["value"], ours=float(r["razor_over_this_trace_rays_per_s_per_core"]), unit="x",
            sense="higher", ours_conditions="same rays, same run, median of repetitions",
            paper_conditions=target["conditions"], source=target["source"],
            scale=analysis.scale_of(df, r)))
    return out


def ablation_sentences(tab: pd.DataFrame) -> list[str]:
    """Razor (full) against its own ablations in the table (single_ray: no packets;
    patch_lattices: no multi-scale tree), as whole-frame time ratios: above 1, full is faster."""
    out = []
    for _, r in tab[(tab["variant"] != RAZOR) & ~tab["variant"].str.startswith("embree")].iterrows():
        full = tab[(tab["variant"] == RAZOR) & (tab["scene"] == r["scene"])]
        if full.empty:
            continue
        ratio = float(r["time_total_s"]) / float(full["time_total_s"].iloc[0])
        out.append(f"{r['scene']}: {r['variant']} takes {ratio:.2f}x the full variant's frame time "
                   f"({float(r['time_total_s']):.2f} s against {float(full['time_total_s'].iloc[0]):.2f} s, medians).")
    return out


def notes(df: pd.DataFrame) -> list[str]:
    return ["Razor's trace time includes its lazy builds (they run inside visibility queries); "
            "the Embree tracer builds everything before the first ray, so its trace-only figure "
            "excludes its build and the with-build figure is the fair whole-frame one."] + ablation_sentences(table(df))
