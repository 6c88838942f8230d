"""Figures and report from synthetic CSVs with known answers."""

from __future__ import annotations

import re

import pandas as pd
import pytest

from razorlab import analysis, figures, paper, report

from synthetic import gallery_csv, parallel_speedup_csv

EIGHT_CORES = {"fast": {1: 1.0, 2: 1.8, 4: 3.0, 8: 4.5},
               "balanced": {1: 1.0, 2: 1.95, 4: 3.8, 8: 6.6},
               "high": {1: 1.0, 2: 1.98, 4: 3.9, 8: 7.5}}
TWO_CORES = {"fast": {1: 1.0, 2: 1.5}, "balanced": {1: 1.0, 2: 1.9}}


def test_speedup_is_the_median_against_one_thread(tmp_path):
    df = analysis.load(parallel_speedup_csv(tmp_path / "parallel_speedup.csv", EIGHT_CORES))
    sp = analysis.speedup(df).set_index(["quality", "threads"])
    for quality, curve in EIGHT_CORES.items():
        for threads, s in curve.items():
            assert sp.loc[(quality, threads), "speedup"] == pytest.approx(s)
            assert sp.loc[(quality, threads), "efficiency"] == pytest.approx(s / threads)
            assert sp.loc[(quality, threads), "n"] == 3


def test_figures_are_drawn_from_the_csv_alone(tmp_path):
    results, out = tmp_path / "results", tmp_path / "figs"
    results.mkdir()
    parallel_speedup_csv(results / "parallel_speedup.csv", EIGHT_CORES)
    gallery_csv(results, {"courtyard": (2, 900), "forest": (1, 2000), "shadow_wall": (1, 10)},
                failed=("displacement",))
    for name in ("parallel_speedup", "gallery"):
        paths = figures.make_figure(name, results, out)
        assert {p.suffix for p in paths} == {".png", ".pdf"}
        assert all(p.exists() and p.stat().st_size > 1000 for p in paths)


def test_an_experiment_without_a_plot_module_gets_the_generic_figure(tmp_path):
    df = pd.DataFrame([{"experiment": "novel", "job_index": i, "repetition": 0,
                        "status": "ok", "scene": s, "frames": "0", "frame": 0,
                        "variant": "full", "quality": "fast", "threads": 1, "width": 8,
                        "height": 8, "time_total_s": 1.0 + i, "rays_total": 100}
                       for i, s in enumerate(["a", "b"])])
    df.to_csv(tmp_path / "novel.csv", index=False)
    paths = figures.make_figure("novel", tmp_path, tmp_path / "figs")
    assert all(p.stat().st_size > 0 for p in paths)
    assert figures.plot_module("novel").__name__ == "razorlab.plots.generic"


def test_a_csv_of_failures_still_gives_a_figure(tmp_path):
    pd.DataFrame([{"experiment": "gallery", "job_index": 0, "status": "failed",
                   "error": "x"}]).to_csv(tmp_path / "gallery.csv", index=False)
    paths = figures.make_figure("gallery", tmp_path, tmp_path / "figs")
    assert paths[0].stat().st_size > 0


def _ratio_line(text: str, quantity: str) -> str:
    lines = [l for l in text.splitlines() if l.startswith(f"| {quantity}")]
    assert lines, f"no table line for {quantity!r}"
    return lines[0]


def test_report_sets_eight_core_speedups_beside_the_papers(tmp_path):
    results, out = tmp_path / "results", tmp_path / "figs"
    results.mkdir()
    parallel_speedup_csv(results / "parallel_speedup.csv", EIGHT_CORES)
    figures.make_figure("parallel_speedup", results, out)
    text = report.write_report(results, out).read_text()
    assert "![parallel_speedup](parallel_speedup.png)" in text
    balanced = _ratio_line(text, "Speedup on 8 threads, courtyard size 64, 1024x1024, balanced")
    # 6.6 / 7.17 = 0.92, 6.6 / 6.21 = 1.06: inside the paper's range
    assert "0.92x-1.06x" in balanced and "| reproduce |" in balanced
    high = _ratio_line(text, "Speedup on 8 threads, courtyard size 64, 1024x1024, high")
    assert "1.05x-1.21x" in high and "| beat |" in high
    assert "Fewer cores than the paper" not in text
    assert "Model-projected" not in text  # 8 threads measured: the measurement speaks, not the model
    assert "fast speedup 4.50x" in text and "as the paper reports" in text
    # Courtyard64 at 1024x1024 and 72 rays/pixel: rays/s at 1 thread is like for like.
    rays = _ratio_line(text, "Courtyard rays/s on 1 thread, balanced")
    ours = 72 * 1024 * 1024 / 10.0
    assert f"{ours / 1.3e6:.2f}x" in rays and rays.endswith("| yes |")
    assert "Different CPUs" in text


def test_report_marks_fewer_cores_and_compares_efficiency(tmp_path):
    results, out = tmp_path / "results", tmp_path / "figs"
    results.mkdir()
    parallel_speedup_csv(results / "parallel_speedup.csv", TWO_CORES, size=2, res=256,
                       rays_per_pixel=20)
    text = report.write_report(results, out).read_text()
    assert "Fewer cores than the paper" in text
    assert "Speedup on 8 threads" not in text
    eff = _ratio_line(text, "Parallel efficiency, courtyard size 2, 256x256, balanced")
    # efficiency 0.95 against the paper's 6.21/8-7.17/8
    lo, hi = 0.95 / (7.17 / 8), 0.95 / (6.21 / 8)
    assert f"{lo:.2f}x-{hi:.2f}x" in eff and "(indicative)" in eff and eff.endswith("| no |")
    assert "fewer than the paper's 8" in text
    per_core = _ratio_line(text, "Courtyard rays/s per core on 2 threads, balanced")
    assert "(indicative)" in per_core
    assert "not Courtyard64 at 1024x1024" in text
    # The model: s = 0.02 (the CSV's share outside the tile render), c from the 2-thread point.
    s, c = 0.02, 1 / 1.9 - 0.02 - 0.98 / 2
    at8 = 1 / (s + (1 - s) / 8 + 7 * c)
    model = _ratio_line(text, "Model-projected speedup on 8 threads, courtyard size 2, 256x256, balanced")
    assert f"| {at8:.3g}x |" in model and "| projection, not scored |" in model and model.endswith("| no |")
    assert "(indicative)" not in model and "| miss" not in model  # a projection gets no score
    assert "A model's projection, not a measurement" in text
    assert "model_speedup_at_16" in text and f"{1 / (s + (1 - s) / 16 + 15 * c):.2f}x at 16" in text


@pytest.mark.parametrize("busy, warned", [(None, False), (0.05, False), (1.2, True)])
def test_report_warns_when_other_processes_loaded_the_machine(tmp_path, busy, warned):
    results = tmp_path / "results"
    results.mkdir()
    parallel_speedup_csv(results / "parallel_speedup.csv", TWO_CORES, busy=busy)
    text = report.write_report(results, tmp_path / "figs").read_text()
    assert ("The machine was busy" in text) == warned
    if warned:
        assert "median 1.20 cores" in text


def test_report_on_gallery_compares_courtyard64_and_lists_failures(tmp_path):
    results, out = tmp_path / "results", tmp_path / "figs"
    results.mkdir()
    gallery_csv(results, {"courtyard": (64, 600_000), "forest": (1, 2000)}, res=1024,
                threads=1, failed=("displacement",))
    text = report.write_report(results, out, ["gallery", "parallel_speedup"]).read_text()
    patches = _ratio_line(text, "Courtyard64 base patches")
    assert f"{600_000 / 605_000:.2f}x" in patches and "reproduce" in patches
    micro = _ratio_line(text, "Courtyard64 micropolygons")
    assert f"{600_000_000 / 24e6:.1f}" in micro and "differ" in micro
    assert "### Failed jobs (1)" in text and "it broke" in text
    assert "No results" in text and "parallel_speedup.csv" in text


@pytest.mark.parametrize("ours, expected", [
    (6.5, "reproduce"), (7.5, "beat"), (5.0, "miss"), (float("nan"), "no data")])
def test_verdicts_follow_the_numbers(ours, expected):
    c = paper.Comparison("speedup", (6.21, 7.17), ours, "x", "higher", "8 threads", "8 cores",
                         "test")
    assert c.verdict() == expected
    assert re.search(r"ratio|no measurement", c.sentence())


def test_lower_is_better_and_match_senses():
    faster = paper.Comparison("time", 100.0, 80.0, "s", "lower", "", "", "")
    assert faster.verdict() == "beat"
    count = paper.Comparison("patches", 100.0, 200.0, "", "match", "", "", "")
    assert count.verdict() == "differ" and "differ from" in count.sentence()


def test_the_report_summarises_robustness_counts(tmp_path):
    from razorlab import report

    missing = report.robustness_section(tmp_path / "robustness.json")
    assert "make robustness" in missing
    (tmp_path / "robustness.json").write_text(
        '{"totals": {"rays": 1234567, "misses": 0, "inputs_fuzzed": 480031, "fuzz_crashes": 0}}')
    text = report.robustness_section(tmp_path / "robustness.json")
    assert "| rays tried | 1,234,567 |" in text and "| misses | 0 |" in text
    assert "| inputs fuzzed | 480,031 |" in text
    assert "regenerate it" in text  # a report that does not name its engine says so
    (tmp_path / "robustness.json").write_text(
        '{"commit": "abc123", "verify": {"engine": "multires_adaptive", "version": "razor 0.1.0 variant=full"}, '
        '"sweeps": [{"engine": "multires_adaptive"}], '
        '"totals": {"rays": 10, "sweep_multires_adaptive_rays": 2000000, "sweep_multires_adaptive_misses": 0}}')
    text = report.robustness_section(tmp_path / "robustness.json")
    assert "commit `abc123`" in text and "engine `multires_adaptive`" in text and "variant=full" in text
    assert "| watertightness sweep, engine `multires_adaptive`: rays | 2,000,000 |" in text
    # Two sweeps of one engine at different ray counts: each with its own totals.
    (tmp_path / "robustness.json").write_text(
        '{"commit": "abc123", "sweeps": ['
        '{"engine": "multires_adaptive", "rays_per_shape_and_placement": 100000, "totals": {"rays": 3900000, "misses": 0}},'
        '{"engine": "multires_adaptive", "rays_per_shape_and_placement": 1000000, "totals": {"rays": 40000000, "misses": 2}}'
        '], "totals": {}}')
    text = report.robustness_section(tmp_path / "robustness.json")
    assert "| watertightness sweep, engine `multires_adaptive`, 100,000 rays per shape: rays | 3,900,000 |" in text
    assert "| watertightness sweep, engine `multires_adaptive`, 1,000,000 rays per shape: misses | 2 |" in text


def _side_by_side_row(text: str, quantity: str) -> list[str]:
    section = text.split("## Beside `", 1)[1].split("\n## ", 1)[0]
    lines = [l for l in section.splitlines() if l.startswith(f"| {quantity} |")]
    assert len(lines) == 1, f"{quantity!r}: {len(lines)} side-by-side rows"
    return [cell.strip() for cell in lines[0].strip("|").split("|")]


def test_the_quick_report_sets_each_verdict_beside_paper_scales(tmp_path):
    results, out = tmp_path / "results", tmp_path / "figs"
    (results / "full").mkdir(parents=True)
    parallel_speedup_csv(results / "parallel_speedup.csv", TWO_CORES, size=2, res=256, rays_per_pixel=20)
    parallel_speedup_csv(results / "full" / "parallel_speedup.csv", EIGHT_CORES)
    assert report.paper_scale_beside(results) == results / "full"
    assert report.paper_scale_beside(results / "full") is None
    text = report.write_report(results, out, beside=report.paper_scale_beside(results)).read_text()
    quick = {c.quantity: c for c in report.experiment_comparisons(results / "parallel_speedup.csv")}
    full = {c.quantity: c for c in report.experiment_comparisons(results / "full" / "parallel_speedup.csv")}
    # A quantity both presets measured: each side's value, scale and verdict in one row.
    both = "Courtyard rays/s on 1 thread, balanced"
    row = _side_by_side_row(text, both)
    q, f = quick[both], full[both]
    assert row == [both, q.paper_text(), paper.fmt(q.ours, q.unit), q.scale, q.verdict_text(),
                   paper.fmt(f.ours, f.unit), f.scale, f.verdict_text()]
    assert "size 2" in q.scale and "size 64" in f.scale
    # Measured at one scale only: the other side stays blank.
    only_full = "Speedup on 8 threads, courtyard size 64, 1024x1024, balanced"
    assert only_full in full and only_full not in quick
    assert _side_by_side_row(text, only_full)[2:5] == ["", "", ""]
    only_quick = "Parallel efficiency, courtyard size 2, 256x256, balanced"
    assert _side_by_side_row(text, only_quick)[5:8] == ["", "", ""]
    # The full preset's own report has nothing beside it.
    assert "## Beside `" not in report.write_report(results / "full", out / "full",
                                                  beside=report.paper_scale_beside(results / "full")).read_text()


def _git(repo, *args):
    import subprocess

    subprocess.run(["git", "-C", str(repo), *args], check=True, capture_output=True,
                   env={"GIT_AUTHOR_NAME": "t", "GIT_AUTHOR_EMAIL": "t@t", "GIT_COMMITTER_NAME": "t",
                        "GIT_COMMITTER_EMAIL": "t@t", "PATH": "/usr/bin:/bin"})


def _history_row(text: str, experiment: str, quantity: str) -> list[str]:
    section = text.split("## Beside earlier runs", 1)[1].split("\n## ", 1)[0]
    block = section.split(f"### {experiment}\n", 1)[1].split("\n### ", 1)[0]
    lines = [l for l in block.splitlines() if l.startswith(f"| {quantity} |")]
    assert len(lines) == 1, f"{quantity!r}: {len(lines)} rows"
    return [cell.strip() for cell in lines[0].strip("|").split("|")]


def test_each_verdict_stands_beside_the_committed_runs_before_it(tmp_path):
    repo = tmp_path / "repo"
    results, out = repo / "results", tmp_path / "figs"
    results.mkdir(parents=True)
    csv = results / "parallel_speedup.csv"
    _git(repo, "init", "-q")
    # Three committed runs (the second committed twice: one version), then the working file.
    curves = [1.5, 1.7, 1.7, 1.8, 1.9]
    for s2 in curves[:-1]:
        parallel_speedup_csv(csv, {"balanced": {1: 1.0, 2: s2}}, size=2, res=256, t1=10.0 / s2)
        _git(repo, "add", "-A")
        _git(repo, "commit", "-q", "--allow-empty", "-m", f"run {s2}")
    parallel_speedup_csv(csv, {"balanced": {1: 1.0, 2: curves[-1]}}, size=2, res=256, t1=10.0 / curves[-1])
    text = report.write_report(results, out).read_text()
    quantity = "Parallel efficiency, courtyard size 2, 256x256, balanced"
    row = _history_row(text, "parallel_speedup", quantity)
    now = {c.quantity: c for c in report.experiment_comparisons(csv)}[quantity]
    # Now, then the three distinct committed versions, newest first (1.7 once: it did not change).
    assert row[2] == f"{paper.fmt(now.ours, now.unit)} ({now.verdict_text()})"
    effs = [float(cell.split(" ")[0]) for cell in row[3:]]
    assert effs == pytest.approx([1.8 / 2, 1.7 / 2, 1.5 / 2], abs=0.006)
    # A run is named by the engine commit its rows record, their date and CPU.
    assert "abc1234 (2026-12-14; Synthetic CPU)" in text
    # Asked for no history, or outside git: said so, never invented.
    assert "## Beside earlier runs" not in report.write_report(results, out, history_runs=0).read_text()
    alone = tmp_path / "alone"
    alone.mkdir()
    parallel_speedup_csv(alone / "parallel_speedup.csv", TWO_CORES, size=2, res=256)
    assert "No earlier run: its folder is not in a git repository" in report.write_report(alone, out).read_text()


def test_the_larger_image_is_scored_on_its_time_per_pixel(tmp_path):
    """Figure 6's claim that 1024x1024 costs less per pixel than 512x512, per scene and quality:
    one scene where it holds (3 s for 4x the pixels of 1 s: 0.75x) and one where it does not."""
    from synthetic import BASE

    times = {("courtyard", 512): 1.0, ("courtyard", 1024): 3.0, ("forest", 512): 1.0, ("forest", 1024): 5.0}
    rows = [{**BASE, "experiment": "performance_table", "job_index": i, "job_id": f"{s}_{w}",
             "repetition": rep, "scene": s, "scene_size": 64, "quality": "balanced", "threads": 2,
             "width": w, "height": w, "time_total_s": t, "rays_total": 10 * w * w}
            for i, ((s, w), t) in enumerate(times.items()) for rep in range(3)]
    csv = tmp_path / "performance_table.csv"
    pd.DataFrame(rows).to_csv(csv, index=False)
    comps = {c.quantity: c for c in report.experiment_comparisons(csv)}
    holds = comps["Frame time per pixel, 1024x1024 over 512x512, courtyard, balanced"]
    fails = comps["Frame time per pixel, 1024x1024 over 512x512, forest, balanced"]
    assert holds.ours == pytest.approx(0.75) and holds.verdict() == "reproduce"
    assert fails.ours == pytest.approx(1.25) and fails.verdict() == "miss"
    assert "1024x1024" in holds.scale
