"""Reductions of a result CSV shared by figures and report: medians, speedup, efficiency.

Figures and report must agree, so they compute every derived number here, from the CSV alone.
"""

from __future__ import annotations

import pandas as pd

# Columns that identify a configuration (repetitions of it are to be reduced by a median).
CONFIG_COLUMNS = ["scene", "scene_size", "scene_seed", "frames", "variant", "setting", "quality",
                  "threads", "width", "height", "spp", "extra_args"]


def load(csv) -> pd.DataFrame:
    """Read a result CSV (missing values stay NaN; group keys below tolerate them)."""
    return pd.read_csv(csv)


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


def speedup(df: pd.DataFrame, time_col: str = "time_total_s") -> pd.DataFrame:
    """Speedup and efficiency against 1 thread of the same configuration, in this CSV.

    A configuration without a 1-thread run gets NaN: a speedup against another base would
    not be the quantity the paper reports.
    """
    med = medians(df, [time_col, "rays_total"])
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
