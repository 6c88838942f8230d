"""scripts/robustness_report.py: sweeps merged with the commit of each row, and each sweep's totals."""

from __future__ import annotations

import json

import pytest

import robustness_report


def sweep(engine: str, rays: int, shape: str, misses: int) -> dict:
    counts = {"rays": 1000, "misses": misses, "double_hits": 0, "winding_errors": 1, "wrong_closest": 0,
              "occluded_misses": 2}
    row = {"shape": shape, "scheme": "bilinear", "placement": "origin", "max_level": 9, "single_rays": counts,
           "packets": dict(counts, misses=0), "inside_not_placed": 5, "seen_at_two_levels": 0}
    return {"engine": engine, "version": f"razor {engine}", "rays_per_shape_and_placement": rays, "rows": [row],
            "pass": misses == 0}


def test_merged_sweeps_keep_each_rows_commit_and_refuse_mixtures(tmp_path):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    a.write_text(json.dumps(sweep("multires_adaptive", 1000000, "box", 0)))
    b.write_text(json.dumps(sweep("multires_adaptive", 1000000, "pyramid", 3)))
    merged = robustness_report.merge_sweeps([f"{a}@abc1234", f"{b}@def5678"])
    assert [(r["shape"], r["commit"]) for r in merged["rows"]] == [("box", "abc1234"), ("pyramid", "def5678")]
    assert merged["rays_per_shape_and_placement"] == 1000000 and merged["pass"] is False
    other = tmp_path / "c.json"
    other.write_text(json.dumps(sweep("embree_subdiv", 1000000, "box", 0)))
    with pytest.raises(SystemExit, match="engine"):
        robustness_report.merge_sweeps([f"{a}@abc1234", f"{other}@abc1234"])
    other.write_text(json.dumps(sweep("multires_adaptive", 1000, "box", 0)))
    with pytest.raises(SystemExit, match="rays per shape"):
        robustness_report.merge_sweeps([f"{a}@abc1234", f"{other}@abc1234"])
    other.write_text(json.dumps(dict(sweep("multires_adaptive", 1000000, "box", 0), corpus="../shared/corpus")))
    with pytest.raises(SystemExit, match="corpus"):
        robustness_report.merge_sweeps([f"{a}@abc1234", f"{other}@abc1234"])
    with pytest.raises(SystemExit, match="FILE@COMMIT"):
        robustness_report.merge_sweeps([str(a)])


def test_the_report_gives_each_sweep_its_own_totals_and_commit_column(tmp_path):
    small, large = tmp_path / "small.json", tmp_path / "large.json"
    small.write_text(json.dumps(sweep("multires_adaptive", 100000, "box", 0)))
    merged = robustness_report.merge_sweeps([f"{small}@abc1234"])
    merged["rows"][0]["single_rays"]["misses"] = 4
    large.write_text(json.dumps(dict(merged, rays_per_shape_and_placement=1000000)))
    out_json, out_md = tmp_path / "r.json", tmp_path / "R.md"
    rc = robustness_report.main(["report", "--verify", str(tmp_path / "none.json"), "--sweep", str(small), "--sweep",
                                 str(large), "--fuzz", str(tmp_path / "none.json"), "--sanitize", str(tmp_path / "no.xml"),
                                 "--json", str(out_json), "--md", str(out_md), "--commit", "abc1234"])
    assert rc == 0
    sweeps = json.loads(out_json.read_text())["sweeps"]
    assert [s["totals"]["misses"] for s in sweeps] == [0, 4]
    assert [s["totals"]["wrong_closest"] for s in sweeps] == [4, 4]  # occluded misses counted as wrong
    md = out_md.read_text()
    assert "100000 rays per shape and placement: misses | 0 |" in md
    assert "1000000 rays per shape and placement: misses | 4 |" in md
    assert "| 5 | 0 | abc1234 |" in md  # the merged table's rows name their commit
