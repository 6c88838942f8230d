"""The Figure 7 table: Razor's speedup over the Embree tracer, per scene."""

from __future__ import annotations

import math

import pandas as pd

from razorlab.plots import batch_comparison


def _rows(spp):
    rows = []
    for scene, razor, embree in (("courtyard", 90.0, None), ("forest", 500.0, 125.0)):
        for variant, t in (("full", razor), ("embree", embree)):
            for rep in range(2):
                rows.append({"experiment": "batch_comparison", "status": "ok" if t else "failed",
                             "scene": scene, "scene_size": 64, "width": 1024, "height": 1024,
                             "quality": "batch", "threads": 2, "spp": spp, "variant": variant,
                             "repetition": rep, "frame": 0, "job_id": f"{scene}_{variant}",
                             "time_total_s": t + rep if t else math.nan, "time_build_s": 0.1,
                             "time_trace_s": t if t else math.nan, "time_shade_s": 1.0,
                             "rays_total": 1e6, "built_memory_bytes": 1e8})
    return pd.DataFrame(rows)


def test_the_speedup_is_embrees_median_frame_over_razors_even_without_an_spp_column_value():
    for spp in (None, 16):
        tab = batch_comparison.table(_rows(spp))
        forest = tab[(tab["scene"] == "forest") & (tab["variant"] == "embree")]
        assert len(forest) == 1
        assert forest["razor_speedup_over_this"].iloc[0] == (125.5 / 500.5), spp
