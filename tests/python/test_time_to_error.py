"""time_to_error: the analysis on synthetic rows with known answers (calibration share, the
reference's noise taken off, log-log curves, the target runs against the fixed sweep, Razor
against the Embree tracer, the verdicts), then one scene of the quick preset through the harness
against the fake renderer (CSV columns, figure, report)."""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from razorlab import accuracy, execute, figures, report, spec
from razorlab.plots import time_to_error as tte

from synthetic import BASE

REFERENCE_NOISE = 1e-4


def _row(variant: str, setting: str, time: float, measured: float, estimated: float, spp: int | None,
         chosen: int | None = None, scene: str = "courtyard") -> dict:
    return {**BASE, "experiment": "time_to_error", "job_id": f"{scene}_{variant}_{setting}", "repetition": 0,
            "scene": scene, "scene_size": 2, "variant": variant, "setting": setting, "quality": "balanced",
            "threads": 2, "width": 64, "height": 64, "spp": spp, "time_total_s": time,
            "image_relative_mse": measured, "sampling_error_relmse": estimated, "target_error_spp": chosen,
            "host_usable_cores": 2, "host_logical_cores": 2, "switch_trace_isa": "avx2"}


def _frame(targets: dict[str, list[tuple[float, float, float, int]]], fixed_cost: dict[str, float],
           noise: float = 0.04) -> pd.DataFrame:
    """Per variant: fixed spp 2..64 with relmse noise / spp (measured against a reference of
    noise REFERENCE_NOISE) and time fixed_cost * spp; target runs (requested, measured net,
    time, spp chosen); a reference each."""
    rows = []
    for variant, cost in fixed_cost.items():
        for spp in (2, 4, 8, 16, 32, 64):
            error = noise / spp
            rows.append(_row(variant, f"spp{spp}", cost * spp, error + REFERENCE_NOISE, error, spp))
        for requested, measured, time, chosen in targets.get(variant, []):
            rows.append(_row(variant, f"target{requested:g}", time, measured + REFERENCE_NOISE, measured, None, chosen))
        rows.append(_row(variant, "reference", cost * 256, 0.0, REFERENCE_NOISE, 256))
    df = pd.DataFrame(rows)
    df["job_index"] = range(len(df))
    return df


def test_measured_is_net_of_the_references_noise_and_scored_against_the_band():
    df = _frame({"full": [(0.01, 0.009, 1.0, 4), (0.003, 0.0049, 1.0, 14), (0.03, 0.005, 0.1, 2)]}, {"full": 0.1})
    runs = tte.runs(df).set_index("setting")
    assert runs.loc["target0.01", "measured"] == pytest.approx(0.009)  # raw 0.0091 less the reference's 1e-4
    assert runs.loc["target0.01", "measured_raw"] == pytest.approx(0.009 + REFERENCE_NOISE)
    assert runs.loc["target0.01", "within_band"] == 1 and runs.loc["target0.003", "within_band"] == 0  # 1.63x
    assert runs.loc["target0.03", "first_pass_only"] and not runs.loc["target0.01", "first_pass_only"]
    assert runs.loc["spp8", "kind"] == "fixed" and runs.loc["reference", "kind"] == "reference"
    # The first-pass run is left out: one of the two scored runs is within the band.
    assert tte.share_within_band(runs.reset_index()) == (0.5, 2, 1)


def test_a_point_below_the_band_is_outside_it_too():
    df = _frame({"full": [(0.01, 0.006, 1.0, 6), (0.01 / 1.4, 0.005, 1.0, 8)]}, {"full": 0.1})
    runs = tte.runs(df)
    targets = runs[runs["kind"] == "target"].set_index("setting")
    assert targets.loc["target0.01", "within_band"] == 0  # 0.6x: below 1 / 1.5
    assert targets.loc["target0.00714286", "within_band"] == 1  # 0.7x


def test_time_at_interpolates_in_log_log_and_never_extrapolates():
    front = pd.DataFrame({"measured": [1e-3, 1e-2], tte.TIME: [10.0, 1.0]})
    times = tte.time_at(front, [1e-3, np.sqrt(1e-5), 1e-2, 1e-4, 0.1])
    assert times[:3] == pytest.approx([10.0, np.sqrt(10.0), 1.0])  # time ~ 1 / error between points
    assert np.isnan(times[3]) and np.isnan(times[4])


def test_the_curve_is_the_pareto_front():
    pts = pd.DataFrame({"measured": [0.01, 0.005, 0.006, 0.001], tte.TIME: [1.0, 2.0, 3.0, 9.0]})
    assert tte.curve(pts)["measured"].tolist() == [0.001, 0.005, 0.01]  # (0.006, 3 s) is beaten


def test_a_target_run_is_set_beside_the_fixed_curve_at_its_own_error():
    # Fixed: error 0.04 / spp at 0.1 s per spp, so the curve's time at error e is 0.004 / e.
    df = _frame({"full": [(0.001, 0.001, 0.8 * 4.0, 40), (0.0001, 0.0001, 1.0, 400)]}, {"full": 0.1})
    versus = tte.target_against_fixed(tte.runs(df)).set_index("setting")
    assert versus.loc["target0.001", "over_fixed_curve"] == pytest.approx(0.8)
    # The cheapest fixed setting at least as accurate as 0.001 is spp64 (0.000625, 6.4 s).
    assert versus.loc["target0.001", "over_best_single"] == pytest.approx(3.2 / 6.4)
    assert np.isnan(versus.loc["target0.0001", "over_fixed_curve"])  # beyond the sweep's finest


def test_razor_over_embree_at_equal_error():
    targets = {"full": [(0.01, 0.009, 0.9, 4)], "embree": [(0.01, 0.009, 0.3, 4)]}
    df = _frame(targets, {"full": 0.2, "embree": 0.1})  # Razor twice the time at every spp
    ratio = tte.razor_over_embree(tte.runs(df))
    assert ratio["error"].tolist() == [0.01]
    # Razor's curve: its fixed points (0.2 s per spp) and its target run (0.009 at 0.9 s, on the front).
    assert ratio["razor_over_embree"].iloc[0] == pytest.approx(tte.time_at(
        tte.curve(tte.runs(df).query("variant == 'full' and kind != 'reference'")), [0.01])[0]
        / tte.time_at(tte.curve(tte.runs(df).query("variant == 'embree' and kind != 'reference'")), [0.01])[0])
    fixed_only = _frame({"full": [(0.01, 0.02, 99.0, 4)], "embree": [(0.01, 0.02, 99.0, 4)]},
                        {"full": 0.2, "embree": 0.1})  # target runs off the fronts: the fixed curves alone
    assert tte.razor_over_embree(tte.runs(fixed_only))["razor_over_embree"].iloc[0] == pytest.approx(2.0)


def test_the_verdicts_follow_the_numbers():
    good = _frame({"full": [(0.01, 0.009, 0.95 * 0.004 / 0.009, 4), (0.003, 0.0028, 0.95 * 0.004 / 0.0028, 14)],
                   "embree": [(0.01, 0.009, 0.9 * 0.002 / 0.009, 4)]}, {"full": 0.1, "embree": 0.05})
    comps = tte.compare(good)
    share = next(c for c in comps if c.quantity.startswith("Share"))
    assert share.ours == 1.0 and share.verdict() == "reproduce"
    speed = [c for c in comps if c.quantity.startswith("--target-error time") and c.quantity.endswith("Razor")]
    assert speed[0].ours == pytest.approx(0.95) and speed[0].verdict() == "reproduce"  # within 10% of 1
    embree = [c for c in comps if c.quantity.startswith("Razor's speedup")]
    assert embree[0].ours == pytest.approx(0.5, rel=0.05) and not embree[0].like_for_like

    bad = _frame({"full": [(0.01, 0.02, 1.5 * 0.2, 4), (0.003, 0.0028, 1.5 * 0.004 / 0.0028, 14)]}, {"full": 0.1})
    comps = tte.compare(bad)
    share = next(c for c in comps if c.quantity.startswith("Share"))
    assert share.ours == 0.5 and share.verdict() == "miss"
    speed = next(c for c in comps if c.quantity.startswith("--target-error time"))
    assert speed.ours == pytest.approx(1.5) and speed.verdict() == "miss"


def test_setting_labels_parse():
    assert tte.requested_error("target0.003") == 0.003 and tte.requested_error("target1e-05") == 1e-5
    assert np.isnan(tte.requested_error("spp4")) and tte.fixed_spp("spp16") == 16
    assert tte.scene_label(pd.Series({"scene": "scenes/textured/scene.json", "scene_size": None})) == "textured"


# Through the harness, against the fake renderer -----------------------------------------------

def _courtyard_only() -> spec.Experiment:
    """The quick preset on its first scene alone."""
    exp = spec.load("time_to_error")
    quick = dataclasses.replace(exp.preset("quick"), scenes=(spec.Scene("courtyard", 2),))
    return dataclasses.replace(exp, presets={"quick": quick})


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    pytest.importorskip("OpenEXR")
    pytest.importorskip("flip_evaluator")
    from conftest import make_fake_bin

    tmp = tmp_path_factory.mktemp("tte")
    summary = execute.run_experiment(_courtyard_only(), "quick", make_fake_bin(tmp / "bin", ("full", "embree")),
                                     tmp / "results", nproc=2, progress=False)
    assert summary.ok, summary.text()
    return tmp / "results", pd.read_csv(summary.csv)


def test_the_harness_rows_carry_what_the_analysis_reads(run):
    _, df = run
    targets = df[df["setting"].str.startswith("target")]
    assert len(targets) == 8 and targets["target_error_spp"].notna().all()
    assert (targets["reported_spp"] == targets["target_error_spp"]).all()  # the frame's own spp
    assert df["image_relative_mse"].notna().all() and df["sampling_error_relmse"].notna().all()
    runs = tte.runs(df)
    calib = tte.calibration(runs)
    # The fake's noise is what it estimates: measured within 1.5x of estimated on every run.
    assert ((calib["measured"] / calib["estimated"]).between(1 / 1.5, 1.5)).all(), calib
    assert (calib["estimated"] <= calib["requested"]).all()
    # The counts each target run settled on, as its stats say (the fake keeps the preset's 4 and 4).
    assert (targets["target_error_shadow_rays"] == 4).all() and (targets["target_error_ao_rays"] == 4).all()
    assert (calib["shadow_rays"] == 4).all() and (calib["ao_rays"] == 4).all()
    assert runs[runs["kind"] == "fixed"]["shadow_rays"].isna().all()  # the sweep chooses nothing


def test_figure_and_report(run, tmp_path):
    results, _ = run
    paths = figures.make_figure("time_to_error", results, tmp_path)
    assert all(p.stat().st_size > 1000 for p in paths)
    text = report.write_report(results, tmp_path, ["time_to_error"]).read_text()
    assert "Share of --target-error runs with measured relmse within 1.5x" in text
    assert "courtyard size 2, Razor, requested -> 0.03: estimated" in text
    assert " spp at 4 shadow, 4 AO rays, " in text  # the counts a target run chose
    assert "Razor's time over the Embree tracer's at equal measured relmse" in text


def _resume_without_images(results: Path, copy: Path, rerun: set[str] = frozenset()) -> execute.RunSummary:
    """A resumed run in a copy of `results` without its images (results/images is not
    committed: a fresh checkout has the CSV only), the jobs in `rerun` marked unfinished."""
    shutil.copytree(results, copy, ignore=shutil.ignore_patterns("images"))
    csv = copy / "time_to_error.csv"
    df = pd.read_csv(csv)
    df.loc[df["job_id"].isin(rerun), "status"] = "failed"
    df.to_csv(csv, index=False)
    return execute.run_experiment(_courtyard_only(), "quick", results.parent / "bin", copy, nproc=2, progress=False,
                                  resume=True)


def test_a_resumed_run_keeps_the_errors_it_measured_when_the_images_are_gone(run, tmp_path):
    results, before = run
    summary = _resume_without_images(results, tmp_path / "results")
    assert summary.ok and summary.resumed == summary.jobs
    after = pd.read_csv(summary.csv)
    columns = ["job_id", *accuracy.ERROR_COLUMNS]
    pd.testing.assert_frame_equal(after[columns], before[columns])
    paths = figures.make_figure("time_to_error", tmp_path / "results", tmp_path / "figures")
    assert all(p.stat().st_size > 1000 for p in paths)


def test_a_rerun_job_whose_reference_image_is_gone_says_so(run, tmp_path):
    results, before = run
    rerun = before[before["setting"] == "spp4"]["job_id"].iloc[0]
    after = pd.read_csv(_resume_without_images(results, tmp_path / "results", {rerun}).csv).set_index("job_id")
    assert np.isnan(after.loc[rerun, "image_relative_mse"])
    assert "reference image" in after.loc[rerun, "image_error_note"]
    assert "--resume" in after.loc[rerun, "image_error_note"]
    kept = before[before["job_id"] != rerun].set_index("job_id")["image_relative_mse"]
    pd.testing.assert_series_equal(after.loc[kept.index, "image_relative_mse"], kept)


def test_the_figure_without_image_errors_says_so(run, tmp_path):
    _, df = run
    copy = tmp_path / "results"
    copy.mkdir()
    df.assign(image_relative_mse=np.nan).to_csv(copy / "time_to_error.csv", index=False)
    paths = figures.make_figure("time_to_error", copy, tmp_path / "figures")
    assert all(p.stat().st_size > 1000 for p in paths)
    report.write_report(copy, tmp_path / "figures", ["time_to_error"])
