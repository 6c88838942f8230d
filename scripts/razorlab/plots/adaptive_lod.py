"""Adaptive vs uniform LOD (Figure 9): each measure as uniform / adaptive, beside the paper's.

Time and memory come from the "frame" setting (medians over repetitions); cache misses from the
profiled crop ("cachegrind" setting; the cache_tool column says whether perf or cachegrind
counted). Memory is shown two ways: the geometry built for the frame (lattices, BVHs, tree:
built_memory_bytes) and the process's peak resident set (which includes the program itself).
"""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd

from .. import analysis, paper
from .base import FigureContext, plt, save

MEASURES = [
    # column, label, setting that measures it, paper anchor
    ("time_total_s", "frame time", "frame", "figure9_time_ratio"),
    ("built_memory_bytes", "geometry memory", "frame", "figure9_memory_ratio"),
    ("peak_memory_bytes", "peak resident memory", "frame", "figure9_memory_ratio"),
    ("micropolygons", "micropolygons", "frame", None),
    ("cache_ll_misses", "last-level cache misses", "cachegrind", "figure9_l2_miss_ratio"),
]
ADAPTIVE, UNIFORM = "full", "uniform_lod"


def _medians(df: pd.DataFrame) -> pd.DataFrame:
    cols = [m[0] for m in MEASURES if m[0] in df.columns]
    return analysis.medians(analysis.ok_rows(df), cols)


def table(df: pd.DataFrame) -> pd.DataFrame:
    """Per measure: adaptive, uniform, and their ratio."""
    med = _medians(df)
    rows = []
    for col, label, setting, _ in MEASURES:
        if col not in med or "setting" not in med:
            continue
        part = med[med["setting"] == setting].set_index("variant")[col]
        if ADAPTIVE not in part or UNIFORM not in part:
            continue
        a, u = float(part[ADAPTIVE]), float(part[UNIFORM])
        rows.append({"measure": label, "setting": setting, "adaptive": a, "uniform": u,
                     "uniform_over_adaptive": u / a if a else math.nan})
    return pd.DataFrame(rows)


def plot(df: pd.DataFrame, ctx: FigureContext) -> list[Path]:
    """Bars of uniform / adaptive per measure, the paper's ratio as a marker."""
    tab = table(df)
    fig, ax = plt.subplots(figsize=(7, 3.8))
    if tab.empty:
        ax.text(0.5, 0.5, "no adaptive/uniform pair in the CSV", ha="center", va="center")
    else:
        x = range(len(tab))
        ax.bar(x, tab["uniform_over_adaptive"], color="#4477aa", label="ours (uniform / adaptive)")
        for i, row in tab.iterrows():
            anchor = next(m[3] for m in MEASURES if m[1] == row["measure"])
            if anchor:
                ax.plot(i, paper.anchor(anchor)["value"], "D", color="#cc6677",
                        label="paper" if i == 0 else None)
            ax.text(i, row["uniform_over_adaptive"], f"{row['uniform_over_adaptive']:.1f}x",
                    ha="center", va="bottom", fontsize=8)
        ax.set_xticks(list(x), tab["measure"], rotation=15, fontsize=8)
        ax.set_yscale("log")
        ax.axhline(1, color="k", linewidth=0.8)
        ax.set_ylabel("uniform / adaptive")
        ax.legend(fontsize=8)
    tool = ", ".join(sorted(set(df.get("cache_tool", pd.Series(dtype=str)).dropna()))) or "none"
    fig.suptitle(f"Adaptive vs uniform LOD, shadow wall (cache misses counted by {tool})", fontsize=10)
    fig.tight_layout()
    return save(fig, ctx)


def compare(df: pd.DataFrame) -> list[paper.Comparison]:
    tab = table(df)
    out = []
    ok = analysis.ok_rows(df)
    res = f"{int(ok['width'].iloc[0])}x{int(ok['height'].iloc[0])}" if not ok.empty else "?"
    tool = ", ".join(sorted(set(ok.get("cache_tool", pd.Series(dtype=str)).dropna())))
    for _, row in tab.iterrows():
        anchor_name = next(m[3] for m in MEASURES if m[1] == row["measure"])
        if not anchor_name:
            continue
        ref = paper.anchor(anchor_name)
        caveats = ["Our shadow-wall scene is a procedural stand-in for the paper's, on a different CPU."]
        if row["setting"] == "cachegrind":
            caveats.append(f"Misses counted by {tool or 'no tool'} over a crop window of the frame"
                           + (" simulating a 4 MB L2, not by hardware counters." if tool == "cachegrind" else "."))
        if row["measure"] == "peak resident memory":
            caveats.append("Peak resident memory includes the program and its libraries (about 140 MB here).")
        out.append(paper.Comparison(
            quantity=f"Uniform / adaptive LOD, {row['measure']}", paper=ref["value"],
            ours=float(row["uniform_over_adaptive"]), unit="x", sense="higher",
            ours_conditions=f"shadow_wall {res}, balanced, medians", paper_conditions=ref["conditions"],
            source=ref["source"], like_for_like=False, caveats=caveats))
    return out


def notes(df: pd.DataFrame) -> list[str]:
    """The issue's targets: uniform needs at least 10x the memory and 1.3x the time."""
    tab = table(df).set_index("measure") if not table(df).empty else None
    if tab is None:
        return []
    lines = []
    for measure, target in (("geometry memory", 10.0), ("frame time", 1.3)):
        if measure in tab.index:
            r = tab.loc[measure, "uniform_over_adaptive"]
            lines.append(f"Target: uniform {measure} at least {target:g}x adaptive; measured {r:.2f}x: "
                         + ("met." if r >= target else "not met."))
    return lines
