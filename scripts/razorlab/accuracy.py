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
"""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd

from . import image_error
from .analysis import row_key

MATCH_KEYS = ["scene", "scene_size", "scene_seed", "frame", "width", "height"]
ERROR_COLUMNS = ["image_rmse", "image_relative_rmse", "image_relative_mse", "image_mean_flip"]


def add_image_errors(df: pd.DataFrame, results_dir: Path, reference: dict[str, str]) -> pd.DataFrame:
    """df with the error columns added (a copy)."""
    results_dir = Path(results_dir)
    df = df.copy()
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
    for _, row in refs.iterrows():
        k = row_key(row, keys) + (() if variant else (row["variant"],))
        ref_images.setdefault(k, results_dir / row["image_exr"])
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
