"""Reductions of a result CSV shared by figures and report: medians, speedup, efficiency,
the parallel speedup model, Pareto fronts.

Figures and report must agree, so they compute every derived number here, from the CSV alone.
"""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd

BUSY_CORES = 0.25  # other processes' load (cores) above which a job's timing counts as disturbed

# Columns that identify a configuration (repetitions of it are to be reduced by a median).
CONFIG_COLUMNS = ["scene", "scene_size", "scene_seed", "frames", "variant", "setting", "quality",
                  "threads", "width", "height", "spp", "extra_args"]


def load(csv) -> pd.DataFrame:
    """Read a result CSV (missing values stay NaN; group keys below tolerate them). The folder
    it came from rides along in df.attrs["results_dir"]: image paths in the rows are relative
    to it (results/ for quick, results/full/ for the full preset)."""
    df = pd.read_csv(csv)
    df.attrs["results_dir"] = str(Path(csv).parent)
    return df


def ok_rows(df: pd.DataFrame) -> pd.DataFrame:
    """Only the rows of jobs that succeeded."""
    if "status" not in df:
        return df
    return df[df["status"] == "ok"]


def config_columns(df: pd.DataFrame, drop: tuple[str, ...] = ()) -> list[str]:
    """The configuration columns present in df, less the ones being varied."""
    return [c for c in CONFIG_COLUMNS if c in df.columns and c not in drop]


def per_repetition(df: pd.DataFrame, metrics: list[str]) -> pd.DataFrame:
    """Sum each metric over the frames of one job run (a run of frames is one measurement)."""
    keys = config_columns(df) + ["repetition"]
    present = [m for m in metrics if m in df.columns]
    grouped = df.groupby(keys, dropna=False)
    out = grouped[present].sum(min_count=1)
    out["frames_rendered"] = grouped.size()
    return out.reset_index()


def medians(df: pd.DataFrame, metrics: list[str]) -> pd.DataFrame:
    """Median over repetitions of each configuration, with the repetition count as `n`."""
    reps = per_repetition(ok_rows(df), metrics)
    keys = config_columns(reps)
    present = [m for m in metrics if m in reps.columns] + ["frames_rendered"]
    grouped = reps.groupby(keys, dropna=False)
    out = grouped[present].median()
    out["n"] = grouped.size()
    return out.reset_index()


def row_key(row: pd.Series, keys: list[str]) -> tuple:
    """The values of keys in a row, NaN and None alike as None: why: a dict keyed by it
    matches a configuration whether its missing values came from the CSV or from a job."""
    return tuple(None if pd.isna(row.get(k)) else row.get(k) for k in keys)


def speedup(df: pd.DataFrame, time_col: str = "time_total_s",
            metrics: tuple[str, ...] = ()) -> pd.DataFrame:
    """Speedup and efficiency against 1 thread of the same configuration, in this CSV.

    A configuration without a 1-thread run gets NaN: a speedup against another base would
    not be the quantity the paper reports. `metrics` are further medians to keep beside it.
    """
    med = medians(df, [time_col, "rays_total", *metrics])
    keys = config_columns(med, drop=("threads",))
    base = med[med["threads"] == 1][keys + [time_col]].rename(columns={time_col: "_t1"})
    out = med.merge(base, on=keys, how="left")
    out["speedup"] = out["_t1"] / out[time_col]
    out["efficiency"] = out["speedup"] / out["threads"]
    if "rays_total" in out:
        out["rays_per_s"] = out["rays_total"] / out[time_col]
        out["rays_per_s_per_thread"] = out["rays_per_s"] / out["threads"]
        out["rays_per_pixel"] = out["rays_total"] / (
            out["width"] * out["height"] * out["frames_rendered"])
    return out.drop(columns="_t1").sort_values(keys + ["threads"]).reset_index(drop=True)


def _scene_text(scene: object, size: object) -> str:
    return f"{scene} size {int(size)}" if pd.notna(size) else str(scene)


def _distinct(values) -> list:
    """The distinct values in first-seen order, missing ones left out."""
    return list(dict.fromkeys(v for v in values if not (v is None or (isinstance(v, float) and math.isnan(v)))))


def scale_text(rows: pd.DataFrame, preset: str | None = None) -> str:
    """Where rows were measured, for the reader to set beside the paper's scale: scene and
    --size, resolution, preset, e.g. 'courtyard size 4, 256x256, quick' (several values joined
    by ' / '). preset stands in where the rows carry none (a table of medians)."""
    if rows.empty:
        return ""
    size = rows["scene_size"] if "scene_size" in rows else pd.Series([math.nan] * len(rows), index=rows.index)
    scenes = _distinct(_scene_text(a, b) for a, b in zip(rows.get("scene", ["?"] * len(rows)), size))
    parts = [" / ".join(scenes)]
    if {"width", "height"} <= set(rows.columns):
        parts.append(" / ".join(_distinct(f"{int(w)}x{int(h)}" for w, h in zip(rows["width"], rows["height"])
                                          if pd.notna(w) and pd.notna(h))))
    presets = _distinct(rows["preset"]) if "preset" in rows else []
    parts.append(" / ".join(str(p) for p in presets) or (preset or ""))
    return ", ".join(p for p in parts if p)


def scale_of(df: pd.DataFrame, row: pd.Series, keys: tuple[str, ...] = ("scene", "scene_size", "width", "height")) -> str:
    """The scale of the CSV rows (df) that a table row stands for: those matching it on keys."""
    present = [k for k in keys if k in df.columns and k in row.index]
    want = row_key(row, present)
    match = df[[row_key(r, present) == want for _, r in df[present].iterrows()]] if present else df
    return scale_text(match if not match.empty else df)


def other_load(df: pd.DataFrame) -> tuple[float, float] | None:
    """Median and maximum of the cores other processes kept busy during the jobs (the runner's
    host_other_busy_cores, one value per job), None where the CSV does not record it."""
    if "host_other_busy_cores" not in df:
        return None
    jobs = df.drop_duplicates(["job_index"]) if "job_index" in df else df
    load = pd.to_numeric(jobs["host_other_busy_cores"], errors="coerce").dropna()
    return None if load.empty else (float(load.median()), float(load.max()))


def machine_summary(df: pd.DataFrame) -> dict[str, object]:
    """The machine and source facts of a CSV (the first row's; a run is one machine)."""
    first = df.iloc[0] if len(df) else pd.Series(dtype=object)
    cores = first.get("host_usable_cores", first.get("host_logical_cores"))
    return {
        "cpu": first.get("host_cpu", "unknown"),
        "cores": int(cores) if pd.notna(cores) else None,
        "logical_cores": first.get("host_logical_cores"),
        "git_commit": first.get("git_commit", "unknown"),
        "git_dirty": first.get("git_dirty"),
        "run_date": first.get("run_date", "unknown"),
        "preset": first.get("preset", "unknown"),
    }


# The parallel speedup model (parallel_speedup experiment, paper Figure 10). Per configuration
# (scene, quality, variant, resolution, ...), with p threads and T(1) the 1-thread frame time:
#   T(p) / T(1) = s + (1 - s) / p + c (p - 1)
# s, the serial fraction, is measured, not fitted: the share of the 1-thread frame spent outside
# the parallel tile render, 1 - (time_trace_s + time_shade_s) / time_total_s (the engine's
# beginFrame, time_build_s, before any ray, and the end-of-frame bookkeeping). c, the overhead
# per added thread as a fraction of T(1) (redundant work such as each thread building the same
# upper kD-tree levels, contention, load imbalance), is fitted by least squares to the measured
# T(p) / T(1) at p >= 2 and clamped at 0: a negative fit means the frame scaled better than the
# measured serial share allows (part of beginFrame is itself parallel) and would project
# speedups above p. model_amdahl_bound_at_<p> is the speedup s alone allows (c = 0): an upper
# bound that does not rest on the multi-thread timings, which another process on the machine
# disturbs far more than the 1-thread split. Every column the model adds starts with
# MODEL_PREFIX, so no reader mistakes a projection for a measurement.
MODEL_PREFIX = "model_"
MODEL_PROJECT_THREADS = (8, 16)  # the paper's 8 cores, and a 16-core machine
# One free parameter (c) fitted to one point passes through it: its RMS error is 0 by
# construction (or only the clamp at 0), no measure of fit quality, so none is reported.
MODEL_MIN_FIT_POINTS = 2


def fit_quality_text(points: float, rms: float) -> str:
    """The model fit's quality in words: its RMS error, or why there is none."""
    if pd.isna(points) or points < MODEL_MIN_FIT_POINTS or pd.isna(rms):
        return f"fitted to {0 if pd.isna(points) else int(points)} thread count(s): one point, no fit quality"
    return f"fitted to {int(points)} thread counts, RMS error {rms:.3f}x"


def model_speedup(s: float, c: float, threads: float) -> float:
    """The model's speedup 1 / (s + (1 - s) / p + c (p - 1)) at p threads."""
    return 1.0 / (s + (1.0 - s) / threads + c * (threads - 1.0))


def fit_overhead(s: float, threads: list[float], speedups: list[float]) -> float:
    """Least-squares c of the model for a known s, from measured speedups at p >= 2, clamped at
    0 (NaN without a multi-thread point)."""
    pts = [(p, 1.0 / sp) for p, sp in zip(threads, speedups) if p >= 2 and sp > 0 and not math.isnan(sp)]
    if not pts or math.isnan(s):
        return math.nan
    num = sum((tau - s - (1.0 - s) / p) * (p - 1.0) for p, tau in pts)
    den = sum((p - 1.0) ** 2 for p, _ in pts)
    c = num / den
    return c if c > 1e-9 else 0.0  # rounding noise of an exact Amdahl curve is no overhead


def model_peak_threads(s: float, c: float) -> float:
    """Where the model's speedup peaks, sqrt((1 - s) / c) (inf without overhead)."""
    return math.inf if c == 0 else math.sqrt((1.0 - s) / c)


def _fit_group(group: pd.DataFrame, project: tuple[int, ...], time_col: str) -> dict[str, float]:
    """The model of one configuration: s from its 1-thread medians, c from its speedups."""
    one = group[group["threads"] == 1]
    s = math.nan
    if not one.empty and {"time_trace_s", "time_shade_s"} <= set(one.columns):
        r = one.iloc[0]
        s = 1.0 - (r["time_trace_s"] + r["time_shade_s"]) / r[time_col]
    multi = group[(group["threads"] >= 2) & group["speedup"].notna()]
    c = fit_overhead(s, multi["threads"].tolist(), multi["speedup"].tolist())
    fit = {"serial_fraction": s, "overhead_per_thread": c, "fit_points": float(len(multi))}
    if not math.isnan(c) and len(multi):
        fit["peak_threads"] = model_peak_threads(s, c)
    if not math.isnan(c) and len(multi) >= MODEL_MIN_FIT_POINTS:
        resid = [model_speedup(s, c, p) - sp for p, sp in zip(multi["threads"], multi["speedup"])]
        fit["fit_rms_speedup"] = math.sqrt(sum(r * r for r in resid) / len(resid))
    for p in project:
        fit[f"speedup_at_{p}"] = model_speedup(s, c, p) if not math.isnan(c) else math.nan
        fit[f"amdahl_bound_at_{p}"] = model_speedup(s, 0.0, p)  # no overhead: what s alone allows
    return {f"{MODEL_PREFIX}{k}": v for k, v in fit.items()}


def prefer_quiet(df: pd.DataFrame, max_busy: float = BUSY_CORES) -> pd.DataFrame:
    """Per configuration and thread count, only the repetitions run while other processes kept
    fewer than max_busy cores busy, where there is one; all of them where there is none. Why: on
    a shared machine a 2-thread run beside a compile measures the compile, and a median of three
    does not save it when two of the three were disturbed."""
    if "host_other_busy_cores" not in df or df.empty:
        return df
    load = pd.to_numeric(df["host_other_busy_cores"], errors="coerce")
    quiet = load.isna() | (load < max_busy)
    any_quiet = quiet.groupby([df[k] for k in config_columns(df)], dropna=False).transform("any")
    return df[quiet | ~any_quiet]


def speedup_model(df: pd.DataFrame, project: tuple[int, ...] = MODEL_PROJECT_THREADS,
                  time_col: str = "time_total_s") -> pd.DataFrame:
    """speedup() with the model's columns (model_*): per configuration s, c, the number of
    points fitted, the fit's RMS error in speedup, where it peaks, its speedup and the Amdahl
    bound (c = 0) at each projected thread count, and per row `model_speedup` at the row's own
    thread count. Speedups and model come from the quiet repetitions (prefer_quiet)."""
    sp = speedup(prefer_quiet(ok_rows(df)), time_col, ("time_trace_s", "time_shade_s"))
    keys = config_columns(sp, drop=("threads",))
    fits = {row_key(g.iloc[0], keys): _fit_group(g, project, time_col)
            for _, g in sp.groupby(keys, dropna=False, sort=False)}
    model = pd.DataFrame([fits[row_key(r, keys)] for _, r in sp.iterrows()], index=sp.index)
    out = pd.concat([sp, model], axis=1)
    s, c = out[f"{MODEL_PREFIX}serial_fraction"], out[f"{MODEL_PREFIX}overhead_per_thread"]
    out[f"{MODEL_PREFIX}speedup"] = [model_speedup(a, b, p) if not (math.isnan(a) or math.isnan(b)) else math.nan
                                     for a, b, p in zip(s, c, out["threads"])]
    return out


def add_speedup_model(df: pd.DataFrame, project: tuple[int, ...] = MODEL_PROJECT_THREADS) -> pd.DataFrame:
    """df (the per-job rows) with its configuration's model columns on every ok row (a copy),
    so that the CSV itself carries the model, labelled as one."""
    model = speedup_model(df, project)
    cols = [c for c in model.columns if c.startswith(MODEL_PREFIX)]
    keys = config_columns(model)
    lookup = {row_key(r, keys): r for _, r in model.iterrows()}
    out = df.copy()
    found = [lookup.get(row_key(r, keys)) if r.get("status", "ok") == "ok" else None for _, r in out.iterrows()]
    for col in cols:
        out[col] = [math.nan if f is None else f[col] for f in found]
    return out


def pareto_front(points: pd.DataFrame, x: str, y: str) -> pd.DataFrame:
    """The rows that no other row beats on both x and y (lower is better for both), by rising
    x: the settings worth their cost. Rows missing x or y are left out; of equal points the
    first is kept."""
    pts = points.dropna(subset=[x, y]).sort_values([x, y], kind="stable")
    keep, best = [], math.inf
    for index, value in zip(pts.index, pts[y]):
        if value < best:
            keep.append(index)
            best = value
    return pts.loc[keep]


def best_within(points: pd.DataFrame, x: str, y: str, budget: float) -> pd.Series | None:
    """The row of lowest y among those with x <= budget (None when no row is that cheap):
    the answer to "how accurate can it be in this much time"."""
    pts = points.dropna(subset=[x, y])
    pts = pts[pts[x] <= budget]
    return None if pts.empty else pts.loc[pts[y].idxmin()]
