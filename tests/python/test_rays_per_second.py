"""Rays/s per core (paper 5.1): trace only, traversal only (the trace without a lazy engine's
builds inside its queries) and with build, Razor's ratio to each Embree variant."""

from __future__ import annotations

import math

import pandas as pd
import pytest

from razorlab.plots import rays_per_second


def _rows(with_lazy_column: bool) -> pd.DataFrame:
    rows = []
    # (variant, trace s, of which lazy build s, whole frame s), two repetitions each.
    for variant, trace, lazy, total in (("full", 4.0, 1.5, 5.0), ("embree", 1.0, 0.0, 3.0)):
        for rep in range(2):
            row = {"experiment": "rays_per_second", "status": "ok", "scene": "courtyard", "scene_size": 2,
                   "width": 256, "height": 256, "quality": "balanced", "threads": 2, "spp": None,
                   "variant": variant, "repetition": rep, "frame": 0, "job_id": f"courtyard_{variant}",
                   "time_total_s": total, "time_build_s": 0.5, "time_trace_s": trace, "rays_total": 1e6,
                   "micropolygons": 1e5, "built_memory_bytes": 1e7}
            if with_lazy_column:
                row["time_lazy_build_s"] = lazy
            rows.append(row)
    return pd.DataFrame(rows)


def test_traversal_only_takes_the_lazy_build_out_of_the_trace():
    tab = rays_per_second.table(_rows(True)).set_index("variant")
    assert tab.loc["full", "trace_rays_per_s_per_core"] == pytest.approx(1e6 / 4.0 / 2)
    assert tab.loc["full", "traversal_rays_per_s_per_core"] == pytest.approx(1e6 / 2.5 / 2)
    assert tab.loc["embree", "traversal_rays_per_s_per_core"] == pytest.approx(1e6 / 1.0 / 2)
    # Razor over the Embree tracer: 1/4 of its trace-only rate, 1/2.5 of its traversal-only one.
    assert tab.loc["embree", "razor_over_this_trace_rays_per_s_per_core"] == pytest.approx(0.25)
    assert tab.loc["embree", "razor_over_this_traversal_rays_per_s_per_core"] == pytest.approx(0.4)
    assert tab.loc["embree", "razor_over_this_rays_per_s_per_core_with_build"] == pytest.approx(0.6)


def test_results_made_before_the_column_have_no_traversal_rate_but_keep_the_others():
    tab = rays_per_second.table(_rows(False)).set_index("variant")
    assert math.isnan(tab.loc["full", "traversal_rays_per_s_per_core"])
    assert tab.loc["embree", "razor_over_this_trace_rays_per_s_per_core"] == pytest.approx(0.25)
