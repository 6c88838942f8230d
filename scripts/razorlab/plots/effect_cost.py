"""Each effect's share of frame time (measured inside the full render) and, per effect left
out, the time saved and the image error against the full render."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from .. import analysis, image_error, spec
from .base import FigureContext, plt, save

TIMERS = ["phase_one", "hit_shader", "soft_shadows", "hard_shadows", "ambient_occlusion", "reflection"]
FULL = "scenes/textured/scene.json"


def _left_out(scene: str) -> str:
    stem = Path(str(scene)).stem
    return stem[3:] if stem.startswith("no_") else "none"


def table(df: pd.DataFrame, results_dir: Path | None = None) -> pd.DataFrame:
    ok = analysis.ok_rows(df)
    cols = [c for c in ["time_total_s", *[f"effect_time_s_{t}" for t in TIMERS]] if c in ok.columns]
    if ok.empty or "scene" not in ok or "time_total_s" not in cols:
        return pd.DataFrame()
    med = analysis.medians(ok, cols)
    med["left_out"] = med["scene"].map(_left_out)
    full = med[med["left_out"] == "none"]
    base_time = float(full["time_total_s"].iloc[0]) if not full.empty else float("nan")
    med["time_saved_s"] = base_time - med["time_total_s"]
    # Image error of each render against the full one (first repetition's images).
    # The rows' image paths are relative to the folder their CSV came from (analysis.load).
    results_dir = Path(results_dir or df.attrs.get("results_dir") or spec.REPO_ROOT / "results")
    errors = {}
    if "image_exr" in ok:
        firsts = ok.dropna(subset=["image_exr"]).drop_duplicates("scene").set_index("scene")["image_exr"]
        try:  # an image that cannot be read leaves NaN (and the figure still draws)
            ref = image_error.read_exr(results_dir / firsts[FULL]) if FULL in firsts.index else None
            for scene, path in firsts.items() if ref is not None else []:
                e = image_error.errors(ref, image_error.read_exr(results_dir / path))
                errors[scene] = (e["relative_rmse"], e["mean_flip"])
        except (OSError, RuntimeError, ValueError):
            pass
    med["image_relative_rmse"] = med["scene"].map(lambda s: errors.get(s, (float("nan"),) * 2)[0])
    med["image_mean_flip"] = med["scene"].map(lambda s: errors.get(s, (float("nan"),) * 2)[1])
    for t in TIMERS:
        c = f"effect_time_s_{t}"
        if c in med:
            med[f"share_{t}"] = med[c] / med["time_total_s"]
    keep = ["left_out", "time_total_s", "time_saved_s", "image_relative_rmse", "image_mean_flip",
            *[f"share_{t}" for t in TIMERS if f"share_{t}" in med], "n"]
    return med[[c for c in keep if c in med.columns]].reset_index(drop=True)


def plot(df: pd.DataFrame, ctx: FigureContext) -> list[Path]:
    tab = table(df, ctx.results_dir)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    if not tab.empty:
        full = tab[tab["left_out"] == "none"]
        shares = [c for c in tab.columns if c.startswith("share_")]
        if not full.empty and shares:
            axes[0].barh([c[6:] for c in shares], [float(full[c].iloc[0]) for c in shares])
        axes[0].set_xlabel("share of frame time (full render)")
        rest = tab[tab["left_out"] != "none"]
        axes[1].barh(rest["left_out"], rest["image_relative_rmse"])
        axes[1].set_xlabel("image error when left out (relative RMSE)")
    fig.tight_layout()
    return save(fig, ctx)


def compare(df: pd.DataFrame) -> list:
    return []  # the paper gives no per-effect numbers


def notes(df: pd.DataFrame) -> list[str]:
    tab = table(df)
    return [f"without {r.left_out}: {r.time_saved_s:+.3f} s saved, relative RMSE {r.image_relative_rmse:.3f}"
            for r in tab.itertuples() if r.left_out != "none"] if not tab.empty else []
