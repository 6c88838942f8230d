"""The build_ablation plots module on a synthetic CSV: build time from the two passes, the
speedup over the eager sorting flat build, the laziness shares and the tree-quality pairs."""

import sys
from pathlib import Path

import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "scripts"))

from razorlab.plots import build_ablation  # noqa: E402


def _rows():
    rows = []
    for frame in (0, 30):
        for i, v in enumerate(build_ablation.ORDER):
            lazy, hier, scan = build_ablation._switches(v)
            build = 0.1 * (1 if lazy else 4) * (1 if hier else 3) * (1 if scan else 2)
            for rep in range(3):
                rows.append({"status": "ok", "frame": frame, "variant": v, "repetition": rep,
                             "scene_size": 4, "time_build_s": 0.0 if lazy else build,
                             "time_trace_s": 1.0 + (build if lazy else 0.0), "time_shade_s": 0.5,
                             "time_retrace_s": 1.5, "kd_nodes": 100 if lazy else 1000,
                             "kd_sah_cost": 50.0 if hier else 48.0, "scene_nodes": 200,
                             "scene_nodes_opened": 20 if (lazy and hier) else 200,
                             "base_patches": 1000, "patches_bounded": 100 if (lazy and hier) else 1000,
                             "patches_built": 50, "kd_candidates": 10})
    return pd.DataFrame(rows)


def test_table_and_notes():
    tab = build_ablation.table(_rows())
    full = tab[(tab["frame"] == 0) & (tab["variant"] == "full")].iloc[0]
    assert abs(full["time_frame_build_s"] - 0.1) < 1e-9
    assert abs(full["build_speedup_vs_eager_sort_flat"] - 24) < 1e-6
    assert abs(full["kd_nodes_share"] - 0.1) < 1e-9
    assert abs(full["scene_nodes_share"] - 0.1) < 1e-9
    notes = build_ablation.notes(_rows())
    assert any("24.0x" in n and "met" in n for n in notes)
    comps = build_ablation.compare(_rows())
    assert comps and all(c.sense == "match" for c in comps)
    sah = [c for c in comps if "SAH" in c.quantity]
    assert abs(sah[0].ours - 50 / 48) < 1e-9
