"""Verdicts that say what was measured (issue 17 item 4), on small synthetic frames: a parallel
efficiency above 1 is flagged, not scored; a model's number is a projection, not scored, and a
fit to one point reports no RMS; the scan-vs-sort statement names whichever build was faster;
every verdict row names the scale it was measured at."""

from __future__ import annotations

import math

import pandas as pd
import pytest

from razorlab import analysis, paper, report
from razorlab.plots import build_ablation, parallel_speedup

from synthetic import parallel_speedup_csv


def _frame(tmp_path, curves, **kw) -> pd.DataFrame:
    return analysis.load(parallel_speedup_csv(tmp_path / "parallel_speedup.csv", curves, **kw))


def _by_quantity(comps: list[paper.Comparison], start: str) -> list[paper.Comparison]:
    found = [c for c in comps if c.quantity.startswith(start)]
    assert found, f"no comparison starting {start!r} in {[c.quantity for c in comps]}"
    return found


# 1. A parallel efficiency above 1 is noise, never reproduce or beat ----------------------------

def test_an_efficiency_of_1_05_is_flagged_not_scored(tmp_path):
    df = _frame(tmp_path, {"high": {1: 1.0, 2: 2.1}}, size=2, res=128)  # efficiency 1.05
    (eff,) = _by_quantity(parallel_speedup.compare(df), "Parallel efficiency")
    assert eff.ours == pytest.approx(1.05)
    assert eff.verdict() == paper.NOISE and not eff.scored()
    assert "1.05 above 1" in eff.verdict_text() and "not scored" in eff.verdict_text()
    assert not any(w in eff.sentence() for w in ("we beat", "we reproduce", "we miss"))


def test_an_efficiency_below_1_is_still_scored(tmp_path):
    df = _frame(tmp_path, {"high": {1: 1.0, 2: 1.9}}, size=2, res=128)  # efficiency 0.95
    (eff,) = _by_quantity(parallel_speedup.compare(df), "Parallel efficiency")
    assert eff.scored() and eff.verdict() == "beat"  # 0.95 above the paper's 0.776-0.896


@pytest.mark.parametrize("speedup, threads, flagged", [
    (2.1, 2, True), (2.0, 2, False), (1.9, 2, False), (8.5, 8, True), (1.0, 1, False)])
def test_superlinear_flag_only_above_the_thread_count(speedup, threads, flagged):
    assert bool(paper.superlinear_flag(speedup, threads)) == flagged


def test_a_flag_overrides_a_number_that_would_beat():
    c = paper.Comparison("speedup", (6.21, 7.17), 9.0, "x", "higher", "", "", "", flag="noise here")
    assert c.verdict() == paper.NOISE and "noise here" in c.verdict_text()


# 2. A model's number is a projection, never a measurement ---------------------------------------

def test_a_projection_inside_the_papers_range_is_labelled_not_reproduced():
    c = paper.Comparison("model speedup", (6.21, 7.17), 6.5, "x", "higher", "model", "8 cores", "",
                         kind=paper.PROJECTION)
    assert c.verdict() == paper.PROJECTION and c.verdict_text().startswith("projection, not scored")
    assert "projected" in c.sentence() and "we reproduce" not in c.sentence()


def test_the_models_projection_and_amdahl_bound_are_projections(tmp_path):
    df = _frame(tmp_path, {"balanced": {1: 1.0, 2: 1.9}}, size=2, res=128)
    comps = parallel_speedup.compare(df)
    model = _by_quantity(comps, "Model-projected") + _by_quantity(comps, "Model's Amdahl bound")
    assert len(model) == 2 and all(c.kind == paper.PROJECTION and c.verdict() == "projection" for c in model)
    measured = _by_quantity(comps, "Parallel efficiency") + _by_quantity(comps, "Courtyard rays/s")
    assert all(c.kind == paper.MEASURED for c in measured)


def test_a_fit_to_one_point_reports_no_rms(tmp_path):
    one = parallel_speedup.model_table(_frame(tmp_path, {"balanced": {1: 1.0, 2: 1.9}}))
    rms = one.get("model_fit_rms_speedup", pd.Series([math.nan] * len(one)))
    assert one["model_fit_points"].eq(1).all() and rms.isna().all()
    text = " ".join(parallel_speedup.model_sentences(one))
    assert "one point, no fit quality" in text and "RMS" not in text


def test_a_fit_to_several_points_reports_its_rms(tmp_path):
    several = parallel_speedup.model_table(_frame(tmp_path, {"balanced": {1: 1.0, 2: 1.9, 4: 3.5}}))
    text = " ".join(parallel_speedup.model_sentences(several))
    assert "fitted to 2 thread counts, RMS error" in text and "no fit quality" not in text


# 3. The scan-vs-sort statement follows the measurement, whichever wins ---------------------------

def _build_times(scan: float, sort: float) -> pd.DataFrame:
    """A build_ablation table of one frame: every scan variant takes `scan` s, every sort `sort`."""
    return pd.DataFrame([{"frame": 0, "variant": v,
                          "time_frame_build_s": scan if build_ablation._switches(v)[2] else sort}
                         for v in build_ablation.ORDER])


@pytest.mark.parametrize("scan, sort, faster, summary", [
    (0.1, 0.2, "scan SAH faster (sorting SAH takes 2.00x its time)", "faster than the sorting SAH in every lazy pair"),
    (0.3, 0.2, "sorting SAH faster (scan SAH takes 1.50x its time)", "slower than the sorting SAH in every lazy pair")])
def test_scan_vs_sort_names_the_faster_build(scan, sort, faster, summary):
    lines = build_ablation.scan_vs_sort(_build_times(scan, sort), "courtyard size 4, 256x256, quick")
    pairs = [l for l in lines if "build time" in l]
    assert len(pairs) == 4 and all(faster in l and f"scan SAH {scan:.3f} s" in l for l in pairs)
    assert all("courtyard size 4, 256x256, quick" in l for l in pairs)
    assert any(summary in l for l in lines)


def test_scan_vs_sort_with_mixed_lazy_pairs_names_no_winner():
    tab = _build_times(0.1, 0.2)
    tab.loc[tab["variant"] == "no_hier", "time_frame_build_s"] = 0.5  # lazy+flat: scan slower
    assert any("1 of 2 lazy pairs" in l for l in build_ablation.scan_vs_sort(tab, "s"))


# 4. Every verdict row names its scale -----------------------------------------------------------

def test_scale_text_names_scene_size_resolution_and_preset(tmp_path):
    df = _frame(tmp_path, {"balanced": {1: 1.0, 2: 1.9}}, size=4, res=256)
    assert analysis.scale_text(df) == "courtyard size 4, 256x256, quick"


def test_a_verdict_row_carries_its_scale(tmp_path):
    df = _frame(tmp_path, {"balanced": {1: 1.0, 2: 1.9}}, size=4, res=256)
    table = report.comparisons_table(report.with_scale(parallel_speedup.compare(df), df))
    rows = [l for l in table.splitlines()[2:]]
    assert rows and all("| courtyard size 4, 256x256, quick |" in l for l in rows)
    assert "ours measured at" in table.splitlines()[0]


def test_a_comparison_without_its_own_scale_gets_the_csvs(tmp_path):
    df = _frame(tmp_path, {"balanced": {1: 1.0, 2: 1.9}}, size=4, res=256)
    bare = paper.Comparison("q", 1.0, 1.0, "x", "match", "", "", "")
    (filled,) = report.with_scale([bare], df)
    assert filled.scale == "courtyard size 4, 256x256, quick" and "at courtyard size 4" in filled.sentence()
    own = paper.Comparison("q", 1.0, 1.0, "x", "match", "", "", "", scale="forest size 1, 64x64, full")
    assert report.with_scale([own], df)[0].scale == "forest size 1, 64x64, full"


def test_no_data_stays_no_data_whatever_its_kind():
    c = paper.Comparison("q", 1.0, math.nan, "x", "higher", "", "", "", kind=paper.PROJECTION)
    assert c.verdict() == "no data"
