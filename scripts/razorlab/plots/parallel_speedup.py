"""Parallel speedup: speedup against threads per quality, the model's curve and the ideal line
(Figure 10).

Compared with the paper: the 8-core speedup at balanced/high (6.21-7.17), the ordering of
fast below balanced/high, and Courtyard64's rays/s on one and eight cores. Where our machine
has fewer than 8 cores, the measured comparison is made as parallel efficiency at our largest
thread count (marked indicative: efficiency usually falls as cores are added, so a match on 2
cores does not show a match on 8), and the model's projection to 8 threads is set beside the
paper's 8-core speedup labelled a projection and never scored. A speedup above its thread count
(efficiency above 1) is flagged as noise, not scored (paper.superlinear_flag). The model
(razorlab/analysis.py, speedup_model) is documented in experiments/parallel_speedup.py.
"""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd

from .. import analysis, paper
from .base import FigureContext, busy_note, plt, save

QUALITY_ORDER = ["fast", "balanced", "high"]


def _quality_key(q: str) -> int:
    return QUALITY_ORDER.index(q) if q in QUALITY_ORDER else len(QUALITY_ORDER)


MODEL = analysis.MODEL_PREFIX
PROJECT = analysis.MODEL_PROJECT_THREADS


def model_table(df: pd.DataFrame) -> pd.DataFrame:
    """Every speedup and model column per configuration and thread count, in reading order."""
    sp = analysis.speedup_model(df)
    sp = sp.assign(_q=sp["quality"].map(_quality_key))
    sort = [c for c in ["scene", "scene_size", "variant", "_q", "threads"] if c in sp.columns]
    return sp.sort_values(sort).drop(columns="_q").reset_index(drop=True)


def table(df: pd.DataFrame) -> pd.DataFrame:
    """Per scene, quality and threads: median time, speedup, efficiency, rays/s per thread, and
    the model's serial fraction, overhead, speedup at these threads and at 8 and 16."""
    keep = ["scene", "scene_size", "width", "height", "variant", "quality", "threads",
            "time_total_s", "speedup", "efficiency", "rays_per_s", "rays_per_s_per_thread",
            "rays_per_pixel", "n", f"{MODEL}serial_fraction", f"{MODEL}overhead_per_thread",
            f"{MODEL}speedup", *[f"{MODEL}speedup_at_{p}" for p in PROJECT],
            *[f"{MODEL}amdahl_bound_at_{p}" for p in PROJECT]]
    sp = model_table(df)
    return sp[[c for c in keep if c in sp.columns]]


def _scene_label(row: pd.Series) -> str:
    size = f" size {int(row['scene_size'])}" if pd.notna(row.get("scene_size")) else ""
    return f"{row['scene']}{size}, {int(row['width'])}x{int(row['height'])}"


def _model_label(row: pd.Series, name: str) -> str:
    """The legend entry of a model curve: it says 'model' and gives the model's two numbers."""
    return (f"{name} model (s={row[f'{MODEL}serial_fraction']:.3f}, "
            f"c={row[f'{MODEL}overhead_per_thread']:.3f})")


def _draw_model(ax, line: pd.DataFrame, name: str, color, max_t: int) -> None:
    """The model's speedup from 1 to max_t threads, dashed, in the quality's colour."""
    first = line.iloc[0]
    s, c = first[f"{MODEL}serial_fraction"], first[f"{MODEL}overhead_per_thread"]
    if pd.isna(s) or pd.isna(c):
        return
    ts = [1 + i * (max_t - 1) / 60 for i in range(61)]
    ax.plot(ts, [analysis.model_speedup(s, c, t) for t in ts], linestyle="--", linewidth=1,
            color=color, label=_model_label(first, name))


def _draw_paper(ax) -> None:
    """The paper's 8-core speedup range at balanced and high, as a bar at 8 threads."""
    lo, hi = paper.anchor("speedup_8_cores_balanced_high")["value"]
    ax.errorbar([paper.PAPER_CORES], [(lo + hi) / 2], yerr=[[(hi - lo) / 2], [(hi - lo) / 2]],
                fmt="none", ecolor="k", capsize=4, label="paper, 8 cores (balanced/high)")


def plot(df: pd.DataFrame, ctx: FigureContext) -> list[Path]:
    """One panel per scene: measured speedup vs threads per quality, the model's projection to
    16 threads (dashed), the paper's 8-core range and the ideal line."""
    tab = model_table(df)
    tab = tab.assign(_label=tab.apply(_scene_label, axis=1))
    panels = list(dict.fromkeys(tab["_label"]))
    fig, axes = plt.subplots(1, len(panels), figsize=(5.2 * len(panels), 4.6), squeeze=False)
    max_t = max(int(tab["threads"].max()), *PROJECT)
    for ax, label in zip(axes.flat, panels):
        part = tab[tab["_label"] == label]
        part = part.assign(_q=part["quality"].map(_quality_key)).sort_values(["variant", "_q", "threads"])
        for (variant, quality), line in part.groupby(["variant", "quality"], sort=False):
            name = quality if part["variant"].nunique() == 1 else f"{variant} {quality}"
            points = ax.plot(line["threads"], line["speedup"], marker="o", label=f"{name} measured")
            _draw_model(ax, line, name, points[0].get_color(), max_t)
        ax.plot([1, max_t], [1, max_t], "k:", linewidth=1, label="ideal")
        _draw_paper(ax)
        ax.set_xlabel("threads")
        ax.set_ylabel("speedup vs 1 thread")
        ax.set_title(label, fontsize=10)
        ax.set_xticks(sorted(set(tab["threads"].astype(int)) | set(PROJECT)))
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    cpu = analysis.machine_summary(df)
    fig.suptitle(f"Parallel speedup (median of the quiet repetitions) on {cpu['cpu']}, {cpu['cores']} cores; "
                 f"dashed: model, projected beyond the measured threads{busy_note(df)}", fontsize=10)
    fig.tight_layout()
    return save(fig, ctx)


def _flag(row: pd.Series) -> str:
    """The reason a row's speedup cannot be scored ('' when it can): superlinear is noise."""
    return paper.superlinear_flag(float(row["speedup"]), int(row["threads"]))


def _speedup_comparisons(tab: pd.DataFrame, cores: int | None, df: pd.DataFrame) -> list[paper.Comparison]:
    """Balanced/high speedup at 8 threads if measured, else efficiency at our most threads;
    either flagged, not scored, when above its thread count."""
    ref = paper.anchor("speedup_8_cores_balanced_high")
    lo, hi = ref["value"]
    out = []
    bh = tab[tab["quality"].isin(["balanced", "high"]) & tab["speedup"].notna()]
    for _, row in bh[bh["threads"] == paper.PAPER_CORES].iterrows():
        out.append(paper.Comparison(
            quantity=f"Speedup on 8 threads, {_scene_label(row)}, {row['quality']}",
            paper=(lo, hi), ours=float(row["speedup"]), unit="x", sense="higher",
            ours_conditions="8 threads, median of repetitions",
            paper_conditions=ref["conditions"], source=ref["source"],
            scale=analysis.scale_of(df, row), flag=_flag(row)))
    if out:
        return out
    for _, group in bh.groupby(["scene", "scene_size", "quality"], dropna=False, sort=False):
        row = group.sort_values("threads").iloc[-1]
        t = int(row["threads"])
        if t < 2:
            continue
        out.append(paper.Comparison(
            quantity=f"Parallel efficiency, {_scene_label(row)}, {row['quality']}",
            paper=(lo / paper.PAPER_CORES, hi / paper.PAPER_CORES), ours=float(row["efficiency"]),
            unit="", sense="higher",
            ours_conditions=f"{t} threads (speedup {row['speedup']:.2f}x)",
            paper_conditions=f"8 cores (speedup {lo}-{hi}x), balanced and high",
            source=ref["source"], like_for_like=False,
            scale=analysis.scale_of(df, row), flag=_flag(row),
            caveats=[f"Our machine has {cores} usable cores, fewer than the paper's "
                     f"{paper.PAPER_CORES}: this compares efficiency at {t} threads with the "
                     "paper's at 8, and efficiency usually falls as cores are added, so it "
                     "does not show that we would reach the paper's 8-core speedup."]))
    return out


def fast_is_lower(tab: pd.DataFrame) -> list[str]:
    """Sentences on the paper's qualitative claim: fast quality scales worse."""
    sentences = []
    top = tab[tab["speedup"].notna()]
    several = "variant" in top.columns and top["variant"].nunique() > 1
    keys = ["scene", "scene_size"] + (["variant"] if "variant" in top.columns else [])
    for key, group in top.groupby(keys, dropna=False):
        scene, size = key[0], key[1]
        t = group["threads"].max()
        at_t = group[group["threads"] == t].set_index("quality")["speedup"]
        if t < 2 or "fast" not in at_t or not ({"balanced", "high"} & set(at_t.index)):
            continue
        others = at_t.drop("fast")
        others = others[others.index.isin(["balanced", "high"])]
        label = f"{scene}" + (f" size {int(size)}" if pd.notna(size) else "") + (f" ({key[2]})" if several else "")
        if at_t["fast"] < others.min():
            verdict = "lower than at balanced/high, as the paper reports"
        else:
            verdict = ("not lower than at balanced/high, unlike the paper (at this thread "
                       "count the redundant upper-tree build may not yet dominate)")
        sentences.append(f"{label}, {int(t)} threads: fast speedup {at_t['fast']:.2f}x vs "
                         f"{', '.join(f'{q} {v:.2f}x' for q, v in others.items())}: {verdict}.")
    return sentences


def _threads_text(t: int) -> str:
    return f"{t} thread" if t == 1 else f"{t} threads"


def _rays_comparison(row: pd.Series, cpu: str, paper_value: float, per_core: bool,
                     ref: dict, df: pd.DataFrame) -> paper.Comparison:
    """One courtyard rays/s comparison, its caveats saying every way the runs differ."""
    t = int(row["threads"])
    size = row.get("scene_size")
    rpp = float(row.get("rays_per_pixel", math.nan))
    same_scene = pd.notna(size) and int(size) == 64
    same_res = int(row["width"]) == 1024 and int(row["height"]) == 1024
    same_rpp = (not math.isnan(rpp)) and abs(rpp / paper.RAYS_PER_PIXEL_COURTYARD64 - 1) <= 0.25
    caveats = [f"Different CPUs (paper: {paper.PAPER_MACHINE}; ours: {cpu}): rays/s compares "
               "whole systems only roughly."]
    if not (same_scene and same_res):
        caveats.append(f"Ours is courtyard size {size} at {int(row['width'])}x"
                       f"{int(row['height'])}, not Courtyard64 at 1024x1024.")
    caveats.append(f"Ours traced {rpp:.1f} rays/pixel per frame, the paper's "
                   f"{paper.RAYS_PER_PIXEL_COURTYARD64}.")
    if per_core:
        caveats.append(f"Our machine lacks {paper.PAPER_CORES} cores, so this sets our rate "
                       f"per thread at {_threads_text(t)} beside the paper's 8-core rate "
                       f"divided by {paper.PAPER_CORES}.")
    ours = float(row["rays_per_s_per_thread"] if per_core else row["rays_per_s"])
    what = "rays/s per core" if per_core else "rays/s"
    return paper.Comparison(
        quantity=f"Courtyard {what} on {_threads_text(t)}, {row['quality']}",
        paper=paper_value, ours=ours, unit="rays/s", sense="higher",
        ours_conditions=f"{_scene_label(row)}, {_threads_text(t)}",
        paper_conditions=ref["conditions"] + (", divided by 8" if per_core else ""),
        source=ref["source"],
        like_for_like=same_scene and same_res and same_rpp and not per_core, caveats=caveats,
        # a per-thread rate above the 1-thread one rests on the same noisy timing as its speedup
        scale=analysis.scale_of(df, row), flag=_flag(row) if per_core and pd.notna(row.get("speedup")) else "")


def _rays_comparisons(tab: pd.DataFrame, df: pd.DataFrame) -> list[paper.Comparison]:
    """Courtyard rays/s at 1 thread and at 8 (per core at our most threads when < 8)."""
    court = tab[(tab["scene"] == "courtyard") & tab["rays_per_s"].notna()]
    if court.empty:
        return []
    cpu = str(analysis.machine_summary(df)["cpu"])
    one = paper.anchor("rays_per_s_1_core_courtyard64")
    eight = paper.anchor("rays_per_s_8_cores_courtyard64")
    out = [_rays_comparison(r, cpu, one["value"], False, one, df)
           for _, r in court[court["threads"] == 1].iterrows()]
    at_eight = court[court["threads"] == paper.PAPER_CORES]
    if not at_eight.empty:
        out += [_rays_comparison(r, cpu, eight["value"], False, eight, df)
                for _, r in at_eight.iterrows()]
    else:
        most = court[court["threads"] == court["threads"].max()]
        most = most[most["threads"] > 1]
        out += [_rays_comparison(r, cpu, eight["value"] / paper.PAPER_CORES, True, eight, df)
                for _, r in most.iterrows()]
    return out


def _noisy_points(group: pd.DataFrame) -> str:
    """The flags of a configuration's measured points (the ones a projection rests on)."""
    return "; ".join(f for f in (_flag(r) for _, r in group[group["speedup"].notna()].iterrows()) if f)


def _model_comparisons(tab: pd.DataFrame, df: pd.DataFrame) -> list[paper.Comparison]:
    """The model's 8-thread projection at balanced/high beside the paper's 8-core speedup, where
    fewer than 8 threads were measured (with 8 measured, the measurement speaks instead)."""
    ref = paper.anchor("speedup_8_cores_balanced_high")
    col = f"{MODEL}speedup_at_{paper.PAPER_CORES}"
    bound = f"{MODEL}amdahl_bound_at_{paper.PAPER_CORES}"
    out = []
    bh = tab[tab["quality"].isin(["balanced", "high"]) & tab[col].notna()]
    for _, group in bh.groupby(["scene", "scene_size", "variant", "quality"], dropna=False, sort=False):
        row = group.sort_values("threads").iloc[-1]
        measured = int(group["threads"].max())
        if measured >= paper.PAPER_CORES:
            continue
        scale, noisy = analysis.scale_of(df, row), _noisy_points(group)
        out.append(paper.Comparison(
            quantity=f"Model-projected speedup on 8 threads, {_scene_label(row)}, {row['quality']}",
            paper=ref["value"], ours=float(row[col]), unit="x", sense="higher",
            ours_conditions=f"model fitted to 1-{measured} threads", paper_conditions=ref["conditions"],
            source=ref["source"], like_for_like=False, scale=scale, kind=paper.PROJECTION, flag=noisy,
            caveats=[f"A model's projection, not a measurement: serial fraction "
                     f"{row[f'{MODEL}serial_fraction']:.3f} from the 1-thread stats, overhead "
                     f"{row[f'{MODEL}overhead_per_thread']:.3f} of T(1) per added thread "
                     f"{_fit_text(row)}, at most {measured} threads measured."]))
        out.append(paper.Comparison(
            quantity=f"Model's Amdahl bound on 8 threads, {_scene_label(row)}, {row['quality']}",
            paper=ref["value"], ours=float(row[bound]), unit="x", sense="higher",
            ours_conditions="serial fraction of the 1-thread frame alone", paper_conditions=ref["conditions"],
            source=ref["source"], like_for_like=False, scale=scale, kind=paper.PROJECTION,
            caveats=["An upper bound, not a measurement: the speedup if added threads cost nothing; the "
                     "paper's measured speedup includes its overheads. It rests on the 1-thread frame only, "
                     "so a busy machine's disturbed multi-thread timings do not move it."]))
    return out


def main_variant(tab: pd.DataFrame) -> pd.DataFrame:
    """The rows of Razor as it ships (`full`) where the CSV has them: the paper's numbers are
    compared with it, not with its ablations (per_thread_trees)."""
    if "variant" in tab.columns and (tab["variant"] == "full").any():
        return tab[tab["variant"] == "full"]
    return tab


def compare(df: pd.DataFrame) -> list[paper.Comparison]:
    """Every comparison with the paper that this CSV supports."""
    tab = main_variant(model_table(df))
    cores = analysis.machine_summary(df)["cores"]
    return _speedup_comparisons(tab, cores, df) + _model_comparisons(tab, df) + _rays_comparisons(tab, df)


def _fit_text(row: pd.Series) -> str:
    """How the overhead was fitted, and its quality only where there is one (two points on)."""
    return analysis.fit_quality_text(row.get(f"{MODEL}fit_points", math.nan),
                                     row.get(f"{MODEL}fit_rms_speedup", math.nan))


def model_sentences(tab: pd.DataFrame) -> list[str]:
    """Per configuration, the model's numbers in words: s, c, its fit and its projections."""
    lines = []
    for _, group in tab.groupby(["scene", "scene_size", "width", "height", "variant", "quality"],
                                dropna=False, sort=False):
        row = group.sort_values("threads").iloc[-1]
        s, c = row[f"{MODEL}serial_fraction"], row[f"{MODEL}overhead_per_thread"]
        if pd.isna(s) or pd.isna(c):
            continue
        peak = row.get(f"{MODEL}peak_threads", float("nan"))
        if peak == math.inf:
            peak_text = "no peak (no overhead)"
        elif peak < 1.5:
            peak_text = "no gain from a second thread on (the overhead outweighs the parallel work)"
        else:
            peak_text = f"peak {analysis.model_speedup(s, c, peak):.2f}x at {peak:.0f} threads, slower beyond"
        projected = ", ".join(f"{row[f'{MODEL}speedup_at_{p}']:.2f}x at {p}" for p in PROJECT)
        bound = ", ".join(f"{row[f'{MODEL}amdahl_bound_at_{p}']:.2f}x at {p}" for p in PROJECT)
        variant = f" ({row['variant']})" if tab["variant"].nunique() > 1 else ""
        lines.append(
            f"Model (a projection), {_scene_label(row)}, {row['quality']}{variant}: serial fraction {s:.3f} (from the stats), "
            f"overhead {c:.4f} of T(1) per added thread ({_fit_text(row)}); "
            f"projected speedup {projected} threads, {peak_text}; the serial fraction alone (no "
            f"overhead) would allow {bound}.")
    return lines


def quiet_note(df: pd.DataFrame) -> list[str]:
    """Which repetitions the speedups rest on, when some ran on a busy machine."""
    ok = analysis.ok_rows(df)
    used = analysis.prefer_quiet(ok)
    if len(used) == len(ok):
        return []
    load = pd.to_numeric(used["host_other_busy_cores"], errors="coerce")
    disturbed = used[load >= analysis.BUSY_CORES]
    keys = analysis.config_columns(disturbed)
    left = len(disturbed.groupby(keys, dropna=False)) if len(disturbed) else 0
    return [f"Speedups and the model use {len(used)} of {len(ok)} runs: per configuration and thread count "
            f"only those made while other processes kept fewer than {analysis.BUSY_CORES} cores busy, where "
            f"there was one (all runs are in the CSV)"
            + (f"; {left} configuration(s) had no quiet run and rest on disturbed timings." if left else ".")]


def tree_sharing(tab: pd.DataFrame) -> list[str]:
    """Per scene and quality at the most threads measured: the speedup of one shared lazy tree
    (full) against per-thread trees (per_thread_trees, the paper's 2007 choice)."""
    if "variant" not in tab.columns or not {"full", "per_thread_trees"} <= set(tab["variant"]):
        return []
    sentences = []
    top = tab[tab["speedup"].notna() & (tab["threads"] >= 2)]
    for (scene, size, quality), group in top.groupby(["scene", "scene_size", "quality"], dropna=False, sort=False):
        t = group["threads"].max()
        at_t = group[group["threads"] == t].set_index("variant")
        if not {"full", "per_thread_trees"} <= set(at_t.index):
            continue
        shared, own = at_t.loc["full"], at_t.loc["per_thread_trees"]
        label = f"{scene}" + (f" size {int(size)}" if pd.notna(size) else "")
        sentences.append(
            f"{label}, {quality}, {int(t)} threads: one shared tree {shared['speedup']:.2f}x, per-thread "
            f"trees {own['speedup']:.2f}x (frame {own['time_total_s'] / shared['time_total_s']:.2f}x the shared "
            f"tree's time).")
    return sentences


def notes(df: pd.DataFrame) -> list[str]:
    """Qualitative findings for the report (fast quality scales worse in the paper), which runs
    the numbers rest on, shared against per-thread trees, and the model's numbers in words."""
    tab = model_table(df)
    return quiet_note(df) + fast_is_lower(tab) + tree_sharing(tab) + model_sentences(tab)
