"""Image error of every render against its experiment's reference render, as CSV columns.

An accuracy experiment declares `"reference": {"setting": "<label>"[, "variant": "<name>"]}`:
the reference is the image of that setting (and that variant, else the row's own) for the same
scene, scene size and seed, frame and resolution. Each row gains image_rmse,
image_relative_rmse, image_relative_mse (the renderer's relmse, measured) and image_mean_flip
(razorlab/image_error.py); the reference rows get 0.
Naming a variant makes one reference for every renderer, so that their errors compare: each
variant's images are measured against that variant's reference image, and another variant's
render of the reference setting gets its distance from it (how far apart the two converge).
Repetitions render the same image, so a job's errors come from its first repetition's image and
are copied to the others. Rows without a reference image get NaN and a reason in
image_error_note, never a silent gap.
A resumed run (execute.run_experiment, resume=True) keeps the jobs an earlier run finished,
whose images may be gone (results/images is not committed): a kept row whose reference job was
kept too keeps the errors measured then (the same two images); any other row is measured anew.
"""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd

from . import image_error
from .analysis import row_key

MATCH_KEYS = ["scene", "scene_size", "scene_seed", "frame", "width", "height"]
ERROR_COLUMNS = ["image_rmse", "image_relative_rmse", "image_relative_mse", "image_mean_flip"]


def add_image_errors(df: pd.DataFrame, results_dir: Path, reference: dict[str, str],
                     measured_earlier: frozenset[str] = frozenset()) -> pd.DataFrame:
    """df with the error columns added (a copy). measured_earlier: the jobs whose rows hold the
    errors an earlier run measured (a resumed run's kept jobs)."""
    results_dir = Path(results_dir)
    df = df.copy()
    stored = _stored_errors(df, measured_earlier)
    for col in ERROR_COLUMNS:
        df[col] = math.nan
    df["image_error_note"] = None
    if "image_exr" not in df or "setting" not in df:
        df["image_error_note"] = "no images or no settings axis in this run"
        return df
    keys = [k for k in MATCH_KEYS if k in df.columns]
    variant = reference.get("variant")
    ok = df[(df.get("status") == "ok") & df["image_exr"].notna()]
    refs = ok[ok["setting"] == reference["setting"]]
    if variant:
        refs = refs[refs["variant"] == variant]
    ref_images: dict[tuple, Path] = {}
    ref_jobs: dict[tuple, str] = {}
    for _, row in refs.iterrows():
        k = row_key(row, keys) + (() if variant else (row["variant"],))
        ref_images.setdefault(k, results_dir / row["image_exr"])
        ref_jobs.setdefault(k, row["job_id"])
    cache: dict[Path, object] = {}

    def load(path: Path):
        if path not in cache:
            cache[path] = image_error.read_exr(path)
        return cache[path]

    per_job: dict[str, dict] = {}
    for _, row in ok.iterrows():
        k = row_key(row, keys) + (() if variant else (row["variant"],))
        job = row["job_id"]
        if k not in ref_images:
            per_job[job] = {"image_error_note": f"no reference image (setting {reference['setting']!r}) for this scene"}
            continue
        if job in stored and ref_jobs[k] in measured_earlier:
            per_job[job] = stored[job]
            continue
        missing = [f"{what} {path}" for what, path in (("reference image", ref_images[k]),
                                                       ("image", results_dir / row["image_exr"])) if not path.exists()]
        if missing:
            per_job[job] = {"image_error_note": f"{' and '.join(missing)} not on disk (an earlier run's, kept by "
                                                "--resume?): rerun without --resume to measure this job"}
            continue
        try:
            per_job[job] = {f"image_{name}": value
                            for name, value in image_error.errors(load(ref_images[k]), load(results_dir / row["image_exr"])).items()}
        except (OSError, ValueError, RuntimeError) as err:  # OpenEXR raises RuntimeError on a bad file
            per_job[job] = {"image_error_note": str(err)}
    for job, values in per_job.items():
        mask = df["job_id"] == job
        for col, value in values.items():
            df.loc[mask, col] = value
    return df


def _stored_errors(df: pd.DataFrame, jobs: frozenset[str]) -> dict[str, dict]:
    """Per job of `jobs`, the error columns (and note) of its first row that holds them."""
    columns = [c for c in [*ERROR_COLUMNS, "image_error_note"] if c in df]
    if not jobs or "image_relative_mse" not in columns:
        return {}
    measured = df[df["job_id"].isin(jobs) & df["image_relative_mse"].notna()]
    first = measured.drop_duplicates("job_id").set_index("job_id")
    return {job: {c: row[c] for c in columns if pd.notna(row[c])} for job, row in first[columns].iterrows()}
