"""Small synthetic result CSVs with known answers, for the figure and report tests."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

BASE = {"experiment": "", "preset": "quick", "status": "ok", "scene_seed": None, "frames": "0",
        "frame": 0, "variant": "full", "spp": None, "extra_args": None,
        "host_cpu": "Synthetic CPU", "git_commit": "abc1234", "git_dirty": False,
        "run_date": "2026-12-14T00:00:00+00:00", "wall_s": 1.0}


def parallel_speedup_csv(path: Path, speedups: dict[str, dict[int, float]], size: int = 64,
                         res: int = 1024, rays_per_pixel: float = 72.0, t1: float = 10.0,
                         reps: int = 3, serial: float = 0.02, busy: float | None = None) -> Path:
    """A parallel_speedup CSV whose median speedups are exactly `speedups[quality][threads]`
    and whose frames spend `serial` x t1 outside the tile render (time_trace_s + time_shade_s
    is the rest), the model's serial fraction."""
    rows, index = [], 0
    cores = max(t for s in speedups.values() for t in s)
    for rep in range(reps):
        for quality, curve in speedups.items():
            for threads, s in curve.items():
                noise = 1.0 + 0.02 * (rep - 1)  # symmetric: the median is the noiseless value
                t = t1 / s * noise
                rays = rays_per_pixel * res * res
                render = t - serial * t1 * noise
                rows.append({**BASE, "experiment": "parallel_speedup", "job_index": index,
                             "job_id": f"c_{quality}_t{threads}", "repetition": rep,
                             "scene": "courtyard", "scene_size": size, "quality": quality,
                             "threads": threads, "width": res, "height": res,
                             "time_total_s": t, "time_trace_s": 0.9 * render, "time_shade_s": 0.1 * render,
                             "time_build_s": serial * t1 * noise, "rays_total": rays * noise,
                             "host_usable_cores": cores, "host_logical_cores": cores,
                             "host_other_busy_cores": busy})
                index += 1
    pd.DataFrame(rows).to_csv(path, index=False)
    return path


def gallery_csv(results: Path, scenes: dict[str, tuple[int, int]], res: int = 64,
                threads: int = 2, failed: tuple[str, ...] = ()) -> Path:
    """A gallery CSV with a real PNG per scene; scenes maps name -> (size, base_patches)."""
    images = results / "images" / "gallery"
    images.mkdir(parents=True, exist_ok=True)
    rows = []
    for i, (scene, (size, patches)) in enumerate(scenes.items()):
        png = images / f"{scene}.png"
        plt.imsave(png, np.random.default_rng(i).random((8, 8, 3)))
        rows.append({**BASE, "experiment": "gallery", "job_index": i, "job_id": scene,
                     "repetition": 0, "scene": scene, "scene_size": size,
                     "quality": "balanced", "threads": threads, "width": res, "height": res,
                     "time_total_s": 1.5 + i, "base_patches": patches,
                     "micropolygons": 1000 * patches, "rays_total": 1e6,
                     "host_usable_cores": threads, "host_logical_cores": threads,
                     "image_png": str(png.relative_to(results))})
    for j, scene in enumerate(failed):
        rows.append({**BASE, "experiment": "gallery", "job_index": len(rows), "job_id": scene,
                     "repetition": 0, "scene": scene, "status": "failed",
                     "quality": "balanced", "threads": threads, "width": res, "height": res,
                     "error": "razor: error: it broke\n"})
    path = results / "gallery.csv"
    pd.DataFrame(rows).to_csv(path, index=False)
    return path
