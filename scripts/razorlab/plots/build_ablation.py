"""Build ablation (Figure 8): frame build and trace time for the eight combinations of lazy,
hierarchical and scan kD-tree build, at the high (frame 0) and low (frame 30) depth-complexity
viewpoints, plus the laziness the statistics prove and the hierarchical tree's quality.

Build time = first pass (build before the first ray + render) - second pass (--repeat-trace:
the same pixels over what the first pass built, i.e. trace and shade only), per repetition,
then medians. Shares: scene-graph nodes opened / all, base patches bounded / all, kD nodes made /
the nodes of the eager tree with the same hierarchical and scan switches (the "possible" nodes).
"""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd

from .. import analysis, paper
from .base import FigureContext, plt, save

ORDER = [
    "full", "no_lazy", "no_hier", "sort_build",
    "no_lazy_no_hier", "no_lazy_sort_build", "no_hier_sort_build", "no_lazy_no_hier_sort_build",
]
BASELINE = "no_lazy_no_hier_sort_build"  # eager sorting build over all geometry


def _switches(variant: str) -> tuple[bool, bool, bool]:
    """(lazy, hierarchical, scan) of a variant name."""
    return ("no_lazy" not in variant, "no_hier" not in variant, "sort_build" not in variant)


def _label(variant: str) -> str:
    lazy, hier, scan = _switches(variant)
    return "+".join(["lazy" if lazy else "eager", "hier" if hier else "flat", "scan" if scan else "sort"])


def _with_build_time(df: pd.DataFrame) -> pd.DataFrame:
    ok = analysis.ok_rows(df).copy()
    if ok.empty or "time_retrace_s" not in ok:
        return ok
    first = ok["time_build_s"] + ok["time_trace_s"] + ok["time_shade_s"]
    ok["time_first_pass_s"] = first
    ok["time_frame_build_s"] = (first - ok["time_retrace_s"]).clip(lower=0)
    return ok


METRICS = ["time_first_pass_s", "time_frame_build_s", "time_retrace_s", "kd_nodes", "kd_sah_cost",
           "scene_nodes", "scene_nodes_opened", "base_patches", "patches_bounded", "patches_built",
           "kd_candidates"]


def table(df: pd.DataFrame) -> pd.DataFrame:
    """Per frame and variant: medians, the build speedup over the eager sorting flat build, the
    laziness shares."""
    ok = _with_build_time(df)
    if ok.empty or "time_frame_build_s" not in ok:
        return pd.DataFrame()
    cols = [c for c in METRICS if c in ok.columns]
    rows = []
    for (frame, variant), g in ok.groupby(["frame", "variant"], sort=False):
        row = {"frame": int(frame), "variant": variant, "build": _label(variant), "n": len(g)}
        for c in cols:
            row[c] = float(g[c].median())
        rows.append(row)
    tab = pd.DataFrame(rows)
    out = []
    for frame, g in tab.groupby("frame"):
        g = g.set_index("variant")
        base = g["time_frame_build_s"].get(BASELINE, math.nan)
        for v in [x for x in ORDER if x in g.index] + [x for x in g.index if x not in ORDER]:
            r = g.loc[v].to_dict()
            r["variant"] = v
            lazy, hier, scan = _switches(v)
            r["build_speedup_vs_eager_sort_flat"] = base / r["time_frame_build_s"] if r["time_frame_build_s"] > 0 else math.nan
            eager = next((e for e in g.index if _switches(e) == (False, hier, scan)), None)
            r["kd_nodes_share"] = r["kd_nodes"] / g.loc[eager, "kd_nodes"] if eager is not None and g.loc[eager, "kd_nodes"] else math.nan
            if r.get("scene_nodes"):
                r["scene_nodes_share"] = r["scene_nodes_opened"] / r["scene_nodes"]
            if r.get("base_patches"):
                r["patches_bounded_share"] = r["patches_bounded"] / r["base_patches"]
            out.append(r)
    return pd.DataFrame(out)


def plot(df: pd.DataFrame, ctx: FigureContext) -> list[Path]:
    """Per frame: build and trace time per combination (log scale)."""
    tab = table(df)
    frames = sorted(tab["frame"].unique()) if not tab.empty else []
    fig, axes = plt.subplots(1, max(len(frames), 1), figsize=(6 * max(len(frames), 1), 4.2), squeeze=False)
    for ax, frame in zip(axes.flat, frames):
        part = tab[tab["frame"] == frame]
        x = range(len(part))
        ax.bar([i - 0.2 for i in x], part["time_frame_build_s"], width=0.4, label="build", color="#cc6677")
        ax.bar([i + 0.2 for i in x], part["time_retrace_s"], width=0.4, label="trace (second pass)", color="#4477aa")
        ax.set_xticks(list(x))
        ax.set_xticklabels(part["build"], rotation=40, ha="right", fontsize=8)
        ax.set_yscale("log")
        ax.set_ylabel("seconds (median)")
        ax.set_title(f"frame {frame}" + (" (high depth complexity)" if frame == 0 else " (low depth complexity)" if frame == 30 else ""), fontsize=10)
        ax.grid(alpha=0.3, axis="y")
        ax.legend(fontsize=8)
    if not frames:
        axes[0][0].text(0.5, 0.5, "no rows with time_retrace_s", ha="center", va="center")
    cpu = analysis.machine_summary(df)
    fig.suptitle(f"kD-tree build ablation, 1 thread, on {cpu['cpu']}", fontsize=10)
    fig.tight_layout()
    return save(fig, ctx)


def _pair(tab: pd.DataFrame, frame: int, a: str, b: str, col: str) -> float:
    part = tab[tab["frame"] == frame].set_index("variant")
    if a not in part.index or b not in part.index or not part.loc[b, col]:
        return math.nan
    return float(part.loc[a, col] / part.loc[b, col])


def compare(df: pd.DataFrame) -> list[paper.Comparison]:
    """The tree-quality claim: the hierarchical tree is "extremely close" to the tree from all
    geometry (eager trees, so both are complete): SAH cost and second-pass trace time ratios."""
    tab = table(df)
    if tab.empty:
        return []
    ref = paper.anchor("figure8_hier_tree_quality")
    out = []
    ok = analysis.ok_rows(df)
    size = int(ok["scene_size"].iloc[0]) if "scene_size" in ok and not ok.empty else None
    for frame in sorted(tab["frame"].unique()):
        for hier, flat, what in (("no_lazy", "no_lazy_no_hier", "scan"), ("no_lazy_sort_build", "no_lazy_no_hier_sort_build", "sort")):
            for col, label in (("kd_sah_cost", "SAH cost"), ("time_retrace_s", "trace time")):
                r = _pair(tab, frame, hier, flat, col)
                if math.isnan(r):
                    continue
                out.append(paper.Comparison(
                    quantity=f"Hierarchical / all-geometry tree, {label}, {what} build, frame {frame}",
                    paper=ref["value"], ours=r, unit="x", sense="match",
                    ours_conditions=f"courtyard size {size}, eager trees, 1 thread, medians",
                    paper_conditions=ref["conditions"], source=ref["source"],
                    like_for_like=size == 64, scale=analysis.scale_text(ok),
                    caveats=[] if size == 64 else [f"Courtyard size {size}, not Courtyard64."]))
    return out


# (scan variant, sorting variant, what the pair shares): the same tree but for the SAH's planes.
SCAN_SORT_PAIRS = [("full", "sort_build", "lazy+hier"), ("no_hier", "no_hier_sort_build", "lazy+flat"),
                   ("no_lazy", "no_lazy_sort_build", "eager+hier"), ("no_lazy_no_hier", BASELINE, "eager+flat")]


def faster_text(name_a: str, time_a: float, name_b: str, time_b: float) -> str:
    """Which of two measured times is faster, with both and their ratio: said whichever wins."""
    if time_a == time_b:
        return f"{name_a} {time_a:.3f} s, {name_b} {time_b:.3f} s: equal"
    fast, slow = ((name_a, time_a), (name_b, time_b)) if time_a < time_b else ((name_b, time_b), (name_a, time_a))
    return (f"{name_a} {time_a:.3f} s, {name_b} {time_b:.3f} s: {fast[0]} faster "
            f"({slow[0]} takes {slow[1] / fast[1]:.2f}x its time)")


def scan_vs_sort(tab: pd.DataFrame, scale: str) -> list[str]:
    """Per frame and pair, the scan SAH build's time against the sorting SAH build's, and per
    frame whether the lazy pairs agree with the paper's 'much faster than a sorting build'
    (Section 5.3): the statement follows the measurement, in both directions."""
    lines = []
    for frame in sorted(tab["frame"].unique()):
        part = tab[tab["frame"] == frame].set_index("variant")["time_frame_build_s"]
        lazy_wins = []
        for scan, sort, shared in SCAN_SORT_PAIRS:
            if scan not in part.index or sort not in part.index:
                continue
            t_scan, t_sort = float(part[scan]), float(part[sort])
            lines.append(f"Frame {frame}, {shared} build time ({scale}, medians): "
                         f"{faster_text('scan SAH', t_scan, 'sorting SAH', t_sort)}.")
            if shared.startswith("lazy"):
                lazy_wins.append(t_scan < t_sort)
        if lazy_wins:
            lines.append(f"Frame {frame}: " + _lazy_summary(lazy_wins))
    return lines


def _lazy_summary(scan_wins: list[bool]) -> str:
    """The lazy pairs' scan-vs-sort outcome against the paper's claim, in one sentence."""
    n, won = len(scan_wins), sum(scan_wins)
    if won == n:
        return f"the scan SAH builds faster than the sorting SAH in every lazy pair ({n}), as the paper says."
    if won == 0:
        return (f"the scan SAH builds slower than the sorting SAH in every lazy pair ({n}), unlike the "
                "paper's 'much faster than a sorting build'.")
    return f"the scan SAH builds faster in {won} of {n} lazy pairs: no clear winner, unlike the paper's claim."


def notes(df: pd.DataFrame) -> list[str]:
    """The issue's aim (lazy+hier+scan build at least 5x faster than the eager sorting build over
    all geometry at the high-depth-complexity viewpoint) and the laziness shares."""
    tab = table(df)
    if tab.empty:
        return []
    scale = analysis.scale_text(analysis.ok_rows(df))
    lines = []
    for frame in sorted(tab["frame"].unique()):
        part = tab[tab["frame"] == frame].set_index("variant")
        if "full" in part.index and BASELINE in part.index:
            s = part.loc["full", "build_speedup_vs_eager_sort_flat"]
            aim = " (aim: at least 5x at frame 0: " + ("met)" if s >= 5 else "not met)") if frame == 0 else ""
            lines.append(f"Frame {frame} ({scale}): lazy+hier+scan builds {s:.1f}x faster than eager+flat+sort{aim}.")
        if "full" in part.index:
            r = part.loc["full"]
            lines.append(f"Frame {frame}, lazy+hier+scan: scene-graph nodes opened {r.get('scene_nodes_share', math.nan):.1%}, "
                         f"base patches bounded {r.get('patches_bounded_share', math.nan):.1%}, "
                         f"kD nodes made {r.get('kd_nodes_share', math.nan):.1%} of the eager tree's.")
    return lines + scan_vs_sort(tab, scale)
